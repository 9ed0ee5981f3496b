"""Compare `semfuse process` variants on the benchmark flight, in alternation.

On a shared machine the speed drifts by tens of percent from one minute to the next, so
two settings (or two versions of the code) are compared by running them in turn, round
after round, in one window: the ratio of their scans/s within each round is what to
read, not the absolute figures.

Usage::

    python scripts/bench/bench_alternate.py --end 20 --rounds 2 \\
        --variant "w424::--set resolution.rgb_max_width=424" \\
        --variant "native::--set resolution.rgb_max_width=0"

A variant is ``LABEL:PYTHONPATH:ARGS``: the code on ``PYTHONPATH`` (empty: this checkout)
runs ``semfuse process FLIGHT --models sim ARGS`` (the sim set: the benchmark flight is
simulated). Prints one line per run and the per-round ratios to the first variant.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

from bench_process import FLIGHT, ROOT, ensure_flight


def run(flight: Path, out: Path, path: str, args: list[str], end_s: float | None) -> float:
    """One run in a fresh interpreter; its scans/s."""
    cmd = [sys.executable, "-m", "semfuse_cli", "process", str(flight), "-o", str(out), "-q"]
    cmd += ["--models", "sim", "--overwrite", *args]
    if end_s is not None:
        cmd += ["--end", f"{end_s:g}"]
    env = {**os.environ, "PYTHONPATH": path or str(ROOT)}
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)
    report = json.loads((out / "run.json").read_text())
    return float(report["load"]["scans_per_s"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--flight", type=Path, default=FLIGHT)
    parser.add_argument("--end", type=float, default=20.0, help="seconds of flight per run")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--variant", action="append", required=True, help="LABEL:PATH:ARGS")
    args = parser.parse_args()
    flight = ensure_flight(args.flight, 60.0)
    variants = []
    for item in args.variant:
        label, path, extra = item.split(":", 2)
        variants.append((label, path, shlex.split(extra)))
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            rates = []
            for label, path, extra in variants:
                rate = run(flight, Path(tmp) / label, path, extra, args.end)
                rates.append(rate)
                print(f"round {r + 1} {label}: {rate:.2f} scans/s", flush=True)
            ratios = ", ".join(
                f"{v[0]} {rate / rates[0]:.3f}" for v, rate in zip(variants, rates, strict=True)
            )
            print(f"round {r + 1} ratio to {variants[0][0]}: {ratios}", flush=True)


if __name__ == "__main__":
    main()
