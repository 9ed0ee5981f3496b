"""The synthetic LiDAR scan the geometry and fusion benchmarks share."""

from __future__ import annotations

import numpy as np

from semfuse_cli.frames import LidarScan

MS = 1_000_000


def os0_scan(stamp_ns: int = 10**18) -> LidarScan:
    """An organized 128x1024 scan of a 12 m sphere around the sensor, 100 ms sweep."""
    elevation = np.radians(np.linspace(45.0, -45.0, 128))[:, None]
    azimuth = np.radians(np.linspace(180.0, -180.0, 1024, endpoint=False))[None, :]
    radius = 12.0 + 3.0 * np.sin(5 * azimuth) * np.cos(3 * elevation)
    xyz = np.stack(
        [
            radius * np.cos(elevation) * np.cos(azimuth),
            radius * np.cos(elevation) * np.sin(azimuth),
            radius * np.sin(elevation) * np.ones_like(azimuth),
        ],
        axis=2,
    ).reshape(-1, 3)
    n = xyz.shape[0]
    offsets = np.broadcast_to(np.arange(1024) * (100 * MS // 1024), (128, 1024)).ravel()
    return LidarScan(
        stamp_ns=stamp_ns,
        frame_id="lidar",
        xyz=xyz.astype(np.float32),
        intensity=np.ones(n, np.float32),
        valid=np.ones(n, bool),
        time_offset_ns=offsets.astype(np.int64),
        shape=(128, 1024),
    )
