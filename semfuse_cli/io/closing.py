"""``Closing``: the ``with`` block of semfuse's readers, writers and guards, written once.

Leaving the block calls :meth:`~Closing.close`; a block that ends by an exception calls
:meth:`~Closing.abort` instead, which a writer overrides to discard what it wrote (a reader
has nothing to discard: its ``abort`` is ``close``).

Example::

    class Reader(Closing):
        def close(self) -> None:
            self._file.close()

    with Reader(path) as reader:
        ...
"""

from __future__ import annotations

from types import TracebackType
from typing import ClassVar, Self


class Closing:
    """A resource used as a context manager that closes it on leaving the block."""

    #: Whether a block stopped by Ctrl-C (``KeyboardInterrupt``) still closes, keeping
    #: what was done so far as a stopped run keeps its outputs, rather than aborting.
    close_on_interrupt: ClassVar[bool] = False

    def close(self) -> object:
        raise NotImplementedError

    def abort(self) -> None:
        """What an exception leaving the block does: by default, :meth:`close`."""
        self.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        interrupted = exc_type is not None and issubclass(exc_type, KeyboardInterrupt)
        if exc_type is None or (interrupted and self.close_on_interrupt):
            self.close()
        else:
            self.abort()
