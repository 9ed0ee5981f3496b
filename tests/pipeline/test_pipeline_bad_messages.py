"""`semfuse process` over a sample flight with bad messages written into it: every bad
scan or frame is dropped with a counted reason (or the run stops with one error line);
never a traceback, never a decoder that allocates what a header claims."""

from __future__ import annotations

import dataclasses
import json
import resource
import struct
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fault_logs import rewrite_log
from models_testdata import constant_graph, write_manifest
from pipeline_testdata import SAMPLE, standin_config

from semfuse_cli.cli import main
from semfuse_cli.export import read_labeled_cloud

pytestmark = pytest.mark.slow  # end to end: real processes or whole runs

LIDAR = "/ouster/points"
RGB = "/camera/color/image_raw/compressed"


@pytest.fixture(scope="module")
def config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return standin_config(tmp_path_factory.mktemp("bad_messages"))


def _process(
    log: Path, out: Path, config: Path, capsys: pytest.CaptureFixture[str]
) -> tuple[int, str, dict[str, Any]]:
    """Exit code, stderr and run.json of a 3-scan run."""
    with pytest.raises(SystemExit) as done:
        main(["process", str(log), "-o", str(out), "--config", str(config), "--max-scans", "3"])
    code = done.value.code if isinstance(done.value.code, int) else 1
    err = capsys.readouterr().err
    report = json.loads((out / "run.json").read_text()) if (out / "run.json").is_file() else {}
    return code, err, report


def _points(cloud: Any) -> Any:
    return np.frombuffer(bytes(cloud.data), np.uint8).reshape(-1, cloud.point_step).copy()


def all_nan(cloud: Any) -> Any:
    rows = _points(cloud)
    nan = np.frombuffer(np.float32(np.nan).tobytes(), np.uint8)
    for field in cloud.fields:
        if field.name in ("x", "y", "z"):
            rows[:, field.offset : field.offset + 4] = nan
    return dataclasses.replace(cloud, data=rows.reshape(-1))


def no_points(cloud: Any) -> Any:
    return dataclasses.replace(cloud, width=0, height=0, row_step=0, data=np.zeros(0, np.uint8))


def five_points(cloud: Any) -> Any:
    rows = _points(cloud)
    x = rows[:, :4].copy().view(np.float32).reshape(-1)
    rows = rows[np.flatnonzero(np.isfinite(x) & (x != 0))[:5]]
    return dataclasses.replace(
        cloud, width=5, height=1, row_step=5 * cloud.point_step, data=rows.reshape(-1)
    )


def short_point_step(cloud: Any) -> Any:
    return dataclasses.replace(cloud, point_step=cloud.point_step - 8)  # still fits the fields


def _skipped(report: dict[str, Any]) -> dict[str, int]:
    skipped: dict[str, int] = report["sync"]["scan"]["skipped"]
    return skipped


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        (all_nan, "no_valid_points"),
        (no_points, "no_valid_points"),
        (short_point_step, "undecodable"),
        (five_points, None),
    ],
)
def test_bad_clouds_are_dropped_with_a_reason(
    tmp_path: Path, config: Path, capsys: pytest.CaptureFixture[str], change: Any, reason: Any
) -> None:
    log = rewrite_log(SAMPLE, tmp_path / "bad.mcap", {LIDAR: change}, seconds=0.5)
    code, err, report = _process(log, tmp_path / "run", config, capsys)
    assert "Traceback" not in err
    assert code in (0, 2) and err.count("\n") <= 1
    assert report, "the run folder has its run.json"
    counts = report["counts"]
    if reason == "no_valid_points":
        assert _skipped(report).get("no_valid_points", 0) >= 3 and counts["scans"] == 0
    elif reason == "undecodable":
        assert counts["undecodable"]["lidar"] >= 3 and counts["scans"] == 0
        assert "rows disagree with point_step" in counts["first_decode_error"]
    else:  # a handful of points is a (small) scan like any other
        assert code == 0 and counts["scans"] == 3 and counts["valid_points"] == 15


def _png_bomb(width: int, height: int) -> bytes:
    def chunk(kind: bytes, body: bytes) -> bytes:
        crc = zlib.crc32(kind + body)
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(bytes(4096)))
        + chunk(b"IEND", b"")
    )


def test_a_png_bomb_frame_is_dropped_before_decoding(
    tmp_path: Path, config: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bomb = np.frombuffer(_png_bomb(30000, 30000), np.uint8).copy()

    def every_rgb_frame(image: Any) -> Any:
        return dataclasses.replace(image, format="png", data=bomb)

    log = rewrite_log(SAMPLE, tmp_path / "bomb.mcap", {RGB: every_rgb_frame}, seconds=0.5)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    code, err, report = _process(log, tmp_path / "run", config, capsys)
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 - before
    assert "Traceback" not in err and code in (0, 2)
    assert grown < 300, f"peak memory grew by {grown:.0f} MB"
    counts = report["counts"]
    assert counts["undecodable"]["rgb"] >= 3
    assert "declares 30000x30000" in counts["first_decode_error"]


def test_nan_from_a_model_stops_the_run_before_it_reaches_a_cloud(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    logits = np.zeros((1, 15, 48, 80), np.float32)
    logits[0, 3, 10:20, 10:20] = np.nan
    seg = tmp_path / "nan_seg"
    constant_graph(seg / "model.onnx", {"logits": logits}, input_shape=(1, 3, 48, 80))
    manifest = write_manifest(
        seg / "manifest.yaml",
        """\
        role: image_segmentation
        input: {width: 80, height: 48}
        label_map: {0: road, 1: sidewalk, 2: building, 3: barrier, 4: pole, 5: traffic_sign,
                    6: vegetation, 7: terrain, 8: sky, 9: person, 10: bicycle, 11: car,
                    12: truck, 13: water, 14: other_object}
        """,
    )
    config = standin_config(tmp_path, models={"rgb_segmentation": str(manifest)})
    log = rewrite_log(SAMPLE, tmp_path / "flight.mcap", {}, seconds=0.5)
    code, err, _ = _process(log, tmp_path / "run", config, capsys)
    assert code == 2 and err.count("\n") == 1
    assert f"{manifest}: the model's logits are NaN or infinite at 100 of 3840 pixels" in err
    for cloud in (tmp_path / "run" / "clouds").glob("*.ply"):
        scores = read_labeled_cloud(cloud).scores
        assert scores is not None and np.isfinite(scores).all()
