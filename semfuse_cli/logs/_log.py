"""``Log``: what every log back-end offers, and the parts they share.

The public reading methods, their arguments and defaults live here once; a back-end
implements the selection hooks (:meth:`Log._stamps`, :meth:`Log._messages`) and the summary
properties, and overrides :meth:`Log.index_times` where its format has a time index.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TypeVar

from semfuse_cli.io.closing import Closing
from semfuse_cli.logs._damage import READ_ERRORS, describe
from semfuse_cli.logs.errors import CorruptLogError
from semfuse_cli.logs.records import LogMessage, TopicSummary

_T = TypeVar("_T")


class Log(Closing, ABC):
    """A flight log open for streaming; use it as a context manager."""

    paths: tuple[Path, ...]
    skip_corrupt: bool = False
    damage: str | None = None  # set when --skip-corrupt stopped reading at damage

    @property
    def name(self) -> str:
        return ", ".join(str(p) for p in self.paths)

    @property
    @abstractmethod
    def topics(self) -> dict[str, TopicSummary]: ...

    @property
    @abstractmethod
    def start_ns(self) -> int | None: ...

    @property
    @abstractmethod
    def end_ns(self) -> int | None: ...

    def index_times(
        self, topic: str, start_ns: int | None = None, end_ns: int | None = None
    ) -> list[int] | None:
        """Sorted log times of a topic's messages in the window from the file's index
        alone (no decompression), or None where the format or file offers none."""
        return None

    def stamps(
        self,
        topics: Sequence[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[tuple[str, int]]:
        """``(topic, log_time_ns)`` of every message of ``topics`` (None: all) with
        ``start_ns <= t <= end_ns``, without decoding: time-ordered across topics, except
        in a damaged ROS 1 bag (file order: it has no time index)."""
        return self._stamps(topics, start_ns, end_ns)

    def messages(
        self,
        topics: Sequence[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[LogMessage]:
        """The messages :meth:`stamps` names, deserialized, in the same order."""
        return self._messages(topics, start_ns, end_ns)

    @abstractmethod
    def _stamps(
        self, topics: Sequence[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[tuple[str, int]]: ...

    @abstractmethod
    def _messages(
        self, topics: Sequence[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[LogMessage]: ...

    def _until_damage(self, records: Iterator[_T], what: str) -> Iterator[_T]:
        """``records`` up to the first read error, which raises :class:`CorruptLogError`
        naming ``what`` (the file as the user knows it) or, with ``skip_corrupt``, ends
        them and is recorded in ``damage``."""
        try:
            yield from records
        except READ_ERRORS as err:
            if not self.skip_corrupt:
                raise CorruptLogError(
                    f"{self.name}: {what} is damaged ({describe(err)}); rerun with "
                    "--skip-corrupt to read what precedes the damage"
                ) from err
            self.damage = describe(err)

    def _undecodable(self, err: BaseException, message: str) -> None:
        """A message that cannot be deserialized: ``message`` is raised as
        :class:`CorruptLogError` or, with ``skip_corrupt``, recorded in ``damage`` (and the
        caller skips the message)."""
        if not self.skip_corrupt:
            raise CorruptLogError(message) from err
        self.damage = describe(err)
