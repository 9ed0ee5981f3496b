"""The tally of dropped scans and frames, and when a run fails for them (issue 15)."""

from __future__ import annotations

from semfuse_cli.pipeline.drops import DropReport, RunFacts, run_problem, tally_drops
from semfuse_cli.sync import SyncDiagnostics

T0 = 1_700_000_000_000_000_000


def _facts(**changes: object) -> RunFacts:
    values: dict[str, object] = {
        "scans_stored": 10,
        "points": 1000,
        "labeled_points": 900,
        "points_in_fov": 300,
        "lidar_model": True,
    }
    return RunFacts(**{**values, **changes})  # type: ignore[arg-type]


def test_a_camera_frame_both_synchronizers_reject_is_counted_once() -> None:
    scan = SyncDiagnostics(
        "scan", skipped={"no_pose": 2}, invalid_frames={"rgb:no_pose": 3, "thermal:no_tf": 1}
    )
    image = SyncDiagnostics(
        "image",
        skipped={"no_pose": 3, "missing_depth": 4},
        invalid_frames={"thermal:no_tf": 1, "lidar:no_pose": 2},
    )
    undecodable = {"lidar": 1, "depth": 5}
    drops = tally_drops(undecodable, scan, image, scans_stored=7, no_valid_points=2)
    assert drops.scans_seen == 12 and drops.scans_dropped == 5
    assert drops.scans == {"undecodable": 1, "no_valid_points": 2, "no_pose": 2}
    assert drops.frames == {
        "rgb": {"no_pose": 3, "missing_depth": 4},
        "depth": {"undecodable": 5},
        "thermal": {"no_tf": 1},
    }
    assert drops.lines() == [
        "dropped: 5 of 12 scans (no valid point: 2, outside the odometry: 2, undecodable: 1)",
        "dropped: 7 rgb frames (missing depth: 4, outside the odometry: 3)",
        "dropped: 5 depth frames (undecodable: 5)",
        "dropped: 1 thermal frames (no TF path to the base frame: 1)",
    ]
    assert tally_drops({}, None, None, scans_stored=3, no_valid_points=0).lines() == []


def test_a_run_fails_when_more_than_half_of_its_scans_are_dropped() -> None:
    half = DropReport(20, {"no_pose": 10})
    assert run_problem(half, _facts()) is None
    most = DropReport(420, {"no_pose": 410, "no_valid_points": 2})
    facts = _facts(scan_stamps_ns=(0, 1_900_000_000), odometry_ns=(T0, T0 + 2_000_000_000))
    assert run_problem(most, facts) == (
        "412 of 420 scans were dropped, 410 for the main reason: their sweeps lie outside "
        "the odometry (cloud stamps 0.0 .. 1.9 s, odometry 1700000000.0 .. 1700000002.0 s); "
        "check the header stamps of the clouds and of the odometry, or shift the LiDAR's "
        "clock with sync.lidar.offset_ns (a scan's whole sweep, its stamp and its points' "
        "times, must lie within the odometry)."
    )
    skipped = DropReport(10, {"missing_rgb": 9})
    assert run_problem(skipped, _facts()) == (
        "9 of 10 scans were dropped: missing rgb (no rgb frame within the tolerance); "
        "widen sync.rgb.tolerance_ns or set sync.rgb.missing: keep."
    )


def test_a_run_fails_when_no_point_is_labeled() -> None:
    nothing = DropReport(10, {})
    assert run_problem(nothing, _facts(labeled_points=0)) == (
        "none of the 1000 points of the 10 scans got a label other than unlabeled: the "
        "LiDAR model labeled every point unlabeled; check the label_map of "
        "models.lidar_segmentation's manifest."
    )
    cameras = _facts(labeled_points=0, lidar_model=False, camera_models=True, points_in_fov=0)
    problem = run_problem(nothing, cameras)
    assert problem is not None and "no LiDAR model ran and 0 points fell into a camera's" in problem
    assert run_problem(nothing, _facts(labeled_points=0, scans_stored=0, points=0)) is None
