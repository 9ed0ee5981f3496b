"""`semfuse batch --engine ray --address` and `process --workers --engine ray --address` on
a Ray cluster of its own: a head started as a separate process (`ray start --head --block`
with a temporary folder, stopped by its process id at the end), two copies of the sample
flight with the stand-in models. The outputs equal the local engine's; a Ray worker killed
mid-flight fails that flight alone."""

from __future__ import annotations

import contextlib
import json
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from batch_testdata import files_of, run_cli, untimed
from pipeline_testdata import SAMPLE, standin_config

from semfuse_cli.batch import process_windows, run_batch
from semfuse_cli.batch.engines import Listener
from semfuse_cli.batch.local import LocalEngine
from semfuse_cli.pipeline.config import load_process_config
from semfuse_cli.pipeline.run import ProcessOptions

pytestmark = pytest.mark.slow
_START_S = 120.0  # a loaded 2-core machine took 21 s to start a head


@dataclass(frozen=True)
class Cluster:
    address: str
    head_pid: int  # `ray start --block`: the processes of the cluster are its descendants


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_until_up(head: subprocess.Popen[bytes], port: int, temp: Path) -> None:
    deadline = time.monotonic() + _START_S
    while time.monotonic() < deadline:
        if head.poll() is not None:
            said = (temp / "ray_start.log").read_text(errors="replace")[-2000:]
            pytest.fail(
                f"ray start exited with {head.returncode} before the cluster was up:\n{said}"
            )
        sockets = list(temp.glob("session_*/sockets/raylet"))
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1.0).close()
            if sockets:
                return
        except OSError:
            pass
        time.sleep(0.5)
    pytest.fail(f"the Ray head did not come up in {_START_S:.0f} s")


@pytest.fixture(scope="module")
def cluster() -> Iterator[Cluster]:
    pytest.importorskip("ray")
    ray_cli = Path(sys.executable).parent / "ray"
    if not ray_cli.is_file():
        pytest.skip(f"no ray command beside {sys.executable}")
    port = _free_port()
    # A short path: Ray's socket paths must stay under the 107 characters of AF_UNIX.
    temp = Path(tempfile.mkdtemp(prefix="sfray", dir="/tmp"))
    args = [
        str(ray_cli), "start", "--head", "--block", f"--port={port}", "--num-cpus=2",
        f"--temp-dir={temp}", "--node-ip-address=127.0.0.1", "--include-dashboard=false",
        f"--dashboard-port={_free_port()}", "--disable-usage-stats",
    ]  # fmt: skip
    log = (temp / "ray_start.log").open("wb")
    head = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT)
    try:
        _wait_until_up(head, port, temp)
        yield Cluster(f"127.0.0.1:{port}", head.pid)
    finally:
        head.terminate()  # --block: it stops the processes it started, then exits
        try:
            head.wait(60)
        except subprocess.TimeoutExpired:
            _kill_tree(head.pid)
        log.close()
        shutil.rmtree(temp, ignore_errors=True)


def _kill_tree(pid: int) -> None:
    import psutil  # type: ignore[import-untyped]

    root = psutil.Process(pid)
    for proc in [*root.children(recursive=True), root]:
        with contextlib.suppress(psutil.Error):
            proc.kill()


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Two flights, their config, and what the local engine makes of them: a batch, and
    the first flight's `process --workers 2`."""
    folder = tmp_path_factory.mktemp("ray_cluster")
    for name in ("alpha", "beta"):
        shutil.copy(SAMPLE, folder / f"{name}.mcap")
    config = standin_config(folder)
    cfg = load_process_config(config)
    run_batch(_logs(folder), folder / "local_batch", cfg, ProcessOptions(), engine=LocalEngine(2))
    process_windows([folder / "alpha.mcap"], folder / "local_windows", cfg, ProcessOptions(), 2)
    return {"folder": folder, "config": config}


def _logs(folder: Path) -> list[Path]:
    return [folder / "alpha.mcap", folder / "beta.mcap"]


def test_batch_on_a_cluster_writes_what_the_local_engine_writes(
    cluster: Cluster, flights: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    folder = flights["folder"]
    out, local = folder / "cluster_batch", folder / "local_batch"
    args = ["batch", *map(str, _logs(folder)), "-o", str(out), "-c", str(flights["config"])]
    more = ["--engine", "ray", "--address", cluster.address, "--workers", "2", "-q"]
    code, stdout, err = run_cli([*args, *more], capsys)
    assert code == 0, stdout + err
    assert files_of(out) == files_of(local)
    for name in ("batch.json", "alpha/run.json", "beta/run.json"):
        a = json.loads((local / name).read_text())
        b = json.loads((out / name).read_text())
        assert untimed(a, local) == untimed(b, out), name
    report = json.loads((out / "batch.json").read_text())
    assert report["engine"] == "ray" and report["map"]["flights"] == ["alpha", "beta"]


def test_process_workers_on_a_cluster_writes_what_local_windows_write(
    cluster: Cluster, flights: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    folder = flights["folder"]
    out, local = folder / "cluster_windows", folder / "local_windows"
    args = ["process", str(folder / "alpha.mcap"), "-o", str(out), "-c", str(flights["config"])]
    more = ["--workers", "2", "--engine", "ray", "--address", cluster.address, "-q"]
    code, stdout, err = run_cli([*args, *more], capsys)
    assert code == 0, stdout + err
    assert files_of(out) == files_of(local)
    a = json.loads((local / "run.json").read_text())
    b = json.loads((out / "run.json").read_text())
    assert untimed(a, local) == untimed(b, out)
    assert [w["status"] for w in b["windows"]] == ["complete", "complete"]


class _KillRayWorker(Listener):
    """Kills the Ray worker process running ``task`` (its title ``ray::TASK``, among the
    head's descendants only) at the first scan it reports."""

    def __init__(self, head_pid: int, task: str) -> None:
        self.head_pid, self.task = head_pid, task
        self.killed: int | None = None

    def scans(self, index: int, done: int, expected: int | None) -> None:
        import psutil

        if index != 0 or self.killed is not None:
            return
        for proc in psutil.Process(self.head_pid).children(recursive=True):
            try:
                title = " ".join(proc.cmdline())
            except psutil.Error:
                continue
            if title.startswith(f"ray::{self.task}"):
                proc.kill()
                self.killed = proc.pid
                return


def test_a_killed_ray_worker_fails_its_flight_alone(
    cluster: Cluster, flights: dict[str, Path]
) -> None:
    from semfuse_cli.batch.ray_engine import RayEngine

    folder = flights["folder"]
    cfg = load_process_config(flights["config"])
    listener = _KillRayWorker(cluster.head_pid, "semfuse:alpha")
    engine = RayEngine(2, cluster.address)
    summary = run_batch(
        _logs(folder), folder / "cluster_killed", cfg, ProcessOptions(), engine=engine,
        listener=listener,
    )  # fmt: skip
    assert listener.killed is not None, "no Ray worker titled ray::semfuse:alpha was found"
    killed, other = summary.results
    # max_retries=0: Ray does not run the task again, the flight fails.
    assert killed.status == "failed" and killed.error is not None
    assert "its worker process died (Ray: " in killed.error
    assert other.status == "complete" and other.scans == 19
    assert files_of(folder / "cluster_killed" / "beta") == files_of(folder / "local_batch" / "beta")
    assert summary.report["status"] == "partial"
    assert summary.report["map"]["flights"] == ["beta"]
