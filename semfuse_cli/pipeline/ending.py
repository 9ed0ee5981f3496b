"""How a run ended, and the error it raises: ``run.json``'s ``status``, ``error``,
``signal`` and ``later_errors`` (a run that fails or is interrupted still writes what it
finished; see :mod:`.run`)."""

from __future__ import annotations

import traceback
from dataclasses import dataclass, field
from typing import Any

from semfuse_cli.errors import SemfuseError
from semfuse_cli.export import RunFolder
from semfuse_cli.pipeline.errors import RunQualityError, UnexpectedError
from semfuse_cli.pipeline.interrupts import Interrupted


@dataclass(slots=True)
class Ending:
    """How a run ended: ``run.json``'s ``status`` (``complete``, ``interrupted`` or
    ``failed``), the first error, the signal, and errors that came after the first."""

    status: str = "complete"
    error: BaseException | None = None
    signal: str | None = None
    later_errors: list[str] = field(default_factory=list)

    def interrupt(self, err: KeyboardInterrupt) -> None:
        self.status = "interrupted"
        self.signal = err.signal_name if isinstance(err, Interrupted) else "SIGINT"

    def fail(self, err: BaseException) -> None:
        if self.error is None:
            self.status, self.error = "failed", err
        else:
            self.later_errors.append(describe_error(err))

    def as_report(self) -> dict[str, Any]:
        err = self.error
        out: dict[str, Any] = {
            "interrupted": self.signal is not None,
            "signal": self.signal,
            "error": describe_error(err) if err is not None else None,
        }
        if err is not None and not isinstance(err, SemfuseError):
            out["traceback"] = traceback.format_exception(err)
        if self.later_errors:
            out["later_errors"] = list(self.later_errors)
        return out


def describe_error(err: BaseException) -> str:
    if isinstance(err, SemfuseError):
        return str(err)
    return f"{type(err).__name__}: {err}"


def raised_error(err: BaseException, run: RunFolder) -> BaseException:
    """The error a failed run raises: its own when semfuse raised it on purpose (or it is
    no ``Exception``, e.g. ``SystemExit``), an :class:`UnexpectedError` otherwise."""
    if isinstance(err, RunQualityError):  # its outputs are worth a look
        return RunQualityError(
            f"{err} The run folder {run.root} keeps what it made (run.json: status failed)."
        )
    if isinstance(err, SemfuseError) or not isinstance(err, Exception):
        return err
    return UnexpectedError(
        f"unexpected {describe_error(err)}. This is a bug in semfuse; please report it "
        f"with {run.file('run.json')}, which holds the traceback."
    )
