"""``simulate``: fly the platform through the scene and write the log and its ground truth.

Recipe:

1. build the scene (static mesh, agents, route) and the ray caster from the seed;
2. lay out every sensor's message stamps for the flight (each at its rate and phase);
3. walk through them in time order — LiDAR sweeps, RGB-D frames, thermal frames and
   odometry — simulating each and writing it through the log writer;
4. accumulate the noise-free LiDAR hits into the annotated map and write it beside the log;
   the log and the map are renamed into place together, when all are complete.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np

from semfuse_cli.io.atomic import Partial
from semfuse_cli.logs import check_replaceable, open_writer
from semfuse_cli.sim.annotated_map import (
    VoxelAccumulator,
    check_map_replaceable,
    map_files,
    stage_annotated_map,
)
from semfuse_cli.sim.config import SimConfig
from semfuse_cli.sim.errors import SimConfigError
from semfuse_cli.sim.lidar import LidarSim, lidar_model
from semfuse_cli.sim.odometry import OdometryBatch, OdometrySource
from semfuse_cli.sim.publish import Publisher
from semfuse_cli.sim.raycast import SceneCaster
from semfuse_cli.sim.rig import build_rig
from semfuse_cli.sim.scene import build_scene
from semfuse_cli.sim.sensors import CameraSim, Timings
from semfuse_cli.sim.trajectory import build_trajectory

_ODOM_CHUNK = 100  # odometry noise is drawn per chunk of this many messages
_ORDER = {"odom": 0, "lidar": 1, "camera": 2, "thermal": 3}
_SUFFIX = {"mcap": ".mcap", "bag": ".bag", "ros2": ""}

ProgressFn = Callable[[int, int], None]


@dataclass(frozen=True, slots=True, eq=False)
class SimResult:
    """What :func:`simulate` wrote.

    Attributes:
        log_path: the log (a file, or a folder for ``ros2``).
        map_path / map_sidecar_path: the annotated map PLY and its YAML, or None.
        messages: messages written per topic.
        num_voxels: voxels in the annotated map.
        scene_triangles / num_agents: size of the scene.
        timings_s: seconds per stage (``scene``, ``lidar``, ``camera_cast``, ...,
            ``write``, ``map``); ``wall_s`` the whole run.
    """

    log_path: Path
    map_path: Path | None
    map_sidecar_path: Path | None
    config: SimConfig
    messages: Mapping[str, int]
    num_voxels: int
    scene_triangles: int
    num_agents: int
    timings_s: Mapping[str, float]
    wall_s: float


def _stamps(config: SimConfig, period_ns: int, phase_ns: int) -> Iterator[int]:
    end = config.start_time_ns + config.duration_ns
    stamp = config.start_time_ns + phase_ns
    while stamp < end:
        yield stamp
        stamp += period_ns


def camera_groups(config: SimConfig) -> list[tuple[int, ...]]:
    """The enabled cameras (indices into ``config.cameras``) grouped by equal rate and
    phase: a group's frames share their stamps and are rendered together."""
    groups: dict[tuple[int, int], list[int]] = {}
    for i, cam in enumerate(config.cameras):
        if cam.enabled:
            groups.setdefault((cam.period_ns, cam.phase_ns), []).append(i)
    return [tuple(g) for g in groups.values()]


def _order(sensor: str) -> int:
    return _ORDER.get(sensor, _ORDER["camera"])


def schedule(config: SimConfig) -> Iterator[tuple[int, str, int]]:
    """``(stamp_ns, sensor, index)`` of every message batch, in time order; ``sensor`` is
    ``odom``, ``lidar``, ``thermal`` or ``camera:<g>`` for group ``g`` of
    :func:`camera_groups` (whose frames are in config order at equal stamps)."""
    streams = [
        ((s, "odom", k) for k, s in enumerate(_stamps(config, config.odometry.period_ns, 0)))
    ]
    streams.append(
        (s, "lidar", k) for k, s in enumerate(_stamps(config, config.lidar.period_ns, 0))
    )
    for g, group in enumerate(camera_groups(config)):
        cam = config.cameras[group[0]]
        streams.append(
            (s, f"camera:{g}", k)
            for k, s in enumerate(_stamps(config, cam.period_ns, cam.phase_ns))
        )
    if config.thermal.enabled:
        streams.append(
            (s, "thermal", k)
            for k, s in enumerate(
                _stamps(config, config.thermal.period_ns, config.thermal.phase_ns)
            )
        )
    return heapq.merge(*streams, key=lambda e: (e[0], _order(e[1])))


