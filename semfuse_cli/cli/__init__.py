"""The ``semfuse`` command line. It parses arguments and calls the library; nothing else.

Heavy imports happen inside the commands so that ``semfuse --help`` stays fast.
"""

from __future__ import annotations

import os
import sys

# The hot paths use small (N, 3) x (3, 3) products, which OpenBLAS threads slow down by an
# order of magnitude on a busy 2-core machine; stages parallelize on their own. Must be set
# before numpy is first imported. A user's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
from typing import Annotated

import typer

from semfuse_cli import __version__
from semfuse_cli.cli._evaluate import evaluate_command, export_app
from semfuse_cli.cli._export import export_mcap_command, export_rerun_command
from semfuse_cli.cli._info import info
from semfuse_cli.cli._models import models_app
from semfuse_cli.cli._process import process_command
from semfuse_cli.cli._simulate import simulate_command
from semfuse_cli.errors import SemfuseError

app = typer.Typer(
    name="semfuse",
    help=(
        "Multi-modal semantic fusion for recorded UAV and robot flight logs "
        "(LiDAR, RGB-D, thermal).\n\n"
        "Examples:\n\n"
        "  semfuse info flight.mcap\n\n"
        "  semfuse process flight.mcap -o runs/flight\n\n"
        "  semfuse evaluate runs/flight --ground-truth annotated_map.ply\n\n"
        "  semfuse export map runs/flight --format ply -o map.ply\n\n"
        "  semfuse export mcap runs/flight -o flight_semantic.mcap\n\n"
        "  semfuse info run_0.bag run_1.bag --json\n\n"
        "  semfuse simulate flight.mcap --duration 3\n\n"
        "  semfuse models list\n\n"
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"semfuse {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """semfuse: semantic fusion for flight logs."""


app.command(
    "info",
    help=info.__doc__,
    no_args_is_help=True,
)(info)


app.command("process", help=process_command.__doc__, no_args_is_help=True)(process_command)
app.command("evaluate", help=evaluate_command.__doc__, no_args_is_help=True)(evaluate_command)
export_app.command("mcap", no_args_is_help=True)(export_mcap_command)
export_app.command("rerun", no_args_is_help=True)(export_rerun_command)
app.add_typer(export_app, name="export")
app.command("simulate", help=simulate_command.__doc__, no_args_is_help=True)(simulate_command)
app.add_typer(models_app, name="models")

EXIT_ERROR = 2


def main(argv: list[str] | None = None) -> None:
    """Console entry point: library errors become one line on stderr and exit code 2."""
    try:
        # Without standalone mode click returns a command's typer.Exit code instead of raising.
        code = app(args=argv, standalone_mode=False)
        sys.exit(code if isinstance(code, int) else 0)
    except SemfuseError as err:
        typer.echo(f"semfuse: error: {err}", err=True)
        sys.exit(EXIT_ERROR)
    except KeyboardInterrupt:
        typer.echo("semfuse: interrupted", err=True)
        sys.exit(130)
    except typer.Exit as done:
        sys.exit(done.exit_code)
    except typer.Abort:
        sys.exit(1)
    except Exception as err:  # click usage errors
        import click

        if isinstance(err, click.ClickException):
            err.show()
            sys.exit(err.exit_code)
        raise
