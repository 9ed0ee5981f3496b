"""Benchmark `semfuse batch --workers 2` and `semfuse process --workers 2` against the same
work as independent runs started together (issue 21's targets: each >= 90 %).

Usage: ``python scripts/bench/bench_batch.py [--flight F.mcap] [--duration S]
[--models sim] [--part batch|windows|all] [--repeat N]``. The flight is the 60 s benchmark
flight of ``bench_process.py`` (``build/bench/bench_flight.mcap``, simulated once). Each
command is a separate process tree:

* ``batch``: the flight twice (two names for one file) with ``--workers 2``, against two
  independent ``semfuse process`` runs of the flight started together;
* ``windows``: ``process --workers 2`` over the flight, against two independent runs over
  its two halves (``--end D/2`` and ``--start D/2``) started together, and the share of
  points whose fused label equals the one-process run's (one of the independent runs of
  the batch comparison; with ``--part windows`` a one-process run of its own).

Throughput is scans stored per wall-clock second of the whole command (start to exit,
including the start-up and the merge). Prints one ``name: value unit`` line per figure,
and at the end one ``target`` line per ratio and run against issue 21's 90 %.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_process import FLIGHT, ensure_flight

from semfuse_cli.batch.agreement import label_agreement
from semfuse_cli.logs import open_log


def _semfuse(*args: str) -> list[str]:
    return [sys.executable, "-m", "semfuse_cli", *args, "-q"]


def together(commands: list[list[str]]) -> float:
    """Run the commands at once; the wall-clock seconds until the last one is done."""
    t0 = time.perf_counter()
    running = [subprocess.Popen(c, stdout=subprocess.DEVNULL) for c in commands]
    codes = [p.wait() for p in running]
    if any(codes):
        raise SystemExit(f"a benchmark command failed (exit codes {codes}): {commands}")
    return time.perf_counter() - t0


def scans_of(run: Path) -> int:
    report = json.loads((run / "run.json").read_text())
    return int(report["counts"]["scans"])


def bench_batch(flight: Path, tmp: Path, models: str) -> tuple[Path, float]:
    """Batch of two against two independent runs; one of the latter (the one-process
    reference) and the ratio."""
    runs = [tmp / "independent_a", tmp / "independent_b"]
    wall = together(
        [_semfuse("process", str(flight), "-o", str(r), "--models", models) for r in runs]
    )
    independent = sum(scans_of(r) for r in runs) / wall
    second = tmp / f"second_{flight.name}"
    os.symlink(flight.resolve(), second)
    out = tmp / "batch"
    cmd = _semfuse("batch", str(flight), str(second), "-o", str(out), "--workers", "2")
    wall_b = together([[*cmd, "--models", models]])
    report = json.loads((out / "batch.json").read_text())
    batch = report["counts"]["scans"] / wall_b
    print(f"independent_2x_process: {independent:.2f} scans/s ({wall:.1f} s)")
    print(f"batch_workers_2: {batch:.2f} scans/s ({wall_b:.1f} s)")
    print(f"batch_vs_independent: {100 * batch / independent:.1f} %")
    print(f"batch_speedup_over_one_worker: {report['timing']['speedup_over_one_worker']:.2f} x")
    return runs[0], batch / independent


def one_process(flight: Path, tmp: Path, models: str) -> Path:
    """A one-process run of the flight: the reference of the label agreement."""
    out = tmp / "reference"
    together([_semfuse("process", str(flight), "-o", str(out), "--models", models)])
    return out


def bench_windows(flight: Path, tmp: Path, models: str, reference: Path | None) -> float:
    """``process --workers 2`` against the two halves; the ratio."""
    with open_log(flight) as log:
        assert log.start_ns is not None and log.end_ns is not None
        half = (log.end_ns - log.start_ns) / 2e9
    halves = [("--end", tmp / "half_a"), ("--start", tmp / "half_b")]
    wall = together(
        [
            _semfuse("process", str(flight), "-o", str(r), flag, f"{half:.3f}", "--models", models)
            for flag, r in halves
        ]
    )
    independent = sum(scans_of(r) for _, r in halves) / wall
    out = tmp / "windows"
    wall_w = together(
        [_semfuse("process", str(flight), "-o", str(out), "--workers", "2", "--models", models)]
    )
    windows = scans_of(out) / wall_w
    print(f"independent_2_halves: {independent:.2f} scans/s ({wall:.1f} s)")
    print(f"process_workers_2: {windows:.2f} scans/s ({wall_w:.1f} s)")
    print(f"windows_vs_halves: {100 * windows / independent:.1f} %")
    agreement = label_agreement(reference or one_process(flight, tmp, models), out)
    print(
        f"windows_label_agreement: {100 * agreement.fraction:.3f} % of {agreement.points} points "
        f"({agreement.clouds} clouds, {agreement.only_a} / {agreement.only_b} in one run only)"
    )
    return windows / independent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--flight", type=Path, default=FLIGHT)
    parser.add_argument("--duration", type=float, default=60.0, help="flight to simulate (s)")
    parser.add_argument("--models", default="sim", help="the bundled model set")
    parser.add_argument("--part", choices=("batch", "windows", "all"), default="all")
    parser.add_argument("--repeat", type=int, default=1, help="runs of each comparison")
    args = parser.parse_args()
    flight = ensure_flight(args.flight, args.duration)
    ratios: dict[str, list[float]] = {"batch_vs_independent": [], "windows_vs_halves": []}
    for i in range(args.repeat):
        print(f"run {i + 1} of {args.repeat}, load_average: {os.getloadavg()[0]:.2f} (1 min)")
        with tempfile.TemporaryDirectory() as tmp:
            reference = None
            if args.part in ("batch", "all"):
                reference, ratio = bench_batch(flight, Path(tmp), args.models)
                ratios["batch_vs_independent"].append(ratio)
            if args.part in ("windows", "all"):
                ratio = bench_windows(flight, Path(tmp), args.models, reference)
                ratios["windows_vs_halves"].append(ratio)
    print(f"load_average: {os.getloadavg()[0]:.2f} (1 min, at the end)")
    for name, values in ratios.items():
        for i, value in enumerate(values):
            met = "met" if value >= 0.9 else "NOT met"
            print(f"target {name} >= 90 %, run {i + 1}: {100 * value:.1f} % ({met})")


if __name__ == "__main__":
    main()
