"""Ctrl-C on a real `semfuse process`: the run folder stays consistent (issue 8)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pipeline_testdata import SAMPLE

pytestmark = pytest.mark.slow  # end to end: real processes or whole runs


@pytest.mark.skipif(os.name != "posix", reason="sends SIGINT")
def test_sigint_finishes_what_was_done_and_exits_130(tmp_path: Path) -> None:
    run = tmp_path / "run"
    # The child inherits this process's SIGINT, ignored when the suite runs as a background
    # job; semfuse installs its own handler either way (pipeline/interrupts.py).
    proc = subprocess.Popen(
        [sys.executable, "-m", "semfuse_cli", "process", str(SAMPLE), "-o", str(run), "-q"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if len(list((run / "clouds").glob("scan_*.ply"))) >= 2:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    report = json.loads((run / "run.json").read_text())
    assert report["interrupted"] is True
    clouds = sorted((run / "clouds").glob("scan_*.ply"))
    assert 2 <= len(clouds) == report["counts"]["scans"] < 19
    assert not list(run.rglob(".*.partial"))
    assert (run / "map" / "semantic_map.npz").is_file()
    import av

    with av.open(str(run / "videos" / "fused_mask.mp4")) as container:
        assert sum(1 for _ in container.decode(video=0)) >= 1
