"""One fault case: how to build its inputs and which ``semfuse`` commands to run on them."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from faults.assets import Assets

#: Exit codes a case may accept: the one-line error, success, an interrupt.
ERROR = frozenset({2})
OK = frozenset({0})
EITHER = frozenset({0, 2})
INTERRUPTED = frozenset({130})


@dataclass(frozen=True)
class Trigger:
    """A signal sent to the running command, at least ``after_s`` seconds after its start
    and once ``count`` paths match the glob ``when`` in the case folder (None: no wait)."""

    signal: int
    after_s: float = 0.0
    when: str | None = None
    count: int = 1


@dataclass(frozen=True)
class Step:
    """One ``semfuse`` command line (the arguments after ``semfuse``) and the exit codes
    that are right for it."""

    args: tuple[str, ...]
    expect: frozenset[int] = ERROR
    triggers: tuple[Trigger, ...] = ()
    #: The step is SIGKILLed on purpose: what it leaves half-written is not held against it
    #: (the next step, a rerun, must then succeed over it).
    killed: bool = False


@dataclass
class Plan:
    """What a case runs, built in its folder.

    Attributes:
        steps: the commands, in order, all in the case folder.
        replaceable: paths the commands may replace or delete (an earlier run or a log
            semfuse wrote, with ``--overwrite``); everything else in the folder must survive.
        python_path: folders the commands import from (a user's decoder package).
        check: after the steps, given their stderr, the problem with what they did or left
            (None: none).
        cleanup: after the check (e.g. unmount a file system).
        skip: the case cannot run here, and why.
        process: needs a real process (signals, file permissions); never run in-process.
        unprivileged: run without the capabilities that let root read and write any file
            (``CAP_DAC_OVERRIDE``, ``CAP_DAC_READ_SEARCH``), so that file modes apply as
            they do to every other user.
        timeout_s: a shorter limit per command than the campaign's (a case that may run
            forever on a bug).
        notes: remarks kept with the outcome (why success is right here, say).
    """

    steps: list[Step]
    replaceable: tuple[Path, ...] = ()
    python_path: tuple[Path, ...] = ()
    check: Callable[[str], str | None] | None = None
    cleanup: Callable[[], None] | None = None
    skip: str | None = None
    process: bool = False
    unprivileged: bool = False
    timeout_s: float | None = None
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Case:
    """A named case of a category; ``build`` makes its inputs in an empty folder."""

    name: str
    category: str
    what: str
    build: Callable[[Assets, Path], Plan]

    @property
    def id(self) -> str:
        return f"{self.category}/{self.name}"


def step(*args: str | Path, expect: frozenset[int] = ERROR) -> Step:
    """A step from command-line words (paths become strings)."""
    return Step(tuple(str(a) for a in args), expect)
