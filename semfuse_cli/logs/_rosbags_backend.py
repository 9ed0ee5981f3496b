"""ROS 1 bags (one or several split files), ROS 2 bag folders and ros2-profile MCAP files,
read through rosbags' ``AnyReader``."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, Self

from rosbags.highlevel import AnyReader

from semfuse_cli.logs._damage import READ_ERRORS, describe
from semfuse_cli.logs._log import Log
from semfuse_cli.logs._typestores import ros2_store
from semfuse_cli.logs.errors import CorruptLogError, UnsupportedLogError
from semfuse_cli.logs.records import LogMessage, RosVersion, TopicSummary


class RosbagsLog(Log):
    """A log read with rosbags. Use as a context manager."""

    def __init__(self, paths: Sequence[Path], *, skip_corrupt: bool = False) -> None:
        self.paths = tuple(paths)
        self.skip_corrupt = skip_corrupt
        self._reader: Any = None

    def __enter__(self) -> Self:
        try:
            reader = AnyReader(list(self.paths), default_typestore=ros2_store())
            reader.open()
        except READ_ERRORS as err:
            cls = UnsupportedLogError if _looks_unsupported(err) else CorruptLogError
            hint = (
                ""
                if cls is UnsupportedLogError
                else (
                    "; the log looks truncated or damaged"
                    + (
                        ""
                        if self.skip_corrupt
                        else ", rerun with --skip-corrupt to read what precedes the damage"
                    )
                )
            )
            raise cls(f"{self.name}: cannot open the log: {describe(err)}{hint}") from err
        self._reader = reader
        return self

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    @property
    def ros_version(self) -> RosVersion:
        return 2 if self._open().is2 else 1

    def _open(self) -> Any:
        if self._reader is None:
            raise RuntimeError("use the log inside a `with open_log(...)` block")
        return self._reader

    @property
    def topics(self) -> dict[str, TopicSummary]:
        reader = self._open()
        out: dict[str, TopicSummary] = {}
        for conn in reader.connections:
            prev = out.get(conn.topic)
            count = conn.msgcount + (prev.count if prev else 0)
            out[conn.topic] = TopicSummary(conn.topic, conn.msgtype, count)
        return dict(sorted(out.items()))

    @property
    def start_ns(self) -> int | None:
        reader = self._open()
        return int(reader.start_time) if reader.message_count else None

    @property
    def end_ns(self) -> int | None:
        reader = self._open()
        # rosbags reports one past the last stamp.
        return int(reader.end_time) - 1 if reader.message_count else None

    def _raw(
        self, topics: Sequence[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[tuple[Any, int, bytes]]:
        reader = self._open()
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        if topics is not None and not conns:
            return
        stop = None if end_ns is None else end_ns + 1
        gen = reader.messages(connections=conns, start=start_ns, stop=stop)
        yield from self._until_damage(gen, "the log")

    def _stamps(
        self, topics: Sequence[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[tuple[str, int]]:
        for conn, stamp, _ in self._raw(topics, start_ns, end_ns):
            yield conn.topic, int(stamp)

    def _messages(
        self, topics: Sequence[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[LogMessage]:
        reader = self._open()
        version = self.ros_version
        for conn, stamp, raw in self._raw(topics, start_ns, end_ns):
            try:
                data = reader.deserialize(raw, conn.msgtype)
            except READ_ERRORS as err:
                self._undecodable(
                    err,
                    f"{self.name}: message on {conn.topic} at {stamp} ns cannot be "
                    f"deserialized ({describe(err)}); rerun with --skip-corrupt to skip it",
                )
                continue
            yield LogMessage(conn.topic, conn.msgtype, int(stamp), data, version)


def _looks_unsupported(err: BaseException) -> bool:
    text = str(err).lower()
    return any(k in text for k in ("not a rosbag", "metadata", "unknown", "not supported"))
