"""Options every command shares (``-v``/``-q``, ``--topic``, ``--set``) and the printing
they control.

``-q`` keeps a command's results and errors (and warnings, on stderr) and drops the rest:
progress bars, notes, summaries. ``-v`` adds detail: the reasons behind choices, every
note in full, timings. Errors are never suppressed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import typer

Verbose = Annotated[
    int,
    typer.Option(
        "--verbose",
        "-v",
        count=True,
        help="More detail: the reasons behind choices, timings.",
        show_default=False,
    ),
]
Quiet = Annotated[
    bool,
    typer.Option(
        "--quiet", "-q", help="Results and errors only: no progress bar, notes or summary."
    ),
]
Topics = Annotated[
    list[str] | None,
    typer.Option(
        "--topic",
        "-t",
        metavar="ROLE=TOPIC",
        help="The topic of a role, repeatable: lidar, rgb, rgb_info, depth, thermal, "
        "thermal_info, odometry (ROLE=none: run without it). Config: topics.ROLE.",
        show_default=False,
    ),
]
Settings = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="KEY=VALUE",
        help="Override one config key, repeatable; VALUE is YAML "
        "(--set fusion.cloud.w_img=0.5 --set topics.thermal=none).",
        show_default=False,
    ),
]
SkipCorrupt = Annotated[
    bool,
    typer.Option("--skip-corrupt", help="Read a damaged log up to the damage instead of failing."),
]
NoRgb = Annotated[bool, typer.Option("--no-rgb", help="Run without the RGB camera.")]
NoDepth = Annotated[bool, typer.Option("--no-depth", help="Run without the depth images.")]
NoThermal = Annotated[bool, typer.Option("--no-thermal", help="Run without the thermal camera.")]
NoOdometry = Annotated[
    bool,
    typer.Option(
        "--no-odometry",
        help="Ignore the odometry: a static rig (fusion runs; the map is in the LiDAR's TF root).",
    ),
]


@dataclass(frozen=True, slots=True)
class Output:
    """What a command prints at its verbosity: ``-q`` -1, normal 0, ``-v`` 1 (more ``v``
    count as one)."""

    level: int = 0

    @classmethod
    def of(cls, verbose: int, quiet: bool) -> Output:
        if verbose and quiet:
            raise typer.BadParameter("-v and -q contradict each other; give one of them.")
        return cls(-1 if quiet else verbose)

    @property
    def quiet(self) -> bool:
        return self.level < 0

    @property
    def verbose(self) -> bool:
        return self.level > 0

    def result(self, text: str) -> None:
        """A command's result: always printed."""
        typer.echo(text)

    def info(self, text: str) -> None:
        """Summaries and notes: not with ``-q``."""
        if self.level >= 0:
            typer.echo(text)

    def detail(self, text: str) -> None:
        """Reasons, timings: only with ``-v``."""
        if self.level > 0:
            typer.echo(text)

    def warn(self, text: str) -> None:
        """``semfuse: warning: ...`` on stderr, at every verbosity."""
        typer.echo(f"semfuse: warning: {text}", err=True)


def off_roles(*, rgb: bool, depth: bool, thermal: bool, odometry: bool) -> list[str]:
    """The roles the ``--no-*`` flags turn off."""
    flags = {"rgb": rgb, "depth": depth, "thermal": thermal, "odometry": odometry}
    return [role for role, off in flags.items() if off]
