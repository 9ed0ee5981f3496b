"""MCAP files of any profile read with the ``mcap`` library.

Used for profiles other than ``ros2`` (ROS 1 in MCAP), with ``--skip-corrupt``, and by
``semfuse process`` for every MCAP file. A file with a summary is read through its chunk
indexes by :mod:`._mcap_chunks` (no copies of the payloads it does not return), up to the
first damaged chunk with ``--skip-corrupt``; a file without a readable summary (a truncated
recording) is read linearly by the library's ``NonSeekingReader``, up to the damage.
Messages are deserialized with rosbags from the schemas the file carries (``ros1msg`` or
``ros2msg``), so every back-end yields the same message objects.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, Any, Self

from mcap.reader import NonSeekingReader, make_reader
from rosbags.typesys import Stores, get_typestore

from semfuse_cli.logs._damage import READ_ERRORS, describe
from semfuse_cli.logs._log import Log
from semfuse_cli.logs._mcap_chunks import indexed_messages, message_index_times
from semfuse_cli.logs._typestores import register_definition
from semfuse_cli.logs.errors import CorruptLogError, UnsupportedLogError
from semfuse_cli.logs.records import LogMessage, RosVersion, TopicSummary, normalize_msgtype

_SCHEMA_VERSIONS: dict[str, RosVersion] = {"ros1msg": 1, "ros2msg": 2}
_MESSAGE_ENCODINGS: dict[str, RosVersion] = {"ros1": 1, "cdr": 2}


class McapLog(Log):
    """A log read with the ``mcap`` library. Use as a context manager."""

    def __init__(
        self,
        path: Path,
        *,
        skip_corrupt: bool = False,
        check_crcs: bool = True,
        partial_chunks: bool = False,
    ) -> None:
        self.path = path
        self.paths = (path,)
        self.skip_corrupt = skip_corrupt
        self.check_crcs = check_crcs
        self.partial_chunks = partial_chunks
        self._stream: IO[bytes] | None = None
        self._reader: Any = None
        self._store = get_typestore(Stores.EMPTY)
        self._registered: set[int] = set()
        self._topics: dict[str, TopicSummary] | None = None
        self._range: tuple[int | None, int | None] = (None, None)
        self._linear = False  # no usable summary: read records in file order

    def __enter__(self) -> Self:
        self._stream = self.path.open("rb")
        summary = None
        try:
            self._reader = make_reader(self._stream, validate_crcs=self.check_crcs)
            self.profile = self._reader.get_header().profile
            summary = self._reader.get_summary()
        except READ_ERRORS as err:
            if not self.skip_corrupt:
                self.close()
                raise CorruptLogError(
                    f"{self.path}: the MCAP file is truncated or damaged ({describe(err)}); "
                    "rerun with --skip-corrupt to read what precedes the damage"
                ) from err
            self.damage = describe(err)
        if summary is not None and summary.statistics is not None:
            counts = summary.statistics.channel_message_counts
            self._topics = {
                ch.topic: TopicSummary(
                    ch.topic,
                    normalize_msgtype(summary.schemas[ch.schema_id].name),
                    int(counts.get(ch.id, 0)),
                )
                for ch in summary.channels.values()
                if ch.schema_id in summary.schemas
            }
            stats = summary.statistics
            if stats.message_count:
                self._range = (int(stats.message_start_time), int(stats.message_end_time))
        elif not self.skip_corrupt:
            self.close()
            raise CorruptLogError(
                f"{self.path}: the MCAP file has no summary (truncated or still being "
                "recorded); rerun with --skip-corrupt to read what precedes the damage"
            )
        else:
            self._linear = True
        return self

    def close(self) -> None:
        if self._stream is not None:
            self._stream.close()
            self._stream = None

    def _scan(self) -> None:
        """Without a summary, count topics by reading the file once (up to any damage)."""
        topics: dict[str, list[Any]] = {}
        start = end = None
        for schema, channel, message in self._iter(None, None, None):
            entry = topics.setdefault(channel.topic, [schema, 0])
            entry[1] += 1
            start = message.log_time if start is None else min(start, message.log_time)
            end = message.log_time if end is None else max(end, message.log_time)
        self._topics = {
            t: TopicSummary(t, normalize_msgtype(s.name) if s else "", n)
            for t, (s, n) in topics.items()
        }
        self._range = (start, end)

    @property
    def topics(self) -> dict[str, TopicSummary]:
        if self._topics is None:
            self._scan()
        assert self._topics is not None
        return dict(sorted(self._topics.items()))

    @property
    def start_ns(self) -> int | None:
        if self._topics is None:
            self._scan()
        return self._range[0]

    @property
    def end_ns(self) -> int | None:
        if self._topics is None:
            self._scan()
        return self._range[1]

    def _iter(
        self, topics: Sequence[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[tuple[Any, Any, Any]]:
        if self._stream is None:
            raise RuntimeError("use the log inside a `with open_log(...)` block")
        wanted = list(topics) if topics is not None else None
        if self._linear:
            # Linear reading streams in file order; sorting would load the whole file.
            self._stream.seek(0)
            linear = NonSeekingReader(self._stream, validate_crcs=self.check_crcs)
            gen = linear.iter_messages(
                wanted, log_time_order=False, starting_at=start_ns, ending_at=end_ns
            )
        elif not (summary := self._reader.get_summary()).chunk_indexes:
            # Unchunked: the library reads the records in file order and sorts them.
            gen = self._reader.iter_messages(
                wanted, log_time_order=True, starting_at=start_ns, ending_at=end_ns
            )
        else:
            # The library's summary, our chunk walk (no copies of unwanted payloads).
            gen = indexed_messages(
                self._stream,
                summary,
                wanted,
                start_ns,
                end_ns,
                check_crcs=self.check_crcs,
                partial=self.partial_chunks,
            )
        yield from self._until_damage(gen, "the MCAP file")

    def index_times(
        self, topic: str, start_ns: int | None = None, end_ns: int | None = None
    ) -> list[int] | None:
        """Sorted log times of ``topic``'s messages in ``[start_ns, end_ns]``, read from the
        message index records after each chunk (nothing decompressed); None when the file
        has no chunk indexes or a chunk has no message indexes."""
        if self._stream is None:
            raise RuntimeError("use the log inside a `with open_log(...)` block")
        summary = None if self._linear else self._reader.get_summary()
        if summary is None or not summary.chunk_indexes:
            return None
        try:
            return message_index_times(self._stream, summary, topic, start_ns, end_ns)
        except READ_ERRORS as err:
            raise CorruptLogError(
                f"{self.path}: the MCAP file's message indexes are damaged ({describe(err)})"
            ) from err

    def _stamps(
        self, topics: Sequence[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[tuple[str, int]]:
        for _, channel, message in self._iter(topics, start_ns, end_ns):
            yield channel.topic, int(message.log_time)

    def _messages(
        self, topics: Sequence[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[LogMessage]:
        for schema, channel, message in self._iter(topics, start_ns, end_ns):
            if schema is None:
                raise UnsupportedLogError(
                    f"{self.path}: topic {channel.topic} has no schema; semfuse reads ROS 1 "
                    "and ROS 2 messages only"
                )
            version = self._version(schema, channel)
            msgtype = self._register(schema)
            try:
                if version == 1:
                    data = self._store.deserialize_ros1(message.data, msgtype)
                else:
                    data = self._store.deserialize_cdr(message.data, msgtype)
            except READ_ERRORS as err:
                self._undecodable(
                    err,
                    f"{self.path}: message on {channel.topic} at {message.log_time} ns "
                    f"cannot be deserialized ({describe(err)}); rerun with --skip-corrupt",
                )
                continue
            yield LogMessage(channel.topic, msgtype, int(message.log_time), data, version)

    def _version(self, schema: Any, channel: Any) -> RosVersion:
        version = _SCHEMA_VERSIONS.get(schema.encoding)
        if version is None or _MESSAGE_ENCODINGS.get(channel.message_encoding) != version:
            raise UnsupportedLogError(
                f"{self.path}: topic {channel.topic} uses schema encoding "
                f"{schema.encoding!r} with message encoding {channel.message_encoding!r}; "
                "semfuse reads ros1msg/ros1 and ros2msg/cdr"
            )
        return version

    def _register(self, schema: Any) -> str:
        msgtype = normalize_msgtype(schema.name)
        if schema.id not in self._registered:
            register_definition(self._store, msgtype, schema.data.decode())
            self._registered.add(schema.id)
        return msgtype
