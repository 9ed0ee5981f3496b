"""A run folder evaluated end to end, every count derived by hand, and the report files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from evaluation_testdata import write_cloud, write_ply

from semfuse_cli.evaluation import (
    AnnotatedMap,
    EvaluationConfig,
    EvaluationConfigError,
    EvaluationError,
    EvaluationReport,
    LabeledCloud,
    PointCounts,
    build_annotated_map,
    evaluate_clouds,
    evaluate_run,
    format_markdown,
    format_table,
    write_report,
)
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()
ROAD, CAR, PERSON = TAX.id_of("road"), TAX.id_of("car"), TAX.id_of("person")
U = 255
NAN = float("nan")


def _gt() -> AnnotatedMap:
    # 1 m voxels along x: road, car, unlabeled, person
    centres = np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [2.5, 0.5, 0.5], [3.5, 0.5, 0.5]])
    return build_annotated_map(centres, [ROAD, CAR, U, PERSON], 1.0)


def _xyz(*x: float) -> np.ndarray:
    return np.array([[v, 0.5, 0.5] for v in x], dtype=np.float32)


def _make_run(run: Path) -> Path:
    #        p0    p1    p2    p3 (unlabeled voxel)  p4 (outside)  p5
    write_cloud(
        run / "clouds" / "000001.ply",
        _xyz(0.5, 0.6, 1.5, 2.5, 9.5, 3.5),
        {
            "label_lidar": np.array([ROAD, CAR, U, CAR, ROAD, CAR]),
            "label": np.array([ROAD, ROAD, CAR, CAR, ROAD, PERSON]),
        },
        in_fov=np.array([1, 0, 1, 1, 0, 1], dtype=bool),
        range_m=np.array([5.0, 15.0, 25.0, 5.0, 50.0, NAN]),
    )
    # only the fused result, no in_fov, no range
    write_cloud(run / "clouds" / "000002.ply", _xyz(1.5, 3.7), {"label": np.array([ROAD, PERSON])})
    return run


@pytest.fixture
def report(tmp_path: Path) -> EvaluationReport:
    return evaluate_run(_make_run(tmp_path / "run"), _gt())


def test_sources_and_totals(report: EvaluationReport) -> None:
    assert report.source_names == ("lidar", "fused")  # fused last, as in Table II
    assert report.num_clouds == 2 and report.num_points == 8
    assert report.clouds_with_fov == 1 and report.clouds_with_range == 1
    assert report.source("lidar").num_clouds == 1 and report.source("fused").num_clouds == 2
    assert report.source("lidar").property == "label_lidar"
    assert report.primary.name == "fused"
    with pytest.raises(EvaluationError, match=r"no source 'image'; it has: lidar, fused"):
        report.source("image")


def test_fused_all_points(report: EvaluationReport) -> None:
    s = report.source("fused").all_points.scores
    assert s.counts == PointCounts(
        total=8, evaluated=6, outside_map=1, unlabeled_gt=1, unpredicted=0
    )
    expected = np.zeros((15, 16), np.int64)
    expected[ROAD, ROAD] = 2  # p0, p1
    expected[CAR, CAR] = 1  # p2
    expected[CAR, ROAD] = 1  # q0
    expected[PERSON, PERSON] = 2  # p5, q1
    np.testing.assert_array_equal(s.confusion, expected)
    # road: TP 2, FP 1 (q0); car: TP 1, FN 1; person: TP 2
    assert s.iou[ROAD] == pytest.approx(2 / 3)
    assert s.iou[CAR] == pytest.approx(1 / 2)
    assert s.iou[PERSON] == pytest.approx(1.0)
    assert np.isnan(np.delete(s.iou, [ROAD, CAR, PERSON])).all()
    assert s.miou == pytest.approx((2 / 3 + 1 / 2 + 1) / 3)
    assert s.paper_miou == pytest.approx(s.miou)  # road, car and person are paper classes
    assert s.accuracy == pytest.approx(5 / 6)


def test_fused_in_fov(report: EvaluationReport) -> None:
    fov = report.source("fused").in_fov
    assert fov is not None
    s = fov.scores
    # p0, p2, p3, p5; cloud 2 has no in_fov, so none of its points is in the FoV
    assert s.counts == PointCounts(
        total=4, evaluated=3, outside_map=0, unlabeled_gt=1, unpredicted=0
    )
    assert [s.iou[ROAD], s.iou[CAR], s.iou[PERSON]] == [1.0, 1.0, 1.0]


def test_lidar_source(report: EvaluationReport) -> None:
    s = report.source("lidar").all_points.scores
    assert s.counts == PointCounts(
        total=6, evaluated=4, outside_map=1, unlabeled_gt=1, unpredicted=1
    )
    # road: TP 1 (p0), FN 1 (p1 -> car); car: FP 2 (p1, p5), FN 1 (p2 unpredicted)
    assert s.iou[ROAD] == pytest.approx(0.5)
    assert s.iou[CAR] == 0.0 and s.iou[PERSON] == 0.0
    assert s.confusion[CAR, 15] == 1
    assert s.miou == pytest.approx(0.5 / 3)


def test_distance_bins(report: EvaluationReport) -> None:
    subset = report.source("fused").all_points
    assert [b.label for b in subset.distance_bins] == ["0-10 m", "10-20 m", "20-40 m", "40+ m"]
    totals = [b.scores.counts.total for b in subset.distance_bins]
    assert totals == [2, 1, 1, 1]  # p0 + p3 | p1 | p2 | p4
    first, second, third, last = subset.distance_bins
    assert first.scores.counts.unlabeled_gt == 1 and first.scores.iou[ROAD] == 1.0
    assert second.scores.iou[ROAD] == 1.0 and third.scores.iou[CAR] == 1.0
    assert last.scores.counts.outside_map == 1 and math.isnan(last.scores.miou)
    assert math.isinf(last.upper_m) and last.lower_m == 40.0
    # p5 (NaN range) and both points of cloud 2 (no range property)
    assert subset.no_range == PointCounts(
        total=3, evaluated=3, outside_map=0, unlabeled_gt=0, unpredicted=0
    )


def test_configurable_bins(tmp_path: Path) -> None:
    run = _make_run(tmp_path / "run")
    rep = evaluate_run(run, _gt(), config=EvaluationConfig(distance_edges_m=(20.0,)))
    bins = rep.source("fused").all_points.distance_bins
    assert [b.label for b in bins] == ["0-20 m", "20+ m"]
    assert [b.scores.counts.total for b in bins] == [3, 2]


def test_ground_truth_from_a_ply_with_sidecar(tmp_path: Path) -> None:
    run = _make_run(tmp_path / "run")
    gt = _gt()
    centres = (gt.indices + 0.5).astype(np.float32)
    path = write_ply(
        tmp_path / "gt.ply",
        {"x": centres[:, 0], "y": centres[:, 1], "z": centres[:, 2], "label": gt.labels},
    )
    (tmp_path / "gt.yaml").write_text("voxel_size: 1.0\nlabel_set: fused\n")
    calls: list[tuple[int, int]] = []
    rep = evaluate_run(run, path, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(1, 2), (2, 2)]
    assert (
        rep.ground_truth == path and rep.label_set == "fused" and rep.voxel_size_source == "sidecar"
    )
    np.testing.assert_array_equal(
        rep.source("fused").all_points.scores.confusion,
        evaluate_run(run, gt).source("fused").all_points.scores.confusion,
    )


def test_evaluate_clouds_in_memory() -> None:
    cloud = LabeledCloud("mem", _xyz(0.5, 1.5), {"fused": np.array([ROAD, ROAD], np.uint8)})
    rep = evaluate_clouds([cloud, cloud], _gt())
    assert rep.run_dir is None and rep.clouds_with_fov == 0
    s = rep.source("fused").all_points.scores
    assert s.confusion[ROAD, ROAD] == 2 and s.confusion[CAR, ROAD] == 2
    assert rep.source("fused").in_fov is None
    with pytest.raises(EvaluationError, match="has no run folder"):
        write_report(rep)


def test_write_report(tmp_path: Path, report: EvaluationReport) -> None:
    files = write_report(report)
    run = tmp_path / "run"
    assert (files.markdown, files.json, files.chart) == (
        run / "report.md",
        run / "report.json",
        run / "report.png",
    )
    assert sorted(p.name for p in run.iterdir()) == [
        "clouds",
        "report.json",
        "report.md",
        "report.png",
    ]
    data = json.loads(files.json.read_text())
    assert data["format"] == "semfuse-evaluation/1"
    fused = data["sources"][1]
    assert fused["name"] == "fused"
    assert fused["all_points"]["iou"]["road"] == pytest.approx(2 / 3)
    assert fused["all_points"]["iou"]["sky"] is None
    assert fused["all_points"]["counts"]["outside_map"] == 1
    assert fused["all_points"]["confusion"][CAR][ROAD] == 1
    assert fused["all_points"]["distance_bins"][3]["upper_m"] is None
    assert data["sources"][0]["in_fov"]["counts"]["total"] == 4
    assert data["ground_truth"]["voxels_per_class"]["car"] == 1
    md = files.markdown.read_text()
    assert "## Table II: all points" in md and "## Table II: in camera FoV" in md
    assert (
        "| fused  |      - | 66.7 |    - | 100.0 |    - | 50.0 |    - | 72.2 |      72.2 |      6 |"
        in md
    )
    assert "## Confusion matrix: fused, all points" in md
    image = cv2.imdecode(np.frombuffer(files.chart.read_bytes(), np.uint8), cv2.IMREAD_COLOR)
    assert image is not None
    assert image.shape[1] == 2 * (150 + 420 + 60)  # two panels: all points, in FoV


def test_format_table(report: EvaluationReport) -> None:
    text = format_table(report)
    lines = text.splitlines()
    assert "all points" in lines and "in camera FoV" in lines
    header = next(line for line in lines if line.startswith("source"))
    assert header.split() == [
        "source",
        "Build.",
        "Road",
        "Veg.",
        "Pers.",
        "Bike",
        "Car",
        "Obj.",
        "Mean",
        "mIoU(all)",
        "points",
    ]
    fused = [line.split() for line in lines if line.startswith("fused")]
    assert fused[0] == ["fused", "-", "66.7", "-", "100.0", "-", "50.0", "-", "72.2", "72.2", "6"]
    assert fused[1] == [
        "fused",
        "-",
        "100.0",
        "-",
        "100.0",
        "-",
        "100.0",
        "-",
        "100.0",
        "100.0",
        "3",
    ]
    assert format_markdown(report).startswith("# Semantic evaluation\n")


def test_report_without_fov_or_range(tmp_path: Path) -> None:
    run = tmp_path / "run"
    write_cloud(run / "clouds" / "a.ply", _xyz(0.5), {"label": np.array([ROAD])})
    rep = evaluate_run(run, _gt())
    assert "in camera FoV: not recorded" in format_table(rep)
    md = format_markdown(rep)
    assert "in camera FoV" not in md and "IoU by distance: not available" in md
    write_report(rep)
    image = cv2.imread(str(run / "report.png"))
    assert image is not None
    assert image.shape[1] == 150 + 420 + 60


# --- errors -----------------------------------------------------------------------------


def test_missing_run_folder(tmp_path: Path) -> None:
    with pytest.raises(EvaluationError, match=r"run folder .*nope does not exist"):
        evaluate_run(tmp_path / "nope", _gt())


def test_run_without_clouds_folder(tmp_path: Path) -> None:
    with pytest.raises(EvaluationError, match="has no clouds/ folder"):
        evaluate_run(tmp_path, _gt())


def test_empty_clouds_folder(tmp_path: Path) -> None:
    (tmp_path / "clouds").mkdir()
    with pytest.raises(EvaluationError, match=r"holds no \.ply clouds"):
        evaluate_run(tmp_path, _gt())


def test_cloud_without_label_property(tmp_path: Path) -> None:
    (tmp_path / "clouds").mkdir()
    zero = np.zeros(1, np.float32)
    write_ply(tmp_path / "clouds" / "a.ply", {"x": zero, "y": zero, "z": zero, "intensity": zero})
    with pytest.raises(
        EvaluationError, match=r"has no label property \(it has: x, y, z, intensity\)"
    ):
        evaluate_run(tmp_path, _gt())


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        (
            {"x": np.zeros(1, np.float32), "label": np.zeros(1, np.uint8)},
            "has no y, z vertex properties",
        ),
        (
            {
                "x": np.zeros(1, np.float32),
                "y": np.zeros(1, np.float32),
                "z": np.zeros(1, np.float32),
                "label": np.zeros(1, np.float32),
            },
            "label property 'label' is float32, expected an integer",
        ),
        (
            {
                "x": np.zeros(1, np.float32),
                "y": np.zeros(1, np.float32),
                "z": np.zeros(1, np.float32),
                "label_image": np.array([300], np.uint16),
            },
            r"'label_image' holds ids outside 0..255 \(300..300\)",
        ),
        (
            {
                "x": np.zeros(2, np.float32),
                "y": np.zeros(2, np.float32),
                "z": np.zeros(2, np.float32),
                "label": np.array([20, 3], np.uint8),
            },
            r"'label' holds ids \[20\] that are no fused class \(0..14\)",
        ),
    ],
)
def test_bad_clouds(tmp_path: Path, fields: dict[str, np.ndarray], match: str) -> None:
    (tmp_path / "clouds").mkdir()
    write_ply(tmp_path / "clouds" / "a.ply", fields)
    with pytest.raises(EvaluationError, match=match):
        evaluate_run(tmp_path, _gt())


def test_cloud_shapes_checked() -> None:
    with pytest.raises(
        EvaluationError, match=r"labels of 'fused' have shape \(1,\), expected \(2,\)"
    ):
        LabeledCloud("c", _xyz(0.5, 1.5), {"fused": np.zeros(1, np.uint8)})
    with pytest.raises(EvaluationError, match=r"in_fov has shape \(3,\), expected \(2,\)"):
        LabeledCloud(
            "c", _xyz(0.5, 1.5), {"fused": np.zeros(2, np.uint8)}, in_fov=np.zeros(3, bool)
        )


def test_no_clouds_in_memory() -> None:
    with pytest.raises(EvaluationError, match="no clouds to evaluate"):
        evaluate_clouds([], _gt())


def test_map_of_another_taxonomy() -> None:
    gt = AnnotatedMap(
        keys=np.zeros(1, np.uint64),
        labels=np.zeros(1, np.uint8),
        voxel_size=1.0,
        origin=np.zeros(3),
        num_classes=3,
    )
    with pytest.raises(EvaluationError, match="the annotated map has 3 classes, the taxonomy"):
        evaluate_clouds([], gt)


def test_unknown_paper_class() -> None:
    cloud = LabeledCloud("mem", _xyz(0.5), {"fused": np.array([ROAD], np.uint8)})
    cfg = EvaluationConfig(paper_classes=("road", "bike"))
    with pytest.raises(
        EvaluationError, match=r"evaluation.paper_classes: unknown fused class 'bike'"
    ):
        evaluate_clouds([cloud], _gt(), config=cfg)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"distance_edges_m": (10.0, 5.0)}, r"strictly increasing .* got \[10.0, 5.0\]"),
        ({"distance_edges_m": (0.0, 5.0)}, "must be > 0"),
        ({"distance_edges_m": (float("inf"),)}, "must be finite numbers"),
        ({"paper_classes": ()}, "non-empty list of fused class names"),
        ({"paper_classes": ("road", "road")}, "repeats a class"),
    ],
)
def test_config_errors(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(EvaluationConfigError, match=match):
        EvaluationConfig(**kwargs)  # type: ignore[arg-type]


def test_overrides_need_a_ply_path(tmp_path: Path) -> None:
    run = _make_run(tmp_path / "run")
    with pytest.raises(EvaluationError, match="apply when the ground truth is a PLY path"):
        evaluate_run(run, _gt(), voxel_size=0.5)


def test_write_into_missing_folder(tmp_path: Path, report: EvaluationReport) -> None:
    with pytest.raises(EvaluationError, match=r"folder .*missing does not exist; create it first"):
        write_report(report, tmp_path / "missing")
