"""Time-ordered messages of an indexed MCAP file, read chunk by chunk without copies.

The ``mcap`` library's seeking reader turns every record of a chunk into Python objects and
copies every message's payload, wanted or not, holding the GIL; pass 1 of ``semfuse
process`` reads five small topics of a log whose chunks are mostly LiDAR and camera
payloads. This reader takes the library's summary (chunk indexes, channels, schemas) and
walks each decompressed chunk with :mod:`struct`: only messages of wanted channels inside
the time window become records, and their payloads are ``memoryview`` slices of the
decompressed chunk, which rosbags deserializes without a copy (the numpy arrays of a decoded
message then view the chunk, which lives as long as they do). Payloads under
:data:`COPY_BELOW` bytes are copied, so that a small message kept for a whole run (a pose, a
camera model) does not hold on to a whole chunk. ``scripts/measure_readers.py`` compares it
with the libraries' readers (``docs/logs.md``).

With ``partial``, a chunk is decompressed only as far as its last wanted message in the
window, found in the message index records after the chunk (a chunk with none is not read
at all): pass 1 reads the small topics of chunks that mostly end in a LiDAR or camera
payload, about a third of their bytes on the benchmark flight. A chunk's CRC covers all of
its records, so it is checked only where a chunk is read to its end; pass 2, which reads
the sensor data, checks the rest.

The order is the library's: by log time, then chunk offset, then position in the chunk;
chunks whose time ranges overlap are merged through one heap. Chunk CRCs are checked when
asked, like the library's ``validate_crcs``, with ISA-L's CRC-32 (``isal``), several times
faster than zlib's on gigabytes of decompressed chunks.
"""

from __future__ import annotations

import heapq
import io
import struct
from collections.abc import Collection, Iterator
from typing import IO, Any, cast

import lz4.frame
import zstandard

try:  # ISA-L's CRC-32: the same checksum as zlib's, faster
    from isal.isal_zlib import crc32
except ImportError:  # pragma: no cover - a platform without an isal wheel
    from zlib import crc32
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError, UnsupportedCompressionError
from mcap.records import Channel, Message, Schema

#: Payloads shorter than this are copied out of their chunk (bytes).
COPY_BELOW = 65536

_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_MESSAGE_INDEX = 0x03, 0x04, 0x05, 0x06, 0x07
_RECORD = struct.Struct("<BQ")  # opcode, content length
_CHUNK = struct.Struct("<QQQI")  # message start / end time, uncompressed size, its CRC
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_INDEX = struct.Struct("<HI")  # a message index record: channel id, entries' byte length

Item = tuple[Schema | None, Channel, Message]


class ChunkCrcError(McapError):
    """A chunk's records do not match the CRC stored with them."""


def indexed_messages(
    stream: IO[bytes],
    summary: Any,
    topics: Collection[str] | None,
    start_ns: int | None,
    end_ns: int | None,
    *,
    check_crcs: bool,
    partial: bool = False,
) -> Iterator[Item]:
    """``(schema, channel, message)`` of ``topics`` (None: all) with
    ``start_ns <= log_time <= end_ns`` (None: open), in log-time order.

    ``summary`` is the ``mcap`` library's ``Summary`` of the file behind ``stream`` (it must
    have chunk indexes). ``partial``: decompress each chunk only up to its last wanted
    message (module docstring; chunks without message indexes are read whole). Raises
    ``McapError`` (a chunk that does not decompress names its offset) or ``struct.error``
    for a damaged chunk.
    """
    lo, hi = _bounds(start_ns, end_ns)
    reader = _ChunkReader(stream, summary, topics, (lo, hi), check_crcs=check_crcs)
    chunks = [
        ci
        for ci in summary.chunk_indexes
        if ci.message_end_time >= lo
        and ci.message_start_time <= hi
        and reader.may_hold(ci.message_index_offsets)
    ]
    chunks.sort(key=lambda ci: (ci.message_start_time, ci.chunk_start_offset))
    pending: list[tuple[int, int, int, Item]] = []
    nxt = 0
    while nxt < len(chunks) or pending:
        # A chunk that starts no later than the earliest pending message may hold messages
        # that come before it: read it first.
        while nxt < len(chunks) and (
            not pending or chunks[nxt].message_start_time <= pending[0][0]
        ):
            ci = chunks[nxt]
            nxt += 1
            prefix = reader.prefix(ci) if partial else None
            if prefix == 0:
                continue  # no wanted message inside the window
            for index, item in reader.read(ci.chunk_start_offset, ci.chunk_length, prefix):
                heapq.heappush(pending, (item[2].log_time, ci.chunk_start_offset, index, item))
        if pending:
            yield heapq.heappop(pending)[3]


