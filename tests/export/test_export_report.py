"""report.html's parts (the top-down map, the page from a run report) and the trajectory
files' formats."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from semfuse_cli.export import ExportInputError, PoseTrack, read_tum
from semfuse_cli.export.report_html import build_report_html
from semfuse_cli.export.topdown import nice_length, render_topdown
from semfuse_cli.export.trajectory import kitti_text, times_text, tum_text
from semfuse_cli.geometry.se3 import transform_from_quat
from semfuse_cli.mapping import MapConfig, SemanticVoxelMap
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()
C = TAX.num_classes


def _one_hot(label: int, n: int = 1) -> np.ndarray:
    scores = np.full((n, C), 0.01 / (C - 1), np.float32)
    scores[:, label] = 0.99
    return scores


def _map() -> SemanticVoxelMap:
    voxel_map = SemanticVoxelMap(C, MapConfig(voxel_size=1.0))
    # a road voxel under a building voxel at (0.5, 0.5); a car voxel at (10.5, 0.5)
    voxel_map.integrate(np.array([[0.5, 0.5, 0.5], [10.5, 0.5, 0.5]], np.float32),
                        np.vstack([_one_hot(0), _one_hot(11)]), 1)  # fmt: skip
    voxel_map.integrate(np.array([[0.5, 0.5, 7.5]], np.float32), _one_hot(2), 2)
    return voxel_map


def test_topdown_shows_the_highest_voxel_and_the_track() -> None:
    snap = _map().snapshot("long")
    track = np.array([[0.5, 9.5], [10.5, 9.5]])  # off the voxels
    image = render_topdown(snap, TAX.colors, track, max_px=100, min_px=0)
    assert image is not None and image.dtype == np.uint8
    colors = {tuple(c) for c in image.reshape(-1, 3).tolist()}
    assert tuple(TAX.colors[2].tolist()) in colors  # building on top
    assert tuple(TAX.colors[0].tolist()) not in colors  # road hidden under it
    assert tuple(TAX.colors[11].tolist()) in colors
    assert (40, 170, 60) in colors and (210, 40, 40) in colors  # start and end
    big = render_topdown(snap, TAX.colors, None, min_px=600)
    assert big is not None and max(big.shape[:2]) >= 600
    assert render_topdown(None, TAX.colors, None) is None


def test_nice_length() -> None:
    assert [nice_length(v) for v in (0.7, 1.0, 3.0, 7.9, 12.0, 45.0, 260.0)] == [
        0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 200.0,
    ]  # fmt: skip


def test_report_page_from_a_bare_run_report() -> None:
    report = {
        "input": {"log": "/logs/<flight>.mcap", "start_ns": 0, "end_ns": 2_000_000_000},
        "counts": {"scans": 3, "fused_labels": {"road": 30, "car": 10}},
        "notes": ["a <b>note</b>"],
        "interrupted": True,
        "outputs": {"videos": {"fused_mask": "x"}},
    }
    text = build_report_html(report, taxonomy=TAX)
    assert text.startswith("<!doctype html>") and text.rstrip().endswith("</html>")
    assert "&lt;flight&gt;.mcap" in text and "a &lt;b&gt;note&lt;/b&gt;" in text
    assert "(interrupted)" in text and "no map and no trajectory" in text
    assert "75.0 %" in text and "25.0 %" in text  # label shares of the points
    assert "<video" in text  # no run folder given: the video is linked as named
    with_map = build_report_html(report, taxonomy=TAX, snapshot=_map().snapshot("long"))
    assert "data:image/png;base64," in with_map and "3 voxels of 1 m" in with_map


def _track() -> PoseTrack:
    quats = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, np.sin(0.3), np.cos(0.3)]])
    poses = transform_from_quat(np.array([[1.0, 2.0, 3.0], [-4.5, 0.25, 1e3]]), quats)
    return PoseTrack(np.array([1_623_240_000_000_000_001, 5]), poses, "map", "base_link")


def test_tum_and_kitti_text() -> None:
    track = _track()
    lines = tum_text(track).splitlines()
    assert lines[0] == "# timestamp tx ty tz qx qy qz qw: T_map_base_link"
    assert lines[1] == (
        "1623240000.000000001 1.000000 2.000000 3.000000 0.000000000 0.000000000 "
        "0.000000000 1.000000000"
    )
    assert lines[2].startswith("0.000000005 -4.500000 0.250000 1000.000000 ")
    kitti = np.array([line.split() for line in kitti_text(track).splitlines()], float)
    np.testing.assert_allclose(kitti.reshape(2, 3, 4), track.poses[:, :3, :], atol=1e-9)
    assert times_text(track) == "1623240000.000000001\n0.000000005\n"


def test_tum_round_trip_and_errors(tmp_path: Path) -> None:
    track = _track()
    path = tmp_path / "t.txt"
    path.write_text(tum_text(track))
    back = read_tum(path, "map", "base_link")
    assert back.stamps_ns.tolist() == track.stamps_ns.tolist()  # exact nanoseconds
    np.testing.assert_allclose(back.poses, track.poses, atol=1e-6)
    path.write_text("# header\n1.5 1 2 3 0 0 0 1\n\n2.0 1 2 3\n")
    with pytest.raises(ExportInputError, match=r"t.txt:4 is not a TUM pose .* 4 values"):
        read_tum(path)
    path.write_text("1e9 1 2 3 0 0 0 1\n")
    with pytest.raises(ExportInputError, match="bad timestamp '1e9'"):
        read_tum(path)
    with pytest.raises(ExportInputError, match="cannot read the trajectory"):
        read_tum(tmp_path / "none.txt")
    with pytest.raises(ExportInputError, match=r"\(K,\) stamps and \(K, 4, 4\) poses"):
        PoseTrack(np.array([1, 2]), np.zeros((1, 4, 4)), "map", "base")
