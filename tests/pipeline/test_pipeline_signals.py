"""SIGTERM, SIGHUP and SIGINT sent to a real `semfuse process`, and a SIGKILL: the run
folder is consistent (interrupted: exit 130) or says it is incomplete, and a rerun with
--overwrite replaces it (issue 15)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from pipeline_testdata import SAMPLE, SAMPLE_MAP, standin_config

from semfuse_cli.cli import main
from semfuse_cli.export.run_folder import MARKER

pytestmark = [
    pytest.mark.skipif(os.name != "posix", reason="POSIX signals"),
    pytest.mark.slow,  # real processes, signalled
]

# The child stores each scan 0.1 s slower, so that a signal always finds the run going.
_CHILD = """
import runpy, sys, time
from semfuse_cli.pipeline.scan_stage import ScanStage
store = ScanStage.store
def slow(self, labeled):
    time.sleep(0.1)
    store(self, labeled)
ScanStage.store = slow
sys.argv = ["semfuse", *sys.argv[1:]]
runpy.run_module("semfuse_cli", run_name="__main__")
"""


# Sets the dispositions, then execs the child: it starts with them, as from a shell.
_LAUNCH = """
import os, signal, sys
ignored = set(filter(None, sys.argv[1].split(",")))
for name in ("SIGINT", "SIGTERM", "SIGHUP"):
    signal.signal(getattr(signal, name), signal.SIG_IGN if name in ignored else signal.SIG_DFL)
os.execv(sys.argv[2], sys.argv[2:])
"""


@pytest.fixture(scope="module")
def config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("config")
    return standin_config(folder, models={"adaptation_scans": 0})


def _start(run: Path, config: Path, ignored: tuple[str, ...] = ()) -> subprocess.Popen[str]:
    """`semfuse process`, started with the signals ``ignored`` ignored and the others at
    their default, whatever this process has (a script's background job starts with
    SIGINT ignored, nohup with SIGHUP; the test suite itself may run under either)."""
    child = [sys.executable, "-c", _CHILD, "process", str(SAMPLE), "-o", str(run)]
    child += ["-c", str(config), "-q"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    return subprocess.Popen(
        [sys.executable, "-c", _LAUNCH, ",".join(ignored), *child],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _wait_for_clouds(proc: subprocess.Popen[str], run: Path, count: int) -> None:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if len(list((run / "clouds").glob("scan_*.ply"))) >= count:
            return
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before it could be stopped"


def _report(run: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((run / "run.json").read_text())
    return data


def _assert_interrupted(proc: subprocess.Popen[str], run: Path, name: str) -> None:
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert f"interrupted ({name}): the run folder holds what was finished" in err
    report = _report(run)
    assert report["status"] == "interrupted" and report["signal"] == name
    clouds = sorted((run / "clouds").glob("scan_*.ply"))
    assert 2 <= len(clouds) == report["completed"]["scans"] < 19
    assert report["completed"]["map_complete"] is True
    assert not list(run.rglob(".*.partial"))


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_sigterm_and_sighup_stop_the_run_like_ctrl_c(
    tmp_path: Path, config: Path, signum: signal.Signals
) -> None:
    run = tmp_path / "run"
    proc = _start(run, config, ignored=("SIGINT",))  # a background job's: no matter
    _wait_for_clouds(proc, run, 2)
    proc.send_signal(signum)
    _assert_interrupted(proc, run, signum.name)


def test_an_ignored_sigint_is_handled_and_nohups_sighup_stays_ignored(
    tmp_path: Path, config: Path
) -> None:
    run = tmp_path / "run"
    proc = _start(run, config, ignored=("SIGINT", "SIGHUP"))
    _wait_for_clouds(proc, run, 2)
    proc.send_signal(signal.SIGHUP)  # nohup's: the run goes on
    _wait_for_clouds(proc, run, 3)
    proc.send_signal(signal.SIGINT)
    _assert_interrupted(proc, run, "SIGINT")


def test_a_killed_run_is_refused_and_a_rerun_with_overwrite_replaces_it(
    tmp_path: Path, config: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    proc = _start(run, config)
    _wait_for_clouds(proc, run, 2)
    proc.kill()
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert (run / MARKER).is_file() and not (run / "run.json").exists()
    with pytest.raises(SystemExit) as done:
        main(["evaluate", str(run), "-g", str(SAMPLE_MAP)])
    assert done.value.code == 2
    assert "holds an incomplete run" in capsys.readouterr().err
    args = ["process", str(SAMPLE), "-o", str(run), "-c", str(config), "-q", "--max-scans", "3"]
    with pytest.raises(SystemExit) as done:
        main([*args, "--overwrite"])
    assert done.value.code == 0
    assert _report(run)["status"] == "complete"
    assert len(list((run / "clouds").glob("scan_*.ply"))) == 3
    assert not list(run.rglob(".*.partial"))
