"""The chunk walk of indexed MCAP files against the ``mcap`` library's own reader."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from semfuse_cli.logs import _mcap_chunks
from semfuse_cli.logs._mcap_chunks import (
    COPY_BELOW,
    ChunkCrcError,
    indexed_messages,
    message_index_times,
)

TOPICS = ("/a", "/b", "/big")


def write_mcap(
    path: Path, compression: CompressionType, *, overlap: bool, grouped: bool = False
) -> None:
    """Three channels in 4 kB chunks: small payloads on /a and /b, 100 kB ones on /big.

    ``overlap``: log times jitter backwards by up to 30 ms, so neighbouring chunks' time
    ranges overlap and messages inside a chunk are out of order. ``grouped``: each topic's
    messages are written together (so its chunks hold nothing else).
    """
    rng = np.random.default_rng(3)
    with path.open("wb") as fh:
        writer = Writer(fh, chunk_size=4096, compression=compression)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema(name="x/msg/Y", encoding="ros2msg", data=b"uint8[] d")
        ids = [writer.register_channel(t, "cdr", schema) for t in TOPICS]
        rows = [(k, i) for k in range(3) for i in range(60)]
        if not grouped:
            rows.sort(key=lambda r: (r[1], r[0]))
        for k, i in rows:
            jitter = int(rng.integers(0, 30_000_000)) if overlap else 0
            stamp = 1_000_000_000 + i * 10_000_000 + k - jitter
            size = 100_000 if k == 2 else int(rng.integers(1, 200))
            payload = bytes([k, i % 256]) + rng.bytes(size)
            writer.add_message(ids[k], stamp, payload, stamp + 5, sequence=i)
        writer.finish()  # type: ignore[no-untyped-call]


def summary_of(fh: Any) -> Any:
    summary = make_reader(fh).get_summary()
    assert summary is not None
    return summary


def read(
    path: Path,
    topics: list[str] | None,
    start: int | None,
    end: int | None,
    *,
    ours: bool,
    partial: bool = False,
) -> list[tuple[Any, ...]]:
    """The messages as ``indexed_messages`` (``ours``) or the library's reader gives them."""
    with path.open("rb") as fh:
        if ours:
            summary = summary_of(fh)
            items = indexed_messages(
                fh, summary, topics, start, end, check_crcs=True, partial=partial
            )
        else:
            items = make_reader(fh).iter_messages(
                topics, log_time_order=True, starting_at=start, ending_at=end
            )
        return [
            (c.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data)) for _, c, m in items
        ]


@pytest.mark.parametrize(
    "compression", [CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE]
)
@pytest.mark.parametrize("overlap", [False, True])
def test_same_messages_in_the_same_order_as_the_library(
    tmp_path: Path, compression: CompressionType, overlap: bool
) -> None:
    path = tmp_path / "f.mcap"
    write_mcap(path, compression, overlap=overlap)
    with path.open("rb") as fh:
        assert len(summary_of(fh).chunk_indexes) > 20
    queries = [
        (None, None, None),
        (["/a"], None, None),
        (["/b", "/big"], 1_200_000_000, 1_400_000_001),  # a bound on a message (inclusive)
        (["/a", "/b"], 1_100_000_000, None),
        (None, None, 1_000_000_000),
        (["/nowhere"], None, None),
    ]
    for topics, start, end in queries:
        expected = read(path, topics, start, end, ours=False)
        got = read(path, topics, start, end, ours=True)
        assert got == expected, (topics, start, end)
        # Chunks decompressed only up to their last wanted message: the same messages.
        assert read(path, topics, start, end, ours=True, partial=True) == expected
    everything = read(path, None, None, None, ours=True)
    assert len(everything) == 180
    stamps = [m[1] for m in everything]
    assert stamps == sorted(stamps)
    if overlap:  # the file's order is not the time order: the merge did work
        assert [m[1] for m in library_file_order(path)] != stamps


def library_file_order(path: Path) -> list[tuple[Any, ...]]:
    with path.open("rb") as fh:
        reader = make_reader(fh)
        return [(c.topic, m.log_time) for _, c, m in reader.iter_messages(log_time_order=False)]


def test_large_payloads_are_views_of_the_chunk_small_ones_copies(tmp_path: Path) -> None:
    path = tmp_path / "f.mcap"
    write_mcap(path, CompressionType.ZSTD, overlap=False)
    with path.open("rb") as fh:
        summary = summary_of(fh)
        kinds = {
            c.topic: type(m.data)
            for _, c, m in indexed_messages(fh, summary, None, None, None, check_crcs=False)
        }
    assert 100_000 > COPY_BELOW > 200
    assert kinds == {"/a": bytes, "/b": bytes, "/big": memoryview}