def _bounds(start_ns: int | None, end_ns: int | None) -> tuple[int, int]:
    """The inclusive log-time bounds of a window (None: open on that side)."""
    return (-1 if start_ns is None else start_ns, (1 << 64) if end_ns is None else end_ns)


def _index_entries(
    stream: IO[bytes], ci: Any
) -> Iterator[tuple[int, tuple[int, ...], tuple[int, ...]]]:
    """``(channel id, log times, offsets in the chunk)`` of each message index record after
    chunk ``ci`` (read in one piece: the records follow the chunk back to back)."""
    offsets: dict[int, int] = ci.message_index_offsets
    span = int(ci.message_index_length)
    if not offsets or span <= 0:
        return
    first = min(offsets.values())
    stream.seek(first)
    block = stream.read(span)
    if len(block) != span:
        raise EndOfFile(f"the message indexes at offset {first} end early")
    pos = 0
    while pos < span:
        opcode, length = _RECORD.unpack_from(block, pos)
        body = pos + _RECORD.size
        pos = body + length
        if pos > span:
            raise McapError(f"a message index at offset {first} runs past its records")
        if opcode != _OP_MESSAGE_INDEX:
            continue
        cid, n = _INDEX.unpack_from(block, body)
        if _INDEX.size + n > length or n % 16:
            raise McapError(f"a message index at offset {first} is malformed")
        entries = struct.unpack_from(f"<{n // 8}Q", block, body + _INDEX.size)
        yield cid, entries[0::2], entries[1::2]


def message_index_times(
    stream: IO[bytes], summary: Any, topic: str, start_ns: int | None, end_ns: int | None
) -> list[int] | None:
    """Sorted log times of ``topic``'s messages in ``[start_ns, end_ns]`` from the message
    index records after the chunks; None when a chunk has no message indexes (the topic's
    messages cannot be told without reading it)."""
    lo, hi = _bounds(start_ns, end_ns)
    ids = {cid for cid, ch in summary.channels.items() if ch.topic == topic}
    times: list[int] = []
    for ci in summary.chunk_indexes:
        if not ci.message_index_offsets:
            return None
        if ci.message_end_time < lo or ci.message_start_time > hi:
            continue
        if ids.isdisjoint(ci.message_index_offsets):
            continue
        for cid, stamps, _ in _index_entries(stream, ci):
            if cid in ids:
                times.extend(t for t in stamps if lo <= t <= hi)
    return sorted(times)


