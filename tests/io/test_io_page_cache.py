"""Written files released from the page cache behind the writer."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from semfuse_cli.io import page_cache
from semfuse_cli.io.page_cache import ReleaseBehind, release


def test_each_file_is_advised_when_written_and_again_lag_files_later(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    advised: list[str] = []
    monkeypatch.setattr(page_cache, "release", lambda path: advised.append(Path(path).name))
    behind = ReleaseBehind(lag=2)
    for name in "abcd":
        behind.written(tmp_path / name)
    assert advised == ["a", "b", "c", "a", "d", "b"]
    behind.flush()
    assert advised[6:] == ["c", "d"]
    behind.flush()  # nothing pending any more
    assert len(advised) == 8


@pytest.mark.skipif(not hasattr(os, "posix_fadvise"), reason="no posix_fadvise here")
def test_release_keeps_the_file_and_reports_what_it_could_do(tmp_path: Path) -> None:
    path = tmp_path / "cloud.ply"
    data = os.urandom(3 * 1024 * 1024)
    path.write_bytes(data)
    assert release(path) is True
    assert path.read_bytes() == data  # advice never changes a file
    assert release(tmp_path / "missing.ply") is False


def test_release_does_nothing_without_posix_fadvise(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "cloud.ply"
    path.write_bytes(b"ply")
    monkeypatch.delattr(os, "posix_fadvise", raising=False)
    assert release(path) is False
    assert path.read_bytes() == b"ply"
