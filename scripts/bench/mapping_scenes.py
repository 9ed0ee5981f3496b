"""Synthetic LiDAR scans for scripts/bench/bench_mapping.py: a street canyon driven through
and city blocks flown over, with random class scores."""

from __future__ import annotations

import numpy as np

from semfuse_cli._arrays import F32, F64, I64

NUM_CLASSES = 15


def lidar_rays(beams: int, columns: int, fov_deg: tuple[float, float]) -> F32:
    """``(beams, columns, 3)`` unit ray directions of a spinning multi-beam LiDAR; column
    ``j`` points at azimuth ``2 pi j / columns``."""
    elevation = np.deg2rad(np.linspace(fov_deg[0], fov_deg[1], beams))
    azimuth = np.linspace(0.0, 2.0 * np.pi, columns, endpoint=False)
    el, az = np.meshgrid(elevation, azimuth, indexing="ij")
    rays = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)
    return rays.astype(np.float32)


def _columns_facing(origin: F64, box: F32, columns: int) -> I64:
    """Azimuth columns whose rays can reach the box's footprint."""
    inside = box[0] <= origin[0] <= box[3] and box[1] <= origin[1] <= box[4]
    if inside:
        return np.arange(columns)
    cx, cy = box[[0, 0, 3, 3]] - origin[0], box[[1, 4, 1, 4]] - origin[1]
    centre = np.arctan2(cy.mean(), cx.mean())
    rel = (np.arctan2(cy, cx) - centre + np.pi) % (2 * np.pi) - np.pi
    step = 2 * np.pi / columns
    first = int(np.floor((centre + rel.min()) / step)) - 1
    last = int(np.ceil((centre + rel.max()) / step)) + 1
    return np.arange(first, last + 1) % columns


def cast(origin: F64, rays: F32, boxes: F32, max_range: float) -> F32:
    """First hits ``(N, 3)`` of ``(beams, columns, 3)`` rays from ``origin`` on the ground
    plane z = 0 and axis-aligned boxes ``(B, 6)`` (min xyz, max xyz); NaN where nothing is
    hit within ``max_range``."""
    o = origin.astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.float32(1.0) / rays
        t = np.where(rays[..., 2] < 0, -o[2] * inv[..., 2], np.inf).astype(np.float32)
        for box in boxes:  # a loop over the boxes in range, each over the rays facing it
            cols = _columns_facing(origin, box, rays.shape[1])
            sub = inv[:, cols]
            t1 = (box[:3] - o) * sub
            t2 = (box[3:] - o) * sub
            near = np.minimum(t1, t2).max(axis=-1)
            far = np.maximum(t1, t2).min(axis=-1)
            current = t[:, cols]
            hit = (far >= near) & (near > 0) & (near < current)
            t[:, cols] = np.where(hit, near, current)
    t[t > max_range] = np.nan
    out: F32 = (o + rays * t[..., None]).reshape(-1, 3).astype(np.float32)
    return out


def street_canyon() -> F32:
    """A street with continuous facades, end walls, two cars and a pole: nearly every ray
    of a car-mounted LiDAR hits something."""
    return np.array(
        [
            [-80, 10, 0, 80, 14, 40],
            [-80, -14, 0, 80, -10, 40],
            [78, -14, 0, 82, 14, 40],
            [-82, -14, 0, -78, 14, 40],
            [5, -6, 0, 9.5, -4.2, 1.5],
            [-12, 3, 0, -7.5, 4.8, 1.6],
            [20, 6, 0, 20.3, 6.3, 6],
        ],
        dtype=np.float32,
    )


def city_blocks(rng: np.random.Generator, x_range: tuple[float, float]) -> F32:
    """Buildings on a 30 m grid (18-24 m footprints, 4-25 m tall) along the flight."""
    boxes = []
    for x in np.arange(x_range[0], x_range[1], 30.0):
        for y in np.arange(-120.0, 121.0, 30.0):
            w, d, h = rng.uniform(18, 24), rng.uniform(18, 24), rng.uniform(4, 25)
            boxes.append([x, y, 0.0, x + w, y + d, h])
    return np.array(boxes, dtype=np.float32)


def random_scores(rng: np.random.Generator, count: int) -> F32:
    logits = rng.normal(scale=2.0, size=(count, NUM_CLASSES)).astype(np.float32)
    probs = np.exp(logits)
    probs /= probs.sum(axis=1, keepdims=True)
    return probs


def canyon_scans(count: int, seed: int = 0) -> list[tuple[F32, F32]]:
    """131,072-point scans (128 x 1024, ±22.5°) driving 1 m per scan down the canyon."""
    rng = np.random.default_rng(seed)
    rays, boxes = lidar_rays(128, 1024, (-22.5, 22.5)), street_canyon()
    out = []
    for k in range(count):
        xyz = cast(np.array([k * 1.0 - 10.0, 0.0, 1.8]), rays, boxes, np.inf)
        xyz += rng.normal(scale=0.02, size=xyz.shape).astype(np.float32)
        out.append((xyz, random_scores(rng, xyz.shape[0])))
    return out


def uav_scans(count: int, seed: int = 0) -> list[tuple[F32, F32]]:
    """About 57,000-point scans (128 x 1024 rays, ±45°, 75 m, the simulator's LiDAR) of a
    UAV at 23 m flying 0.3 m per scan over city blocks: 25-45k voxels per scan, the scans
    ``semfuse process`` maps."""
    rng = np.random.default_rng(seed)
    rays = lidar_rays(128, 1024, (-45.0, 45.0))
    blocks = city_blocks(rng, (-120.0, 120.0 + count * 0.3))
    out = []
    for k in range(count):
        origin = np.array([k * 0.3, 0.0, 23.0])
        near = np.abs(blocks[:, 0] - origin[0]) < 105.0
        xyz = cast(origin, rays, blocks[near], 75.0)
        xyz = xyz[np.isfinite(xyz[:, 0])]
        out.append((xyz, random_scores(rng, xyz.shape[0])))
    return out
