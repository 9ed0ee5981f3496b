"""Pass 1 on the bundled sample flight and on nuScenes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from semfuse_cli.geometry.config import GeometryConfig
from semfuse_cli.logs import open_log
from semfuse_cli.pipeline.context import read_context
from semfuse_cli.pipeline.topics import select_topics

ROOT = Path(__file__).resolve().parents[2]
REAL = ROOT.parent / "shared" / "real"


def test_sample_flight_context() -> None:
    with open_log(ROOT / "sample_logs" / "urban_flight.mcap") as log:
        sel = select_topics(log.topics)
        ctx = read_context(log, sel, GeometryConfig())
        odom_count = log.topics["/odom"].count
    assert ctx.poses == odom_count == 200
    assert ctx.trajectory is not None
    assert ctx.rgb_info is not None and (ctx.rgb_info.width, ctx.rgb_info.height) == (424, 240)
    assert ctx.thermal_info is not None and ctx.thermal_info.width == 320
    assert set(ctx.camera_infos) == {ctx.rgb_info.frame_id, ctx.thermal_info.frame_id}
    # The LiDAR and both cameras hang off the odometry's child frame.
    base = ctx.trajectory.child_frame_id
    stamp = ctx.trajectory.start_ns + 500_000_000
    for frame in ("os_lidar", ctx.rgb_info.frame_id, ctx.thermal_info.frame_id):
        t = ctx.tf.lookup(base, frame, stamp)
        assert t.shape == (4, 4) and np.allclose(t[3], [0, 0, 0, 1])


def test_nuscenes_context() -> None:
    path = REAL / "nuscenes_sample.mcap"
    if not path.exists():
        pytest.skip(f"real recording {path} not found")
    with open_log(path) as log:
        ctx = read_context(log, select_topics(log.topics), GeometryConfig())
    assert ctx.poses == 7 and ctx.thermal_info is None
    assert ctx.rgb_info is not None and ctx.rgb_info.frame_id == "CAM_FRONT"
