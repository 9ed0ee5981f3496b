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

CASES = all_cases()


@pytest.fixture(scope="module")
def assets(tmp_path_factory: pytest.TempPathFactory) -> Assets:
    """The campaign's inputs, built on first use and shared by the suite's modules."""
    return Assets(tmp_path_factory.getbasetemp() / "fault-assets")


#: The suite's cases: id -> why it fails today (None: it passes).
SUITE: dict[str, str | None] = {
    # logs
    "logs/mcap-truncated-50pct-process": None,
    "logs/mcap-random-bytes-info": None,
    "logs/mcap-zeroed-first-chunk-4k-info": "a damaged MCAP chunk: ZstdError traceback",
    "logs/bag-lz4-zeroed-middle-4k-info": "a bag with 4 KB zeroed: LZ4F RuntimeError traceback",
    "logs/bag-bz2-truncated-60pct-info": None,
    "logs/ros2-no-metadata-info": None,
    "logs/ros2-db3-header-zeroed-info": None,
    "logs/lfs-pointer-mcap-info": None,
    "logs/directory-named-mcap-info": None,
    "logs/symlink-loop-info": None,
    "logs/nonexistent-process": None,
    "logs/mode-000-info": "an unreadable log is a typer usage error with a traceback",
    # messages
    "messages/cloud-all-nan": "an all-NaN cloud: ValueError traceback, run folder half-written",
    "messages/cloud-zero-points": "a 0 x 0 cloud: IndexError traceback",
    "messages/cloud-wrong-point-step": "wrong point_step: all scans dropped, exit 0; no status",
    "messages/cloud-stamp-zero": "cloud stamps 0: all scans dropped, exit 0; no status",
    "messages/rgb-undecodable-jpeg": "run.json has no status",
    "messages/rgb-png-header-65535-tiny-body": (
        "a PNG declaring 65535 x 65535: OpenCV traceback, run folder without run.json"
    ),
    "messages/thermal-zero-size": (
        "a 0 x 0 thermal image: ZeroDivisionError traceback, run folder without run.json"
    ),
    "messages/camera-info-nan-k": "NaN CameraInfo: run folder without run.json",
    "messages/odometry-nan-quaternion": None,
    "messages/tf-missing": "no TF: run folder without run.json",
    # configs
    "configs/unclosed-bracket": "the YAML error is several lines, not one",
    "configs/random-bytes": "a binary config: UnicodeDecodeError traceback",
    "configs/duplicate-key": "duplicate config keys: the last one wins, exit 0; no run status",
    "configs/unknown-key": None,
    "configs/voxel-size-nan": None,
    "configs/alpha-unknown-class": "an unknown class in the config: run folder without run.json",
    "configs/dynamic-class-id-99": "an unknown class id in the config is accepted; no run status",
    # models
    "models/manifest-onnx-missing": None,
    "models/manifest-output-tensor-missing": "run.json has no status",
    "models/decoder-import-raises": "a decoder raising at import: traceback",
    "models/decoder-import-syntax-error": "a decoder with a syntax error: traceback",
    "models/decoder-system-exit-7": (
        "a decoder calling SystemExit(7) exits 7 with no message, run folder without run.json"
    ),
    "models/decoder-nan-scores": "NaN decoder scores accepted, exit 0; no run status",
    "models/decoder-wrong-class-count": "decoder output of the wrong shape accepted; no run status",
    "models/decoder-module-not-found": None,
    # ground truth and incomplete runs
    "ground_truth/gt-no-label-property": None,
    "ground_truth/gt-all-unlabeled": "ground truth with no usable label: exit 0",
    "ground_truth/gt-empty-map": "an empty annotated map: exit 0",
    "ground_truth/gt-sidecar-binary": "a binary sidecar: UnicodeDecodeError traceback",
    "ground_truth/marker-without-run-json-evaluate": "evaluate on an incomplete run exits 0",
    "ground_truth/marker-without-run-json-export-ply": "export on an incomplete run exits 0",
    "ground_truth/npz-truncated-export-ply": None,
    "ground_truth/npz-truncated-export-npz": "a corrupt npz is copied on export, exit 0",
    # security and data safety
    "security/simulate-onto-user-folder": "simulate deletes a folder of the user's files",
    "security/simulate-onto-user-mcap-overwrite": "simulate has no --overwrite (usage traceback)",
    "security/process-overwrite-input-inside-run": "--overwrite deletes the input inside the run",
    "security/process-dotdot-user-folder": "-o runs/../FOLDER writes a run into a non-empty folder",
    "security/export-ply-onto-run-npz": "export overwrites the run's own map",
    "security/export-onto-user-file": "export overwrites an existing file without --overwrite",
    "security/paths-unicode": "run.json has no status",
    # command line
    "cli/bare": "bare semfuse: usage traceback, exit 1",
    "cli/unknown-option": "usage errors: traceback, exit 1",
    "cli/process-start-nan": "--start nan: traceback",
    "cli/process-max-scans-negative": None,
    "cli/process-skip-corrupt-mcap-truncated": "process has no --skip-corrupt (usage traceback)",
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
