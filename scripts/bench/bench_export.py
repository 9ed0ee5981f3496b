"""Benchmark the export package: labeled PLY clouds, H.264 encoding and overlays.

Prints one line per figure (``name: value unit``) and exits 0. Inputs are synthetic, sized
like the paper's data: a 131,072-point scan (an OS-1-128 at 1024 columns) with the 15 fused
class scores and four per-source properties, and 848 x 480 frames (the paper's camera
resolution). Files go to a temporary folder that is removed afterwards.
"""

from __future__ import annotations

import functools
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from timing import best_ms

from semfuse_cli._arrays import U8, Array
from semfuse_cli.export import (
    VideoWriter,
    overlay,
    read_ply,
    write_labeled_cloud,
)
from semfuse_cli.frames import Detections
from semfuse_cli.taxonomy import load_taxonomy

WIDTH, HEIGHT = 848, 480


def _bench_ply(folder: Path) -> None:
    tax = load_taxonomy()
    rng = np.random.default_rng(0)
    n = 131_072
    xyz = rng.normal(scale=30.0, size=(n, 3)).astype(np.float32)
    scores = rng.dirichlet(np.ones(tax.num_classes), size=n).astype(np.float32)
    labels = overlay.scores_to_labels(scores)
    extra: dict[str, Array] = {
        "label_lidar": labels,
        "label_image": labels[::-1].copy(),
        "range": np.linalg.norm(xyz, axis=1),
        "modalities": rng.integers(0, 8, n, dtype=np.uint8),
    }
    path = folder / "scan.ply"

    def write() -> None:
        write_labeled_cloud(path, xyz, labels, None, scores=scores, in_fov=labels < 9, extra=extra)

    ms = best_ms(write)
    size_mb = path.stat().st_size / 1e6
    print(f"ply_write_131k_points_15_scores: {ms:.1f} ms")
    print(f"ply_write_throughput: {size_mb / ms * 1e3:.0f} MB/s")
    print(f"ply_file_size_131k_points: {size_mb:.2f} MB")
    print(f"ply_read_131k_points: {best_ms(lambda: read_ply(path)):.1f} ms")


def _frames(n: int) -> list[U8]:
    """Camera-like frames: a moving gradient with a blended, moving label mask."""
    tax = load_taxonomy()
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH]
    lut = tax.color_lut()
    out = []
    for i in range(n):
        rgb = np.stack(
            [(xx + 3 * i) % 256, yy * 255 // HEIGHT, np.full_like(xx, 80)], axis=-1
        ).astype(np.uint8)
        labels = np.where(yy > HEIGHT // 2, 0, 8).astype(np.uint8)
        labels[300:420, 100 + 4 * i % 500 : 250 + 4 * i % 500] = 11
        out.append(overlay.blend(rgb, overlay.colorize_labels(labels, lut), 0.5))
    return out


def _bench_video(folder: Path) -> None:
    frames = _frames(100)
    path = folder / "fused.mp4"
    t0 = time.perf_counter()
    with VideoWriter(path, fps=10.0, width=WIDTH, height=HEIGHT) as vw:
        for frame in frames:
            vw.write(frame)
    seconds = time.perf_counter() - t0
    print(f"video_encode_100_frames_848x480: {seconds:.2f} s")
    print(f"video_encode_rate_848x480: {100 / seconds:.0f} frames/s")
    print(f"video_file_size_100_frames: {path.stat().st_size / 1e6:.2f} MB")


def _bench_overlays() -> None:
    tax = load_taxonomy()
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (HEIGHT, WIDTH, 3), dtype=np.uint8)
    scores = rng.random((HEIGHT, WIDTH, tax.num_classes), dtype=np.float32)
    labels = overlay.scores_to_labels(scores)
    colour = overlay.colorize_labels(labels, tax.color_lut())
    mask = labels != tax.unlabeled_id
    k = 20
    corners = rng.uniform(0, 400, (k, 2)).astype(np.float32)
    dets = Detections(
        stamp_ns=0,
        frame_id="camera",
        boxes=np.hstack([corners, corners + 60]),
        class_ids=rng.integers(9, 12, k).astype(np.int32),
        scores=rng.random(k).astype(np.float32),
    )
    strip = overlay.legend(tax.names, tax.colors, WIDTH)
    figures = {
        "scores_to_labels_848x480x15": lambda: overlay.scores_to_labels(scores),
        "colorize_labels_848x480": lambda: overlay.colorize_labels(labels, tax.color_lut()),
        "blend_masked_848x480": lambda: overlay.blend(rgb, colour, 0.5, mask=mask),
        "draw_detections_20_boxes": lambda: overlay.draw_detections(
            rgb, dets, tax.names, tax.colors
        ),
        "legend_15_classes_848": lambda: overlay.legend(tax.names, tax.colors, WIDTH),
        "append_legend_848x480": lambda: overlay.append_legend(rgb, strip),
    }
    for name, fn in figures.items():
        print(f"{name}: {best_ms(fn):.2f} ms")


def _bench_maps(folder: Path) -> None:
    """The map formats of ``export map`` for one map of ~200k voxels (0.25 m, 15 classes)."""
    from semfuse_cli.export.map_las import write_map_las
    from semfuse_cli.export.map_plain import write_map_npz_plain
    from semfuse_cli.mapping import MapConfig, MemoryTiles, SemanticVoxelMap
    from semfuse_cli.mapping.stream import write_map_ply_streamed

    tax = load_taxonomy()
    rng = np.random.default_rng(1)
    voxel_map = SemanticVoxelMap(tax.num_classes, MapConfig(voxel_size=0.25))
    for stamp in range(4):
        xyz = rng.uniform(-40, 40, (60_000, 3)).astype(np.float32)
        xyz[:, 2] *= 0.1
        scores = rng.dirichlet(np.full(tax.num_classes, 0.3), 60_000).astype(np.float32)
        voxel_map.integrate(xyz, scores, 1_000 + stamp)
    source = MemoryTiles(voxel_map)
    names, colors = tax.names, tax.colors
    writers: dict[str, Callable[[Path], object]] = {
        "ply": lambda p: write_map_ply_streamed(source, p, colors=colors, class_names=names),
        "npz_plain": lambda p: write_map_npz_plain(
            source, p, class_names=names, colors=colors, frame="map"
        ),
        "las": lambda p: write_map_las(source, p, class_names=names, colors=colors),
        "laz": lambda p: write_map_las(
            source, p, class_names=names, colors=colors, compressed=True
        ),
    }
    print(f"map_voxels: {source.num_voxels}")
    for name, write in writers.items():
        path = folder / f"map.{name}"
        ms = best_ms(functools.partial(write, path), repeats=3)
        print(f"map_export_{name}: {ms:.0f} ms, {path.stat().st_size / 1e6:.1f} MB")


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="semfuse-bench-export-") as tmp:
        _bench_ply(Path(tmp))
        _bench_video(Path(tmp))
        _bench_maps(Path(tmp))
    _bench_overlays()


if __name__ == "__main__":
    main()
