"""``semfuse batch``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Any

import typer

from semfuse_cli.cli._output import Output, Quiet, Settings, Verbose
from semfuse_cli.cli._process import resolve_config

Workers = Annotated[
    int | None,
    typer.Option(
        "--workers",
        "-j",
        help="Processes (or Ray tasks) at a time, one flight each (default: the CPU count, "
        "at most one per flight).",
        show_default=False,
    ),
]


def batch_command(
    logs: Annotated[
        list[Path] | None,
        typer.Argument(
            help="The flights: .mcap or ROS 1 .bag files, or ROS 2 bag folders, one flight each.",
            show_default=False,
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "-o",
            "--out",
            help="Batch folder: one run folder per flight, map/, batch.json.",
            show_default=False,
        ),
    ] = None,
    workers: Workers = None,
    engine: Annotated[
        str,
        typer.Option(
            help="local (processes on this machine) or ray (Ray tasks; the semfuse[ray] extra)."
        ),
    ] = "local",
    address: Annotated[
        str | None,
        typer.Option(
            help="A Ray cluster to join (e.g. ray://head:10001 or auto); with --engine ray. "
            "Without it a local Ray instance runs the batch.",
            show_default=False,
        ),
    ] = None,
    config: Annotated[
        Path | None, typer.Option("--config", "-c", help="YAML config (see process --dump-config).")
    ] = None,
    settings: Settings = None,
    models: Annotated[
        str | None,
        typer.Option(
            "--models",
            help="Bundled model set: real (the default) or sim. Config: models.set.",
            show_default=False,
        ),
    ] = None,
    overwrite: Annotated[
        bool,
        typer.Option(
            "--overwrite", help="Replace an earlier batch in the folder (only one semfuse made)."
        ),
    ] = False,
    skip_corrupt: Annotated[
        bool,
        typer.Option(
            "--skip-corrupt", help="Read damaged logs up to the damage instead of failing them."
        ),
    ] = False,
    verbose: Verbose = 0,
    quiet: Quiet = False,
) -> None:
    """Process many flights in parallel: one run folder each, their maps merged.

    Each flight runs in a process (or Ray task) of its own, as `semfuse process` would run
    it, into OUT/<log name>/ (names that collide get -2, -3, ... in log order). The maps of
    the complete flights are merged in log order into OUT/map/, and OUT/batch.json gives
    every flight's status, counts and timing. A flight that fails (a damaged log, a killed
    worker, a full disk) is reported and the others go on; the batch then exits 2.

    Examples:

      semfuse batch logs/*.mcap -o runs/day1

      semfuse batch a.mcap b.mcap -o runs/day1 --workers 2 --models sim

      semfuse batch logs/*.mcap -o runs/day1 --engine ray

      semfuse batch /shared/logs/*.mcap -o /shared/runs/day1 --engine ray --address auto
    """
    from semfuse_cli.batch import BatchError, make_engine, run_batch
    from semfuse_cli.cli._batch_progress import ProgressBars
    from semfuse_cli.pipeline.run import ProcessOptions

    out_ = Output.of(verbose, quiet)
    if not logs:
        raise BatchError("give the logs to process: semfuse batch A.mcap B.mcap -o OUT.")
    if out is None:
        raise BatchError("give the batch folder: semfuse batch LOG... -o OUT.")
    cfg = resolve_config(config, settings, models)
    count = workers if workers is not None else min(len(logs), os.cpu_count() or 1)
    runner = make_engine(engine, count, address)
    options = ProcessOptions(overwrite=overwrite, skip_corrupt=skip_corrupt)
    bars = ProgressBars(len(logs)) if not out_.quiet else None
    try:
        summary = run_batch(logs, out, cfg, options, engine=runner, listener=bars)
    finally:
        if bars is not None:
            bars.close()
    _print(summary, out_)
    if summary.interrupted:
        typer.echo("interrupted: the batch folder holds what was finished", err=True)
        raise typer.Exit(130)
    failed = summary.failed
    if failed:
        names = ", ".join(r.name for r in failed)
        raise BatchError(
            f"{len(failed)} of {len(summary.results)} flights failed ({names}); the others "
            f"are complete, and {summary.root / 'batch.json'} says why each failed."
        )


def _print(summary: Any, out_: Output) -> None:
    out_.result(f"batch folder: {summary.root}")
    for r in summary.results:
        line = f"  {r.name}: {r.status}, {r.scans} scans"
        if r.error:
            line += f": {r.error}"
        out_.result(line)
    report = summary.report
    if report["map"] is not None:
        merged = report["map"]
        out_.info(
            f"  map: {merged['voxels']} voxels of {len(merged['flights'])} flights in "
            f"{summary.root / 'map'}"
        )
    if report["map_error"]:
        out_.result(f"  map not merged: {report['map_error']}")
    timing = report["timing"]
    out_.info(
        f"  {report['counts']['scans']} scans in {timing['wall_s']:.1f} s "
        f"({timing['scans_per_s']:.2f} scans/s, {timing['speedup_over_one_worker']:.2f}x one "
        "worker)"
    )
