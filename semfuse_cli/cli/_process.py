"""``semfuse process``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from semfuse_cli.cli._output import (
    NoDepth,
    NoOdometry,
    NoRgb,
    NoThermal,
    Output,
    Quiet,
    Settings,
    SkipCorrupt,
    Topics,
    Verbose,
    off_roles,
)

PROCESS_HELP = """Process a flight log: labeled clouds, fused videos, semantic map, run report.

Runs the bundled models on the log's LiDAR, RGB(-D) and thermal data, fuses them (paper
Eq. 1-5) and integrates the labeled scans into a voxel map (Eq. 6-13). A log without
some sensor runs with what it has and says what it skipped, and what it dropped (scans
without a pose, frames that do not decode, ...). Ctrl-C, SIGTERM and SIGHUP stop early
and leave a consistent run folder (exit 130); a run that drops more than half of its
scans, or labels no point, fails (exit 2) with the main reason.

Examples:

  semfuse process sample_logs/urban_flight.mcap

  semfuse process flight.mcap -o runs/f1 --max-scans 50 --start 10

  semfuse process ouster.mcap --no-rgb

  semfuse process truck.bag -t lidar=/luminar/points -t odometry=/gps/odom

  semfuse process flight.mcap --set fusion.cloud.w_img=0.5 --set resolution.rgb_max_width=0

  semfuse process run_0.bag run_1.bag --config my.yaml --sources lidar,fused

  semfuse process simulated.mcap --models sim

  semfuse process simulated.mcap --models sim --preset paper -o runs/paper

  semfuse process damaged.mcap --skip-corrupt

  semfuse process flight.mcap --mcap    # and open runs/flight/semantic.mcap in Foxglove

  semfuse process long_flight.mcap --workers 2    # two time windows in parallel

  semfuse process /shared/long.mcap -o /shared/runs/long --workers 8 --engine ray --address auto

  semfuse process --dump-config > my.yaml
