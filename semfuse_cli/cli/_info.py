"""``semfuse info``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer


def info(
    log: Annotated[
        list[Path],
        typer.Argument(
            help="An .mcap file, a ROS 2 bag folder, or one or several split ROS 1 .bag files."
        ),
    ],
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    skip_corrupt: Annotated[
        bool,
        typer.Option(
            "--skip-corrupt", help="Read a damaged log up to the damage instead of failing."
        ),
    ] = False,
) -> None:
    """Show what is in a flight log: topics, types, counts, rates, gaps and sensor roles.

    Examples:

      semfuse info flight.mcap

      semfuse info flight_0.bag flight_1.bag --json

      semfuse info rosbag2_folder/ --skip-corrupt
    """
    from semfuse_cli.logs import open_log
    from semfuse_cli.logs.inspect import summarize_log
    from semfuse_cli.logs.report import format_summary

    with open_log(log, skip_corrupt=skip_corrupt) as opened:
        summary = summarize_log(opened)
    if as_json:
        typer.echo(json.dumps(summary.to_dict(), indent=2))
    else:
        typer.echo(format_summary(summary))
