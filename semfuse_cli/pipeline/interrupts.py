"""Ctrl-C, SIGTERM and SIGHUP that stop a run early, but never inside a step that must not
be cut in half.

The run ends on any of these signals with what it finished (:class:`Interrupted`, a
``KeyboardInterrupt``, is raised in the main thread). A scan entering the voxel map on the
main thread must enter it whole: the map's rows, window and statistics change together.
:class:`DeferredInterrupt` holds a signal that arrives inside
:meth:`~DeferredInterrupt.critical` until the block is done, then raises it.

The handlers are installed explicitly, whatever the process inherited: a shell starts
background jobs (``cmd &`` in a script) with SIGINT ignored, and Python then installs no
``KeyboardInterrupt`` handler of its own, yet ``kill -INT`` must still stop a run cleanly.
One exception: a SIGHUP that was ignored at the start stays ignored, because ``nohup``
ignores it precisely so that the run survives the closing terminal.

Example::

    with DeferredInterrupt() as guard:
        for scan in scans:
            with guard.critical():
                voxel_map.integrate(...)  # a signal here is raised after the block
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType
from typing import Any, Self

from semfuse_cli.io.closing import Closing

#: The signals that stop a run (those this platform has).
SIGNALS: tuple[signal.Signals, ...] = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


class Interrupted(KeyboardInterrupt):
    """A run was stopped by a signal; ``signal_name`` says which (``SIGINT``, ...)."""

    def __init__(self, signum: int) -> None:
        self.signal_name = signal.Signals(signum).name
        super().__init__(self.signal_name)


class DeferredInterrupt(Closing):
    """Raises :class:`Interrupted` on SIGINT, SIGTERM or SIGHUP, only outside
    :meth:`critical` blocks; restores the previous handlers on exit.

    Signal handlers can be set on the main thread alone: elsewhere it installs nothing, and
    :meth:`critical` is a plain block.
    """

    def __init__(self) -> None:
        self._depth = 0
        self._pending: int | None = None
        self._previous: dict[int, Any] = {}
        self.installed = False

    def __enter__(self) -> Self:
        if threading.current_thread() is not threading.main_thread():
            return self
        for signum in SIGNALS:
            current = signal.getsignal(signum)
            if signum != signal.SIGINT and current is signal.SIG_IGN:
                continue  # nohup's SIGHUP (and an ignored SIGTERM) stay ignored
            self._previous[signum] = signal.signal(signum, self._handle)
        self.installed = True
        return self

    def close(self) -> None:
        """Put back the handlers :meth:`__enter__` replaced."""
        for signum, previous in self._previous.items():
            # None: a handler not set from Python; the default is the closest there is.
            signal.signal(signum, signal.SIG_DFL if previous is None else previous)
        self._previous.clear()
        self.installed = False

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self._depth:
            self._pending = self._pending or signum
            return
        raise Interrupted(signum)

    @contextlib.contextmanager
    def critical(self) -> Iterator[None]:
        """A block a signal does not cut: one that arrives inside is raised at its end
        (unless the block raised an error of its own)."""
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
        if not self._depth and self._pending is not None:
            signum, self._pending = self._pending, None
            raise Interrupted(signum)
