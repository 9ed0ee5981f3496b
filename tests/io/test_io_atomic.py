"""Atomic writes raise semfuse_cli.io's own errors (export's tests cover the behaviour)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from semfuse_cli.io import (
    FileInputError,
    FileWriteError,
    atomic_write,
    partial_path,
    to_plain,
    write_bytes_atomic,
    write_json_atomic,
)


def test_a_write_goes_through_the_partial_file(tmp_path: Path) -> None:
    with atomic_write(tmp_path / "a.bin") as tmp, open(tmp, "wb") as fh:
        assert tmp == partial_path(tmp_path / "a.bin") == tmp_path / ".a.bin.partial"
        fh.write(b"abc")
    assert (tmp_path / "a.bin").read_bytes() == b"abc"
    assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]


def test_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(FileWriteError, match=r"folder .*nope does not exist; create it first"):
        write_bytes_atomic(tmp_path / "nope" / "a.bin", b"x")
    (tmp_path / "a.bin").write_bytes(b"old")

    def broken_replace(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("semfuse_cli.io.atomic.os.replace", broken_replace)
    with pytest.raises(FileWriteError, match=r"writing .*a\.bin failed: .*No space left"):
        write_bytes_atomic(tmp_path / "a.bin", b"new")
    assert (tmp_path / "a.bin").read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]
    with pytest.raises(FileInputError, match="cannot write a complex to JSON/YAML"):
        write_json_atomic(tmp_path / "r.json", {"bad": 1j})
    with pytest.raises(FileInputError, match="cannot write a object"):
        to_plain(object(), finite_floats=True)


def test_a_partial_folder_replaces_the_old_folder_whole(tmp_path: Path) -> None:
    from semfuse_cli.io import Partial

    target = tmp_path / "bag"
    target.mkdir()
    (target / "old.db3").write_text("old")
    partial = Partial(target, folder=True)
    partial.tmp.mkdir()
    (partial.tmp / "new.db3").write_text("new")
    assert partial.commit() == target
    assert [p.name for p in target.iterdir()] == ["new.db3"]
    assert [p.name for p in tmp_path.iterdir()] == ["bag"]


def test_a_failed_commit_keeps_the_old_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from semfuse_cli.io import Partial

    target = tmp_path / "bag"
    target.mkdir()
    (target / "old.db3").write_text("old")
    partial = Partial(target, folder=True)
    partial.tmp.mkdir()
    (partial.tmp / "new.db3").write_text("new")
    real_replace = os.replace

    def fail_onto_target(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        if Path(src) == partial.tmp:
            raise OSError(28, "No space left on device")
        real_replace(src, dst)

    monkeypatch.setattr("semfuse_cli.io.atomic.os.replace", fail_onto_target)
    with pytest.raises(FileWriteError, match=r"No space left on device.*Free some disk space"):
        partial.commit()
    assert [p.name for p in target.iterdir()] == ["old.db3"]
    assert [p.name for p in tmp_path.iterdir()] == ["bag"]


def test_a_file_partial_never_replaces_a_folder(tmp_path: Path) -> None:
    from semfuse_cli.io import Partial

    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "keep").write_text("mine")
    partial = Partial(tmp_path / "x")
    partial.tmp.write_text("new")
    with pytest.raises(FileWriteError, match=r"writing .*x failed"):
        partial.commit()
    assert (tmp_path / "x" / "keep").read_text() == "mine"
    assert [p.name for p in tmp_path.iterdir()] == ["x"]


def test_copy_file_atomic_streams_a_copy(tmp_path: Path) -> None:
    from semfuse_cli.io import copy_file_atomic

    (tmp_path / "a").write_bytes(b"abc" * 1000)
    copy_file_atomic(tmp_path / "a", tmp_path / "b")
    assert (tmp_path / "b").read_bytes() == b"abc" * 1000
