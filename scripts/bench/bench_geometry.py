"""Benchmark the geometry hot paths; prints one ``name: value unit`` line per figure.

The issue's budget: projecting 131,072 points and bilinearly sampling an 848x480x15 score
map in at most 15 ms. Two scenes are timed:

* ``all_in_image``: the worst case, every one of the 131,072 points lands in the image;
* ``os0_scan``: a full OS0-128 scan (128 x 1024 beams over 360 x 90 deg) seen by a D455-like
  848x480 camera, as in the paper: every point is projected, the visible ones are sampled.

Run: ``.venv/bin/python scripts/bench/bench_geometry.py``
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np
from scans import os0_scan

from semfuse_cli.frames import CameraInfo, LidarScan, PoseStamped, Transform
from semfuse_cli.geometry import (
    CameraModel,
    MotionChain,
    TfTree,
    Trajectory,
    build_range_image,
    depth_buffer_visible,
    project_points,
    sample_bilinear,
    transform_from_quat,
    transform_points,
)

N_POINTS = 128 * 1024
WIDTH, HEIGHT, CLASSES = 848, 480, 15
MS = 1_000_000


def timed(fn: Callable[[], object], repeats: int = 15) -> float:
    """Median wall time in ms after one warm-up call."""
    fn()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - start) * 1e3)
    return statistics.median(samples)


def d455() -> CameraModel:
    k = np.array([[425.0, 0.0, 424.0], [0.0, 425.0, 240.0], [0.0, 0.0, 1.0]])
    d = np.array([-0.055, 0.065, 0.0005, -0.0004, -0.021])
    info = CameraInfo(
        0, "cam", WIDTH, HEIGHT, "plumb_bob", k, d, np.eye(3), np.hstack([k, np.zeros((3, 1))])
    )
    return CameraModel.from_camera_info(info)


def rig(scan: LidarScan) -> tuple[MotionChain, int]:
    """A platform at 8 m/s with odometry at 100 Hz, a forward camera, 50 ms after the scan."""
    stamps = scan.stamp_ns + np.arange(-5, 16) * 10 * MS
    poses = [
        PoseStamped(
            int(t),
            "map",
            "base_link",
            transform_from_quat([8.0 * (t - stamps[0]) / 1e9, 0, 0], [0, 0, 0.01 * i, 1]),
        )
        for i, t in enumerate(stamps)
    ]
    tf = TfTree(
        [
            Transform(0, "base_link", "lidar", np.eye(4), True),
            Transform(
                0,
                "base_link",
                "cam",
                transform_from_quat([0.1, 0, 0], [-0.5, 0.5, -0.5, 0.5]),
                True,
            ),
        ]
    )
    return MotionChain(Trajectory.from_poses(poses), tf, "lidar", "cam"), scan.stamp_ns + 50 * MS


def worst_case_points(cam: CameraModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """131,072 camera-frame points, all inside the image, in LiDAR scan order (a 128 x 1024
    grid of beams sweeping the image, neighbours adjacent in memory) and shuffled (every
    gather a cache miss)."""
    rows, cols = np.meshgrid(
        np.linspace(0, HEIGHT - 1, 128), np.linspace(0, WIDTH - 1, 1024), indexing="ij"
    )
    uv_grid = np.column_stack([cols.ravel(), rows.ravel()]) + rng.uniform(-0.4, 0.4, (N_POINTS, 2))
    depth = rng.uniform(2.0, 40.0, N_POINTS)
    in_scan_order = cam.unproject_depth(uv_grid, depth)
    return in_scan_order, in_scan_order[rng.permutation(N_POINTS)]


def main() -> None:
    rng = np.random.default_rng(0)
    cam = d455()
    scores = rng.random((HEIGHT, WIDTH, CLASSES), dtype=np.float32)
    scores /= scores.sum(axis=2, keepdims=True)

    in_scan_order, shuffled = worst_case_points(cam, rng)

    def all_in_image(points: np.ndarray, method: str) -> Callable[[], object]:
        def run() -> object:
            proj = project_points(cam, points)
            return sample_bilinear(scores, proj.uv[proj.visible], method=method)  # type: ignore[arg-type]

        return run

    scan = os0_scan()
    chain, t_cam = rig(scan)
    cam_lidar = chain.transform(scan.stamp_ns, t_cam)

    def os0(method: str, deskew: bool) -> Callable[[], object]:
        def run() -> object:
            if deskew:
                pts = chain.points_in_camera(scan, t_cam)
            else:
                pts = transform_points(cam_lidar, scan.xyz)
            proj = project_points(cam, pts)
            return sample_bilinear(scores, proj.uv[proj.visible], method=method)  # type: ignore[arg-type]

        return run

    visible = project_points(cam, transform_points(cam_lidar, scan.xyz)).num_visible
    proj = project_points(cam, shuffled)
    assert proj.num_visible == N_POINTS
    print(f"os0_scan_visible_points: {visible} points")
    for order, pts in (("scan_order", in_scan_order), ("shuffled", shuffled)):
        for method in ("exact", "fast"):
            ms = timed(all_in_image(pts, method))
            print(f"project_sample_131k_all_in_image_{order}_{method}: {ms:.2f} ms")
    print(f"project_sample_os0_scan_exact: {timed(os0('exact', False)):.2f} ms")
    print(f"project_sample_os0_scan_fast: {timed(os0('fast', False)):.2f} ms")
    print(f"deskew_project_sample_os0_scan_exact: {timed(os0('exact', True)):.2f} ms")
    print(f"project_131k: {timed(lambda: cam.project(shuffled)):.2f} ms")
    print(f"sample_bilinear_131k_exact: {timed(lambda: sample_bilinear(scores, proj.uv)):.2f} ms")
    print(
        "sample_bilinear_131k_fast: "
        f"{timed(lambda: sample_bilinear(scores, proj.uv, method='fast')):.2f} ms"
    )
    print(f"deskew_131k_1024_stamps: {timed(lambda: chain.points_in_camera(scan, t_cam)):.2f} ms")
    stamps = scan.stamp_ns + np.arange(1024) * (100 * MS // 1024)
    print(f"trajectory_1024_stamps: {timed(lambda: chain.trajectory.poses_at(stamps)):.2f} ms")
    depth = proj.depth
    print(
        "depth_buffer_131k: "
        f"{timed(lambda: depth_buffer_visible(proj.uv, depth, WIDTH, HEIGHT)):.2f} ms"
    )
    print(f"range_image_128x1024: {timed(lambda: build_range_image(scan, 64, 512)):.2f} ms")


if __name__ == "__main__":
    main()