def test_chunks_without_a_wanted_channel_are_not_read(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "f.mcap"
    write_mcap(path, CompressionType.ZSTD, overlap=False, grouped=True)
    read: list[int] = []
    original = _mcap_chunks._ChunkReader.read

    def counting(
        self: _mcap_chunks._ChunkReader, offset: int, length: int, prefix: int | None = None
    ) -> list[tuple[Any, ...]]:
        read.append(offset)
        return original(self, offset, length, prefix)

    monkeypatch.setattr(_mcap_chunks._ChunkReader, "read", counting)
    with path.open("rb") as fh:
        summary = summary_of(fh)
        (a_id,) = [cid for cid, ch in summary.channels.items() if ch.topic == "/a"]
        a_chunks = [ci for ci in summary.chunk_indexes if a_id in ci.message_index_offsets]
        got = list(indexed_messages(fh, summary, ["/a"], None, None, check_crcs=True))
    assert len(got) == 60 and {c.topic for _, c, _ in got} == {"/a"}
    assert 0 < len(read) == len(a_chunks) < len(summary.chunk_indexes) // 3


def damaged_mcap(path: Path) -> Any:
    """An uncompressed file with one bit flipped near the end of its middle chunk (inside
    the chunk's last payload, a /big one); returns the file's summary."""
    write_mcap(path, CompressionType.NONE, overlap=False)
    with path.open("rb") as fh:
        summary = summary_of(fh)
    ci = summary.chunk_indexes[len(summary.chunk_indexes) // 2]
    data = bytearray(path.read_bytes())
    data[ci.chunk_start_offset + ci.chunk_length - 20] ^= 0x01
    path.write_bytes(bytes(data))
    return summary


def test_a_damaged_chunk_fails_its_crc_unless_unchecked(tmp_path: Path) -> None:
    path = tmp_path / "f.mcap"
    summary = damaged_mcap(path)
    with path.open("rb") as fh, pytest.raises(ChunkCrcError, match="crc validation failed"):
        list(indexed_messages(fh, summary, None, None, None, check_crcs=True))
    with path.open("rb") as fh:
        assert len(list(indexed_messages(fh, summary, None, None, None, check_crcs=False))) == 180


def test_partial_reads_stop_after_the_last_wanted_message(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Each chunk here holds small /a and /b messages and ends with a 100 kB /big one:
    reading /a and /b decompresses a few percent of the chunks' bytes, and none of a chunk
    whose wanted messages lie outside the window."""
    path = tmp_path / "f.mcap"
    write_mcap(path, CompressionType.ZSTD, overlap=False)
    heads: list[int] = []
    original = _mcap_chunks._ChunkReader._decompress

    def counting(
        self: _mcap_chunks._ChunkReader,
        compression: str,
        records: Any,
        size: int,
        offset: int,
        *,
        head: bool = False,
    ) -> Any:
        if head:
            heads.append(size)
        return original(self, compression, records, size, offset, head=head)

    monkeypatch.setattr(_mcap_chunks._ChunkReader, "_decompress", counting)
    with path.open("rb") as fh:
        summary = summary_of(fh)
        total = sum(ci.uncompressed_size for ci in summary.chunk_indexes)
        got = list(
            indexed_messages(fh, summary, ["/a", "/b"], None, None, check_crcs=True, partial=True)
        )
        assert len(got) == 120 and len(heads) >= 40
        assert sum(heads) < 0.05 * total
        heads.clear()
        window = list(
            indexed_messages(
                fh, summary, ["/a"], 1_100_000_000, 1_190_000_000, check_crcs=True, partial=True
            )
        )
    assert [m.log_time for _, _, m in window] == [1_100_000_000 + i * 10_000_000 for i in range(10)]
    assert 0 < len(heads) <= 11


def test_a_partial_read_skips_the_crc_of_the_bytes_it_does_not_read(tmp_path: Path) -> None:
    """Damage in a chunk's unread tail goes unnoticed by a partial read (the CRC covers the
    whole chunk; pass 2 checks it) and fails a whole read."""
    path = tmp_path / "f.mcap"
    summary = damaged_mcap(path)
    with path.open("rb") as fh:
        small = list(
            indexed_messages(fh, summary, ["/a"], None, None, check_crcs=True, partial=True)
        )
        assert len(small) == 60
        with pytest.raises(ChunkCrcError, match="crc validation failed"):
            list(indexed_messages(fh, summary, ["/a"], None, None, check_crcs=True))


@pytest.mark.parametrize("overlap", [False, True])
def test_message_index_times_are_the_messages_log_times(tmp_path: Path, overlap: bool) -> None:
    path = tmp_path / "f.mcap"
    write_mcap(path, CompressionType.LZ4, overlap=overlap)
    with path.open("rb") as fh:
        summary = summary_of(fh)
        for topic, start, end in (("/a", None, None), ("/big", 1_200_000_000, 1_300_000_002)):
            expected = [m[1] for m in read(path, [topic], start, end, ours=False)]
            assert message_index_times(fh, summary, topic, start, end) == expected
            assert len(expected) == (60 if start is None else 11)
        assert message_index_times(fh, summary, "/nowhere", None, None) == []
