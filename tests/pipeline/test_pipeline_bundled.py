"""The demo's claims, checked on the bundled sample flight (simulated):

* with the sim set (the models trained on the simulator), the fused cloud beats LiDAR-only
  segmentation (the paper's Table II), and adapting the LiDAR normalization to the log
  helps (rows 1-2);
* with the real set (the default), the run completes, and the LiDAR network's guesses do
  not become confident labels where no camera sees: high entropy, no person asserted.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pipeline_testdata import SAMPLE, SAMPLE_MAP

from semfuse_cli.evaluation import EvaluationReport, evaluate_run
from semfuse_cli.io.ply import read_ply
from semfuse_cli.pipeline.config import ProcessConfig
from semfuse_cli.pipeline.run import process_log
from semfuse_cli.taxonomy import load_taxonomy

pytestmark = pytest.mark.slow  # end to end: real processes or whole runs


def _run(tmp_path_factory: pytest.TempPathFactory, model_set: str) -> Path:
    run = tmp_path_factory.mktemp(model_set) / "run"
    cfg = ProcessConfig.from_dict({"output": {"videos": False}, "models": {"set": model_set}})
    process_log(SAMPLE, run, cfg)
    return run


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> EvaluationReport:
    return evaluate_run(_run(tmp_path_factory, "sim"), SAMPLE_MAP)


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
    assert _paper_miou(report, "image", fov=True) > 0.35  # measured: 0.449


def test_the_real_set_keeps_lidar_only_points_uncertain(
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    run = _run(tmp_path_factory, "real")
    clouds = [read_ply(p) for p in sorted((run / "clouds").glob("*.ply"))]
    assert len(clouds) == 19
    entropy = np.concatenate([c["entropy"] for c in clouds])
    in_fov = np.concatenate([c["in_fov"] for c in clouds]).astype(bool)
    labels = np.concatenate([c["label"] for c in clouds])
    # measured: outside the FoV the entropy is 0.80-0.97 (median 0.92), inside median 0.72
    assert entropy[~in_fov].min() > 0.75
    assert np.median(entropy[~in_fov]) > np.median(entropy[in_fov])
    person = load_taxonomy().id_of("person")
    assert not np.any(labels[~in_fov] == person)  # reliability 0 on real scans
    assert np.any(labels[in_fov] == person)  # the cameras still paint persons
