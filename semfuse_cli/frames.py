"""Typed records that cross stage boundaries.

Conventions (see ``docs/design.md``):

* time is ``int`` nanoseconds since the epoch (``stamp_ns``), offsets are ``int64`` ns;
* poses are ``(4, 4) float64`` homogeneous transforms ``T_target_source`` (a point in the
  source frame maps into the target frame as ``p_target = T @ p_source``);
* arrays are owned by the record and must not be mutated after construction.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from semfuse_cli._arrays import F32, F64, I32, I64, U16, Array, Bool, Ints


@dataclass(frozen=True, slots=True)
class TimeLayout:
    """How a driver publishes each point's time: the field(s), the PointField type and the
    unit of its message definition (the reference, absolute or relative to the scan stamp,
    is told from the values: drivers offer both)."""

    driver: str
    fields: tuple[str, ...]
    datatype: str  # numpy name of the PointField type: uint32, float32, float64
    unit: str  # ns, s, or s+ns (a seconds field and a nanoseconds field)
    source: str  # the definition it comes from


@dataclass(frozen=True, slots=True)
class TimeReading:
    """The per-point time a scan was read with: its layout and reference."""

    layout: TimeLayout
    absolute: bool  # the values were times on the stamp's clock (subtracted)

    def describe(self) -> str:
        ref = "absolute" if self.absolute else "relative to the scan stamp"
        return (
            f"{'/'.join(self.layout.fields)} ({self.layout.driver}: {self.layout.datatype} "
            f"{self.layout.unit}, {ref})"
        )


@dataclass(frozen=True, slots=True, eq=False)
class LidarScan:
    """One LiDAR sweep.

    Attributes:
        stamp_ns: scan stamp (``header.stamp``), ns since the epoch.
        frame_id: sensor frame of ``xyz``.
        xyz: ``(N, 3) float32`` point coordinates in metres; invalid returns keep their slot.
        intensity: ``(N,) float32`` intensity (or reflectivity when the driver has none).
        valid: ``(N,) bool``; False for missing returns (zeros, NaN, inf).
        time_offset_ns: ``(N,) int64`` per-point time relative to ``stamp_ns``, or None.
        shape: organized ``(H, W)`` with ``N == H * W`` in row-major order, or None.
        ring: ``(N,) uint16`` beam index, or None.
        fields: every other point field by name, ``(N,)`` arrays in their native dtype.
        time_reading: how ``time_offset_ns`` was read (the driver's time field, its type,
            unit and reference), or None.
    """

    stamp_ns: int
    frame_id: str
    xyz: F32
    intensity: F32
    valid: Bool
    time_offset_ns: I64 | None = None
    shape: tuple[int, int] | None = None
    ring: U16 | None = None
    fields: Mapping[str, Array] = field(default_factory=dict)
    time_reading: TimeReading | None = None

    @property
    def num_points(self) -> int:
        return int(self.xyz.shape[0])

    @property
    def num_valid(self) -> int:
        return int(np.count_nonzero(self.valid))

    def subset(self, index: Ints, *, fields: bool = True) -> LidarScan:
        """The points ``index`` (e.g. ``np.flatnonzero(valid)``) as an unorganized scan.

        Every per-point array (``xyz``, ``intensity``, ``valid``, time offsets, ``ring``,
        and with ``fields`` the other ``fields``) is taken at ``index``; ``shape`` becomes
        None.
        """
        return LidarScan(
            self.stamp_ns,
            self.frame_id,
            self.xyz[index],
            self.intensity[index],
            self.valid[index],
            None if self.time_offset_ns is None else self.time_offset_ns[index],
            None,
            None if self.ring is None else self.ring[index],
            {name: values[index] for name, values in self.fields.items()} if fields else {},
            self.time_reading,
        )


@dataclass(frozen=True, slots=True, eq=False)
class ImageFrame:
    """A decoded camera image.

    ``pixels`` is ``(H, W, 3) uint8`` RGB for colour encodings (``rgb8``; BGR and alpha
    inputs are converted), ``(H, W) uint8`` for ``mono8``, ``(H, W) uint16`` for ``mono16``
    and ``16UC1``, ``(H, W) float32`` for ``32FC1``. ``encoding`` names that normalized
    layout; ``source_encoding`` is what the message said.
    """

    stamp_ns: int
    frame_id: str
    pixels: Array
    encoding: str
    source_encoding: str

    @property
    def height(self) -> int:
        return int(self.pixels.shape[0])

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])


@dataclass(frozen=True, slots=True, eq=False)
class DepthFrame:
    """Depth image in metres: ``depth (H, W) float32``, NaN where there is no measurement."""

    stamp_ns: int
    frame_id: str
    depth: F32

    @property
    def height(self) -> int:
        return int(self.depth.shape[0])

    @property
    def width(self) -> int:
        return int(self.depth.shape[1])


@dataclass(frozen=True, slots=True, eq=False)
class CameraInfo:
    """Intrinsic calibration of one camera (``sensor_msgs/CameraInfo``).

    ``k (3, 3)``, ``r (3, 3)``, ``p (3, 4)`` float64; ``d (n,)`` float64 distortion
    coefficients of ``distortion_model`` (``plumb_bob``, ``rational_polynomial``,
    ``equidistant`` or ``none``).
    """

    stamp_ns: int
    frame_id: str
    width: int
    height: int
    distortion_model: str
    k: F64
    d: F64
    r: F64
    p: F64


@dataclass(frozen=True, slots=True, eq=False)
class PoseStamped:
    """A pose ``T_parent_child (4, 4) float64`` at ``stamp_ns``.

    From ``nav_msgs/Odometry`` (``child_frame_id`` set, twist in the child frame when the
    log has it), ``geometry_msgs/PoseStamped`` or ``PoseWithCovarianceStamped``
    (``child_frame_id`` empty). ``linear_velocity`` and ``angular_velocity`` are ``(3,)
    float64`` or None when the message has no twist (all zeros counts as none).
    """

    stamp_ns: int
    frame_id: str
    child_frame_id: str
    transform: F64
    linear_velocity: F64 | None = None
    angular_velocity: F64 | None = None


@dataclass(frozen=True, slots=True, eq=False)
class Transform:
    """One TF edge: ``transform`` is ``T_parent_child (4, 4) float64``."""

    stamp_ns: int
    parent_frame_id: str
    child_frame_id: str
    transform: F64
    static: bool


@dataclass(frozen=True, slots=True, eq=False)
class Detections:
    """2-D detections in one image.

    ``boxes (K, 4) float32`` as ``x_min, y_min, x_max, y_max`` in pixels; ``class_ids (K,)
    int32`` fused-taxonomy ids; ``scores (K,) float32`` in ``[0, 1]``.
    """

    stamp_ns: int
    frame_id: str
    boxes: F32
    class_ids: I32
    scores: F32

    def __len__(self) -> int:
        return int(self.boxes.shape[0])
