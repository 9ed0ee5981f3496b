"""A run over a rig of two RGB-D cameras: both fused, each with its flags, videos and row."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pipeline_testdata import SAMPLE, SAMPLE_MAP, standin_config

from semfuse_cli.cli import main
from semfuse_cli.io.ply import read_ply
from semfuse_cli.logs import open_log
from semfuse_cli.logs.write import open_writer

pytestmark = pytest.mark.slow
SECONDS = 0.95  # of the sample flight: 10 scans
FRAME = "camera_color_optical_frame"


def _second_camera(msg_topic: str, data: Any) -> tuple[str, Any] | None:
    """The copy of a camera message as the second camera's (``/cam2/...``, its own frame)."""
    if not msg_topic.startswith("/camera/"):
        return None
    header = dataclasses.replace(data.header, frame_id="cam2_" + data.header.frame_id)
    return "/cam2/" + msg_topic[len("/camera/") :], dataclasses.replace(data, header=header)


def _with_cam2_tf(data: Any) -> Any:
    """/tf_static with the second camera's frames beside the first's."""
    extra = [
        dataclasses.replace(t, child_frame_id="cam2_" + t.child_frame_id)
        for t in data.transforms
        if t.child_frame_id.startswith("camera_") and t.child_frame_id != "camera_link"
    ]
    extra = [
        dataclasses.replace(
            t, header=dataclasses.replace(t.header, frame_id="cam2_" + t.header.frame_id)
        )
        if t.header.frame_id.startswith("camera_") and t.header.frame_id != "camera_link"
        else t
        for t in extra
    ]
    return dataclasses.replace(data, transforms=[*data.transforms, *extra])


def _rig_log(dst: Path, *, drop_cam2_info: bool = False) -> Path:
    with open_log(SAMPLE) as log, open_writer(dst, "mcap") as writer:
        assert log.start_ns is not None
        end = log.start_ns + int(SECONDS * 1e9)
        for msg in log.messages(None, None, end):
            data = _with_cam2_tf(msg.data) if msg.topic == "/tf_static" else msg.data
            latched = msg.topic == "/tf_static"
            writer.write(msg.topic, msg.msgtype, msg.log_time_ns, data, latched=latched)
            copy = _second_camera(msg.topic, msg.data)
            if copy is not None and not (drop_cam2_info and copy[0].endswith("camera_info")):
                writer.write(copy[0], msg.msgtype, msg.log_time_ns, copy[1])
    return dst


def _run(capsys: pytest.CaptureFixture[str], *args: str | Path) -> tuple[int, str]:
    with pytest.raises(SystemExit) as done:
        main([str(a) for a in args])
    code = done.value.code
    return (0 if code is None else int(code)), capsys.readouterr().err


def test_two_cameras_are_fused_with_their_own_flags_videos_and_rows(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = _rig_log(tmp_path / "rig.mcap")
    config = standin_config(tmp_path / "cfg", models={"adaptation_scans": 0})
    run = tmp_path / "run"
    code, err = _run(
        capsys, "process", log, "-o", run, "-c", config, "-q", "--set", "output.image_rate_hz=10"
    )
    assert code == 0, err
    report = json.loads((run / "run.json").read_text())
    cams = report["cameras"]
    assert set(cams) == {"camera", "cam2", "thermal"}
    # Equal ranks: the first camera is the first name (/cam2 before /camera).
    assert (cams["cam2"]["key"], cams["camera"]["key"]) == ("rgb", "rgb@camera")
    assert cams["cam2"]["frame_id"] == "cam2_" + FRAME
    assert cams["cam2"]["depth"] == "/cam2/aligned_depth_to_color/image_raw"
    assert cams["cam2"]["cloud"]["scans_with_frame"] == report["counts"]["scans"]
    # The same images from the same pose: the second camera sees what the first sees.
    assert cams["cam2"]["cloud"]["points_in_fov"] == cams["camera"]["cloud"]["points_in_fov"] > 0
    assert cams["cam2"]["image_path"]["frames"] == cams["camera"]["image_path"]["frames"] > 0
    assert cams["cam2"]["image"] == "/cam2/color/image_raw/compressed"
    assert "rgb_segmentation" in cams["cam2"]["timing_ms"]
    videos = sorted(p.name for p in (run / "videos").iterdir())
    assert "fused_mask_cam2.mp4" in videos and "fused_mask_camera.mp4" in videos
    assert "thermal_detections.mp4" in videos
    cloud = read_ply(next((run / "clouds").glob("scan_*.ply")))
    assert (cloud["in_fov_cam2"] == cloud["in_fov_camera"]).all()
    assert not np.any((cloud["visible_cam2"] != 0) & (cloud["in_fov_cam2"] == 0))
    assert ((cloud["in_fov"] != 0) == (cloud["in_fov_camera"] != 0)).all()
    code, err = _run(capsys, "evaluate", run, "--ground-truth", SAMPLE_MAP)
    assert code == 0, err
    rows = {s["name"] for s in json.loads((run / "report.json").read_text())["cameras"]}
    # Each RGB camera's FoV is the whole FoV here (the same images): their rows would repeat
    # the FoV rows and are left out; the thermal camera sees less and has its rows.
    assert {"fused@thermal", "image@thermal"} <= rows
    assert not rows & {"fused@camera", "fused@cam2", "image@cam2"}


def test_a_camera_without_camera_info_messages_is_skipped_with_a_note(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = _rig_log(tmp_path / "rig.mcap", drop_cam2_info=True)
    config = standin_config(
        tmp_path / "cfg", models={"adaptation_scans": 0}, output={"videos": False}
    )
    run = tmp_path / "run"
    code, err = _run(capsys, "process", log, "-o", run, "-c", config, "-q")
    assert code == 0, err
    report = json.loads((run / "run.json").read_text())
    assert set(report["cameras"]) == {"camera", "thermal"}
    assert (
        "rgb: /cam2/color/image_raw/compressed not used: no CameraInfo topic beside it (name "
        "one with --topic rgb_info=TOPIC to use it)" in report["notes"]
    )
    assert report["topics"]["depth"] == "/camera/aligned_depth_to_color/image_raw"
