"""Benchmark the evaluation: 100 clouds of 131,072 points against a 100,000-voxel map.

Prints one line per figure (``name: value unit``) and exits 0. Inputs are synthetic and
written to a temporary folder: a fused-id map of 100k voxels of 0.25 m and four distinct
cloud PLYs (x y z, three sources, in_fov, range; 90 % of the points inside map voxels),
hard-linked to 100 cloud files, so reading comes from the page cache as after a run.
"""

from __future__ import annotations

import os
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
from timing import best_ms

from semfuse_cli.evaluation import (
    evaluate_run,
    load_annotated_map,
    read_labeled_cloud,
    write_report,
)

VOXELS = 100_000
POINTS = 131_072
CLOUDS = 100
SIZE = 0.25


def _ply(path: Path, fields: dict[str, np.ndarray]) -> None:
    kinds = {"f4": "float", "u1": "uchar", "u2": "ushort"}
    rec = np.empty(len(next(iter(fields.values()))), [(k, v.dtype.str) for k, v in fields.items()])
    for k, v in fields.items():
        rec[k] = v
    head = ["ply", "format binary_little_endian 1.0", f"element vertex {rec.size}"]
    head += [f"property {kinds[v.dtype.str[1:]]} {k}" for k, v in fields.items()]
    path.write_bytes(("\n".join([*head, "end_header"]) + "\n").encode() + rec.tobytes())


def _make(folder: Path, rng: np.random.Generator) -> tuple[Path, Path]:
    # Map voxels: unique cells of a 200 m x 200 m x 10 m block.
    flat = rng.choice(800 * 800 * 40, size=VOXELS, replace=False)
    cells = np.stack(np.unravel_index(flat, (800, 800, 40)), axis=1) - [400, 400, 0]
    centres = ((cells + 0.5) * SIZE).astype(np.float32)
    labels = rng.integers(0, 15, VOXELS).astype(np.uint8)
    gt = folder / "map.ply"
    _ply(gt, {"x": centres[:, 0], "y": centres[:, 1], "z": centres[:, 2], "label": labels})
    (folder / "map.yaml").write_text(f"voxel_size: {SIZE}\nlabel_set: fused\n")
    run = folder / "run"
    (run / "clouds").mkdir(parents=True)
    for k in range(4):
        pick = rng.integers(0, VOXELS, POINTS)
        xyz = (cells[pick] + rng.random((POINTS, 3))) * SIZE
        outside = rng.random(POINTS) < 0.1
        xyz[outside] += 1000.0
        truth = labels[pick]
        noisy = np.where(rng.random(POINTS) < 0.2, rng.integers(0, 15, POINTS), truth)
        fov = rng.random(POINTS) < 0.3
        _ply(
            run / "clouds" / f"src{k}.ply",
            {
                "x": xyz[:, 0].astype(np.float32),
                "y": xyz[:, 1].astype(np.float32),
                "z": xyz[:, 2].astype(np.float32),
                "label": truth,
                "label_lidar": noisy.astype(np.uint8),
                "label_image": np.where(fov, truth, 255).astype(np.uint8),
                "in_fov": fov.astype(np.uint8),
                "range": np.linalg.norm(xyz, axis=1).astype(np.float32),
            },
        )
    for i in range(CLOUDS):
        os.link(run / "clouds" / f"src{i % 4}.ply", run / "clouds" / f"{i:06d}.ply")
    for k in range(4):
        (run / "clouds" / f"src{k}.ply").unlink()
    return gt, run


def main() -> None:
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory(prefix="bench_evaluation_") as tmp:
        gt_path, run = _make(Path(tmp), rng)
        cloud_path = run / "clouds" / "000000.ply"
        print(f"map_load_100k_voxels: {best_ms(lambda: load_annotated_map(gt_path), 5):.1f} ms")
        gt = load_annotated_map(gt_path)
        cloud = read_labeled_cloud(cloud_path)
        print(f"cloud_read_131k_points: {best_ms(lambda: read_labeled_cloud(cloud_path)):.2f} ms")
        print(f"voxel_lookup_131k_points: {best_ms(lambda: gt.lookup(cloud.xyz)):.2f} ms")

        t0 = time.perf_counter()
        report = evaluate_run(run, gt)
        total = time.perf_counter() - t0
        points = report.num_points
        print(f"evaluate_run_100_clouds_3_sources: {total:.2f} s")
        print(f"evaluate_run_per_cloud: {total / CLOUDS * 1e3:.1f} ms")
        print(f"evaluate_run_throughput: {points / total / 1e6:.1f} Mpoints/s")
        fused = report.source("fused").all_points.scores
        print(f"check_fused_miou: {fused.miou:.3f} (1.000 expected)")
        print(f"check_outside_map_share: {fused.counts.outside_map / points:.3f} (0.1 expected)")

        # Peak traced allocation with 10 vs 100 clouds: streaming keeps them equal.
        for n in (10, CLOUDS):
            sub = Path(tmp) / f"run{n}"
            (sub / "clouds").mkdir(parents=True)
            for i in range(n):
                os.link(run / "clouds" / f"{i:06d}.ply", sub / "clouds" / f"{i:06d}.ply")
            tracemalloc.start()
            evaluate_run(sub, gt)
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            print(f"evaluate_run_peak_alloc_{n}_clouds: {peak / 2**20:.1f} MiB")
        print(f"write_report: {best_ms(lambda: write_report(report), 3):.1f} ms")


if __name__ == "__main__":
    main()