def _count(config: SimConfig) -> int:
    d = config.duration_ns
    n = -(-d // config.odometry.period_ns) + -(-d // config.lidar.period_ns)
    for group in camera_groups(config):
        cam = config.cameras[group[0]]
        n += -(-(d - cam.phase_ns) // cam.period_ns)
    if config.thermal.enabled:
        n += -(-(d - config.thermal.phase_ns) // config.thermal.period_ns)
    return int(n)


def check_output(out: Path, config: SimConfig) -> None:
    """The output name must match the format (``.mcap``, ``.bag``, a folder for ``ros2``)."""
    want = _SUFFIX[config.format]
    if out.suffix.lower() != want and not (config.format == "ros2" and out.suffix == ""):
        hint = f"name it {out.with_suffix(want).name}" if want else "give a folder name"
        what = f"a {want} file" if want else "a ROS 2 bag folder"
        raise SimConfigError(
            f"{out}: format {config.format!r} writes {what}; {hint} or pick the format that "
            "matches the name (mcap, bag, ros2)."
        )


class _Flight:
    """The simulation state of one flight: scene, sensors and the ground-truth map."""

    def __init__(self, config: SimConfig, timings: Timings) -> None:
        t0 = time.perf_counter()
        self.config = config
        self.timings = timings
        self.scene = build_scene(config)
        self.caster = SceneCaster(self.scene, config.threads)
        self.trajectory = build_trajectory(config, self.scene.route, self.scene.start_s)
        self.rig = build_rig(config)
        timings.add("scene", t0)
        self.cameras = CameraSim(
            config, self.scene, self.caster, self.rig, trajectory=self.trajectory, timings=timings
        )
        self.lidar = LidarSim(
            lidar_model(config.lidar),
            self.caster,
            self.trajectory,
            self.rig.t_base_lidar,
            seed=config.seed,
            materials=self.cameras.materials,
            sun=self.scene.sun,
            shadow_map=self.cameras.shadow_map,
        )
        self.odometry = OdometrySource(config.odometry, self.trajectory, config.seed)
        self.gt_map = VoxelAccumulator(config.ground_truth.voxel_size_m)
        self.groups = camera_groups(config)
        self._batch: tuple[int, OdometryBatch] | None = None

    def step(self, pub: Publisher, stamp: int, sensor: str, index: int) -> None:
        """Simulate and write one scheduled message batch."""
        t0 = time.perf_counter()
        if sensor == "odom":
            self._odometry(pub, index)
        elif sensor == "lidar":
            sweep = self.lidar.sweep(stamp, index)
            t0 = self.timings.add("lidar", t0)
            if self.config.ground_truth.annotated_map:
                self.gt_map.add(sweep.world_points, sweep.world_labels)
                t0 = self.timings.add("map", t0)
            pub.sweep(sweep)
            self.timings.add("write", t0)
        elif sensor == "thermal":
            thermal = self.cameras.thermal_frame(index, stamp)
            t0 = time.perf_counter()
            pub.thermal(thermal)
            self.timings.add("write", t0)
        else:
            group = self.groups[int(sensor.partition(":")[2])]
            frames = self.cameras.color_frames(group, index, stamp)
            t0 = time.perf_counter()
            for i, frame in zip(group, frames, strict=True):
                pub.color(frame, self.config.cameras[i])
            self.timings.add("write", t0)

    def _odometry(self, pub: Publisher, index: int) -> None:
        """Odometry message ``index``; its noise is drawn per chunk of messages."""
        odo = self.config.odometry
        chunk = index // _ODOM_CHUNK
        if self._batch is None or self._batch[0] != chunk:
            t0 = time.perf_counter()
            first = self.config.start_time_ns + chunk * _ODOM_CHUNK * odo.period_ns
            stamps = first + np.arange(_ODOM_CHUNK, dtype=np.int64) * odo.period_ns
            self._batch = (chunk, self.odometry.batch(stamps))
            self.timings.add("odometry", t0)
        t0 = time.perf_counter()
        batch, k = self._batch[1], index % _ODOM_CHUNK
        pub.odometry(
            batch.record(k, odo.frame_id, odo.child_frame_id, published=True),
            batch.record(k, odo.frame_id, odo.child_frame_id, published=False),
        )
        self.timings.add("write", t0)

    def stage_map(self, out: Path) -> tuple[list[Partial], int]:
        """The annotated map beside the log, under partial names; its voxel count."""
        t0 = time.perf_counter()
        amap = self.gt_map.result()
        cfg = self.config
        desc = f"seed {cfg.seed}, {cfg.duration_s:g} s, {cfg.platform.kind} with {cfg.lidar.model}"
        if cfg.rig != "default":
            desc += f", rig {cfg.rig}"
        staged = stage_annotated_map(out, amap, desc)
        self.timings.add("map", t0)
        return staged, amap.num_voxels


def _write_flight(
    out: Path,
    config: SimConfig,
    flight: _Flight,
    timings: Timings,
    *,
    progress: ProgressFn | None,
    overwrite: bool,
) -> tuple[Publisher, list[Partial], int]:
    """Every message of the flight into the log, then the annotated map committed beside
    it (nothing of it left behind on a failure)."""
    total = _count(config)
    num_voxels = 0
    with map_files(out) as staged:
        with open_writer(out, config.format, overwrite=overwrite) as writer:
            pub = Publisher(writer, config)
            pub.static(flight.rig.static_transforms)
            for done, (stamp, sensor, index) in enumerate(schedule(config), start=1):
                flight.step(pub, stamp, sensor, index)
                if progress is not None:
                    progress(done, total)
            if config.ground_truth.annotated_map:
                files, num_voxels = flight.stage_map(out)
                staged.extend(files)
            t0 = time.perf_counter()
        timings.add("write", t0)  # closing the log flushes its last chunks
        for partial in staged:
            partial.commit()
    return pub, staged, num_voxels


def simulate(
    out: Path | str,
    config: SimConfig,
    *,
    progress: ProgressFn | None = None,
    overwrite: bool = False,
) -> SimResult:
    """Simulate a flight into the log ``out`` and its annotated map beside it.

    The log and the map are written under partial names and renamed when all are complete,
    so a failure (a full disk) leaves no partial file and earlier files as they were.

    Args:
        out: ``flight.mcap``, ``flight.bag`` or a ROS 2 bag folder (per ``config.format``).
        config: every setting; see :func:`~semfuse_cli.sim.config.preset_config`.
        progress: called as ``progress(done, total)`` after each message batch.
        overwrite: replace an existing log (and its map) that semfuse wrote; other
            existing paths are never replaced (see
            :func:`~semfuse_cli.logs.provenance.check_replaceable`).

    Raises:
        SimConfigError: the name does not fit the format.
        LogWriteError: the path may not be replaced, or the log cannot be written.
        SimError: the annotated map may not be replaced or cannot be written.
    """
    out = Path(out)
    check_output(out, config)
    # Before any work: refuse what may not be replaced.
    check_replaceable(out, config.format, overwrite=overwrite)
    if config.ground_truth.annotated_map:
        check_map_replaceable(out, overwrite=overwrite)
    wall = time.perf_counter()
    timings = Timings()
    flight = _Flight(config, timings)
    pub, staged, num_voxels = _write_flight(
        out, config, flight, timings, progress=progress, overwrite=overwrite
    )
    map_path = staged[0].target if staged else None
    side_path = staged[1].target if staged else None
    scene = flight.scene
    return SimResult(
        log_path=out,
        map_path=map_path,
        map_sidecar_path=side_path,
        config=config,
        messages=MappingProxyType(dict(pub.counts)),
        num_voxels=num_voxels,
        scene_triangles=scene.static.num_triangles + scene.actors.mesh.num_triangles,
        num_agents=scene.actors.count,
        timings_s=MappingProxyType(dict(timings.seconds)),
        wall_s=time.perf_counter() - wall,
    )
