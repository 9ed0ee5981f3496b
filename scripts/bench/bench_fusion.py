"""Benchmark the fusion stage; prints one ``name: value unit`` line per figure.

The issue's budgets:

* cloud fusion of a 131k-point scan with two cameras and 10 detections <= 30 ms;
* image fusion with temporal smoothing at 848x480 <= 40 ms (the fused scores, labels and
  modalities; ``_with_entropy`` adds the per-pixel entropy, computed on first access).

Synthetic inputs of those sizes: an OS0-128 scan (128 x 1024 beams over 360 x 90 deg, per
column times over a 100 ms sweep) of a 12 m sphere around a platform flying 8 m/s with a
yaw rate, a D455-like 848x480 RGB camera with plumb_bob distortion and aligned depth, a
640x512 thermal camera beside it, 15-class probabilities, 6 RGB and 4 thermal boxes.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python scripts/bench/bench_fusion.py`` (OpenCV on
one thread; medians of 25 runs; ``--image-only`` skips the cloud figures). Each figure is
the median CPU time (``time.process_time``, which other load on the shared machine moves
less) with the wall-clock median beside it (``<name>_wall``).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections.abc import Callable

import cv2
import numpy as np
from scans import os0_scan

from semfuse_cli.frames import CameraInfo, Detections, PoseStamped, Transform
from semfuse_cli.fusion import (
    CameraObservation,
    CloudFuser,
    CloudFusionConfig,
    FusedImage,
    ImageFuser,
    ImageFusionConfig,
    ImageObservation,
)
from semfuse_cli.geometry import CameraModel, TfTree, Trajectory, transform_from_quat
from semfuse_cli.taxonomy import load_taxonomy

MS = 1_000_000
T0 = 10**18
N_BOXES_RGB, N_BOXES_THERMAL = 6, 4
OPTICAL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def timed(fn: Callable[[], object], repeats: int = 25) -> tuple[float, float]:
    """Median CPU and wall times in ms after one warm-up call."""
    fn()
    cpu, wall = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        fn()
        cpu.append((time.process_time() - start_cpu) * 1e3)
        wall.append((time.perf_counter() - start) * 1e3)
    return statistics.median(cpu), statistics.median(wall)


def report(name: str, fn: Callable[[], object]) -> None:
    """Print ``name: <CPU ms>`` and ``name_wall: <wall ms>``."""
    cpu, wall = timed(fn)
    print(f"{name}: {cpu:.1f} ms")
    print(f"{name}_wall: {wall:.1f} ms")


def camera(frame: str, width: int, height: int, f: float, d: list[float]) -> CameraModel:
    k = np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])
    info = CameraInfo(
        0,
        frame,
        width,
        height,
        "plumb_bob",
        k,
        np.array(d),
        np.eye(3),
        np.hstack([k, np.zeros((3, 1))]),
    )
    return CameraModel.from_camera_info(info)


RGB = camera("rgb", 848, 480, 425.0, [-0.055, 0.065, 0.0005, -0.0004, -0.021])
THERMAL = camera("thermal", 640, 512, 550.0, [-0.1, 0.05, 0.0, 0.0, 0.0])


def rig() -> tuple[Trajectory, TfTree]:
    """8 m/s forward with 0.5 rad/s yaw; LiDAR on top, two forward cameras."""
    stamps = T0 + np.arange(-5, 30) * 20 * MS
    poses = []
    for s in stamps:
        t = (s - T0) / 1e9
        yaw = 0.5 * t
        pose = transform_from_quat(
            [8.0 * t, 0.0, 20.0], [0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)]
        )
        poses.append(PoseStamped(int(s), "map", "base", pose))
    edges = [Transform(0, "base", "lidar", transform_from_quat([0, 0, 0.15], [0, 0, 0, 1]), True)]
    for name, y in (("rgb", 0.0), ("thermal", 0.06)):
        extrinsic = np.eye(4)
        extrinsic[:3, :3] = OPTICAL.T
        extrinsic[:3, 3] = [0.1, y, -0.05]
        edges.append(Transform(0, "base", name, extrinsic, True))
    return Trajectory.from_poses(poses), TfTree(edges)


def boxes(cam: CameraModel, count: int, seed: int) -> Detections:
    """Person-sized boxes (~5 % of the width, ~30 % of the height) spread over the image."""
    rng = np.random.default_rng(seed)
    w, h = 0.06 * cam.width, 0.3 * cam.height
    x0 = rng.uniform(0, cam.width - w, count)
    y0 = rng.uniform(0, cam.height - h, count)
    xyxy = np.column_stack([x0, y0, x0 + w, y0 + h]).astype(np.float32)
    return Detections(
        0,
        cam.frame_id,
        xyxy,
        np.full(count, 9, np.int32),
        rng.uniform(0.5, 0.95, count).astype(np.float32),
    )


def probabilities(shape: tuple[int, ...], seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    logits = rng.normal(0.0, 2.0, (*shape, 15)).astype(np.float32)
    e = np.exp(logits - logits.max(axis=-1, keepdims=True))
    probs: np.ndarray = (e / e.sum(axis=-1, keepdims=True)).astype(np.float32)
    return probs


def depth_image(shift_px: int) -> np.ndarray:
    """8 m ground-like ramp, a few 3 m people, no depth in the top fifth (sky)."""
    h, w = RGB.height, RGB.width
    rows = np.arange(h, dtype=np.float32)[:, None]
    depth = np.broadcast_to(4.0 + 20.0 * (1.0 - rows / h), (h, w)).copy()
    for x in (150, 400, 650):
        depth[200:420, x + shift_px : x + shift_px + 50] = 3.0
    depth[: h // 5] = np.nan
    return depth


def bench_cloud() -> None:
    traj, tf = rig()
    tax = load_taxonomy()
    scan = os0_scan()
    lidar = probabilities((scan.num_points,), 1)
    t_rgb, t_th = T0 + 50 * MS, T0 + 70 * MS
    rgb = CameraObservation(
        t_rgb, probabilities((RGB.height, RGB.width), 2), boxes(RGB, N_BOXES_RGB, 3), depth_image(0)
    )
    thermal = CameraObservation(t_th, detections=boxes(THERMAL, N_BOXES_THERMAL, 4))
    fuser = CloudFuser(CloudFusionConfig(), tax, traj, tf, rgb_camera=RGB, thermal_camera=THERMAL)
    out = fuser.fuse(scan, lidar, rgb, thermal)
    print(f"cloud_points_in_rgb_fov: {int(out.in_fov.sum())} points")
    print(f"cloud_points_with_detections: {int(((out.modalities & 12) > 0).sum())} points")
    report("cloud_fusion_131k_2cams_10dets", lambda: fuser.fuse(scan, lidar, rgb, thermal))
    variants = {
        "cloud_fusion_paper_mode_no_occlusion": {"occlusion": "none"},
        "cloud_fusion_no_clustering": {"use_clustering": False},
        "cloud_fusion_no_deskew": {"deskew": False},
    }
    for name, change in variants.items():
        other = fuser.with_config(dataclasses.replace(fuser.config, **change))  # type: ignore[arg-type]

        def run(f: CloudFuser = other) -> object:
            return f.fuse(scan, lidar, rgb, thermal)

        report(name, run)


def bench_image() -> None:
    tax = load_taxonomy()
    scores = [probabilities((RGB.height, RGB.width), 10 + i) for i in range(2)]
    depths = [depth_image(0), depth_image(4)]
    rgb_dets = boxes(RGB, N_BOXES_RGB, 5)
    th_dets = boxes(THERMAL, N_BOXES_THERMAL, 6)
    t_th_rgb = np.eye(4)
    t_th_rgb[0, 3] = -0.06
    fuser = ImageFuser(ImageFusionConfig(), tax, RGB, THERMAL)
    step = [0]

    def frame() -> FusedImage:
        i = step[0]
        step[0] += 1
        pose = np.eye(4)
        pose[2, 3] = 0.25 * i  # 0.25 m forward per frame (7.5 m/s at 30 Hz)
        return fuser.fuse(
            ImageObservation(
                T0 + 33 * MS * i,
                scores[i % 2],
                depths[i % 2],
                pose,
                rgb_dets,
                th_dets,
                t_th_rgb,
            )
        )

    report("image_fusion_848x480_smoothing_10dets", frame)
    # FusedImage.entropy is computed when first read (semfuse process never reads it).
    report("image_fusion_848x480_smoothing_10dets_with_entropy", lambda: frame().entropy)

    # FusedImage.scores is an (H, W, C) view of class planes; an interleaved copy costs extra.
    def frame_hwc() -> np.ndarray:
        return np.ascontiguousarray(frame().scores)

    report("image_fusion_848x480_smoothing_10dets_hwc_copy", frame_hwc)
    plain = ImageFuser(ImageFusionConfig(temporal_smoothing=False), tax, RGB, THERMAL)
    obs = ImageObservation(T0, scores[0], depths[0], np.eye(4), rgb_dets, th_dets, t_th_rgb)
    report("image_fusion_848x480_no_smoothing_10dets", lambda: plain.fuse(obs))
    bare = ImageObservation(T0, scores[0], depths[0], np.eye(4))
    report("image_fusion_848x480_seg_only", lambda: plain.fuse(bare))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--image-only", action="store_true", help="only the image fusion")
    args = parser.parse_args()
    cv2.setNumThreads(1)  # single-threaded figures: the machine is shared
    if not args.image_only:
        bench_cloud()
    bench_image()


if __name__ == "__main__":
    main()
