"""Validated settings of the simulator (frozen dataclasses with the paper's defaults).

The defaults reproduce the platform of Bultmann et al. (ECMR 2021, Sec. III-A) as the
``default`` rig: a DJI M210 with an Ouster OS0-128, a RealSense D455 (colour + aligned
depth) and a FLIR ADK thermal camera, flying ~12 m above an urban scene.
:func:`preset_config` picks a rig (:mod:`semfuse_cli.sim.rig_presets`: ``paper``'s two
stacked D455s, ``surround``'s six cameras on a car) and the ground-vehicle domain of KITTI
(Velodyne HDL-64 on a car). Every value is checked when the record is built; a bad one
raises :class:`~semfuse_cli.sim.errors.SimConfigError` naming the key (``lidar.columns``).
Seconds and Hz appear only here, as user-facing knobs; the simulator works in ``int``
nanoseconds. The sections' records live in :mod:`~semfuse_cli.sim.sensor_config`,
:mod:`~semfuse_cli.sim.world_config` and :mod:`~semfuse_cli.sim.mounts`; the YAML form in
:mod:`~semfuse_cli.sim.config_yaml`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, cast

from semfuse_cli.logs.write import FORMATS, LogFormat
from semfuse_cli.sim._checks import choice, integer, number
from semfuse_cli.sim.errors import SimConfigError
from semfuse_cli.sim.mounts import (
    ADK_THERMAL,
    D455_COLOR,
    D455_COLOR_FULL_FOV,
    OPTICAL_RPY_DEG,
    SURROUND_COLOR,
    Extrinsic,
    PinholeConfig,
    Vec3,
)
from semfuse_cli.sim.rig_presets import RIG_NAMES, RigName, rig_parts
from semfuse_cli.sim.sensor_config import (
    COLUMN_CHOICES,
    CameraConfig,
    LidarConfig,
    OdometryConfig,
    ThermalConfig,
    hdl64_beams,
    uniform_beams,
)
from semfuse_cli.sim.world_config import (
    PLATFORM_KINDS,
    GroundTruthConfig,
    PlatformConfig,
    PlatformKind,
    SceneConfig,
)

__all__ = [
    "ADK_THERMAL",
    "COLUMN_CHOICES",
    "D455_COLOR",
    "D455_COLOR_FULL_FOV",
    "OPTICAL_RPY_DEG",
    "PLATFORM_KINDS",
    "RIG_NAMES",
    "SURROUND_COLOR",
    "CameraConfig",
    "Extrinsic",
    "GroundTruthConfig",
    "LidarConfig",
    "OdometryConfig",
    "PinholeConfig",
    "PlatformConfig",
    "PlatformKind",
    "RigName",
    "SceneConfig",
    "SimConfig",
    "ThermalConfig",
    "Vec3",
    "hdl64_beams",
    "preset_config",
    "uniform_beams",
]

SECTIONS: dict[str, type[Any]] = {
    "scene": SceneConfig,
    "platform": PlatformConfig,
    "lidar": LidarConfig,
    "thermal": ThermalConfig,
    "odometry": OdometryConfig,
    "ground_truth": GroundTruthConfig,
}


@dataclass(frozen=True, slots=True)
class SimConfig:
    """Everything :func:`~semfuse_cli.sim.simulate` needs; build it with :func:`preset_config`.

    Attributes:
        duration_s: flight length; every sensor message lies in ``[start, start + duration)``.
        seed: one integer decides the scene, the agents and every noise draw.
        format: log format of the output (``mcap``, ``bag``, ``ros2``).
        start_time_ns: stamp of the first message (ns since the epoch).
        threads: ray-casting threads (0 = all cores).
        rig: the rig preset the sensors came from (``default``, ``paper``, ``surround``;
            see :mod:`~semfuse_cli.sim.rig_presets`); the sensors are the fields below.
        cameras: the RGB(-D) cameras, each with its own name, topics and mount.
    """

    duration_s: float = 10.0
    seed: int = 0
    format: LogFormat = "mcap"
    start_time_ns: int = 1_623_240_000_000_000_000
    threads: int = 0
    rig: RigName = "default"
    scene: SceneConfig = field(default_factory=SceneConfig)
    platform: PlatformConfig = field(default_factory=PlatformConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    cameras: tuple[CameraConfig, ...] = (CameraConfig(),)
    thermal: ThermalConfig = field(default_factory=ThermalConfig)
    odometry: OdometryConfig = field(default_factory=OdometryConfig)
    ground_truth: GroundTruthConfig = field(default_factory=GroundTruthConfig)

    def __post_init__(self) -> None:
        number("duration_s", self.duration_s, 0.0, 3600.0, open_lo=True)
        integer("seed", self.seed, 0, 2**63 - 1)
        choice("format", self.format, FORMATS)
        integer("start_time_ns", self.start_time_ns, 0)
        integer("threads", self.threads, 0, 1024)
        choice("rig", self.rig, RIG_NAMES)
        for name, cls in SECTIONS.items():
            if not isinstance(getattr(self, name), cls):
                raise SimConfigError(f"{name} must be a {cls.__name__}.")
        if not isinstance(self.cameras, tuple) or not self.cameras:
            raise SimConfigError(
                "cameras must list at least one camera (enabled: false leaves one out)."
            )
        for i, cam in enumerate(self.cameras):
            if not isinstance(cam, CameraConfig):
                raise SimConfigError(f"cameras[{i}] must be a CameraConfig, got {cam!r}.")
        bx, by = self.scene.blocks
        (lx, ly), (ox, oy) = self.platform.loop_blocks, self.platform.route_origin_block
        if ox + lx > bx or oy + ly > by:
            raise SimConfigError(
                f"platform.route_origin_block {self.platform.route_origin_block} + "
                f"platform.loop_blocks {self.platform.loop_blocks} does not fit the "
                f"scene.blocks grid {self.scene.blocks}; enlarge the grid or move the loop."
            )
        self._check_names()

    def _check_names(self) -> None:
        """Cameras, frames, topics and TF edges must not collide."""
        _unique("camera name", [c.name for c in self.cameras], "every camera needs its own name")
        frames = [self.lidar.frame_id, *(c.frame_id for c in self.cameras), self.thermal.frame_id]
        if self.lidar.frame_id in frames[1:] or self.thermal.frame_id in frames[:-1]:
            raise SimConfigError(
                "lidar.frame_id, camera.frame_id and thermal.frame_id must differ."
            )
        _unique("frame_id", frames, "every sensor needs its own frame")
        topics = [self.lidar.topic, self.odometry.topic, self.thermal.topic]
        topics += [self.thermal.info_topic, *(t for c in self.cameras for t in c.topics)]
        if self.lidar.metadata_topic:
            topics.append(self.lidar.metadata_topic)
        _unique("topic", topics, "every sensor stream needs its own topic")
        edges: dict[str, Extrinsic] = {}
        chains = [self.lidar.extrinsics, self.thermal.extrinsics]
        for edge in (e for chain in chains + [c.extrinsics for c in self.cameras] for e in chain):
            if edges.setdefault(edge.child, edge) != edge:
                raise SimConfigError(
                    f"the TF frame {edge.child!r} is placed twice, under {edges[edge.child].parent}"
                    f" and under {edge.parent} (or at two poses); give each sensor its own frames."
                )

    @property
    def camera(self) -> CameraConfig:
        """The first camera: the default rig's one camera."""
        return self.cameras[0]

    @property
    def duration_ns(self) -> int:
        return round(self.duration_s * 1e9)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SimConfig:
        """Build from a (YAML) mapping; see :func:`~semfuse_cli.sim.config_yaml.sim_config`."""
        from semfuse_cli.sim.config_yaml import sim_config

        return sim_config(data)


