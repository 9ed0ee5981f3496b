"""The fault suite, in-process part: a subset of the campaign's bad inputs
(``scripts/fault_campaign.py``, cases in ``scripts/faults``) run through
``semfuse_cli.cli.main``. Each must end as the campaign demands: the right exit code, one
``semfuse: error:`` line for exit 2, no traceback, the user's files intact, no run folder
left half-written.

A case marked ``xfail`` fails today for the reason given (issue 15); the marks are strict,
so a fix turns its case into a failure until the mark is removed.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from faults import all_cases
from faults.assets import Assets
from faults.report import failures
from faults.runner import run_case

pytestmark = pytest.mark.slow  # end to end: real processes or whole runs

CASES = all_cases()


@pytest.fixture(scope="module")
def assets(tmp_path_factory: pytest.TempPathFactory) -> Assets:
    """The campaign's inputs, built on first use and shared by the suite's modules."""
    return Assets(tmp_path_factory.getbasetemp() / "fault-assets")


#: The suite's cases: id -> why it fails today (None: it passes; a reason makes the case
#: a strict xfail, so that it turns into a failure once fixed).
SUITE: dict[str, str | None] = {
    # logs
    "logs/mcap-truncated-50pct-process": None,
    "logs/mcap-random-bytes-info": None,
    "logs/mcap-zeroed-first-chunk-4k-info": None,
    "logs/bag-lz4-zeroed-middle-4k-info": None,
    "logs/bag-bz2-truncated-60pct-info": None,
    "logs/ros2-no-metadata-info": None,
    "logs/ros2-db3-header-zeroed-info": None,
    "logs/lfs-pointer-mcap-info": None,
    "logs/directory-named-mcap-info": None,
    "logs/symlink-loop-info": None,
    "logs/nonexistent-process": None,
    "logs/mode-000-info": None,
    # messages
    "messages/cloud-all-nan": None,
    "messages/cloud-zero-points": None,
    "messages/cloud-wrong-point-step": None,
    "messages/cloud-stamp-zero": None,
    "messages/rgb-undecodable-jpeg": None,
    "messages/rgb-png-header-65535-tiny-body": None,
    "messages/thermal-zero-size": None,
    "messages/camera-info-nan-k": None,
    "messages/odometry-nan-quaternion": None,
    "messages/tf-missing": None,
    # configs
    "configs/unclosed-bracket": None,
    "configs/random-bytes": None,
    "configs/duplicate-key": None,
    "configs/unknown-key": None,
    "configs/voxel-size-nan": None,
    "configs/alpha-unknown-class": None,
    "configs/dynamic-class-id-99": None,
    # models
    "models/manifest-onnx-missing": None,
    "models/manifest-output-tensor-missing": None,
    "models/decoder-import-raises": None,
    "models/decoder-import-syntax-error": None,
    "models/decoder-system-exit-7": None,
    "models/decoder-nan-scores": None,
    "models/decoder-wrong-class-count": None,
    "models/decoder-module-not-found": None,
    # ground truth
    "ground_truth/gt-no-label-property": None,
    "ground_truth/gt-all-unlabeled": None,
    "ground_truth/gt-empty-map": None,
    "ground_truth/gt-sidecar-binary": None,
    "ground_truth/marker-without-run-json-evaluate": None,
    "ground_truth/marker-without-run-json-export-ply": None,
    "ground_truth/npz-truncated-export-ply": None,
    "ground_truth/npz-truncated-export-npz": None,
    # security
    "security/simulate-onto-user-folder": None,
    "security/simulate-onto-user-mcap-overwrite": None,
    "security/process-overwrite-input-inside-run": None,
    "security/process-dotdot-user-folder": None,
    "security/export-ply-onto-run-npz": None,
    "security/export-onto-user-file": None,
    "security/paths-unicode": None,
    # cli
    "cli/bare": None,
    "cli/unknown-option": None,
    "cli/process-start-nan": None,
    "cli/process-max-scans-negative": None,
    "cli/process-skip-corrupt-mcap-truncated": None,
    "cli/help": None,
}


def _params() -> list[object]:
    out: list[object] = []
    for case_id, reason in SUITE.items():
        marks = [pytest.mark.xfail(strict=True, reason=f"issue 15: {reason}")] if reason else []
        out.append(pytest.param(case_id, marks=marks, id=case_id))
    return out


@pytest.mark.parametrize("case_id", _params())
def test_bad_input_fails_cleanly(case_id: str, assets: Assets, tmp_path: Path) -> None:
    outcome = run_case(CASES[case_id], assets, tmp_path / "case", in_process=True)
    if outcome.skipped:
        pytest.skip(outcome.skipped)
    assert not outcome.failures, failures([outcome])


def test_the_suite_covers_every_category() -> None:
    from faults import CATEGORIES

    covered = {case_id.split("/")[0] for case_id in SUITE}
    covered |= {"signals", "disk"}  # in test_faults_processes.py
    assert covered == set(CATEGORIES)
    assert set(SUITE) <= set(CASES)
