"""A linear reader for damaged ROS 1 bags: every complete chunk before the damage.

rosbags needs a bag's index, which a truncated recording lacks; this reader walks the records
from the start instead (bag format 2.0: ``header_len, header, data_len, data``; chunks hold
connection and message records, uncompressed, lz4 or bz2) and stops at the first damage.
Used only with ``--skip-corrupt``.
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import BinaryIO

import lz4.frame
from rosbags.typesys import Stores, get_typestore

from semfuse_cli.logs._damage import READ_ERRORS, describe
from semfuse_cli.logs._log import Log
from semfuse_cli.logs._typestores import register_definition
from semfuse_cli.logs.records import LogMessage, TopicSummary, normalize_msgtype

_OP_MSG_DATA, _OP_CHUNK, _OP_CONNECTION = 0x02, 0x05, 0x07
_MAGIC = b"#ROSBAG V2.0\n"


def _fields(header: bytes) -> dict[str, bytes]:
    out, pos = {}, 0
    while pos + 4 <= len(header):
        (size,) = struct.unpack_from("<I", header, pos)
        name, _, value = header[pos + 4 : pos + 4 + size].partition(b"=")
        out[name.decode()] = value
        pos += 4 + size
    return out


def _records(data: bytes) -> Iterator[tuple[dict[str, bytes], bytes]]:
    """Records of an in-memory buffer (a decompressed chunk)."""
    pos = 0
    while pos < len(data):
        (hlen,) = struct.unpack_from("<I", data, pos)
        header = data[pos + 4 : pos + 4 + hlen]
        (dlen,) = struct.unpack_from("<I", data, pos + 4 + hlen)
        body = data[pos + 8 + hlen : pos + 8 + hlen + dlen]
        if len(header) != hlen or len(body) != dlen:
            raise EOFError("record cut short")
        pos += 8 + hlen + dlen
        yield _fields(header), body


def _file_records(f: BinaryIO) -> Iterator[tuple[dict[str, bytes], bytes]]:
    """Records of a bag file, read one at a time (a chunk is the largest unit in memory)."""
    while True:
        head = f.read(4)
        if not head:
            return
        (hlen,) = struct.unpack("<I", head)
        header = f.read(hlen)
        size = f.read(4)
        if len(header) != hlen or len(size) != 4:
            raise EOFError("the file ends inside a record header")
        (dlen,) = struct.unpack("<I", size)
        body = f.read(dlen)
        if len(body) != dlen:
            raise EOFError("the file ends inside a record")
        yield _fields(header), body


class Bag1LinearLog(Log):
    """Reads what precedes the damage in one or several ROS 1 bags, in file order."""

    skip_corrupt = True  # what it is for: a message that cannot be read is skipped

    def __init__(self, paths: Sequence[Path]) -> None:
        self.paths = tuple(paths)
        self._store = get_typestore(Stores.EMPTY)
        self._conns: dict[tuple[int, int], tuple[str, str]] = {}
        self._summary: tuple[dict[str, TopicSummary], int | None, int | None] | None = None

    def close(self) -> None:
        """Forget the topic summary (the files are open only while they are read)."""
        self._summary = None

    def _raw(self) -> Iterator[tuple[str, str, int, bytes]]:
        """(topic, msgtype, stamp, data) of every readable message, in file order."""
        for n, path in enumerate(self.paths):
            with path.open("rb") as f:
                if f.read(len(_MAGIC)) != _MAGIC:
                    self.damage = f"{path}: no ROS bag header"
                    continue
                try:
                    for fields, body in _file_records(f):
                        op = fields.get("op", b"\0")[0]
                        if op == _OP_CONNECTION:
                            self._connection(n, fields, body)
                        elif op == _OP_CHUNK:
                            yield from self._chunk(n, fields, body)
                except READ_ERRORS as err:
                    self.damage = f"{path}: {describe(err)}"

    def _connection(self, n: int, fields: dict[str, bytes], body: bytes) -> None:
        (conn,) = struct.unpack("<I", fields["conn"])
        info = _fields(body)
        msgtype = normalize_msgtype(info["type"].decode())
        if msgtype not in self._store.fielddefs:
            register_definition(self._store, msgtype, info["message_definition"].decode())
        self._conns[(n, conn)] = (fields["topic"].decode(), msgtype)

    def _chunk(
        self, n: int, fields: dict[str, bytes], body: bytes
    ) -> Iterator[tuple[str, str, int, bytes]]:
        compression = fields.get("compression", b"none").decode()
        if compression == "lz4":
            raw = lz4.frame.decompress(body)
        elif compression == "bz2":
            raw = bz2.decompress(body)
        else:
            raw = body
        for inner, data in _records(raw):
            op = inner.get("op", b"\0")[0]
            if op == _OP_CONNECTION:
                self._connection(n, inner, data)
            elif op == _OP_MSG_DATA:
                (conn,) = struct.unpack("<I", inner["conn"])
                sec, nsec = struct.unpack("<II", inner["time"])
                topic, msgtype = self._conns[(n, conn)]
                yield topic, msgtype, sec * 1_000_000_000 + nsec, data

    def _summarize(self) -> tuple[dict[str, TopicSummary], int | None, int | None]:
        if self._summary is None:
            counts: dict[str, tuple[str, int]] = {}
            first = last = None
            for topic, msgtype, stamp, _ in self._raw():
                counts[topic] = (msgtype, counts.get(topic, (msgtype, 0))[1] + 1)
                first = stamp if first is None else min(first, stamp)
                last = stamp if last is None else max(last, stamp)
            topics = {t: TopicSummary(t, m, c) for t, (m, c) in sorted(counts.items())}
            self._summary = (topics, first, last)
        return self._summary

    @property
    def topics(self) -> dict[str, TopicSummary]:
        return dict(self._summarize()[0])

    @property
    def start_ns(self) -> int | None:
        return self._summarize()[1]

    @property
    def end_ns(self) -> int | None:
        return self._summarize()[2]

    def _select(
        self, topics: Sequence[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[tuple[str, str, int, bytes]]:
        for rec in self._raw():
            if topics is not None and rec[0] not in topics:
                continue
            if (start_ns is not None and rec[2] < start_ns) or (
                end_ns is not None and rec[2] > end_ns
            ):
                continue
            yield rec

    def _stamps(
        self, topics: Sequence[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[tuple[str, int]]:
        for topic, _, stamp, _ in self._select(topics, start_ns, end_ns):
            yield topic, stamp

    def _messages(
        self, topics: Sequence[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[LogMessage]:
        for topic, msgtype, stamp, raw in self._select(topics, start_ns, end_ns):
            try:
                data = self._store.deserialize_ros1(raw, msgtype)
            except READ_ERRORS as err:
                self._undecodable(err, f"{topic}: a message at {stamp} ns cannot be read ({err})")
                continue
            yield LogMessage(topic, msgtype, stamp, data, 1)
