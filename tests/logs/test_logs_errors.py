"""Bad input: each case is one clear error naming the file; --skip-corrupt reads what it can."""

from __future__ import annotations

from pathlib import Path

import pytest
from _logdata import write_noise_log, write_sample_log
from mcap.reader import NonSeekingReader
from rosbags.highlevel import AnyReader

from semfuse_cli.logs import (
    CorruptLogError,
    LogNotFoundError,
    UnknownMessageTypeError,
    UnsupportedLogError,
    decode_message,
    open_log,
)
from semfuse_cli.logs._damage import READ_ERRORS


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(LogNotFoundError, match=r"nope\.mcap: no such file or folder"):
        open_log(tmp_path / "nope.mcap")


def test_folder_that_is_no_bag(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("hi")
    with pytest.raises(UnsupportedLogError, match=r"no metadata\.yaml \(it holds: notes\.txt\)"):
        open_log(tmp_path)


def test_unknown_suffix(tmp_path: Path) -> None:
    (tmp_path / "scan.pcd").write_text("x")
    with pytest.raises(UnsupportedLogError, match=r"unknown log format '\.pcd'"):
        open_log(tmp_path / "scan.pcd")


def test_bag_without_rosbag_header(tmp_path: Path) -> None:
    (tmp_path / "x.bag").write_bytes(b"hello world, not a bag")
    with pytest.raises(UnsupportedLogError, match="not a ROS 1 bag"):
        open_log(tmp_path / "x.bag")


def test_mcap_without_magic(tmp_path: Path) -> None:
    (tmp_path / "x.mcap").write_bytes(b"\0" * 64)
    with pytest.raises(CorruptLogError, match="not an MCAP file"):
        open_log(tmp_path / "x.mcap")


def test_mixed_paths(tmp_path: Path) -> None:
    write_sample_log(tmp_path / "a.bag", "bag", scans=1)
    write_sample_log(tmp_path / "b.mcap", "mcap", scans=1)
    with pytest.raises(UnsupportedLogError, match="several paths can only be split ROS 1 bags"):
        open_log([tmp_path / "a.bag", tmp_path / "b.mcap"])


def _truncate(path: Path, fraction: float) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])


@pytest.mark.parametrize(("fmt", "name"), [("mcap", "t.mcap"), ("bag", "t.bag")])
def test_truncated_log(tmp_path: Path, fmt: str, name: str) -> None:
    path = tmp_path / name
    write_noise_log(path, fmt)
    with open_log(path) as log:
        total = sum(1 for _ in log.messages())
    _truncate(path, 0.5)
    with (
        pytest.raises(CorruptLogError, match=rf"{name}.*rerun with --skip-corrupt"),
        open_log(path) as log,
    ):
        list(log.messages())
    with open_log(path, skip_corrupt=True) as log:
        read = [m for m in log.messages()]
        damage = log.damage
    assert damage
    assert 0 < len(read) < total
    # What precedes the damage decodes; stamps keep the file's order.
    stamps = [m.log_time_ns for m in read]
    assert stamps == sorted(stamps)
    for m in read:
        decode_message(m)


def _library_count(path: Path) -> int:
    """Messages the libraries' own readers yield before they raise (rosbags for a bag, the
    ``mcap`` library's linear reader for MCAP): what semfuse's readers must match."""
    count = 0
    try:
        if path.suffix == ".bag":
            with AnyReader([path]) as reader:
                for _ in reader.messages():
                    count += 1
        else:
            with path.open("rb") as f:
                linear = NonSeekingReader(f, validate_crcs=True)
                for _ in linear.iter_messages(log_time_order=False):
                    count += 1
    except READ_ERRORS:
        pass
    return count


@pytest.mark.parametrize(("fmt", "name"), [("mcap", "t.mcap"), ("bag", "t.bag")])
def test_skip_corrupt_recovers_at_least_what_the_libraries_do(
    tmp_path: Path, fmt: str, name: str
) -> None:
    # Why logs/_bag1_linear.py exists: rosbags reads nothing of a truncated bag (its index
    # is at the end); semfuse reads every complete chunk (docs/logs.md, measure_readers.py).
    path = tmp_path / name
    write_noise_log(path, fmt)
    _truncate(path, 0.5)
    library = _library_count(path)
    with open_log(path, skip_corrupt=True, mcap_library=fmt == "mcap") as log:
        ours = sum(1 for _ in log.messages())
    assert ours >= library > 0 if fmt == "mcap" else ours > library == 0


def test_corrupted_mcap_chunk(tmp_path: Path) -> None:
    path = tmp_path / "c.mcap"
    write_noise_log(path, "mcap")
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 64] = b"\xff" * 64
    path.write_bytes(bytes(data))
    with pytest.raises(CorruptLogError, match=r"c\.mcap"), open_log(path) as log:
        list(log.messages())


def test_chunk_crcs_are_checked_unless_a_pass_has_checked_them(tmp_path: Path) -> None:
    """One flipped bit in a stored (incompressible) chunk: the CRC catches it; a second
    pass opened with ``check_crcs=False`` reads the messages without the check."""
    path = tmp_path / "c.mcap"
    write_noise_log(path, "mcap")
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))
    with (
        pytest.raises(CorruptLogError, match="crc validation failed"),
        open_log(path, mcap_library=True) as log,
    ):
        list(log.messages())
    with open_log(path, mcap_library=True, check_crcs=False) as log:
        assert len(list(log.messages())) == 200


def test_unknown_message_type(tmp_path: Path) -> None:
    from semfuse_cli.logs import encode, open_writer

    with open_writer(tmp_path / "s.mcap") as w:
        w.write("/chatter", "std_msgs/msg/String", 1, encode.string("x"))
    with open_log(tmp_path / "s.mcap") as log:
        (msg,) = log.messages()
    with pytest.raises(
        UnknownMessageTypeError, match="/chatter: no decoder for message type std_msgs/msg/String"
    ):
        decode_message(msg)