def _unique(what: str, values: list[str], hint: str) -> None:
    twice = [v for v, n in Counter(values).items() if n > 1]
    if twice:
        raise SimConfigError(f"{what} {twice[0]!r} is used twice; {hint}.")


def preset_config(
    *,
    duration_s: float = 10.0,
    seed: int = 0,
    fmt: str = "mcap",
    lidar: str | None = None,
    columns: int = 1024,
    thermal: bool | None = None,
    camera: bool = True,
    ground_truth_topics: bool = True,
    rig: str = "default",
) -> SimConfig:
    """The config behind ``semfuse simulate``'s flags.

    ``lidar="os0-128"`` is the paper's UAV; ``lidar="hdl-64"`` puts a KITTI-like Velodyne
    HDL-64E (and the cameras, looking ahead) on a car driving the streets at 8 m/s — the
    ground-vehicle domain the LiDAR segmentation model is trained on. ``rig`` picks the
    cameras (:mod:`~semfuse_cli.sim.rig_presets`); ``lidar`` None is the rig's (the
    OS0-128; the HDL-64E on ``surround``'s car); ``camera`` False disables all cameras;
    ``thermal`` None keeps the rig's choice (on, except for ``surround``).
    """
    choice("format", fmt, FORMATS)
    integer("columns", columns)
    choice("columns", columns, COLUMN_CHOICES)
    parts = rig_parts(rig, lidar=lidar, columns=columns)
    on = parts.thermal.enabled if thermal is None else thermal
    base = SimConfig()
    return replace(
        base,
        duration_s=duration_s,
        seed=seed,
        format=cast(LogFormat, fmt),
        rig=cast(RigName, rig),
        platform=parts.platform,
        lidar=parts.lidar,
        cameras=tuple(replace(c, enabled=camera) for c in parts.cameras),
        thermal=replace(parts.thermal, enabled=on),
        ground_truth=replace(base.ground_truth, topics=ground_truth_topics),
    )
