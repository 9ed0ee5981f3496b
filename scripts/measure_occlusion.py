"""Score the cloud fusion's occlusion test against the simulator's ground truth.

For sampled scans of a simulated flight, every valid LiDAR return that projects into the
RGB camera's image is truly visible when a ray cast from the camera centre (the scene at
the camera's time) reaches it (within 5 cm + 0.5 % of its distance), and truly hidden when
the ray stops at least 5 % of the distance (and 25 cm) short of it; returns in between lie
on a surface that touches the one in front of them (a curb, a facade's relief) and are
not scored (their number is reported). The occlusion test of ``fusion.cloud`` (the scan's
own depth buffer and the aligned depth image, as ``semfuse process`` runs it) keeps or
hides each return at each working width; the script reports the share of truly visible
returns kept and of truly hidden ones hidden. Points are the measured (noisy) returns,
deskewed with the true trajectory; the depth image is the simulator's (noisy, D455-like).
The KITTI-like figure is the real SemanticKITTI scan of ../shared/real with KITTI's camera
2 calibration (odometry sequence 00, 1242 x 375): the share of its in-view points hidden.

    PYTHONPATH=. python scripts/measure_occlusion.py --scans 12 --lidar hdl-64 --widths 424 0
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from semfuse_cli._arrays import F64, Bool
from semfuse_cli.frames import CameraInfo
from semfuse_cli.fusion.cloud import occlusion_visible
from semfuse_cli.fusion.config import CloudFusionConfig
from semfuse_cli.geometry import CameraModel, invert_transform
from semfuse_cli.geometry.lidar_spacing import angular_spacing
from semfuse_cli.pipeline.resolution import FrameScaler
from semfuse_cli.sim import preset_config
from semfuse_cli.sim.lidar import LidarSim, lidar_model, sweep_poses
from semfuse_cli.sim.raycast import SceneCaster
from semfuse_cli.sim.rig import build_rig
from semfuse_cli.sim.scene import build_scene
from semfuse_cli.sim.sensors import CameraSim, Timings
from semfuse_cli.sim.trajectory import build_trajectory

REAL = Path(__file__).resolve().parents[2] / "shared" / "real" / "semantickitti_000000"


@dataclasses.dataclass
class Score:
    visible: int = 0
    visible_kept: int = 0
    hidden: int = 0
    hidden_hidden: int = 0
    ambiguous: int = 0

    def add(self, truth: tuple[Bool, Bool], kept: Bool) -> None:
        visible, hidden = truth
        self.visible += int(visible.sum())
        self.visible_kept += int((visible & kept).sum())
        self.hidden += int(hidden.sum())
        self.hidden_hidden += int((hidden & ~kept).sum())
        self.ambiguous += int((~visible & ~hidden).sum())

    def as_dict(self) -> dict[str, float]:
        return {
            "visible": self.visible,
            "hidden": self.hidden,
            "ambiguous": self.ambiguous,
            "visible_kept_pct": round(100 * self.visible_kept / max(self.visible, 1), 2),
            "hidden_hidden_pct": round(100 * self.hidden_hidden / max(self.hidden, 1), 2),
        }


def _flight(seed: int, lidar: str, duration_s: float):  # type: ignore[no-untyped-def]
    config = preset_config(duration_s=duration_s, seed=seed, lidar=lidar, thermal=False)
    scene = build_scene(config)
    caster = SceneCaster(scene, config.threads)
    trajectory = build_trajectory(config, scene.route, scene.start_s)
    rig = build_rig(config)
    cameras = CameraSim(config, scene, caster, rig, trajectory=trajectory, timings=Timings())
    model = lidar_model(config.lidar)
    lidar_sim = LidarSim(
        model,
        caster,
        trajectory,
        rig.t_base_lidar,
        seed=config.seed,
        materials=cameras.materials,
        sun=scene.sun,
        shadow_map=cameras.shadow_map,
    )
    return config, caster, trajectory, rig, cameras, model, lidar_sim


def _truth(caster: SceneCaster, t_s: float, centre: F64, world: F64) -> tuple[Bool, Bool]:
    """Which world points a ray from the camera centre reaches (visible), and which it
    does not by a clear margin (hidden)."""
    delta = world - centre
    dist = np.linalg.norm(delta, axis=1)
    rays = np.concatenate([np.broadcast_to(centre, world.shape), delta / dist[:, None]], axis=1)
    hit = caster.cast_rays(rays.astype(np.float32), t_s).distance
    visible = hit >= dist - (0.05 + 0.005 * dist)
    hidden = hit < dist - np.maximum(0.25, 0.05 * dist)
    return np.asarray(visible), np.asarray(hidden)


def measure_sim(
    seed: int, lidar: str, scans: int, widths: list[int], cfg: CloudFusionConfig
) -> dict[str, object]:
    config, caster, trajectory, rig, cameras, model, lidar_sim = _flight(
        seed, lidar, 0.1 * scans + 1.0
    )
    scores = {w: Score() for w in widths}
    camera_period = config.camera.period_ns
    for i in range(scans):
        t_l = config.start_time_ns + (i + 5) * config.lidar.period_ns
        sweep = lidar_sim.sweep(t_l, i + 5)
        since = t_l + 50_000_000 - config.start_time_ns - config.camera.phase_ns
        j = round(since / camera_period)  # the camera frame nearest to mid-sweep
        t_c = config.start_time_ns + config.camera.phase_ns + j * camera_period
        frame = cameras.color_frame(j, t_c)
        t_map_cam = trajectory.poses(np.array([t_c]))[0] @ rig.t_base_camera
        # The measured returns, deskewed with the true per-column poses, in the camera frame.
        poses = sweep_poses(model, trajectory, rig.t_base_lidar, t_l)  # (W, 4, 4)
        h, w = sweep.shape
        xyz = np.stack([sweep.fields[c] for c in "xyz"], axis=1).astype(np.float64)
        column = np.tile(np.arange(w), h)
        valid = np.flatnonzero(sweep.valid)
        world_measured = np.einsum("nij,nj->ni", poses[column[valid], :3, :3], xyz[valid])
        world_measured += poses[column[valid], :3, 3]
        cam_from_map = invert_transform(t_map_cam)
        cam = world_measured @ cam_from_map[:3, :3].T + cam_from_map[:3, 3]
        info = frame.info
        base = CameraModel.from_camera_info(info)
        uv, depth = base.project(cam)
        inside = (depth > cfg.min_depth_m) & np.isfinite(uv[:, 0])
        inside &= (uv[:, 0] >= -0.5) & (uv[:, 0] < info.width - 0.5)
        inside &= (uv[:, 1] >= -0.5) & (uv[:, 1] < info.height - 0.5)
        idx = np.flatnonzero(inside)
        t_s = (t_c - trajectory.start_ns) * 1e-9
        spacing = angular_spacing(xyz[valid])
        truth = _truth(caster, t_s, t_map_cam[:3, 3], sweep.world_points[idx].astype(np.float64))
        depth_m = frame.depth_mm.astype(np.float32) / 1000.0 if frame.depth_mm is not None else None
        for width in widths:
            scaler = FrameScaler(width)
            scaled = scaler.info(info)
            camera = CameraModel.from_camera_info(scaled)
            depth_img = None
            if depth_m is not None:
                from semfuse_cli.frames import DepthFrame

                depth_img = scaler.depth(DepthFrame(t_c, info.frame_id, depth_m)).depth
            kept = occlusion_visible(camera, cam[idx], depth_img, cfg, spacing)
            scores[width].add(truth, kept)
    return {str(w): s.as_dict() for w, s in scores.items()}


def measure_kitti(widths: list[int], cfg: CloudFusionConfig) -> dict[str, object]:
    """The share of the in-view points of the real SemanticKITTI scan the test hides,
    with KITTI's camera 2 calibration (odometry sequence 00)."""
    scan = np.fromfile(REAL / "000000.bin", dtype=np.float32).reshape(-1, 4)[:, :3]
    p2 = np.array(
        [[718.856, 0.0, 607.1928, 45.38225], [0.0, 718.856, 185.2157, -0.1130887], [0, 0, 1, 0.0]]
    )
    tr = np.array(
        [
            [4.276802385584e-04, -9.999672484946e-01, -8.084491683471e-03, -1.198459927713e-02],
            [-7.210626507497e-03, 8.081198471645e-03, -9.999413164504e-01, -5.403984729748e-02],
            [9.999738645903e-01, 4.859485810390e-04, -7.206933692422e-03, -2.921968648686e-01],
        ]
    )
    cam = scan.astype(np.float64) @ tr[:, :3].T + tr[:, 3]
    cam[:, 0] += p2[0, 3] / p2[0, 0]
    info = CameraInfo(0, "cam2", 1242, 375, "none", p2[:, :3], np.zeros(5), np.eye(3), p2)
    out: dict[str, object] = {}
    for width in widths:
        scaled = FrameScaler(width).info(info)
        camera = CameraModel.from_camera_info(scaled)
        uv, depth = camera.project(cam)
        inside = (depth > cfg.min_depth_m) & (uv[:, 0] >= -0.5) & (uv[:, 0] < scaled.width - 0.5)
        inside &= (uv[:, 1] >= -0.5) & (uv[:, 1] < scaled.height - 0.5)
        idx = np.flatnonzero(inside)
        kept = occlusion_visible(camera, cam[idx], None, cfg, angular_spacing(scan))
        out[str(width)] = {
            "in_view": int(idx.size),
            "hidden_pct": round(100 * (1 - kept.mean()), 2),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scans", type=int, default=10)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--lidar", default="os0-128")
    parser.add_argument("--widths", type=int, nargs="+", default=[424, 0])
    parser.add_argument("--set", action="append", default=[], help="fusion.cloud KEY=VALUE")
    args = parser.parse_args()
    values = {}
    for item in args.set:
        key, _, text = item.partition("=")
        values[key] = json.loads(text)
    cfg = CloudFusionConfig(**values)
    t0 = time.perf_counter()
    report = {
        "config": {
            k: v for k, v in dataclasses.asdict(cfg).items() if "occlusion" in k or "depth" in k
        },
        "sim": measure_sim(args.seed, args.lidar, args.scans, args.widths, cfg),
        "kitti": measure_kitti(args.widths, cfg) if REAL.is_dir() else None,
        "seconds": round(time.perf_counter() - t0, 1),
    }
    json.dump(report, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
