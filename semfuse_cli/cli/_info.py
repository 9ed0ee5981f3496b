"""``semfuse info``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from semfuse_cli.cli import _output as opt


def info(
    log: Annotated[
        list[Path],
        typer.Argument(
            help="An .mcap file, a ROS 2 bag folder, or one or several split ROS 1 .bag files."
        ),
    ],
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    skip_corrupt: opt.SkipCorrupt = False,
    config: Annotated[
        Path | None,
        typer.Option("--config", "-c", help="The process config whose topics to apply."),
    ] = None,
    topic: opt.Topics = None,
    no_rgb: opt.NoRgb = False,
    no_depth: opt.NoDepth = False,
    no_thermal: opt.NoThermal = False,
    no_odometry: opt.NoOdometry = False,
    verbose: opt.Verbose = 0,
    quiet: opt.Quiet = False,
) -> None:
    """Show what is in a flight log (topics, types, counts, rates, gaps, sensor roles) and
    what `semfuse process` would do with it: the topic of every role and why, each
    PointCloud2's fields and time field (deskewing), header stamps far from the log times,
    the odometry's coverage of the scans, calibrations and static transforms that change.

    The same --topic, --no-rgb, ... and --config as `process` show what those change.

    Examples:

      semfuse info flight.mcap

      semfuse info flight_0.bag flight_1.bag --json

      semfuse info ouster.mcap --no-rgb

      semfuse info rosbag2_folder/ --skip-corrupt
    """
    from semfuse_cli.logs import open_log
    from semfuse_cli.logs.inspect import summarize_log
    from semfuse_cli.logs.report import format_summary, mismatch_warnings
    from semfuse_cli.pipeline.config import apply_topic_flags, load_process_config
    from semfuse_cli.pipeline.preview import format_preview, preview_process

    out = opt.Output.of(verbose, quiet)
    off = opt.off_roles(rgb=no_rgb, depth=no_depth, thermal=no_thermal, odometry=no_odometry)
    cfg = apply_topic_flags(load_process_config(config), topic or [], off)
    with open_log(log, skip_corrupt=skip_corrupt) as opened:
        summary = summarize_log(opened)
        preview = preview_process(opened, summary, cfg.topics)
    for line in mismatch_warnings(summary):
        out.warn(line)
    if as_json:
        data = summary.to_dict()
        data["process"] = preview.to_dict()
        out.result(json.dumps(data, indent=2))
        return
    out.result(format_summary(summary))
    out.info(format_preview(preview, verbose=out.verbose))
