"""Project the nuScenes sample's LiDAR sweep into its six cameras and save overlay PNGs.

Each PNG shows the camera image with the visible points drawn over it, red near to blue
far (50 m), using the full motion-compensated chain of paper Eq. 1 (the odometry pose at
each camera's own stamp). Prints one line per camera.

Usage::

    .venv/bin/python scripts/nuscenes_overlay.py OUT_DIR [--log ../shared/real/nuscenes_sample.mcap]
        [--occlusion] [--max-depth 50]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from semfuse_cli.errors import SemfuseError
from semfuse_cli.frames import CameraInfo, ImageFrame, LidarScan, PoseStamped, Transform
from semfuse_cli.geometry import (
    CameraModel,
    MotionChain,
    ProjectionConfig,
    TfTree,
    Trajectory,
    draw_points,
    project_points,
)
from semfuse_cli.logs import decode_message, open_log

DEFAULT_LOG = Path(__file__).resolve().parents[2] / "shared" / "real" / "nuscenes_sample.mcap"


@dataclass(frozen=True, slots=True)
class LogFrames:
    """A short log decoded: its scans, the last image and CameraInfo of each camera (by
    frame id), the trajectory of its poses and the tree of its transforms."""

    scans: list[LidarScan]
    images: dict[str, ImageFrame]
    infos: dict[str, CameraInfo]
    trajectory: Trajectory
    tf: TfTree


def read_frames(log_path: Path) -> LogFrames:
    """Every frame of the log at ``log_path``, decoded (a short log: all are kept)."""
    poses: list[PoseStamped] = []
    edges: list[Transform] = []
    images: dict[str, ImageFrame] = {}
    infos: dict[str, CameraInfo] = {}
    scans: list[LidarScan] = []
    with open_log(log_path) as log:
        for msg in log.messages():
            frame = decode_message(msg)
            if isinstance(frame, PoseStamped):
                poses.append(frame)
            elif isinstance(frame, tuple):
                edges.extend(frame)
            elif isinstance(frame, CameraInfo):
                infos[frame.frame_id] = frame
            elif isinstance(frame, ImageFrame):
                images[frame.frame_id] = frame
            elif isinstance(frame, LidarScan):
                scans.append(frame)
    return LogFrames(scans, images, infos, Trajectory.from_poses(poses), TfTree(edges))


def overlays(log_path: Path, out_dir: Path, occlusion: bool, max_depth_m: float) -> None:
    frames = read_frames(log_path)
    if not frames.scans:
        raise SemfuseError(f"{log_path} has no LiDAR scan to project.")
    scan, images, infos = frames.scans[0], frames.images, frames.infos
    trajectory, tf = frames.trajectory, frames.tf
    config = ProjectionConfig(min_depth_m=1.0, occlusion=occlusion)
    out_dir.mkdir(parents=True, exist_ok=True)
    valid = np.flatnonzero(scan.valid)
    for cam_id in sorted(images):
        image = images[cam_id]
        if cam_id not in infos:
            print(f"{cam_id}: skipped, no CameraInfo")
            continue
        camera = CameraModel.from_camera_info(infos[cam_id])
        chain = MotionChain(trajectory, tf, scan.frame_id, cam_id)
        points = chain.points_in_camera(scan, image.stamp_ns, index=valid)
        proj = project_points(camera, points, config)
        vis = proj.visible
        drawn = draw_points(image.pixels, proj.uv[vis], proj.depth[vis], max_depth_m=max_depth_m)
        path = out_dir / f"{cam_id}.png"
        cv2.imwrite(str(path), cv2.cvtColor(drawn, cv2.COLOR_RGB2BGR))
        dt_ms = (image.stamp_ns - scan.stamp_ns) / 1e6
        print(f"{cam_id}: {proj.num_visible} points visible, camera {dt_ms:+.1f} ms -> {path}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", type=Path, help="folder for the PNGs (created)")
    parser.add_argument("--log", type=Path, default=DEFAULT_LOG, help="the nuScenes sample MCAP")
    parser.add_argument("--occlusion", action="store_true", help="hide occluded points")
    parser.add_argument("--max-depth", type=float, default=50.0, help="far end of the colours")
    args = parser.parse_args(argv)
    if not args.log.exists():
        print(f"error: {args.log} does not exist; pass --log PATH", file=sys.stderr)
        return 2
    try:
        overlays(args.log, args.out_dir, args.occlusion, args.max_depth)
    except SemfuseError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
