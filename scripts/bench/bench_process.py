"""Benchmark `semfuse process` end to end on the >= 60 s benchmark flight.

Usage: ``python scripts/bench/bench_process.py [--rig default,paper] [--flight F.mcap]
[--duration S] [--short S] [--models sim,real] [--set KEY=VALUE ...]``; ``--make-flights``
only makes every rig's flight (``make bench`` does that first); ``--set`` passes config
overrides to every run (``--set models.image_rate_hz=3``).

The benchmark flight is the simulator's full-rate UAV flight (OS0-128 at 1024 columns and
10 Hz, RGB-D 848 x 480 at 30 Hz, thermal 640 x 512 at 9 Hz, odometry at 100 Hz), made once
with ``bench_sim.py``'s settings into ``build/bench/bench_flight.mcap`` (several minutes;
reused afterwards), and the paper rig's flight (same seed and route; two stacked RGB-D
640 x 400 at 30 Hz, ``cam_upper`` and ``cam_lower``, thermal at 9 Hz, OS0-128 at 10 Hz),
made once into ``build/bench/bench_flight_paper.mcap``: one invocation measures both rigs
(``--rig`` picks some), the paper rig's lines prefixed ``paper_``.

Each run is a separate process with one bundled model set (``sim``,
the simulator-trained set the flight is made for, and ``real``, the default set for real
recordings, in the same invocation: their figures are comparable) and every output
(clouds, videos, map, report), so its peak memory is its own: the flight's first
``--short`` seconds, then the whole flight. Peak memory must not grow with flight length
(the voxel map grows with the area flown over, not with time). Prints one ``name: value
unit`` line per figure, prefixed with the set.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FLIGHT = ROOT / "build" / "bench" / "bench_flight.mcap"
PAPER_FLIGHT = ROOT / "build" / "bench" / "bench_flight_paper.mcap"
FLIGHTS = {"default": FLIGHT, "paper": PAPER_FLIGHT}
"""The benchmark flight of each simulator rig (``semfuse simulate --rig``)."""


def ensure_flight(path: Path, duration: float, rig: str = "default") -> Path:
    """Simulate the benchmark flight of ``rig`` unless it is there already."""
    if path.is_file():
        return path
    from semfuse_cli.sim import preset_config, simulate

    path.parent.mkdir(parents=True, exist_ok=True)
    print(f"simulating the {duration:g} s {rig} rig flight into {path} (once) ...", flush=True)
    t0 = time.perf_counter()
    config = preset_config(duration_s=duration, seed=0, ground_truth_topics=False, rig=rig)
    simulate(path, config)
    print(f"flight_simulation: {time.perf_counter() - t0:.1f} s")
    return path


def run(
    flight: Path,
    out: Path,
    end_s: float | None,
    models: str = "sim",
    settings: Sequence[str] = (),
) -> dict[str, object]:
    """One `semfuse process` in a fresh interpreter; returns its run.json."""
    cmd = [sys.executable, "-m", "semfuse_cli", "process", str(flight), "-o", str(out), "-q"]
    cmd += ["--models", models]
    for setting in settings:
        cmd += ["--set", setting]
    if end_s is not None:
        cmd += ["--end", f"{end_s:g}"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    report: dict[str, object] = json.loads((out / "run.json").read_text())
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--rig", default="default,paper", help="simulator rigs, in this order (default,paper)"
    )
    parser.add_argument("--flight", type=Path, default=None, help="default: the rig's flight")
    parser.add_argument("--duration", type=float, default=60.0, help="flight to simulate (s)")
    parser.add_argument("--short", type=float, default=20.0, help="the short run's length (s)")
    parser.add_argument("--models", default="sim,real", help="model sets, in this order")
    parser.add_argument(
        "--set",
        dest="settings",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a config override for every run (repeatable)",
    )
    parser.add_argument("--make-flights", action="store_true", help="make the flights, exit")
    args = parser.parse_args()
    if args.make_flights:
        for rig, path in FLIGHTS.items():
            ensure_flight(path, args.duration, rig)
        return
    rigs = args.rig.split(",")
    unknown = sorted(set(rigs) - set(FLIGHTS))
    if unknown:
        parser.error(f"--rig {unknown[0]}: the rigs are {', '.join(sorted(FLIGHTS))}")
    with tempfile.TemporaryDirectory() as tmp:
        for rig in rigs:
            flight = ensure_flight(args.flight or FLIGHTS[rig], args.duration, rig)
            for models in args.models.split(","):
                prefix = models if rig == "default" else f"{rig}_{models}"
                bench_set(flight, Path(tmp) / rig / models, prefix, args.short, args.settings)


def bench_set(
    flight: Path, tmp: Path, models: str, short: float, settings: Sequence[str] = ()
) -> None:
    """The short and the full run of one model set (``models``: the set, prefixed with
    the rig for rigs other than the default), with the config overrides ``settings``."""
    for run_label, end in (("short", short), ("full", None)):
        label = f"{models}_{run_label}"
        report = run(flight, tmp / run_label, end, models.rsplit("_", 1)[-1], settings)
        load = report["load"]
        counts = report["counts"]
        assert isinstance(load, dict) and isinstance(counts, dict)
        timing = report["timing_ms"]
        assert isinstance(timing, dict)
        print(f"{label}_scans: {counts['scans']} scans")
        print(f"{label}_image_frames: {counts['image_frames_processed']} frames")
        print(f"{label}_wall: {load['wall_s']:.1f} s")
        print(f"{label}_scans_per_s: {load['scans_per_s']:.2f} scans/s")
        print(f"{label}_frames_per_s: {load['image_frames_per_s']:.2f} frames/s")
        print(f"{label}_cpu_load: {load['cpu_load_percent']:.0f} %")
        print(f"{label}_peak_rss: {load['peak_rss_mib']:.0f} MiB")
        if run_label == "full":
            for stage, row in sorted(timing.items(), key=lambda kv: -kv[1]["total_s"]):
                print(f"{models}_stage_{stage}: {row['mean_ms']:.1f} ms mean, {row['count']} calls")


if __name__ == "__main__":
    main()
