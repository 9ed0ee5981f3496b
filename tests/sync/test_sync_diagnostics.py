"""Diagnostics per sensor pair: histogram, unmatched counts, worst skew, JSON."""

from __future__ import annotations

import json

import numpy as np

from semfuse_cli.frames import ImageFrame, LidarScan
from semfuse_cli.sync import ScanSynchronizer, StreamConfig, SyncConfig
from semfuse_cli.sync.diagnostics import PairStats

MS = 1_000_000


def test_pair_stats_hand_computed() -> None:
    stats = PairStats("lidar", "rgb", 10 * MS, bins=4)
    for dt in (-10 * MS, -3 * MS, 2 * MS, 4 * MS, 10 * MS):
        stats.add_match(dt)
    stats.add_miss()
    snap = stats.snapshot()
    assert snap.histogram_edges_ns == (-10 * MS, -5 * MS, 0, 5 * MS, 10 * MS)
    assert snap.histogram_counts == (1, 1, 2, 1)
    assert (snap.matched, snap.unmatched) == (5, 1)
    assert snap.worst_skew_ns == 10 * MS
    assert snap.mean_dt_ns == 3 * MS / 5
    assert snap.mean_abs_dt_ns == 29 * MS / 5
    empty = PairStats("a", "b", 0, 3).snapshot()
    assert empty.worst_skew_ns is None and empty.mean_dt_ns is None


def test_synchronizer_diagnostics_to_json() -> None:
    cfg = SyncConfig(rgb=StreamConfig(tolerance_ns=20 * MS), histogram_bins=2)
    sync = ScanSynchronizer(cfg, streams=("rgb",))
    t0 = 10**12
    pix = np.zeros((1, 1, 3), np.uint8)
    for i in range(5):
        t = t0 + i * 100 * MS
        sync.push(
            "lidar",
            LidarScan(
                t, "l", np.zeros((1, 3), np.float32), np.zeros(1, np.float32), np.ones(1, bool)
            ),
        )
        if i != 2:
            sync.push("rgb", ImageFrame(t + (i - 2) * 4 * MS, "c", pix, "rgb8", "rgb8"))
    sync.push("rgb", ImageFrame(t0 + 250 * MS, "c", pix, "rgb8", "rgb8"))  # matches no scan
    sync.flush()
    data = json.loads(json.dumps(sync.diagnostics().to_dict()))
    pair = data["pairs"][0]
    assert (pair["reference"], pair["target"]) == ("lidar", "rgb")
    assert pair["matched"] == 4 and pair["unmatched"] == 1 and pair["unused_targets"] == 1
    assert pair["worst_skew_ns"] == 8 * MS
    assert pair["histogram_counts"] == [2, 2]
    assert data["emitted"] == 5 and data["path"] == "scan"
    assert data["frames_in"] == {"lidar": 5, "rgb": 5}
