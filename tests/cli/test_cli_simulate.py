"""``semfuse simulate`` writes a log that ``semfuse info`` reads with every sensor."""

from __future__ import annotations

import errno
import json
from pathlib import Path

import pytest

from semfuse_cli.cli import main


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    out = capsys.readouterr()
    return int(done.value.code or 0), out.out, out.err


@pytest.mark.slow
def test_simulate_then_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "short.mcap"
    code, text, err = _run(
        ["simulate", str(out), "--duration", "0.35", "--columns", "512", "--seed", "3"], capsys
    )
    assert code == 0, err
    assert f"wrote {out}" in text and (tmp_path / "short.ply").is_file()
    code, text, err = _run(["info", str(out), "--json"], capsys)
    assert code == 0, err
    topics = {t["topic"]: t for t in json.loads(text)["topics"]}
    assert topics["/ouster/points"]["count"] == 4 and topics["/ouster/points"]["roles"] == ["lidar"]
    assert topics["/odom"]["rate_hz"] == pytest.approx(100.0)
    assert topics["/camera/color/image_raw/compressed"]["rate_hz"] == pytest.approx(30.0)
    assert topics["/thermal/image_raw"]["roles"] == ["thermal"]
    assert topics["/ground_truth/odom"]["roles"] == []


def test_simulate_name_must_fit_format(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _run(["simulate", str(tmp_path / "x.mcap"), "--format", "bag"], capsys)
    assert code == 2 and "format 'bag' writes a .bag file" in err


# A small city without shadows, LiDAR and odometry only: about a second per flight.
TINY_CONFIG = """\
scene: {blocks: [2, 2], block_size_m: [30.0, 40.0], shadows: false}
platform: {route_origin_block: [0, 0]}
lidar: {columns: 512}
camera: {enabled: false}
thermal: {enabled: false}
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    """The options of a 0.1 s flight with that config (kept outside the tests' folders)."""
    path = tmp_path_factory.mktemp("config") / "tiny.yaml"
    path.write_text(TINY_CONFIG)
    return ["--duration", "0.1", "--config", str(path)]


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize("overwrite", [[], ["--overwrite"]])
def test_a_folder_of_the_user_survives(
    tmp_path: Path, tiny: list[str], overwrite: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    runs = tmp_path / "runs"
    for i in range(3):
        (runs / f"run_{i}").mkdir(parents=True)
        (runs / f"run_{i}" / "run.json").write_text(f"{{'run': {i}}}")
    before = _files(tmp_path)
    code, _, err = _run(["simulate", str(runs), *tiny, *overwrite], capsys)
    assert code == 2 and err.count("\n") == 1 and err.startswith("semfuse: error: ")
    if overwrite:
        assert "was not written by semfuse" in err and "even with --overwrite" in err
    else:
        assert "already exists; pass --overwrite to replace it" in err
    assert _files(tmp_path) == before


@pytest.mark.parametrize("overwrite", [[], ["--overwrite"]])
def test_files_of_the_user_survive(
    tmp_path: Path, tiny: list[str], overwrite: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "mine.mcap").write_bytes(b"\x89MCAP0\r\n someone else's recording")
    (tmp_path / "other.ply").write_text("ply\nformat ascii 1.0\nend_header\n")
    before = _files(tmp_path)
    code, _, err = _run(["simulate", str(tmp_path / "mine.mcap"), *tiny, *overwrite], capsys)
    assert code == 2 and str(tmp_path / "mine.mcap") in err
    # a log name free, but the annotated map's name taken by a file of the user
    code, _, err2 = _run(["simulate", str(tmp_path / "other.mcap"), *tiny, *overwrite], capsys)
    assert code == 2 and str(tmp_path / "other.ply") in err2
    assert _files(tmp_path) == before


@pytest.mark.slow
def test_only_its_own_log_is_replaced_with_overwrite(
    tmp_path: Path, tiny: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "f.mcap"
    code, _, err = _run(["simulate", str(out), *tiny], capsys)
    assert code == 0, err
    first = _files(tmp_path)
    assert sorted(first) == ["f.mcap", "f.ply", "f.yaml"]
    code, _, err = _run(["simulate", str(out), *tiny, "--seed", "1"], capsys)
    assert code == 2 and "f.mcap already exists; pass --overwrite" in err
    assert _files(tmp_path) == first
    code, _, err = _run(["simulate", str(out), *tiny, "--seed", "1", "--overwrite"], capsys)
    assert code == 0, err
    second = _files(tmp_path)
    assert sorted(second) == sorted(first) and second["f.mcap"] != first["f.mcap"]


def _disk_full(*args: object, **kwargs: object) -> None:
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_is_one_line_and_leaves_nothing(
    tmp_path: Path,
    tiny: list[str],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setattr("semfuse_cli.logs.write._McapLogWriter._write", _disk_full)
    code, out, err = _run(["simulate", str(tmp_path / "f.mcap"), *tiny], capsys)
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("semfuse: error: writing ") and "No space left on device" in err
    assert "Traceback" not in out + err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_full_disk_keeps_the_earlier_log_and_map(
    tmp_path: Path,
    tiny: list[str],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "f.mcap"
    assert _run(["simulate", str(out), *tiny], capsys)[0] == 0
    before = _files(tmp_path)
    write_bytes = Path.write_bytes

    def map_disk_full(self: Path, data: bytes) -> int:
        if self.name.endswith(".ply.partial"):
            _disk_full()
        return write_bytes(self, data)

    monkeypatch.setattr(Path, "write_bytes", map_disk_full)
    code, _, err = _run(["simulate", str(out), *tiny, "--seed", "2", "--overwrite"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "cannot write the annotated map" in err and "No space left on device" in err
    assert _files(tmp_path) == before
    monkeypatch.setattr("semfuse_cli.logs.write._McapLogWriter._finish_partial", _disk_full)
    code, _, err = _run(["simulate", str(out), *tiny, "--seed", "2", "--overwrite"], capsys)
    assert code == 2 and "No space left on device" in err
    assert _files(tmp_path) == before