"""


def process_command(
    logs: Annotated[
        list[Path] | None,
        typer.Argument(
            help="The log: an .mcap file, one or several split ROS 1 .bag files, or a ROS 2 "
            "bag folder.",
            show_default=False,
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("-o", "--out", help="Run folder (default: runs/<log name>)."),
    ] = None,
    config: Annotated[
        Path | None, typer.Option("--config", "-c", help="YAML config (see --dump-config).")
    ] = None,
    preset: Annotated[
        str | None,
        typer.Option(
            "--preset",
            help="Named settings over the config: paper (the paper's method: no occlusion "
            "test, its clustering rule read literally).",
            show_default=False,
        ),
    ] = None,
    topic: Topics = None,
    no_rgb: NoRgb = False,
    no_depth: NoDepth = False,
    no_thermal: NoThermal = False,
    no_odometry: NoOdometry = False,
    settings: Settings = None,
    models: Annotated[
        str | None,
        typer.Option(
            "--models",
            help="Bundled model set: real (trained on real sensors; the default) or sim "
            "(trained on semfuse's simulator, for simulated flights). Config: models.set.",
            show_default=False,
        ),
    ] = None,
    sources: Annotated[
        str | None,
        typer.Option(
            help="Label sources kept per point, comma-separated: lidar_raw, lidar, image, "
            "fused (default: all; fused is always kept)."
        ),
    ] = None,
    max_scans: Annotated[
        int | None, typer.Option("--max-scans", help="Stop after N scans.")
    ] = None,
    start: Annotated[
        float | None, typer.Option(help="Start of the window, seconds from the log's start.")
    ] = None,
    end: Annotated[
        float | None, typer.Option(help="End of the window, seconds from the log's start.")
    ] = None,
    overwrite: Annotated[
        bool,
        typer.Option(
            "--overwrite",
            help="Replace an earlier run in the run folder (only a folder semfuse made, "
            "and never one that holds the input log).",
        ),
    ] = False,
    skip_corrupt: SkipCorrupt = False,
    no_videos: Annotated[bool, typer.Option("--no-videos", help="Write no videos.")] = False,
    no_clouds: Annotated[
        bool, typer.Option("--no-clouds", help="Write no per-scan clouds.")
    ] = False,
    mcap: Annotated[
        bool,
        typer.Option(
            "--mcap",
            help="Also write semantic.mcap (Foxglove: clouds, map, images, detections, TF) "
            "during the run.",
        ),
    ] = False,
    workers: Annotated[
        int,
        typer.Option(
            "--workers",
            "-j",
            help="Split the flight into N time windows, one process each, and stitch "
            "their outputs (each window warms up on the 2 s before it; see docs).",
        ),
    ] = 1,
    engine: Annotated[
        str,
        typer.Option(
            help="What runs the --workers windows: local (processes) or ray (Ray tasks; the "
            "semfuse[ray] extra)."
        ),
    ] = "local",
    address: Annotated[
        str | None,
        typer.Option(
            help="A Ray cluster to run the --workers windows on (with --engine ray; its nodes "
            "see the log and -o at the same paths).",
            show_default=False,
        ),
    ] = None,
    verbose: Verbose = 0,
    quiet: Quiet = False,
    dump_config: Annotated[
        bool,
        typer.Option("--dump-config", help="Print the resolved config as YAML and exit."),
    ] = False,
) -> None:
    """Process a flight log (the help text: :data:`PROCESS_HELP`)."""
    from semfuse_cli.batch.prestart import started_workers
    from semfuse_cli.errors import ConfigError

    out_ = Output.of(verbose, quiet)
    off = off_roles(rgb=no_rgb, depth=no_depth, thermal=no_thermal, odometry=no_odometry)
    # The local windows' processes load the pipeline while this one does (batch.prestart).
    local = workers > 1 and engine == "local" and address is None and bool(logs) and not dump_config
    with started_workers(workers if local else 0) as ready:
        cfg = resolve_config(
            config,
            settings,
            models,
            topics=topic,
            off=off,
            sources=sources,
            no_videos=no_videos,
            no_clouds=no_clouds,
            mcap=mcap,
            preset=preset,
        )
        if dump_config:
            from semfuse_cli.pipeline.config import dump_config as dump

            typer.echo(dump(cfg), nl=False)
            return
        if not logs:
            raise ConfigError("give the log to process: semfuse process FLIGHT.mcap (see --help).")
        _run(
            logs,
            out,
            cfg,
            max_scans,
            start,
            end,
            overwrite=overwrite,
            skip_corrupt=skip_corrupt,
            out_=out_,
            workers=workers,
            engine=(engine, address, ready),
        )


def resolve_config(
    config: Path | None,
    settings: list[str] | None,
    models: str | None,
    *,
    topics: list[str] | None = None,
    off: list[str] | None = None,
    sources: str | None = None,
    no_videos: bool = False,
    no_clouds: bool = False,
    mcap: bool = False,
    preset: str | None = None,
) -> Any:
    """The run's config: the YAML file, its ``--preset``, then ``--set``, the topic flags,
    ``--models``, ``--sources`` and the output flags on top (``process`` and ``batch``
    alike)."""
    from semfuse_cli.pipeline.config import (
        apply_settings,
        apply_topic_flags,
        load_process_config,
        parse_sources,
    )
    from semfuse_cli.pipeline.presets import apply_preset

    cfg = apply_settings(apply_preset(load_process_config(config), preset), settings or [])
    cfg = apply_topic_flags(cfg, topics or [], off or [])
    if models is not None:
        cfg = cfg.with_overrides(models=cfg.models.with_set(models))
    if sources is not None:
        cfg = cfg.with_overrides(sources=parse_sources(sources))
    if no_videos or no_clouds or mcap:
        cfg = _without_outputs(cfg, no_videos=no_videos, no_clouds=no_clouds, mcap=mcap)
    return cfg


def _without_outputs(cfg: Any, *, no_videos: bool, no_clouds: bool, mcap: bool) -> Any:
    """``cfg`` with the outputs --no-videos and --no-clouds turn off and --mcap on."""
    import dataclasses

    output = dataclasses.replace(
        cfg.output,
        videos=cfg.output.videos and not no_videos,
        clouds=cfg.output.clouds and not no_clouds,
        mcap=cfg.output.mcap or mcap,
    )
    return cfg.with_overrides(output=output)


def _run(
    logs: list[Path],
    out: Path | None,
    cfg: Any,
    max_scans: int | None,
    start: float | None,
    end: float | None,
    *,
    overwrite: bool,
    skip_corrupt: bool,
    out_: Output,
    workers: int = 1,
    engine: tuple[str, str | None, list[Any]] = ("local", None, []),
) -> None:
    from tqdm import tqdm

    from semfuse_cli.pipeline.run import ProcessOptions, process_log

    options = ProcessOptions(
        max_scans=max_scans,
        start_s=start,
        end_s=end,
        overwrite=overwrite,
        skip_corrupt=skip_corrupt,
    )
    from semfuse_cli.batch.folder import log_stem

    out_dir = out or Path("runs") / log_stem(logs[0])
    bar: tqdm[Any] | None = None

    def progress(kind: str, scans: int, expected: int | None) -> None:
        nonlocal bar
        if out_.quiet or kind != "scan":
            return
        if bar is None:
            bar = tqdm(total=expected, unit="scan", desc="process", dynamic_ncols=True)
        bar.update(scans - bar.n)

    if workers != 1:
        summary = _run_windows(logs, out_dir, cfg, options, workers, out_, engine)
    elif engine[:2] != ("local", None):
        from semfuse_cli.batch import BatchError

        raise BatchError(
            "--engine and --address run the time windows of --workers; give --workers 2 or "
            "more (or semfuse batch for many flights)."
        )
    else:
        target: Path | list[Path] = logs[0] if len(logs) == 1 else list(logs)
        try:
            summary = process_log(target, out_dir, cfg, options, progress=progress)
        finally:
            if bar is not None:
                bar.close()
    _print_summary(summary, out_)
    if summary.interrupted:
        signal = summary.report.get("signal") or "interrupt"
        typer.echo(f"interrupted ({signal}): the run folder holds what was finished", err=True)
        raise typer.Exit(130)


def _run_windows(
    logs: list[Path],
    out_dir: Path,
    cfg: Any,
    options: Any,
    workers: int,
    out_: Output,
    engine: tuple[str, str | None, list[Any]],
) -> Any:
    """``--workers N``: the flight in N time windows (semfuse_cli/batch/windows.py) on the
    engine ``(--engine, --address, the local workers started already)``."""
    from semfuse_cli.batch import make_engine, process_windows
    from semfuse_cli.batch.local import LocalEngine
    from semfuse_cli.cli._batch_progress import ProgressBars

    name, address, ready = engine
    # --workers < 1 and the other bad combinations: one clear error.
    runner = LocalEngine(workers, ready) if ready else make_engine(name, workers, address)
    bars = ProgressBars(workers, unit="window") if not out_.quiet else None
    try:
        return process_windows(logs, out_dir, cfg, options, workers, listener=bars, engine=runner)
    finally:
        if bars is not None:
            bars.close()


def _print_summary(summary: Any, out_: Output) -> None:
    report = summary.report
    counts, load = report["counts"], report["load"]
    out_.result(f"run folder: {summary.run.root}")
    if out_.verbose:
        for key, reason in report["topics"].get("reasons", {}).items():
            out_.detail(f"  topic {key}: {report['topics'].get(key) or '-'} ({reason})")
    for note in summary.notes:
        # A damaged log is a loss: said at every verbosity, as the drops below.
        say = out_.result if note.startswith("damaged log") else out_.info
        say(f"  skipped/note: {note}")
    out_.info(
        f"  {counts['scans']} scans, {counts['image_frames_processed']} image frames in "
        f"{load['wall_s']:.1f} s ({load['scans_per_s']:.2f} scans/s, "
        f"{load['image_frames_per_s']:.2f} frames/s, CPU {load['cpu_load_percent']:.0f} %)"
    )
    outputs = report["outputs"]
    out_.info(f"  clouds: {outputs['clouds']} in {summary.run.clouds_dir}")
    for name, path in outputs.get("videos", {}).items():
        out_.info(f"  video {name}: {path}")
    if "map" in outputs:
        out_.info(f"  map: {outputs['map']['voxels']} voxels in {summary.run.map_dir}")
    # What was lost is printed at every verbosity.
    for line in summary.drops.lines():
        out_.result(f"  {line}")
    if counts.get("first_decode_error"):
        out_.result(f"  first undecodable message: {counts['first_decode_error']}")
    for key in ("mcap", "report"):
        if key in outputs:
            out_.info(f"  {key}: {outputs[key]}")
    for stage, timing in report.get("timing_ms", {}).items():
        out_.detail(
            f"  timing {stage}: {timing['count']} x {timing['mean_ms']:.1f} ms "
            f"(p90 {timing['p90_ms']:.1f} ms)"
        )
