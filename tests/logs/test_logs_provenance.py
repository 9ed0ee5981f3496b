"""Logs carry semfuse's mark; only a marked log is replaced, and a failed write keeps the old."""

from __future__ import annotations

import errno
import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from semfuse_cli.logs import (
    LogWriteError,
    check_replaceable,
    encode,
    open_log,
    open_writer,
    written_by_semfuse,
)
from semfuse_cli.logs.provenance import MARKER, bag_marker_path

FORMATS = [("mcap", "x.mcap"), ("bag", "x.bag"), ("ros2", "x_ros2")]


def _write(path: Path, fmt: str, text: str = "hello", *, overwrite: bool = False) -> None:
    with open_writer(path, fmt, overwrite=overwrite) as w:  # type: ignore[arg-type]
        w.write("/s", "std_msgs/msg/String", 5, encode.string(text))


def _text(path: Path) -> str:
    with open_log(path) as log:
        (msg,) = log.messages()
    return str(msg.data.data)


def _snapshot(path: Path) -> dict[str, bytes]:
    if path.is_file():
        return {path.name: path.read_bytes()}
    return {str(p.relative_to(path)): p.read_bytes() for p in path.rglob("*") if p.is_file()}


def test_mcap_holds_a_semfuse_metadata_record(tmp_path: Path) -> None:
    _write(tmp_path / "x.mcap", "mcap")
    with (tmp_path / "x.mcap").open("rb") as fh:
        (record,) = list(make_reader(fh).iter_metadata())
    assert record.name == "semfuse" and record.metadata["writer"] == "semfuse"
    assert record.metadata["version"]
    assert _text(tmp_path / "x.mcap") == "hello"


@pytest.mark.parametrize(("fmt", "name"), FORMATS)
def test_a_marked_log_is_replaced_only_with_overwrite(tmp_path: Path, fmt: str, name: str) -> None:
    path = tmp_path / name
    _write(path, fmt, "first")
    assert written_by_semfuse(path, fmt)  # type: ignore[arg-type]
    before = _snapshot(path)
    with pytest.raises(LogWriteError, match=r"already exists; pass --overwrite to replace it"):
        _write(path, fmt, "second")
    assert _snapshot(path) == before
    _write(path, fmt, "second", overwrite=True)
    assert _text(path) == "second" and written_by_semfuse(path, fmt)  # type: ignore[arg-type]
    assert not [p for p in tmp_path.iterdir() if p.name.endswith((".partial", ".replaced"))]


@pytest.mark.parametrize(("fmt", "name"), FORMATS)
def test_a_foreign_path_is_never_replaced(tmp_path: Path, fmt: str, name: str) -> None:
    path = tmp_path / name
    if fmt == "ros2":
        path.mkdir()
        (path / "run_1").mkdir()
        (path / "run_1" / "notes.txt").write_text("200 runs")
    else:
        path.write_bytes(b"a recording semfuse did not write")
    before = _snapshot(path)
    with pytest.raises(LogWriteError, match=r"was not written by semfuse .*even with --overwrite"):
        _write(path, fmt, overwrite=True)
    assert _snapshot(path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


def test_marks_that_do_not_fit_are_not_semfuse_s(tmp_path: Path) -> None:
    bag = tmp_path / "x.bag"
    _write(bag, "bag")
    marker = json.loads(bag_marker_path(bag).read_text())
    assert marker["log"] == "x.bag" and marker["bytes"] == bag.stat().st_size
    bag.write_bytes(bag.read_bytes() + b"another recording of that name")
    assert not written_by_semfuse(bag, "bag")
    folder = tmp_path / "x_ros2"
    _write(folder, "ros2")
    assert (folder / MARKER).is_file()
    (folder / "my_notes.txt").write_text("mine")  # a user's file in the bag folder
    assert not written_by_semfuse(folder, "ros2")
    with pytest.raises(LogWriteError, match=r"no \.semfuse-log marker listing every file"):
        check_replaceable(folder, "ros2", overwrite=True)


def test_wrong_kinds_links_and_empty_paths(tmp_path: Path) -> None:
    (tmp_path / "d.mcap").mkdir()
    with pytest.raises(LogWriteError, match=r"exists and is a folder, but the log is a \.mcap"):
        check_replaceable(tmp_path / "d.mcap", "mcap", overwrite=True)
    (tmp_path / "f").write_text("x")
    with pytest.raises(LogWriteError, match="is a file, but the log is a ROS 2 bag folder"):
        check_replaceable(tmp_path / "f", "ros2", overwrite=True)
    (tmp_path / "link.mcap").symlink_to(tmp_path / "f")
    with pytest.raises(LogWriteError, match="is a symbolic link"):
        check_replaceable(tmp_path / "link.mcap", "mcap", overwrite=True)
    (tmp_path / "empty.mcap").touch()
    (tmp_path / "empty").mkdir()
    _write(tmp_path / "empty.mcap", "mcap")
    _write(tmp_path / "empty", "ros2")
    assert _text(tmp_path / "empty.mcap") == _text(tmp_path / "empty") == "hello"


@pytest.mark.parametrize(("fmt", "name"), FORMATS)
def test_a_full_disk_keeps_the_old_log_and_leaves_no_partial(
    tmp_path: Path, fmt: str, name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / name
    _write(path, fmt, "old")
    before = sorted(p.name for p in tmp_path.iterdir())
    writer = open_writer(path, fmt, overwrite=True)  # type: ignore[arg-type]

    def full(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(writer, "_finish_partial", full)
    with (
        pytest.raises(LogWriteError, match=r"No space left on device.*Free some disk space"),
        writer,
    ):
        writer.write("/s", "std_msgs/msg/String", 5, encode.string("new"))
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert _text(path) == "old"


def test_a_failed_message_write_is_a_log_write_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    writer = open_writer(tmp_path / "x.mcap")

    def full(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(writer, "_write", full)
    with (
        pytest.raises(LogWriteError, match=r"writing .*x\.mcap failed: .*No space left"),
        writer,
    ):
        writer.write("/s", "std_msgs/msg/String", 5, encode.string("new"))
    assert list(tmp_path.iterdir()) == []
