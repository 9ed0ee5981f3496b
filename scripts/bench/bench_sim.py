"""Benchmark the simulator: a full-rate flight with every sensor, and where the time goes.

Usage: ``python scripts/bench/bench_sim.py [--rig R] [--duration S] [--keep FLIGHT.mcap]``.
By default it simulates the 60 s benchmark flight (OS0-128 at 1024 columns and 10 Hz, RGB-D
848 x 480 at 30 Hz, thermal 640 x 512 at 9 Hz, odometry at 100 Hz, all ground truth) into a
temporary folder that is removed afterwards; ``--rig paper`` the paper rig's (two stacked
RGB-D 640 x 400 at 30 Hz instead of one); ``--keep`` writes it (and its annotated map) to a
path instead, for use as the benchmark flight. A rig with several cameras also times its
first two cameras cast in one batch against one after the other (30 instants, alternating).
Prints one line per figure (``name: value unit``) and exits 0.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from semfuse_cli.sim import SimConfig, SimResult, preset_config, simulate
from semfuse_cli.sim.camera import camera_model, render
from semfuse_cli.sim.raycast import SceneCaster
from semfuse_cli.sim.rig import build_rig
from semfuse_cli.sim.scene import build_scene
from semfuse_cli.sim.sensors import CameraSim, Timings
from semfuse_cli.sim.trajectory import build_trajectory


def _raycast_rate() -> None:
    """Open3D ray casting of one full-resolution colour frame into the default scene."""
    cfg = preset_config()
    scene = build_scene(cfg)
    caster = SceneCaster(scene)
    model = camera_model(cfg.camera.intrinsics)
    traj = build_trajectory(cfg, scene.route, scene.start_s)
    pose = traj.poses(np.array([cfg.start_time_ns]))[0] @ build_rig(cfg).t_base_camera
    render(model, caster, pose, 0.0)  # builds the BVH
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        render(model, caster, pose, 0.0)
        best = min(best, time.perf_counter() - t0)
    rays = model.rays.shape[0]
    print(f"scene_triangles: {scene.static.num_triangles + scene.actors.mesh.num_triangles} count")
    print(f"raycast_colour_frame: {best * 1e3:.1f} ms")
    print(f"raycast_rate: {rays / best / 1e6:.2f} Mrays/s")


def _joint_cast(cfg: SimConfig, instants: int = 30) -> None:
    """The rig's first two cameras cast in one batch or one after the other, alternating."""
    scene = build_scene(cfg)
    caster = SceneCaster(scene)
    traj = build_trajectory(cfg, scene.route, scene.start_s)
    cams = CameraSim(cfg, scene, caster, build_rig(cfg), trajectory=traj, timings=Timings())
    first = cfg.start_time_ns + cfg.camera.phase_ns
    joint, split = [], []
    for k in range(0, 2 * instants, 2):
        t0 = time.perf_counter()
        cams.color_frames((0, 1), k, first + k * cfg.camera.period_ns)
        t1 = time.perf_counter()
        for cam in (0, 1):
            cams.color_frames((cam,), k + 1, first + (k + 1) * cfg.camera.period_ns)
        joint.append(t1 - t0)
        split.append(time.perf_counter() - t1)
    print(f"two_cameras_one_cast: {np.median(joint) * 1e3:.0f} ms")
    print(f"two_cameras_one_after_the_other: {np.median(split) * 1e3:.0f} ms")


def _report(result: SimResult, duration: float) -> None:
    msgs = result.messages
    cfg = result.config
    t = result.timings_s
    print(f"sim_{duration:g}s_wall: {result.wall_s:.1f} s")
    print(f"sim_realtime_factor: {result.wall_s / duration:.2f} x")
    for stage in sorted(t):
        print(f"stage_{stage}: {t[stage]:.1f} s")
    sweeps = msgs.get(cfg.lidar.topic, 0)
    colour = sum(msgs.get(cam.color_topic, 0) for cam in cfg.cameras)
    thermal = msgs.get(cfg.thermal.topic, 0)
    if sweeps:
        print(f"lidar_sweep: {t.get('lidar', 0.0) / sweeps * 1e3:.1f} ms")
    if colour:
        cam = sum(v for k, v in t.items() if k.startswith("camera_"))
        print(f"colour_depth_frame: {cam / colour * 1e3:.1f} ms (per camera)")
    if thermal:
        th = sum(v for k, v in t.items() if k.startswith("thermal_"))
        print(f"thermal_frame: {th / thermal * 1e3:.1f} ms")
    messages = sum(msgs.values())
    print(f"write_per_message: {t.get('write', 0.0) / max(messages, 1) * 1e3:.2f} ms")
    print(f"messages: {messages} count")
    size = result.log_path.stat().st_size if result.log_path.is_file() else 0
    print(f"log_size: {size / 1e6:.0f} MB")
    print(f"annotated_map_voxels: {result.num_voxels} count")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="flight length (s)")
    parser.add_argument("--keep", type=Path, default=None, help="write the flight here")
    parser.add_argument("--rig", default="default", help="default, paper or surround")
    args = parser.parse_args()
    _raycast_rate()
    config = preset_config(duration_s=args.duration, seed=0, rig=args.rig)
    if len(config.cameras) > 1:
        _joint_cast(config)
    if args.keep is not None:
        result = simulate(args.keep, config, overwrite=True)
        _report(result, args.duration)
        return
    with tempfile.TemporaryDirectory(prefix="semfuse-bench-sim-") as tmp:
        result = simulate(Path(tmp) / "bench_flight.mcap", config)
        _report(result, args.duration)


if __name__ == "__main__":
    main()
