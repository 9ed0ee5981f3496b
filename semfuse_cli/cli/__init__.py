"""The ``semfuse`` command line. It parses arguments and calls the library; nothing else.

Heavy imports happen inside the commands so that ``semfuse --help`` stays fast.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import signal
import sys
import threading
import traceback

# The hot paths use small (N, 3) x (3, 3) products, which OpenBLAS threads slow down by an
# order of magnitude on a busy 2-core machine; stages parallelize on their own. Must be set
# before numpy is first imported. A user's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
from typing import Annotated, Any

import typer
import typer.main

from semfuse_cli import __version__
from semfuse_cli.cli._adapt import adapt_command
from semfuse_cli.cli._batch import batch_command
from semfuse_cli.cli._evaluate import evaluate_command, export_app
from semfuse_cli.cli._export import export_mcap_command, export_rerun_command
from semfuse_cli.cli._export_map import export_map_command, export_objects_command
from semfuse_cli.cli._info import info
from semfuse_cli.cli._models import models_app
from semfuse_cli.cli._process import PROCESS_HELP, process_command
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
        "  semfuse adapt runs/f1 runs/f2 -o my_lidar\n\n"
        "  semfuse batch logs/*.mcap -o runs/day1 --workers 2\n\n"
        "Shell completion: semfuse --install-completion (or --show-completion).\n\n"
    ),
    no_args_is_help=True,
    # typer's own --install-completion / --show-completion (bash, zsh, fish, PowerShell);
    # main() answers the shell's completion requests (_SEMFUSE_COMPLETE).
    add_completion=True,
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


# Commands name what is missing themselves (click's "Missing argument"); only the groups
# stop at no arguments (see main: "a command is missing").
app.command("info", help=info.__doc__)(info)
app.command("process", help=PROCESS_HELP)(process_command)
app.command("evaluate", help=evaluate_command.__doc__)(evaluate_command)
export_app.command("map")(export_map_command)
export_app.command("objects")(export_objects_command)
export_app.command("mcap")(export_mcap_command)
export_app.command("rerun")(export_rerun_command)
app.add_typer(export_app, name="export")
app.command("simulate", help=simulate_command.__doc__)(simulate_command)
app.add_typer(models_app, name="models")
app.command("adapt", help=adapt_command.__doc__)(adapt_command)
app.command("batch", help=batch_command.__doc__)(batch_command)

COMPLETE_VAR = "_SEMFUSE_COMPLETE"
EXIT_OK = 0
EXIT_ERROR = 2
EXIT_INTERRUPTED = 130


def main(argv: list[str] | None = None) -> None:
    """Console entry point; every way out is one of three exit codes.

    0: done. 2: an error: a library error, a usage error (bad option, missing argument,
    bad value) or an unexpected exception (a bug), as ``semfuse: error: ...`` on stderr (a
    usage error after click's usage line); no traceback unless ``SEMFUSE_TRACEBACK`` is
    set. 130: interrupted (Ctrl-C, SIGTERM, SIGHUP).
    """
    args = sys.argv[1:] if argv is None else list(argv)
    usage_errors = _click_exception_types()
    # The command itself, not typer's standalone wrapper: that one turns Ctrl-C into a
    # silent exit code and prints usage errors its own way.
    command = typer.main.get_command(app)
    # A shell asking for completions (typer's scripts set _SEMFUSE_COMPLETE): answer, exit.
    command._main_shell_completion({}, "semfuse", COMPLETE_VAR)
    previous = _stop_on_termination()
    try:
        with command.make_context("semfuse", args) as ctx:
            command.invoke(ctx)
        code = EXIT_OK
    except SemfuseError as err:
        code = _fail(f"semfuse: error: {err}")
    except usage_errors as err:
        code = _usage_error(err)
    except KeyboardInterrupt:
        code = _fail("semfuse: interrupted", EXIT_INTERRUPTED)
    except typer.Exit as done:
        code = done.exit_code
    except typer.Abort:
        code = _fail("semfuse: aborted", EXIT_INTERRUPTED)
    except BrokenPipeError:
        # The reader of stdout went away (`semfuse info x | head -1`); nothing more to say,
        # and Python's flush of stdout at exit must not fail again.
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = EXIT_ERROR
    except Exception as err:  # not raised on purpose: still one line, never a traceback
        if os.environ.get("SEMFUSE_TRACEBACK"):
            traceback.print_exc()
        code = _fail(
            f"semfuse: error: unexpected {type(err).__name__}: {err} (this is a bug in "
            "semfuse; rerun with SEMFUSE_TRACEBACK=1 for the traceback and report it)"
        )
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    sys.exit(code)


def _stop_on_termination() -> dict[int, Any]:
    """SIGINT, SIGTERM and SIGHUP stop a command with exit 130 from the start, also while
    it loads (and whatever a library set since Python started), as the run's own handlers
    do (``pipeline/interrupts.py``): SIGINT even where the shell ignored it (a script's
    background job), SIGHUP not where it was ignored (``nohup``).
    The run installs its own handlers on top (``pipeline/interrupts.py``). Returns the
    handlers replaced."""
    replaced: dict[int, Any] = {}
    if threading.current_thread() is not threading.main_thread():
        return replaced
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):
        signum = getattr(signal, name, None)
        if signum is None or (name == "SIGHUP" and signal.getsignal(signum) == signal.SIG_IGN):
            continue
        replaced[signum] = signal.signal(signum, _interrupt)
    return replaced


def _interrupt(signum: int, frame: Any) -> None:
    from semfuse_cli.pipeline.interrupts import Interrupted

    raise Interrupted(signum)


def _fail(line: str, code: int = EXIT_ERROR) -> int:
    typer.echo(" ".join(line.split()), err=True)
    return code


def _click_exception_types() -> tuple[type[Exception], ...]:
    """The ``ClickException`` classes typer may raise: typer >= 0.20 bundles its own click
    (``typer._click``); older typer raises those of the installed ``click``."""
    found: list[type[Exception]] = []
    for name in ("typer._click.exceptions", "click.exceptions"):
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        cls = getattr(module, "ClickException", None)
        if isinstance(cls, type) and issubclass(cls, Exception):
            found.append(cls)
    return tuple(found)


def _usage_error(err: Exception) -> int:
    """Click's usage line, then one ``semfuse: error:`` line that says where to look."""
    ctx: Any = getattr(err, "ctx", None)
    path = ctx.command_path if ctx is not None else "semfuse"
    if ctx is not None:
        typer.echo(ctx.get_usage(), err=True)
    if type(err).__name__ == "NoArgsIsHelpError":
        group = getattr(ctx.command, "commands", None) is not None
        message = "a command is missing." if group else "arguments are missing."
    else:
        format_message = getattr(err, "format_message", None)
        message = format_message() if callable(format_message) else str(err)
        message = message.strip().rstrip(".") + "."
    return _fail(f"semfuse: error: {message} `{path} --help` shows the usage.")
