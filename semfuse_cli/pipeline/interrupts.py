"""Ctrl-C that waits for the end of a step that must not be cut in half.

The run ends on Ctrl-C with what it finished (``KeyboardInterrupt`` is raised in the main
thread). A scan entering the voxel map on the main thread must enter it whole: the map's
rows, window and statistics change together. :class:`DeferredInterrupt` holds a Ctrl-C that
arrives inside :meth:`~DeferredInterrupt.critical` until the block is done, then raises it.

Example::

    with DeferredInterrupt() as guard:
        for scan in scans:
            with guard.critical():
                voxel_map.integrate(...)  # a Ctrl-C here is raised after the block
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType, TracebackType
from typing import Any, Self


class DeferredInterrupt:
    """Raises a Ctrl-C (SIGINT) only outside :meth:`critical` blocks.

    It takes over SIGINT only where Python's own handler is in place and only on the main
    thread (signal handlers can be set there alone); elsewhere it changes nothing, and
    :meth:`critical` is a plain block.
    """

    def __init__(self) -> None:
        self._depth = 0
        self._pending = False
        self._previous: Any = None
        self.installed = False

    def __enter__(self) -> Self:
        if (
            threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) is signal.default_int_handler
        ):
            self._previous = signal.signal(signal.SIGINT, self._handle)
            self.installed = True
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self.installed:
            signal.signal(signal.SIGINT, self._previous)
            self.installed = False

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self._depth:
            self._pending = True
            return
        raise KeyboardInterrupt

    @contextlib.contextmanager
    def critical(self) -> Iterator[None]:
        """A block a Ctrl-C does not cut: one that arrives inside is raised at its end
        (unless the block raised an error of its own)."""
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
        if not self._depth and self._pending:
            self._pending = False
            raise KeyboardInterrupt
