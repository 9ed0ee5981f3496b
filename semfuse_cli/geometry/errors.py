"""Errors raised by :mod:`semfuse_cli.geometry`.

Every message says what was wrong, what was available and what to do.
"""

from __future__ import annotations

from semfuse_cli.errors import SemfuseError


class GeometryError(SemfuseError):
    """Base class of the geometry package's errors."""


class TrajectoryError(GeometryError):
    """A trajectory cannot be built from the given poses (empty, non-finite, conflicting)."""


class ExtrapolationError(TrajectoryError):
    """A pose was requested outside the trajectory's time range (beyond the allowed bound)."""


class TrajectoryGapError(TrajectoryError):
    """A pose was requested inside a gap between odometry poses longer than allowed."""


class FrameLookupError(GeometryError):
    """A frame id is not in the TF tree, or two frames are not connected."""


class CameraModelError(GeometryError):
    """A camera calibration cannot be used (unknown distortion model, bad intrinsics)."""
