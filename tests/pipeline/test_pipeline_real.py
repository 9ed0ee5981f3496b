"""`semfuse process` on real recordings by others (../shared/real): a LiDAR-only Ouster
log and a nuScenes sample with six cameras and no thermal. Skipped where absent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pipeline_testdata import REAL, standin_config

from semfuse_cli.export import read_labeled_cloud
from semfuse_cli.pipeline.config import load_process_config
from semfuse_cli.pipeline.run import process_log

pytestmark = pytest.mark.slow  # end to end: real processes or whole runs

OUSTER = REAL / "ouster_os1_128_urban.mcap"
NUSCENES = REAL / "nuscenes_sample.mcap"


@pytest.mark.skipif(not OUSTER.is_file(), reason=f"{OUSTER} is absent")
def test_lidar_only_log_runs_and_says_what_it_skipped(tmp_path: Path) -> None:
    cfg = load_process_config(standin_config(tmp_path))
    summary = process_log(OUSTER, tmp_path / "run", cfg)
    notes = "\n".join(summary.notes)
    for sensor in ("rgb", "depth", "thermal"):
        assert f"{sensor}: no topic in the log" in notes
    assert "rgb_segmentation: not run, the log has no rgb topic" in notes
    report = summary.report
    # 3 scans; the last one's sweep reaches past the last odometry message
    assert report["counts"]["scans"] == 2
    assert report["sync"]["scan"]["skipped"] == {"no_pose": 1}
    assert report["outputs"]["videos"] == {}
    assert report["outputs"]["map"]["voxels"] > 10_000
    cloud = read_labeled_cloud(sorted((tmp_path / "run" / "clouds").glob("*.ply"))[0])
    assert cloud.num_points > 100_000  # OS1-128: 131,072 slots, most of them valid returns
    assert cloud.in_fov is not None and not cloud.in_fov.any()
    assert "label_image" not in cloud.extra


@pytest.mark.skipif(not NUSCENES.is_file(), reason=f"{NUSCENES} is absent")
def test_nuscenes_sample_fuses_all_six_cameras(tmp_path: Path) -> None:
    cfg = load_process_config(standin_config(tmp_path))
    summary = process_log(NUSCENES, tmp_path / "run", cfg)
    notes = "\n".join(summary.notes)
    assert "thermal: no topic in the log" in notes
    report = summary.report
    assert report["topics"]["rgb"] == "/CAM_FRONT/image_rect_compressed"
    assert len(report["topics"]["cameras"]) == 6
    assert report["counts"]["scans"] == 1
    names = [c["name"] for c in report["topics"]["cameras"]]
    assert set(report["outputs"]["videos"]) == {
        f"{video}_{name}"
        for video in ("fused_mask", "rgb_segmentation", "rgb_detections")
        for name in names
    }
    cloud = read_labeled_cloud(sorted((tmp_path / "run" / "clouds").glob("*.ply"))[0])
    assert cloud.in_fov is not None
    fov = cloud.in_fov
    # The six cameras see most of the sweep; each one a sector of it.
    assert fov.mean() > 0.5
    each = [cloud.extra[f"in_fov_{name}"] != 0 for name in names]
    assert all(0.05 < m.mean() < 0.25 for m in each)
    np.testing.assert_array_equal(np.logical_or.reduce(each), fov)
    assert np.count_nonzero(cloud.extra["label_image"][fov] != 255) > 0
