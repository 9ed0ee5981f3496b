"""Atomic writes: the target holds the old file or the whole new one, never a partial file."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml

from semfuse_cli.export import (
    ExportFileError,
    ExportInputError,
    atomic_write,
    partial_path,
    write_bytes_atomic,
    write_json_atomic,
    write_text_atomic,
    write_yaml_atomic,
)


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_partial_path_is_hidden_beside_the_target(tmp_path: Path) -> None:
    assert partial_path(tmp_path / "scan.ply") == tmp_path / ".scan.ply.partial"


def test_success_renames_the_partial_file(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    with atomic_write(target) as tmp:
        assert tmp == tmp_path / ".out.txt.partial"
        tmp.write_text("hello")
        assert not target.exists()  # nothing visible before the block ends
    assert target.read_text() == "hello"
    assert _listing(tmp_path) == ["out.txt"]


@pytest.mark.parametrize("error", [RuntimeError("boom"), KeyboardInterrupt()])
def test_exception_keeps_the_old_file_and_removes_the_partial(
    tmp_path: Path, error: BaseException
) -> None:
    target = tmp_path / "report.json"
    target.write_text("old")
    with pytest.raises(type(error)), atomic_write(target) as tmp:
        tmp.write_text("half a fi")
        raise error
    assert target.read_text() == "old"
    assert _listing(tmp_path) == ["report.json"]


def test_os_error_in_the_block_becomes_export_file_error(tmp_path: Path) -> None:
    target = tmp_path / "x.bin"
    with (
        pytest.raises(ExportFileError, match=r"writing .*x\.bin failed"),
        atomic_write(target) as tmp,
    ):
        tmp.write_bytes(b"abc")
        raise OSError(28, "No space left on device")
    assert _listing(tmp_path) == []


def test_missing_folder_is_reported(tmp_path: Path) -> None:
    with pytest.raises(ExportFileError, match=r"folder .*nope does not exist; create it first"):
        write_text_atomic(tmp_path / "nope" / "a.txt", "x")


def test_block_that_writes_nothing_is_an_error(tmp_path: Path) -> None:
    with (
        pytest.raises(ExportFileError, match="nothing was written"),
        atomic_write(tmp_path / "a.txt"),
    ):
        pass
    assert _listing(tmp_path) == []


def test_stale_partial_from_a_killed_run_is_replaced(tmp_path: Path) -> None:
    partial_path(tmp_path / "a.txt").write_text("stale garbage")
    write_text_atomic(tmp_path / "a.txt", "fresh", durable=True)
    assert (tmp_path / "a.txt").read_text() == "fresh"
    assert _listing(tmp_path) == ["a.txt"]


def test_bytes_and_text(tmp_path: Path) -> None:
    assert write_bytes_atomic(tmp_path / "b", b"\x00\xff") == tmp_path / "b"
    assert (tmp_path / "b").read_bytes() == b"\x00\xff"
    write_text_atomic(tmp_path / "t", "grüße")
    assert (tmp_path / "t").read_bytes() == "grüße".encode()


@dataclass(frozen=True)
class _Timing:
    stage: str
    seconds: float


def test_json_converts_numpy_paths_dataclasses_and_non_finite(tmp_path: Path) -> None:
    report = {
        "count": np.int64(7),
        "iou": np.float32(0.5),
        "per_class": np.array([0.25, 1.0]),
        "missing": math.nan,
        "worst": -math.inf,
        "input": Path("/logs/flight.mcap"),
        "shape": (480, 848),
        "topics": {"b", "a"},
        "timing": _Timing("sync", 1.5),
        "ok": True,
    }
    write_json_atomic(tmp_path / "r.json", report)
    assert json.loads((tmp_path / "r.json").read_text()) == {
        "count": 7,
        "iou": 0.5,
        "per_class": [0.25, 1.0],
        "missing": None,
        "worst": None,
        "input": "/logs/flight.mcap",
        "shape": [480, 848],
        "topics": ["a", "b"],
        "timing": {"stage": "sync", "seconds": 1.5},
        "ok": True,
    }


def test_yaml_keeps_key_order_and_nan(tmp_path: Path) -> None:
    write_yaml_atomic(
        tmp_path / "c.yaml", {"z": 1, "a": {"voxel_size": np.float64(0.25)}, "n": math.nan}
    )
    text = (tmp_path / "c.yaml").read_text()
    assert text.index("z:") < text.index("a:")
    loaded = yaml.safe_load(text)
    assert loaded["z"] == 1 and loaded["a"] == {"voxel_size": 0.25}
    assert math.isnan(loaded["n"])


def test_unserializable_value_writes_nothing(tmp_path: Path) -> None:
    with pytest.raises(ExportInputError, match="cannot write a complex to JSON/YAML"):
        write_json_atomic(tmp_path / "r.json", {"bad": 1j})
    assert _listing(tmp_path) == []
