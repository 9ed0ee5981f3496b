"""Validated configuration of the geometry stage (frozen dataclasses with defaults).

Times are ``int`` nanoseconds. ``GeometryConfig.from_dict`` reads the ``geometry`` section of
a YAML config; a bad value raises :class:`~semfuse_cli.errors.ConfigError` naming the key,
e.g. ``geometry.trajectory.max_gap_ns``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, Literal, TypeVar

from semfuse_cli._arrays import F64
from semfuse_cli.config_checks import (
    build_section,
    build_sections,
    check_bool,
    check_choice,
    check_float,
    check_int,
)
from semfuse_cli.errors import ConfigError
from semfuse_cli.geometry.se3 import is_rigid, transform_from_quat

InterpolationMode = Literal["auto", "linear", "hermite"]
_INTERPOLATION_MODES = ("auto", "linear", "hermite")

T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class TrajectoryConfig:
    """How poses are interpolated between odometry messages.

    Attributes:
        interpolation: ``linear`` (slerp + linear), ``hermite`` (cubic Hermite on position and
            on the rotation vector, using the odometry twist; requires twist on every pose)
            or ``auto`` (``hermite`` when every pose has twist, else ``linear``).
        max_extrapolation_ns: how far before the first / after the last pose a query may
            reach (constant velocity); 0 makes any query outside the range an error.
        max_gap_ns: two consecutive poses further apart than this form a gap; a query inside
            a gap is an error. ``0`` disables gap detection.
    """

    SECTION: ClassVar[str] = "geometry.trajectory"
    interpolation: InterpolationMode = "auto"
    max_extrapolation_ns: int = 0
    max_gap_ns: int = 1_000_000_000

    def __post_init__(self) -> None:
        check_choice(self.SECTION, "interpolation", self.interpolation, _INTERPOLATION_MODES)
        check_int(self.SECTION, "max_extrapolation_ns", self.max_extrapolation_ns, 0)
        check_int(self.SECTION, "max_gap_ns", self.max_gap_ns, 0)


@dataclass(frozen=True, slots=True)
class ExtrinsicOverride:
    """A static transform ``T_parent_child`` that replaces (or adds) a TF edge.

    Attributes:
        parent: parent frame id.
        child: child frame id.
        translation: ``(x, y, z)`` metres.
        rotation_xyzw: unit quaternion ``(x, y, z, w)`` (ROS order).
    """

    SECTION: ClassVar[str] = "geometry.tf.extrinsics"
    parent: str
    child: str
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        for name in ("parent", "child"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                raise ConfigError(f"{self.SECTION}.{name} must be a non-empty frame id.")
        if self.parent == self.child:
            raise ConfigError(f"{self.SECTION}: parent and child are both {self.parent!r}.")
        for name, size in (("translation", 3), ("rotation_xyzw", 4)):
            value = getattr(self, name)
            if not isinstance(value, Sequence) or len(value) != size:
                raise ConfigError(f"{self.SECTION}.{name} must be a list of {size} numbers.")
            converted = tuple(check_float(self.SECTION, name, v) for v in value)
            object.__setattr__(self, name, converted)
        norm = math.sqrt(sum(v * v for v in self.rotation_xyzw))
        if abs(norm - 1.0) > 1e-3:
            raise ConfigError(
                f"{self.SECTION}.rotation_xyzw must be a unit quaternion (x, y, z, w); "
                f"its norm is {norm:.6f}."
            )

    @property
    def matrix(self) -> F64:
        """``T_parent_child (4, 4) float64``."""
        out = transform_from_quat(self.translation, self.rotation_xyzw)
        assert is_rigid(out)
        return out


@dataclass(frozen=True, slots=True)
class TfConfig:
    """TF tree settings.

    Attributes:
        extrinsics: static transforms that override the log's ``/tf_static`` edges between the
            same two frames (in either direction) or add missing ones.
    """

    SECTION: ClassVar[str] = "geometry.tf"
    extrinsics: tuple[ExtrinsicOverride, ...] = ()

    def __post_init__(self) -> None:
        items = []
        for item in self.extrinsics:
            if isinstance(item, ExtrinsicOverride):
                items.append(item)
            elif isinstance(item, Mapping):
                items.append(build_section(ExtrinsicOverride, item, ExtrinsicOverride.SECTION))
            else:
                raise ConfigError(
                    f"{self.SECTION}.extrinsics entries must be mappings with parent, child, "
                    f"translation and rotation_xyzw; got {item!r}."
                )
        object.__setattr__(self, "extrinsics", tuple(items))


@dataclass(frozen=True, slots=True)
class ProjectionConfig:
    """LiDAR-to-camera projection settings (paper Eq. 1 and beyond).

    Attributes:
        deskew: move every point by the motion between its own time and the camera's capture
            time (needs per-point time offsets); otherwise use the scan stamp for all points.
        min_depth_m: points closer than this to the camera plane are not projected.
        max_depth_m: points further away are not projected (``inf`` for no limit).
        rectified: project with ``P`` (rectified image, no distortion) instead of ``K, D``.
        occlusion: drop points hidden behind nearer points (depth-buffer test).
        occlusion_radius_px: half-size of the square each point covers in the depth buffer.
        occlusion_tolerance_m: a point this much behind the buffer depth still counts visible.
        occlusion_tolerance_rel: plus this fraction of the buffer depth.
    """

    SECTION: ClassVar[str] = "geometry.projection"
    deskew: bool = True
    min_depth_m: float = 0.1
    max_depth_m: float = math.inf
    rectified: bool = False
    occlusion: bool = False
    occlusion_radius_px: int = 2
    occlusion_tolerance_m: float = 0.3
    occlusion_tolerance_rel: float = 0.02

    def __post_init__(self) -> None:
        s = self.SECTION
        check_bool(s, "deskew", self.deskew)
        check_bool(s, "rectified", self.rectified)
        check_bool(s, "occlusion", self.occlusion)
        lo = check_float(s, "min_depth_m", self.min_depth_m, 0.0)
        hi = check_float(s, "max_depth_m", self.max_depth_m, 0.0, allow_inf=True)
        if hi <= lo:
            raise ConfigError(f"{s}.max_depth_m ({hi}) must be larger than min_depth_m ({lo}).")
        check_int(s, "occlusion_radius_px", self.occlusion_radius_px, 0)
        check_float(s, "occlusion_tolerance_m", self.occlusion_tolerance_m, 0.0)
        check_float(s, "occlusion_tolerance_rel", self.occlusion_tolerance_rel, 0.0)


@dataclass(frozen=True, slots=True)
class GeometryConfig:
    """The ``geometry`` section: trajectory, TF and projection settings."""

    SECTION: ClassVar[str] = "geometry"
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    tf: TfConfig = field(default_factory=TfConfig)
    projection: ProjectionConfig = field(default_factory=ProjectionConfig)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None) -> GeometryConfig:
        """Build from the YAML ``geometry`` mapping (missing keys take their defaults)."""
        parts = {"trajectory": TrajectoryConfig, "tf": TfConfig, "projection": ProjectionConfig}
        return build_sections(cls, data, "geometry", parts)

    def to_dict(self) -> dict[str, Any]:
        """A YAML/JSON-able mapping that ``from_dict`` reads back to an equal config."""
        return {
            "trajectory": {
                "interpolation": self.trajectory.interpolation,
                "max_extrapolation_ns": self.trajectory.max_extrapolation_ns,
                "max_gap_ns": self.trajectory.max_gap_ns,
            },
            "tf": {
                "extrinsics": [
                    {
                        "parent": e.parent,
                        "child": e.child,
                        "translation": list(e.translation),
                        "rotation_xyzw": list(e.rotation_xyzw),
                    }
                    for e in self.tf.extrinsics
                ]
            },
            "projection": {
                f.name: getattr(self.projection, f.name) for f in fields(self.projection)
            },
        }
