"""Validated configuration of the sync stage (frozen dataclasses with defaults).

Times are ``int`` nanoseconds. Every sensor's stamps are moved onto the common clock by its
``offset_ns`` (``common = header.stamp + offset_ns``) before matching.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, Literal

from semfuse_cli.config_checks import build_section, check_choice, check_int, check_mapping
from semfuse_cli.errors import ConfigError

MissingPolicy = Literal["keep", "skip", "error"]
InvalidPolicy = Literal["skip", "error"]
_MISSING = ("keep", "skip", "error")
_INVALID = ("skip", "error")

_MS = 1_000_000


@dataclass(frozen=True, slots=True)
class StreamConfig:
    """Matching of one camera stream against its reference.

    Attributes:
        tolerance_ns: the largest ``|t_frame - t_reference|`` that still counts as a match.
        offset_ns: added to this sensor's header stamps to put them on the common clock.
        missing: when no frame is within the tolerance: ``keep`` the reference with this
            frame as None, ``skip`` the reference (counted), or raise an ``error``.
    """

    SECTION: ClassVar[str] = "sync.<stream>"
    tolerance_ns: int = 50 * _MS
    offset_ns: int = 0
    missing: MissingPolicy = "keep"

    def __post_init__(self) -> None:
        check_int(self.SECTION, "tolerance_ns", self.tolerance_ns, 0)
        check_int(self.SECTION, "offset_ns", self.offset_ns)
        check_choice(self.SECTION, "missing", self.missing, _MISSING)


@dataclass(frozen=True, slots=True)
class LidarStreamConfig:
    """The LiDAR stream: only a clock offset (scans are the reference of the cloud path).

    Attributes:
        offset_ns: added to the scan stamps to put them on the common clock.
        image_tolerance_ns: for the image path, the largest ``|t_scan - t_rgb|`` for which
            an RGB frame gets a scan.
        image_missing: image-path policy when no scan is within ``image_tolerance_ns``.
    """

    SECTION: ClassVar[str] = "sync.lidar"
    offset_ns: int = 0
    image_tolerance_ns: int = 100 * _MS
    image_missing: MissingPolicy = "keep"

    def __post_init__(self) -> None:
        check_int(self.SECTION, "offset_ns", self.offset_ns)
        check_int(self.SECTION, "image_tolerance_ns", self.image_tolerance_ns, 0)
        check_choice(self.SECTION, "image_missing", self.image_missing, _MISSING)


@dataclass(frozen=True, slots=True)
class SyncConfig:
    """The ``sync`` section.

    Attributes:
        lidar: LiDAR clock offset and the image path's scan matching.
        rgb: RGB frames against each scan.
        depth: depth frames against their RGB frame (aligned depth: a tight tolerance).
        thermal: thermal frames against each scan (cloud path) or RGB frame (image path).
        reorder_window_ns: how far a frame's stamp may lag the newest stamp seen on any
            stream (log order is arrival order: a LiDAR scan arrives a sweep after its
            stamp). It bounds the buffers: frames older than this window are dropped.
        on_missing_pose: a frame whose time the odometry does not cover: ``skip`` or ``error``.
        on_missing_camera_info: a camera frame without ``CameraInfo``: ``skip`` or ``error``.
        on_missing_tf: a frame whose ``frame_id`` is not connected to the base in TF.
        histogram_bins: number of bins over ``[-tolerance, +tolerance]`` in the diagnostics.
        camera_offsets_ns: per camera name, an offset added to that camera's (and its
            depth's) stamps instead of ``rgb.offset_ns`` / ``depth.offset_ns`` /
            ``thermal.offset_ns``: each camera of a rig on its own clock.
    """

    SECTION: ClassVar[str] = "sync"
    lidar: LidarStreamConfig = field(default_factory=LidarStreamConfig)
    rgb: StreamConfig = field(default_factory=lambda: StreamConfig(tolerance_ns=50 * _MS))
    depth: StreamConfig = field(default_factory=lambda: StreamConfig(tolerance_ns=20 * _MS))
    thermal: StreamConfig = field(default_factory=lambda: StreamConfig(tolerance_ns=50 * _MS))
    reorder_window_ns: int = 200 * _MS
    on_missing_pose: InvalidPolicy = "skip"
    on_missing_camera_info: InvalidPolicy = "error"
    on_missing_tf: InvalidPolicy = "error"
    histogram_bins: int = 20
    camera_offsets_ns: Mapping[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        s = self.SECTION
        if not isinstance(self.camera_offsets_ns, Mapping):
            raise ConfigError(
                f"{s}.camera_offsets_ns must map camera names to offsets in ns, got "
                f"{self.camera_offsets_ns!r}."
            )
        for name, offset in self.camera_offsets_ns.items():
            check_int(s, f"camera_offsets_ns.{name}", offset)
        for name, kind in (
            ("lidar", LidarStreamConfig),
            ("rgb", StreamConfig),
            ("depth", StreamConfig),
            ("thermal", StreamConfig),
        ):
            if not isinstance(getattr(self, name), kind):
                raise ConfigError(f"{s}.{name} must be a mapping of {kind.__name__} settings.")
        check_int(s, "reorder_window_ns", self.reorder_window_ns, 0)
        check_choice(s, "on_missing_pose", self.on_missing_pose, _INVALID)
        check_choice(s, "on_missing_camera_info", self.on_missing_camera_info, _INVALID)
        check_choice(s, "on_missing_tf", self.on_missing_tf, _INVALID)
        check_int(s, "histogram_bins", self.histogram_bins, 1)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None) -> SyncConfig:
        """Build from the YAML ``sync`` mapping (missing keys take their defaults)."""
        if data is None:
            return cls()
        if not isinstance(data, Mapping):
            raise ConfigError(f"sync must be a mapping, got {type(data).__name__}.")
        allowed = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise ConfigError(
                f"sync.{unknown[0]} is not a known setting; sync accepts: {', '.join(allowed)}."
            )
        kwargs: dict[str, Any] = dict(data)
        if "lidar" in data:
            kwargs["lidar"] = _section(LidarStreamConfig, data["lidar"], "sync.lidar")
        for name in ("rgb", "depth", "thermal"):
            if name in data:
                merged = {
                    **_defaults(getattr(cls(), name)),
                    **check_mapping(data[name], f"sync.{name}"),
                }
                kwargs[name] = _section(StreamConfig, merged, f"sync.{name}")
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        """A YAML/JSON-able mapping that ``from_dict`` reads back to an equal config."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = _defaults(value) if hasattr(value, "__dataclass_fields__") else value
        return out


def _defaults(value: Any) -> dict[str, Any]:
    return {f.name: getattr(value, f.name) for f in fields(value)}


def _section(kind: type[Any], data: Any, section: str) -> Any:
    """Build a stream section, re-raising its errors under the stream's own key."""
    try:
        return build_section(kind, data, section)
    except ConfigError as err:
        raise ConfigError(str(err).replace("sync.<stream>", section)) from err
