"""Small analytic scenes, straight-line trajectories and tiny configs for the sim tests."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from semfuse_cli.sim.actors import ActorBuilder
from semfuse_cli.sim.config import (
    Extrinsic,
    LidarConfig,
    PinholeConfig,
    SceneConfig,
    SimConfig,
    preset_config,
    uniform_beams,
)
from semfuse_cli.sim.layout import plan_city
from semfuse_cli.sim.materials import material_id
from semfuse_cli.sim.mesh import MeshBuilder, Part, quad, quads
from semfuse_cli.sim.paths import PathLoop
from semfuse_cli.sim.props import Piece
from semfuse_cli.sim.rig_presets import RIG_LIDARS
from semfuse_cli.sim.rng import stream
from semfuse_cli.sim.scene import Scene, instance_classes
from semfuse_cli.sim.trajectory import Trajectory

START_NS = 1_700_000_000_000_000_000
SUN = np.array([0.0, 0.0, 1.0])  # overhead: nothing on the ground is shadowed sideways


def wall_x(x: float, class_id: int, material: str = "facade") -> tuple[Part, int, int]:
    """A vertical plane ``x = const`` spanning y, z in [-200, 200]."""
    corners = np.array(
        [[[x, -200.0, -200.0], [x, 200.0, -200.0], [x, 200.0, 200.0], [x, -200.0, 200.0]]]
    )
    return quads(corners), class_id, material_id(material)


def ground(
    class_id: int,
    z: float = 0.0,
    material: str = "asphalt",
    extent: tuple[float, float, float, float] = (-500.0, -500.0, 500.0, 500.0),
) -> tuple[Part, int, int]:
    """A horizontal plane at height ``z``."""
    return quad(*extent, z), class_id, material_id(material)


def scene_of(
    surfaces: list[tuple[Part, int, int]],
    objects: list[tuple[list[Piece], tuple[float, float, float]]] | None = None,
    sun: NDArray[np.float64] = SUN,
) -> Scene:
    """A scene of static surfaces and static objects (each its own instance), no agents."""
    b = MeshBuilder()
    for part, cls, mat in surfaces:
        b.add(part, cls, mat, (0.5, 0.5, 0.5))
    for pieces, (x, y, z) in objects or []:
        inst = b.new_instance()
        for p in pieces:
            b.add(p.part.moved((x, y, z)), p.class_id, p.material, p.albedo, inst)
    static = b.build()
    actors = ActorBuilder(b).build()
    layout = plan_city(SceneConfig(blocks=(1, 1)), stream(0, "layout"))
    route = PathLoop.from_points([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)])
    return Scene(
        static,
        actors,
        layout,
        route,
        0.0,
        sun / np.linalg.norm(sun),
        instance_classes(static, actors.mesh),
    )


def straight_trajectory(
    x: float, y: float, z: float, speed: float = 0.0, heading: float = 0.0
) -> Trajectory:
    """Level motion from ``(x, y, z)`` along ``heading`` at ``speed`` (starts at START_NS)."""
    d = np.array([np.cos(heading), np.sin(heading)])
    n = np.array([-d[1], d[0]])
    p0 = np.array([x, y])
    pts = [p0, p0 + 10_000.0 * d, p0 + 10_000.0 * d - n, p0 - 10_000.0 * d - n, p0 - 10_000.0 * d]
    route = PathLoop.from_points(np.array(pts))
    return Trajectory(
        route=route,
        start_ns=START_NS,
        start_s=0.0,
        speed=speed,
        height=z,
        banking=False,
        forward_pitch=0.0,
        wobble=0.0,
        wave=0.0,
        phases=np.zeros(6),
        bank_s=np.array([0.0, route.length]),
        bank_roll=np.zeros(2),
    )


def ideal_lidar(columns: int = 1024, beams: int = 128, **kw: object) -> LidarConfig:
    """A LiDAR on ``base_link`` itself (identity extrinsic) without noise or dropouts."""
    settings: dict[str, object] = {
        "beam_altitudes_deg": uniform_beams(45.0, -45.0, beams),
        "columns": columns,
        "max_range_m": 1000.0,
        "min_range_m": 0.0,
        "range_noise_m": 0.0,
        "dropout_prob": 0.0,
        "extrinsics": (Extrinsic("base_link", "os_lidar"),),
    }
    settings.update(kw)
    return replace(LidarConfig(), **settings)  # type: ignore[arg-type]


SMALL_CAMERA = PinholeConfig(64, 48, 40.0, 40.0, 32.0, 24.0, (-0.05, 0.02, 0.001, -0.001, 0.0))
SMALL_THERMAL = PinholeConfig(64, 52, 60.0, 60.0, 32.0, 26.0, (-0.1, 0.05, 0.0, 0.0, 0.0))


def tiny_config(
    duration_s: float = 0.25,
    *,
    fmt: str = "mcap",
    lidar: str = "os0-128",
    shadows: bool = False,
    seed: int = 4,
) -> SimConfig:
    """A whole flight that simulates in about a second: small city, sensors at low
    resolution, every sensor at its real rate."""
    base = preset_config(duration_s=duration_s, seed=seed, fmt=fmt, lidar=lidar, columns=512)
    beams = base.lidar.beam_altitudes_deg[::4]
    return replace(
        base,
        scene=replace(base.scene, blocks=(2, 2), block_size_m=(30.0, 40.0), shadows=shadows),
        platform=replace(base.platform, route_origin_block=(0, 0)),
        lidar=replace(base.lidar, beam_altitudes_deg=beams),
        cameras=(replace(base.camera, intrinsics=base.camera.intrinsics.scaled(106, 60)),),
        thermal=replace(base.thermal, intrinsics=base.thermal.intrinsics.scaled(80, 64)),
        ground_truth=replace(base.ground_truth, min_box_pixels=2),
    )


def tiny_rig(rig: str, duration_s: float = 0.25, *, lidar: str | None = None) -> SimConfig:
    """:func:`tiny_config`'s small city and sensors with the cameras of ``rig`` (each at an
    eighth of its resolution) and its LiDAR (``lidar`` None: the rig's)."""
    lidar = lidar or RIG_LIDARS[rig]
    tiny = tiny_config(duration_s, lidar=lidar)
    base = preset_config(duration_s=duration_s, seed=4, columns=512, rig=rig, lidar=lidar)
    cameras = tuple(
        replace(
            c, intrinsics=c.intrinsics.scaled(c.intrinsics.width // 8, c.intrinsics.height // 8)
        )
        for c in base.cameras
    )
    return replace(
        tiny,
        rig=base.rig,
        platform=replace(base.platform, route_origin_block=(0, 0)),
        lidar=replace(base.lidar, beam_altitudes_deg=base.lidar.beam_altitudes_deg[::4]),
        cameras=cameras,
        thermal=replace(
            tiny.thermal, extrinsics=base.thermal.extrinsics, enabled=base.thermal.enabled
        ),
    )
