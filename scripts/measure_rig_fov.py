"""How much of each LiDAR scan a simulator rig's cameras see (geometric FoV, no occlusion).

For sweeps every 6 s of a 60 s flight (seed 0, the rig's platform and route), every valid
noise-free return is projected into each camera with the pipeline's own projection
(``geometry.project_points``, the camera's CameraInfo, the exposure pose at the sweep
stamp); a return is in a camera's FoV when it lands inside its image. Prints the share of
returns in each camera's FoV and in any camera's, per rig.

    PYTHONPATH=. python scripts/measure_rig_fov.py default paper surround
"""

from __future__ import annotations

import argparse

import numpy as np

from semfuse_cli.geometry import CameraModel
from semfuse_cli.geometry.visibility import project_points
from semfuse_cli.sim import preset_config
from semfuse_cli.sim.camera import camera_model
from semfuse_cli.sim.lidar import LidarSim, lidar_model
from semfuse_cli.sim.materials import material_table
from semfuse_cli.sim.raycast import SceneCaster
from semfuse_cli.sim.rig import build_rig
from semfuse_cli.sim.scene import build_scene
from semfuse_cli.sim.trajectory import build_trajectory


def rig_fov(rig: str, sweeps: int = 10, duration_s: float = 60.0) -> None:
    """Print the FoV shares of ``rig``'s cameras over ``sweeps`` sweeps of the flight."""
    cfg = preset_config(rig=rig, duration_s=duration_s)
    scene = build_scene(cfg)
    trajectory = build_trajectory(cfg, scene.route, scene.start_s)
    rig_ = build_rig(cfg)
    lidar = LidarSim(
        lidar_model(cfg.lidar),
        SceneCaster(scene),
        trajectory,
        rig_.t_base_lidar,
        seed=cfg.seed,
        materials=material_table(),
        sun=scene.sun,
        shadow_map=None,
    )
    cams = [
        CameraModel.from_camera_info(camera_model(c.intrinsics).camera_info(0, c.frame_id))
        for c in cfg.cameras
    ]
    step = int(cfg.duration_ns // cfg.lidar.period_ns) // sweeps
    seen = np.zeros(len(cams))
    any_cam, total = 0, 0
    for k in range(0, sweeps * step, step):
        stamp = cfg.start_time_ns + k * cfg.lidar.period_ns
        world = lidar.sweep(stamp, k).world_points.astype(np.float64)
        t_map_base = trajectory.poses(np.array([stamp]))[0]
        inside = []
        for cam, t_base_cam in zip(cams, rig_.t_base_cameras, strict=True):
            t_cam_map = np.linalg.inv(t_map_base @ t_base_cam)
            points = world @ t_cam_map[:3, :3].T + t_cam_map[:3, 3]
            inside.append(project_points(cam, points).in_image)
        mask = np.array(inside)
        seen += mask.sum(axis=1)
        any_cam += int(mask.any(axis=0).sum())
        total += world.shape[0]
    per = ", ".join(
        f"{c.name} {100 * n / total:.1f} %" for c, n in zip(cfg.cameras, seen, strict=True)
    )
    print(f"{rig}: {total} returns, {100 * any_cam / total:.1f} % in some camera's FoV ({per})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("rigs", nargs="+", choices=["default", "paper", "surround"])
    parser.add_argument("--sweeps", type=int, default=10)
    args = parser.parse_args()
    for rig in args.rigs:
        rig_fov(rig, args.sweeps)


if __name__ == "__main__":
    main()
