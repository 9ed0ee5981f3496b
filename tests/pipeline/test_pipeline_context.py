"""Pass 1 on the bundled sample flight and on nuScenes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from semfuse_cli.frames import LidarScan
from semfuse_cli.geometry.config import GeometryConfig
from semfuse_cli.logs import decode_message, open_log
from semfuse_cli.pipeline.context import ScanSample, read_context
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


def _sampler(got: list[int]) -> ScanSample:
    return ScanSample(count=6, step=3, on_scan=lambda scan: got.append(scan.stamp_ns))


@pytest.mark.parametrize("mcap_library", [True, False])
def test_two_threads_read_the_same_context(mcap_library: bool) -> None:
    """Pass 1 on two handles (two halves of the log at once) finds what one reader finds:
    every pose once, the same static TF and camera infos. The adaptation sample comes from
    the scans' index where the log has one (the mcap back-end: the same scans for one
    reader and two), else from each half alike (rosbags: half the sample each)."""
    path = ROOT / "sample_logs" / "urban_flight.mcap"
    got: dict[str, list[int]] = {"one": [], "two": []}
    with (
        open_log(path, mcap_library=mcap_library) as log,
        open_log(path, mcap_library=mcap_library) as other,
    ):
        sel = select_topics(log.topics)
        assert sel.lidar is not None
        indexed = log.index_times(sel.lidar)
        one = read_context(log, sel, GeometryConfig(), _sampler(got["one"]))
        two = read_context(log, sel, GeometryConfig(), _sampler(got["two"]), second=other)
        start, end = log.start_ns, log.end_ns
        scans = [decode_message(m) for m in log.messages([sel.lidar])]
    every = [s.stamp_ns for s in scans if isinstance(s, LidarScan)]
    assert one.trajectory is not None and two.trajectory is not None
    assert one.poses == two.poses == 200
    assert np.array_equal(one.trajectory.stamps_ns, two.trajectory.stamps_ns)
    stamp = one.trajectory.start_ns + 700_000_000
    assert np.array_equal(one.trajectory.pose_at(stamp), two.trajectory.pose_at(stamp))
    assert one.rgb_info is not None and two.rgb_info is not None
    assert np.array_equal(one.rgb_info.k, two.rgb_info.k)
    assert sorted(one.tf.frames) == sorted(two.tf.frames)
    assert len(every) == 20 and len(got["one"]) == len(got["two"]) == 6
    # One reader takes scans 0, 3, ..., 15.
    assert got["one"] == every[0:18:3]
    if mcap_library:
        assert indexed is not None and len(indexed) == 20
        assert got["two"] == got["one"]
    else:
        assert indexed is None
        assert start is not None and end is not None
        middle = start + (end - start) // 2
        assert sum(s <= middle for s in got["two"]) == 3


@pytest.mark.parametrize("mcap_library", [True, False])
def test_a_window_reads_the_small_topics_to_its_end_and_samples_the_whole_log(
    mcap_library: bool,
) -> None:
    """Pass 1 over the first half of the log with a sample of the whole log (a time window
    of ``process --workers``): the sample's scans span the log either way; where they are
    read one by one (the scans' index: the mcap back-end) the odometry stops at the
    window's end, else the pass reads on to the sample's last scan."""
    path = ROOT / "sample_logs" / "urban_flight.mcap"
    got: list[int] = []
    with open_log(path, mcap_library=mcap_library) as log:
        sel = select_topics(log.topics)
        assert log.start_ns is not None and log.end_ns is not None
        half = log.start_ns + (log.end_ns - log.start_ns) // 2
        ctx = read_context(log, sel, GeometryConfig(), _sampler(got), window=(None, half))
        end = log.end_ns
    assert ctx.trajectory is not None and len(got) == 6
    assert got[-1] > half  # the sample is the whole log's: scans 0, 3, ..., 15 of 20
    if mcap_library:
        assert ctx.poses < 200 and ctx.trajectory.end_ns <= half
    else:
        assert ctx.trajectory.end_ns >= got[-1] and ctx.trajectory.end_ns <= end
