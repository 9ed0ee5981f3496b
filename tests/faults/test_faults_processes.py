"""The fault suite, real-process part: signals sent to a running ``semfuse process``, a full
file system (where a tmpfs can be mounted) and the peak memory of a decompression bomb.

The cases come from the campaign (``scripts/faults``); the commands run as
``python -m semfuse_cli`` with SIGINT, SIGTERM and SIGHUP at their defaults, so the suite
behaves the same in the foreground, as a background job and under ``nohup``. A case marked
``xfail`` fails today for the reason given (issue 15; strict, like the in-process part).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from faults import all_cases, category_cases
from faults.assets import Assets
from faults.disk import mount_reason
from faults.report import failures
from faults.runner import RSS_LIMIT_MB, Limits, judge_memory, run_case

pytestmark = pytest.mark.slow  # end to end: real processes or whole runs

CASES = all_cases()


@pytest.fixture(scope="module")
def assets(tmp_path_factory: pytest.TempPathFactory) -> Assets:
    """The campaign's inputs, built on first use and shared by the suite's modules."""
    return Assets(tmp_path_factory.getbasetemp() / "fault-assets")


SIGNAL_CASES: dict[str, str | None] = {
    "signals/sigint-first-cloud": None,
    "signals/sigterm-first-cloud": None,
    "signals/sighup-folder-made": None,
    "signals/sigkill-at-start-rerun-overwrite": None,
}


def _xfail(reason: str | None) -> list[pytest.MarkDecorator]:
    return [pytest.mark.xfail(strict=True, reason=f"issue 15: {reason}")] if reason else []


@pytest.mark.parametrize(
    "case_id", [pytest.param(c, marks=_xfail(r), id=c) for c, r in SIGNAL_CASES.items()]
)
def test_signal_ends_the_run_cleanly(case_id: str, assets: Assets, tmp_path: Path) -> None:
    outcome = run_case(CASES[case_id], assets, tmp_path / "case", limits=Limits(60))
    assert not outcome.failures, failures([outcome])


def test_full_disk_fails_cleanly(assets: Assets, tmp_path: Path) -> None:
    if (why := mount_reason()) is not None:
        pytest.skip(why)
    outcome = run_case(CASES["disk/process-4m"], assets, tmp_path / "case", limits=Limits(60))
    if outcome.skipped:
        pytest.skip(outcome.skipped)
    assert not outcome.failures, failures([outcome])


@pytest.fixture(scope="module")
def normal_process_mb(assets: Assets, tmp_path_factory: pytest.TempPathFactory) -> float:
    """The peak RSS of a normal ``process`` run of the base flight."""
    (normal,) = [c for c in category_cases("baseline") if c.name == "process"]
    outcome = run_case(normal, assets, tmp_path_factory.mktemp("normal") / "case")
    assert outcome.code == 0 and outcome.rss_mb is not None, failures([outcome])
    return outcome.rss_mb


def test_decompression_bomb_stays_within_memory(
    normal_process_mb: float, assets: Assets, tmp_path: Path
) -> None:
    # The guard kills the command just past the limit, so the bomb never takes gigabytes.
    cap = normal_process_mb + RSS_LIMIT_MB + 100
    case = CASES["messages/rgb-png-bomb-30000"]
    outcome = run_case(case, assets, tmp_path / "case", limits=Limits(60, cap))
    judge_memory(outcome, {"process": normal_process_mb})
    assert not outcome.failures, failures([outcome])