class _ChunkReader:
    """Reads one chunk's wanted messages; tracks channels and schemas met in chunks."""

    def __init__(
        self,
        stream: IO[bytes],
        summary: Any,
        topics: Collection[str] | None,
        window: tuple[int, int],
        *,
        check_crcs: bool,
    ) -> None:
        """``window``: the inclusive log times of the messages to keep."""
        self.stream = stream
        self.channels: dict[int, Channel] = dict(summary.channels)
        self.schemas: dict[int, Schema] = dict(summary.schemas)
        self.topics = None if topics is None else frozenset(topics)
        self.wanted: set[int] | None = (
            None
            if self.topics is None
            else {cid for cid, ch in self.channels.items() if ch.topic in self.topics}
        )
        self.start, self.end = window
        self.check_crcs = check_crcs
        self._zstd = zstandard.ZstdDecompressor()
        self._raw = bytearray()

    def may_hold(self, channel_ids: Collection[int]) -> bool:
        """Whether a chunk with messages on ``channel_ids`` (empty: unknown) matters."""
        if self.wanted is None or not channel_ids:
            return True
        return not self.wanted.isdisjoint(channel_ids)

    def prefix(self, ci: Any) -> int | None:
        """How many decompressed bytes of chunk ``ci`` hold all its wanted messages inside
        the window: 0 for none, None for all of them (the chunk ends with one, or its
        message indexes are missing or name a channel the summary lacks)."""
        offsets: dict[int, int] = ci.message_index_offsets
        if self.wanted is None or not offsets or ci.message_index_length <= 0:
            return None
        if any(cid not in self.channels for cid in offsets):
            return None  # a channel defined inside the chunk: it may be wanted
        last = -1  # where the last wanted message inside the window starts
        starts: list[int] = []  # where every indexed message starts
        for cid, times, places in _index_entries(self.stream, ci):
            starts.extend(places)
            if cid in self.wanted:
                for t, at in zip(times, places, strict=True):
                    if self.start <= t <= self.end and at > last:
                        last = at
        if last < 0:
            return 0
        # The wanted message ends where the next indexed message starts (or the chunk does;
        # an unindexed channel or schema record in between only makes the prefix longer).
        size = int(ci.uncompressed_size)
        end = min((at for at in starts if at > last), default=size)
        return None if end >= size else end

    def read(self, offset: int, length: int, prefix: int | None = None) -> list[tuple[int, Item]]:
        """``(position in the chunk, item)`` of the wanted messages of the chunk record at
        ``offset`` (``length`` bytes with its opcode and length fields); with ``prefix``,
        of its first ``prefix`` decompressed bytes only (and no CRC check)."""
        # The compressed chunk goes into one reused buffer (a fresh 1 MB object per chunk
        # costs page faults); an uncompressed chunk's payloads are views, so it gets its own.
        if len(self._raw) < length:
            self._raw = bytearray(length)
        raw = memoryview(self._raw)[:length]
        self.stream.seek(offset)
        got = self.stream.readinto(raw)  # type: ignore[attr-defined]
        if got != length:
            raise EndOfFile(f"the chunk at offset {offset} ends early ({got} of {length} B)")
        opcode, _ = _RECORD.unpack_from(raw, 0)
        if opcode != _OP_CHUNK:
            raise McapError(f"the chunk index points at offset {offset}, which holds no chunk")
        _, _, size, crc = _CHUNK.unpack_from(raw, _RECORD.size)
        pos = _RECORD.size + _CHUNK.size
        (n,) = _U32.unpack_from(raw, pos)
        compression = bytes(raw[pos + 4 : pos + 4 + n]).decode()
        pos += 4 + n
        (n,) = _U64.unpack_from(raw, pos)
        pos += 8
        if pos + n > length:
            raise McapError(f"the chunk at offset {offset} is shorter than its records")
        if prefix is not None:
            head = self._inflate(compression, raw[pos : pos + n], prefix, offset, head=True)
            return self._messages(head, offset)
        data = self._inflate(compression, raw[pos : pos + n], size, offset)
        if self.check_crcs and crc != 0:
            actual = crc32(data)
            if actual != crc:
                raise ChunkCrcError(
                    f"crc validation failed in the chunk at offset {offset}, expected: "
                    f"{crc}, calculated: {actual}"
                )
        return self._messages(data, offset)

    def _inflate(
        self, compression: str, records: memoryview, size: int, offset: int, *, head: bool = False
    ) -> Any:
        """:meth:`_decompress`, its decompressor's errors as an ``McapError`` that names
        the chunk (zstd and lz4 name no position)."""
        try:
            return self._decompress(compression, records, size, offset, head=head)
        except (zstandard.ZstdError, RuntimeError) as err:
            text = " ".join(str(err).split()) or type(err).__name__
            raise McapError(
                f"the {compression} chunk at offset {offset} does not decompress ({text})"
            ) from err

    def _decompress(
        self, compression: str, records: memoryview, size: int, offset: int, *, head: bool = False
    ) -> Any:
        """The chunk's ``size`` decompressed bytes; with ``head``, the first ``size`` bytes
        of a longer chunk, through the decompressor's stream (nothing beyond is decoded)."""
        if compression == "zstd":
            if head:
                reader = self._zstd.stream_reader(records)
                parts = [reader.read(size)]
                got = len(parts[0])
                while got < size and (more := reader.read(size - got)):
                    parts.append(more)
                    got += len(more)
                data = parts[0] if len(parts) == 1 else b"".join(parts)
            else:
                data = self._zstd.decompress(records, max_output_size=size)
        elif compression == "lz4":
            if head:
                lz4_reader = lz4.frame.LZ4FrameDecompressor()
                data = lz4_reader.decompress(records, max_length=size)
                while len(data) < size and not lz4_reader.eof:
                    more = lz4_reader.decompress(b"", max_length=size - len(data))
                    if not more:
                        break
                    data += more
            else:
                data = lz4.frame.decompress(records)
        elif compression == "":
            # Out of the reused buffer: the payloads will view it.
            return bytes(records[:size] if head else records)
        else:
            raise UnsupportedCompressionError(compression)
        if len(data) != size:
            raise McapError(
                f"the chunk at offset {offset} decompresses to {len(data)} B, not {size} B"
            )
        return data

    def _messages(self, data: Any, offset: int) -> list[tuple[int, Item]]:
        view = memoryview(data)
        size = len(view)
        out: list[tuple[int, Item]] = []
        wanted, channels, start, end = self.wanted, self.channels, self.start, self.end
        record, message = _RECORD.unpack_from, _MESSAGE.unpack_from
        pos = index = 0
        while pos < size:
            opcode, length = record(data, pos)
            body = pos + _RECORD.size
            pos = body + length
            if pos > size:
                raise McapError(f"a record runs past the end of the chunk at offset {offset}")
            if opcode == _OP_MESSAGE:
                cid, sequence, log_time, publish_time = message(data, body)
                if (wanted is None or cid in wanted) and start <= log_time <= end:
                    channel = channels.get(cid)
                    if channel is None:
                        raise McapError(
                            f"a message in the chunk at offset {offset} is on channel {cid}, "
                            "which the file never defines"
                        )
                    payload: bytes | memoryview = view[body + _MESSAGE.size : pos]
                    if len(payload) < COPY_BELOW:
                        payload = bytes(payload)
                    schema = self.schemas.get(channel.schema_id) if channel.schema_id else None
                    # The library types ``data`` as bytes; a bytes-like view reads alike.
                    data_ = cast(bytes, payload)
                    item = (schema, channel, Message(cid, log_time, data_, publish_time, sequence))
                    out.append((index, item))
            elif opcode in (_OP_CHANNEL, _OP_SCHEMA):
                self._define(opcode, bytes(view[body:pos]))
            index += 1
        return out

    def _define(self, opcode: int, content: bytes) -> None:
        """A channel or schema record inside a chunk (most writers put them in the summary
        too; the first definition wins, as in the summary)."""
        stream = ReadDataStream(io.BytesIO(content))
        if opcode == _OP_SCHEMA:
            schema = Schema.read(stream)
            self.schemas.setdefault(schema.id, schema)
            return
        channel = Channel.read(stream)
        if channel.id not in self.channels:
            self.channels[channel.id] = channel
            if self.wanted is not None and self.topics is not None and channel.topic in self.topics:
                self.wanted.add(channel.id)
