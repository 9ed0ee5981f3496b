"""The frame budget: at most so many frames a second per camera through the image models."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pipeline_testdata import SAMPLE, standin_config

from semfuse_cli.cli import main
from semfuse_cli.errors import ConfigError
from semfuse_cli.pipeline.config import ModelsConfig, load_process_config
from semfuse_cli.pipeline.frame_gate import FrameGate, FrameHold
from semfuse_cli.pipeline.run import ProcessOptions, process_log

MS = 1_000_000


def test_the_gate_takes_one_frame_per_period_per_camera() -> None:
    gate = FrameGate(10.0)  # 100 ms, 10 % slack
    stamps = [0, 33 * MS, 66 * MS, 99 * MS, 132 * MS, 200 * MS]
    assert [gate.admit("a", t) for t in stamps] == [True, False, False, True, False, True]
    assert gate.admit("b", 33 * MS)  # each camera on its own
    assert gate.skipped == {"a": 3}
    assert all(FrameGate(None).admit("a", t) for t in stamps)


@pytest.mark.parametrize("rate", [0, -1, True, "fast", 1e6])
def test_a_bad_rate_is_refused(rate: object) -> None:
    with pytest.raises(ConfigError, match=r"models.image_rate_hz must be a number"):
        ModelsConfig(image_rate_hz=rate)  # type: ignore[arg-type]


def test_a_scan_whose_frame_is_left_out_gets_the_last_one_taken_while_it_is_fresh() -> None:
    hold: FrameHold[str] = FrameHold(10.0)  # two periods: 200 ms
    assert hold.get("a", 0) is None  # nothing taken yet
    hold.keep("a", 100 * MS, "frame at 100 ms")
    assert hold.get("a", 250 * MS) == "frame at 100 ms"
    assert hold.get("a", 301 * MS) is None  # too old
    assert hold.get("b", 150 * MS) is None  # each camera on its own
    assert hold.used == {"a": 1}
    off: FrameHold[str] = FrameHold(10.0, hold=False)
    off.keep("a", 100 * MS, "frame")
    assert off.get("a", 100 * MS) is None
    assert FrameHold(None).max_age_ns == 0


@pytest.mark.slow
@pytest.mark.parametrize("hold", [True, False])
def test_a_run_within_a_budget_fuses_fewer_frames(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], hold: bool
) -> None:
    models = {"adaptation_scans": 0, "image_rate_hz": 2.5, "hold_frames": hold}
    config = standin_config(tmp_path / "cfg", models=models)
    run = tmp_path / "run"
    with pytest.raises(SystemExit) as done:
        main(["process", str(SAMPLE), "-o", str(run), "-c", str(config), "-q", "--end", "2"])
    assert done.value.code in (None, 0), capsys.readouterr().err
    report = json.loads((run / "run.json").read_text())
    camera = report["cameras"]["camera"]
    scans = report["counts"]["scans"]
    assert scans >= 15
    # 2 s at 2.5 frames/s: 5 frames through the models in each path, the others skipped;
    # held, the scans between them are fused with the last frame taken (at most 0.8 s old).
    assert camera["timing_ms"]["rgb_segmentation"]["count"] == 5
    assert camera["cloud"]["frames_over_budget"] == scans - 5
    held = camera["cloud"]["scans_with_held_frame"]
    assert held == (scans - 5 if hold else 0)
    assert camera["cloud"]["scans_with_frame"] == 5 + held
    assert camera["image_path"]["frames"] == 5 and camera["image_path"]["frames_over_budget"] > 0
    assert report["counts"]["scans_with_rgb"] == scans  # matched, then left out by the budget


@pytest.mark.slow
def test_a_window_s_budget_starts_at_its_first_frame_in_both_paths(tmp_path: Path) -> None:
    # A --workers window: read from 0.3 s, keep 0.6-1.6 s (warm-up frames are fused only).
    models = {"adaptation_scans": 0, "image_rate_hz": 2.5}
    cfg = load_process_config(standin_config(tmp_path / "cfg", models=models))
    options = ProcessOptions(start_s=0.3, end_s=1.9, keep_s=(0.6, 1.6))
    report = process_log(SAMPLE, tmp_path / "run", cfg, options).report
    camera, scans = report["cameras"]["camera"], report["counts"]["scans"]
    cloud, image = camera["cloud"], camera["image_path"]
    taken = cloud["scans_with_frame"] - cloud["scans_with_held_frame"]
    # 1 s at 2.5 frames/s: both paths take the same 3 frames of the window; the warm-up
    # takes one more of its own (0.3 s), and none of its frames is counted.
    assert scans == 10 and taken == image["frames"] == 3
    assert cloud["frames_over_budget"] == image["frames_over_budget"] == scans - 3
    assert camera["timing_ms"]["rgb_segmentation"]["count"] == 3 + 1
