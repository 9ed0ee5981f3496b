"""The demo's claim, checked: on the bundled sample flight with the bundled models, the
fused cloud beats LiDAR-only segmentation (the paper's Table II), and adapting the LiDAR
normalization to the log helps (rows 1-2)."""

from __future__ import annotations

import pytest
from pipeline_testdata import SAMPLE, SAMPLE_MAP

from semfuse_cli.evaluation import EvaluationReport, evaluate_run
from semfuse_cli.pipeline.config import ProcessConfig
from semfuse_cli.pipeline.run import process_log


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> EvaluationReport:
    run = tmp_path_factory.mktemp("bundled") / "run"
    cfg = ProcessConfig.from_dict({"output": {"videos": False}})
    process_log(SAMPLE, run, cfg)
    return evaluate_run(run, SAMPLE_MAP)


def _paper_miou(report: EvaluationReport, source: str, fov: bool) -> float:
    result = next(s for s in report.sources if s.name == source)
    subset = result.in_fov if fov else result.all_points
    assert subset is not None
    return float(subset.scores.paper_miou)


def test_fused_beats_lidar_only_and_adaptation_helps(report: EvaluationReport) -> None:
    fused = _paper_miou(report, "fused", fov=False)
    lidar = _paper_miou(report, "lidar", fov=False)
    raw = _paper_miou(report, "lidar_raw", fov=False)
    assert fused > lidar + 0.05  # measured: 0.178 vs 0.101
    assert lidar > raw  # measured: 0.101 vs 0.065
    assert _paper_miou(report, "fused", fov=True) > 3 * _paper_miou(report, "lidar", fov=True)
    assert _paper_miou(report, "image", fov=True) > 0.35  # measured: 0.454
