"""The LiDAR against analytic cases: known planes, a moving sensor, the ouster-ros layout."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from sim_fixtures import START_NS, ground, ideal_lidar, scene_of, straight_trajectory, wall_x

from semfuse_cli.frames import LidarScan
from semfuse_cli.logs import LogMessage, decode_message, encode
from semfuse_cli.sim.classes import class_ids
from semfuse_cli.sim.config import LidarConfig, hdl64_beams, preset_config
from semfuse_cli.sim.lidar import (
    OUSTER_OFFSETS,
    OUSTER_POINT_STEP,
    LidarSim,
    Sweep,
    lidar_model,
    sweep_poses,
)
from semfuse_cli.sim.materials import material_table
from semfuse_cli.sim.publish import POINTCLOUD2
from semfuse_cli.sim.raycast import SceneCaster
from semfuse_cli.sim.scene import Scene
from semfuse_cli.sim.trajectory import Trajectory


def _sweep(scene: Scene, traj: Trajectory, cfg: LidarConfig, index: int = 0) -> Sweep:
    sim = LidarSim(
        lidar_model(cfg),
        SceneCaster(scene),
        traj,
        np.eye(4),
        seed=1,
        materials=material_table(),
        sun=scene.sun,
    )
    return sim.sweep(START_NS, index)


def test_ray_onto_ground_plane_returns_range_and_label() -> None:
    ids = class_ids()
    h = 10.0
    cfg = ideal_lidar(columns=512, beams=32)
    sweep = _sweep(scene_of([ground(ids.road)]), straight_trajectory(0, 0, h), cfg)
    el = np.radians(np.asarray(cfg.beam_altitudes_deg))
    rows = np.repeat(np.arange(cfg.beams), cfg.columns)
    down = el[rows] < -np.radians(20.0)  # steep enough that dark asphalt still returns
    expected_mm = np.round(h / np.sin(-el[rows[down]]) * 1000.0)
    rng_mm = sweep.fields["range"].astype(np.float64)
    np.testing.assert_allclose(rng_mm[down], expected_mm, atol=1.0)
    assert np.all(sweep.labels[down] == ids.road)
    np.testing.assert_allclose(sweep.fields["z"][down], -h, atol=2e-3)
    # beams above the horizon see nothing: kept in place, zeroed, unlabeled
    up = el[rows] > 0
    assert not sweep.valid[up].any()
    assert np.all(sweep.fields["range"][up] == 0)
    assert np.all(sweep.fields["x"][up] == 0) and np.all(sweep.fields["z"][up] == 0)
    assert np.all(sweep.labels[up] == ids.unlabeled)
    # the noise-free world points of the valid returns lie on the plane
    np.testing.assert_allclose(sweep.world_points[:, 2], 0.0, atol=1e-3)


def test_each_return_carries_the_class_of_the_surface_it_hit() -> None:
    ids = class_ids()
    surfaces = [
        ground(ids.road, extent=(-500, -500, 500, 0)),
        ground(ids.sidewalk, z=0.0, material="concrete", extent=(-500, 0, 500, 500)),
    ]
    sweep = _sweep(scene_of(surfaces), straight_trajectory(0.3, 0.3, 5.0), ideal_lidar(512, 32))
    world_y = sweep.world_points[:, 1]
    labels = sweep.labels[sweep.valid]
    assert np.all(labels[world_y < -0.01] == ids.road)
    assert np.all(labels[world_y > 0.01] == ids.sidewalk)


def test_moving_sensor_skews_a_straight_wall_by_its_motion() -> None:
    ids = class_ids()
    speed, wall = 10.0, 30.0
    cfg = ideal_lidar(columns=1024, beams=16)
    traj = straight_trajectory(0.0, 0.0, 0.0, speed=speed)
    sweep = _sweep(scene_of([wall_x(wall, ids.building)]), traj, cfg)
    ok = sweep.valid
    t = sweep.fields["t"][ok].astype(np.float64) * 1e-9
    x = sweep.fields["x"][ok].astype(np.float64)
    assert np.all(sweep.labels[ok] == ids.building)
    # every point is where its beam hit at its own time, in the sensor frame of that time
    np.testing.assert_allclose(x, wall - speed * t, atol=2e-3)
    # so the published (not deskewed) wall is slanted by speed * time spread of its columns
    skew = x.max() - x.min()
    assert skew == pytest.approx(speed * (t.max() - t.min()), abs=4e-3)
    assert skew > 0.4  # the wall fills about half the sweep: ~50 ms at 10 m/s
    # moving the points with the pose of their own column time makes the wall straight again
    model = lidar_model(cfg)
    poses = np.broadcast_to(
        sweep_poses(model, traj, np.eye(4), START_NS)[None], (cfg.beams, cfg.columns, 4, 4)
    ).reshape(-1, 4, 4)[ok]
    xyz = np.stack([sweep.fields[a][ok] for a in "xyz"], 1).astype(np.float64)
    world = np.einsum("nij,nj->ni", poses[:, :3, :3], xyz) + poses[:, :3, 3]
    np.testing.assert_allclose(world[:, 0], wall, atol=2e-3)


def test_ring_and_time_fields_follow_the_column_timing() -> None:
    ids = class_ids()
    cfg = ideal_lidar(columns=512, beams=8)
    sweep = _sweep(scene_of([ground(ids.road)]), straight_trajectory(0, 0, 3.0), cfg)
    ring = sweep.fields["ring"].reshape(8, 512)
    t = sweep.fields["t"].reshape(8, 512).astype(np.int64)
    assert np.all(ring == np.arange(8)[:, None])
    assert np.all(t == (np.arange(512) * 100_000_000 // 512)[None, :])
    assert t.max() < 100_000_000


def test_dropouts_and_blind_zone_keep_the_grid_and_zero_the_point() -> None:
    ids = class_ids()
    scene = scene_of([ground(ids.road)])
    lost = _sweep(scene, straight_trajectory(0, 0, 5.0), ideal_lidar(512, 8, dropout_prob=1.0))
    assert lost.valid.sum() == 0 and lost.fields["range"].max() == 0
    assert lost.world_points.shape == (0, 3)
    near = _sweep(scene, straight_trajectory(0, 0, 5.0), ideal_lidar(512, 8, min_range_m=100.0))
    assert near.valid.sum() == 0


def test_dark_slanted_surfaces_fade_before_bright_ones() -> None:
    ids = class_ids()
    cfg = ideal_lidar(512, 64, max_range_m=60.0)
    traj = straight_trajectory(0, 0, 10.0)
    dark = _sweep(scene_of([ground(ids.road, material="asphalt")]), traj, cfg)
    bright = _sweep(scene_of([ground(ids.road, material="road_paint")]), traj, cfg)
    assert bright.valid.sum() > dark.valid.sum() > 0
    # asphalt (rho 0.17): lost beyond max_range * sqrt(rho cos / 0.8)
    r = dark.fields["range"][dark.valid].astype(np.float64) / 1000.0
    cos = 10.0 / r
    assert np.all(r <= 60.0 * np.sqrt(0.17 * cos / 0.8) + 1e-3)


def test_sweep_encodes_in_the_ouster_ros_point_layout() -> None:
    ids = class_ids()
    cfg = ideal_lidar(columns=512, beams=16)
    sweep = _sweep(scene_of([ground(ids.road)]), straight_trajectory(0, 0, 4.0), cfg)
    msg = encode.pointcloud2(
        START_NS,
        "os_lidar",
        sweep.fields,
        16,
        512,
        offsets=OUSTER_OFFSETS,
        point_step=OUSTER_POINT_STEP,
    )
    assert msg.point_step == 48 and msg.row_step == 48 * 512
    layout = {f.name: (f.offset, f.datatype) for f in msg.fields}
    assert layout == {
        "x": (0, 7),
        "y": (4, 7),
        "z": (8, 7),
        "intensity": (16, 7),
        "t": (20, 6),
        "reflectivity": (24, 4),
        "ring": (26, 4),
        "ambient": (28, 4),
        "range": (32, 6),
    }
    scan = decode_message(LogMessage("/ouster/points", POINTCLOUD2, START_NS, msg, 2))
    assert isinstance(scan, LidarScan)
    assert scan.shape == (16, 512)
    np.testing.assert_array_equal(scan.valid, sweep.valid)
    assert scan.time_offset_ns is not None
    np.testing.assert_array_equal(scan.time_offset_ns, sweep.fields["t"].astype(np.int64))


def test_hdl64_preset_sits_on_a_car_like_kitti() -> None:
    cfg = preset_config(lidar="hdl-64", columns=2048)
    beams = np.asarray(cfg.lidar.beam_altitudes_deg)
    assert cfg.lidar.beams == 64 and cfg.lidar.columns == 2048
    assert beams[0] == pytest.approx(2.0) and beams[-1] == pytest.approx(-24.33)
    assert beams == pytest.approx(np.asarray(hdl64_beams()))
    assert cfg.platform.kind == "car" and cfg.lidar.extrinsics[0].xyz[2] == pytest.approx(1.73)
    # a level car on flat ground: the lowest beam meets the road 1.73 / tan(24.33 deg) away
    ids = class_ids()
    lidar = replace(cfg.lidar, columns=512, range_noise_m=0.0, dropout_prob=0.0, min_range_m=0.0)
    t_base = np.eye(4)
    t_base[2, 3] = 1.73
    sim = LidarSim(
        lidar_model(lidar),
        SceneCaster(scene_of([ground(ids.road)])),
        straight_trajectory(0, 0, 0.0),
        t_base,
        seed=0,
        materials=material_table(),
        sun=np.array([0.0, 0.0, 1.0]),
    )
    sweep = sim.sweep(START_NS, 0)
    last = sweep.fields["range"].reshape(64, 512)[-1].astype(np.float64) / 1000.0
    assert last == pytest.approx(1.73 / np.sin(np.radians(24.33)), abs=2e-3)
