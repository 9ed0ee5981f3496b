"""Damage to log files: byte edits, where the records of MCAP files and ROS 1 bags lie, and
rewrites of an MCAP file with some messages changed.

Byte edits work on a copy the case owns; offsets come from the file's own layout (chunk
offsets from the MCAP summary, the index position from the bag header), so the damage lands
where it is meant to whatever size the base flight has.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

MCAP_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_BYTES = 1 + 8 + 8 + 8 + 4  # opcode, length, summary start, summary offset start, crc
BAG_MAGIC = b"#ROSBAG V2.0\n"

#: Edits one message: ``(topic, msgtype, message, index on its topic)`` -> the message to
#: write (the same or a changed one), or None to drop it.
MessageEdit = Callable[[str, str, Any, int], Any | None]


def truncate(path: Path, keep: int) -> None:
    """Cut ``path`` to its first ``keep`` bytes (a negative ``keep`` counts from the end)."""
    size = path.stat().st_size
    with path.open("r+b") as f:
        f.truncate(keep if keep >= 0 else max(0, size + keep))


def truncate_fraction(path: Path, fraction: float) -> None:
    """Keep the first ``fraction`` of ``path``."""
    truncate(path, int(path.stat().st_size * fraction))


def zero(path: Path, offset: int, length: int) -> None:
    """Overwrite ``length`` bytes at ``offset`` (clipped to the file) with zeros."""
    size = path.stat().st_size
    offset = max(0, min(offset, size))
    length = max(0, min(length, size - offset))
    with path.open("r+b") as f:
        f.seek(offset)
        f.write(b"\x00" * length)


def flip_bits(path: Path, start: int, end: int, count: int, seed: int = 0) -> None:
    """Flip one bit in each of ``count`` bytes drawn from ``[start, end)``."""
    data = bytearray(path.read_bytes())
    end = min(end, len(data))
    if end <= start:
        return
    rng = np.random.default_rng(seed)
    for offset in rng.integers(start, end, size=count):
        data[int(offset)] ^= 1 << int(rng.integers(0, 8))
    path.write_bytes(bytes(data))


class Chunk(NamedTuple):
    """A chunk record: its first byte, its length, and where its compressed records begin."""

    start: int
    length: int
    records: int

    @property
    def end(self) -> int:
        return self.start + self.length


@dataclass(frozen=True)
class McapLayout:
    """Byte ranges of an indexed MCAP file.

    Attributes:
        size: file size.
        chunks: the chunk records in file order.
        summary_start: first byte of the summary section (0: none).
        footer_start: first byte of the footer record.
    """

    size: int
    chunks: tuple[Chunk, ...]
    summary_start: int
    footer_start: int


def mcap_layout(path: Path) -> McapLayout:
    """The chunk, summary and footer offsets of an MCAP file the writers made."""
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    if summary is None:
        raise ValueError(f"{path} has no summary")
    size = path.stat().st_size
    footer_start = size - len(MCAP_MAGIC) - _FOOTER_BYTES
    raw = path.read_bytes()
    summary_start = struct.unpack_from("<Q", raw, footer_start + 9)[0]
    chunks = []
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        start = index.chunk_start_offset
        compression_len = struct.unpack_from("<I", raw, start + 9 + 28)[0]
        records_start = start + 9 + 28 + 4 + compression_len + 8
        chunks.append(Chunk(start, index.chunk_length, records_start))
    return McapLayout(size, tuple(chunks), int(summary_start), footer_start)


def bag_index_position(path: Path) -> int:
    """Where a ROS 1 bag's index (connections and chunk infos) starts (its header's
    ``index_pos``)."""
    with path.open("rb") as f:
        if f.read(len(BAG_MAGIC)) != BAG_MAGIC:
            raise ValueError(f"{path} is not a ROS 1 bag")
        header_len = struct.unpack("<I", f.read(4))[0]
        header = f.read(header_len)
    pos = 0
    while pos < len(header):
        field_len = struct.unpack_from("<I", header, pos)[0]
        name, _, value = header[pos + 4 : pos + 4 + field_len].partition(b"=")
        if name == b"index_pos":
            return int(struct.unpack("<Q", value)[0])
        pos += 4 + field_len
    raise ValueError(f"{path}: the bag header has no index_pos")


def rewrite_mcap(
    src: Path,
    dst: Path,
    edit: MessageEdit | None = None,
    *,
    topics: frozenset[str] | None = None,
    repeat: int = 1,
) -> None:
    """Copy the messages of ``src`` into a new MCAP ``dst``, through ``edit``.

    Only messages on ``topics`` are decoded and passed to ``edit`` (None: every topic);
    the others are copied as bytes. ``repeat`` > 1 appends that many copies of the whole
    flight one after another in time, header stamps shifted with them (latched topics only
    once): a longer log of the same valid content, for cases that need a run to last.
    """
    with src.open("rb") as f, dst.open("wb") as out:
        writer = McapWriter(out, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="semfuse fault campaign")
        copier = _Copier(writer, edit, topics)
        span = _span_ns(f)
        for copy in range(repeat):
            f.seek(0)
            for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                qos = channel.metadata.get("offered_qos_profiles", "")
                if schema is None or (copy and "durability: 1" in qos):
                    continue
                copier.add(schema, channel, message, copy * span)
        writer.finish()  # type: ignore[no-untyped-call]


def _span_ns(f: Any) -> int:
    summary = make_reader(f).get_summary()
    if summary is None or summary.statistics is None:
        return 0
    stats = summary.statistics
    return int(stats.message_end_time - stats.message_start_time) + 10_000_000


class _Copier:
    """Registers schemas and channels on first use and writes (edited) messages."""

    def __init__(
        self, writer: McapWriter, edit: MessageEdit | None, topics: frozenset[str] | None
    ) -> None:
        from semfuse_cli.logs._typestores import ros2_store

        self.store = ros2_store()
        self.writer = writer
        self.edit = edit
        self.topics = topics
        self.schemas: dict[int, int] = {}
        self.channels: dict[int, int] = {}
        self.seen: dict[str, int] = {}

    def add(self, schema: Any, channel: Any, message: Any, shift_ns: int) -> None:
        writer = self.writer
        if schema.id not in self.schemas:
            self.schemas[schema.id] = writer.register_schema(
                schema.name, schema.encoding, schema.data
            )
        if channel.id not in self.channels:
            self.channels[channel.id] = writer.register_channel(
                channel.topic, channel.message_encoding, self.schemas[schema.id], channel.metadata
            )
        data: bytes | None = bytes(message.data)
        edited = self.edit is not None and (self.topics is None or channel.topic in self.topics)
        if edited or shift_ns:
            data = self._edit(channel.topic, schema.name, bytes(message.data), shift_ns, edited)
        if data is None:
            return
        writer.add_message(
            self.channels[channel.id],
            message.log_time + shift_ns,
            data,
            message.publish_time + shift_ns,
            message.sequence,
        )

    def _edit(
        self, topic: str, msgtype: str, data: bytes, shift_ns: int, edited: bool
    ) -> bytes | None:
        msg = self.store.deserialize_cdr(data, msgtype)
        header = getattr(msg, "header", None)
        if shift_ns and header is not None:
            stamp = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec + shift_ns
            header.stamp.sec, header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        if edited and self.edit is not None:
            index = self.seen.get(topic, 0)
            self.seen[topic] = index + 1
            msg = self.edit(topic, msgtype, msg, index)
            if msg is None:
                return None
        return bytes(self.store.serialize_cdr(msg, msgtype))
