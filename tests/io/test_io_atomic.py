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
