"""The training set's pieces: subsampling phases, pooled statistics, the pseudo-label tally,
and the pairing of clouds with their scans."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from adapt_testdata import SCANS_DEFAULT, write_log, write_run

from semfuse_cli.adaptation.dataset import LabelTally, RangeSpec, pool_statistics
from semfuse_cli.adaptation.errors import AdaptationError
from semfuse_cli.adaptation.runs import (
    check_pairing,
    lidar_geometry,
    open_adapt_run,
    paired_scans,
    read_cloud,
)
from semfuse_cli.frames import LidarScan
from semfuse_cli.geometry.range_image import build_range_image
from semfuse_cli.models.lidar_input import channel_statistics


def _organized(h: int, w: int) -> LidarScan:
    rng = np.random.default_rng(0)
    xyz = rng.uniform(1, 5, (h * w, 3)).astype(np.float32)
    valid = np.ones(h * w, bool)
    valid[3] = False
    return LidarScan(0, "lidar", xyz, np.arange(h * w, dtype=np.float32), valid, shape=(h, w))


def test_an_organized_scan_gives_one_image_per_subsampling_phase() -> None:
    scan = _organized(4, 8)
    phases = RangeSpec(2, 4).phases(scan)
    assert len(phases) == 4
    indices = np.sort(np.concatenate([index for _, index in phases]))
    assert indices.tolist() == list(range(32))  # every point in exactly one phase
    first, index = phases[0]
    assert index.tolist() == [0, 2, 4, 6, 16, 18, 20, 22]  # rows 0, 2; columns 0, 2, 4, 6
    # the first phase is the range image process builds
    want = build_range_image(scan, 2, 4)
    got = build_range_image(first, 2, 4)
    assert np.array_equal(got.range, want.range) and np.array_equal(got.valid, want.valid)
    assert np.array_equal(got.intensity, want.intensity)
    assert RangeSpec(2, 4, max_phases=2).phases(scan)[1][1][0] == 9  # row 1, column 1


def test_other_scans_have_one_phase() -> None:
    scan = _organized(4, 8)
    unorganized = LidarScan(0, "lidar", scan.xyz, scan.intensity, scan.valid)
    assert len(RangeSpec(2, 4).phases(unorganized)) == 1
    assert len(RangeSpec(3, 4).phases(scan)) == 1  # 4 rows are no multiple of 3


def test_pooled_statistics_are_those_of_all_pixels() -> None:
    a, b = build_range_image(_organized(4, 8), 4, 8), build_range_image(_organized(2, 8), 2, 8)
    pooled = pool_statistics([channel_statistics([a]), channel_statistics([b])])
    direct = channel_statistics([a, b])
    assert pooled.count == direct.count
    assert np.allclose(pooled.mean, direct.mean) and np.allclose(pooled.std, direct.std)


def test_the_tally_checks_labels_against_the_truth() -> None:
    tally = LabelTally(15, has_truth=True)
    labels = np.array([0, 0, 2, 255, 9], np.uint8)
    truth = np.array([0, 1, 255, 0, 9], np.uint8)  # 255: an unlabeled voxel, not checked
    tally.add("agreed", labels, truth)
    assert tally.points[0, [0, 2, 9]].tolist() == [2, 1, 1]
    assert tally.checked[0, [0, 2, 9]].tolist() == [2, 0, 1]
    assert tally.correct[0, [0, 2, 9]].tolist() == [1, 0, 1]


def test_each_cloud_is_paired_with_its_scan(tmp_path: Path) -> None:
    log = write_log(tmp_path / "f.mcap", SCANS_DEFAULT)
    run = open_adapt_run(write_run(tmp_path / "run", log, SCANS_DEFAULT))
    pairs = list(paired_scans(run))
    assert [c.index for c, _ in pairs] == list(range(SCANS_DEFAULT))
    cloud, scan = pairs[1]
    assert scan.stamp_ns == cloud.stamp_ns
    record = read_cloud(cloud.path)
    index = check_pairing(record, scan, cloud)
    assert np.array_equal(index, np.flatnonzero(scan.valid))
    assert lidar_geometry(scan).describe() == "16 beams x 64 columns"
    # a cloud whose ranges are not its scan's is refused
    shifted = type(scan)(
        scan.stamp_ns, scan.frame_id, scan.xyz * 1.01, scan.intensity, scan.valid, shape=scan.shape
    )
    with pytest.raises(AdaptationError, match="ranges differ from its scan's"):
        check_pairing(record, shifted, cloud)
