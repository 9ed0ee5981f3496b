"""Rig settings: presets, the YAML ``rig`` / ``camera`` / ``cameras`` keys, and their errors."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from semfuse_cli.cli import main
from semfuse_cli.sim import SimConfigError
from semfuse_cli.sim.config import CameraConfig, Extrinsic, SimConfig, preset_config
from semfuse_cli.sim.sensor_config import renamed


def test_the_yaml_rig_key_gives_the_presets_sensors() -> None:
    for rig in ("default", "paper", "surround"):
        preset = preset_config(rig=rig)
        cfg = SimConfig.from_dict({"rig": rig})
        assert (cfg.rig, cfg.cameras, cfg.platform, cfg.lidar, cfg.thermal) == (
            rig,
            preset.cameras,
            preset.platform,
            preset.lidar,
            preset.thermal,
        )
    assert SimConfig.from_dict({}) == SimConfig()


def test_cameras_start_from_the_rigs_camera_of_that_name() -> None:
    cfg = SimConfig.from_dict(
        {
            "rig": "paper",
            "platform": {"speed_mps": 5.0},
            "cameras": [{"name": "cam_upper", "rate_hz": 15.0}, {"name": "cam_side"}],
        }
    )
    upper, side = cfg.cameras
    paper = preset_config(rig="paper").cameras[0]
    assert upper == replace(paper, rate_hz=15.0)
    assert cfg.platform.speed_mps == 5.0 and cfg.platform.kind == "uav"
    assert (side.color_topic, side.depth_info_topic, side.frame_id) == (
        "/cam_side/color/image_raw/compressed",
        "/cam_side/aligned_depth_to_color/camera_info",
        "cam_side_color_optical_frame",
    )
    assert [(e.parent, e.child) for e in side.extrinsics] == [
        ("base_link", "cam_side_link"),
        ("cam_side_link", "cam_side_color_optical_frame"),
    ]


def test_a_renamed_camera_takes_the_new_names() -> None:
    cfg = SimConfig.from_dict({"camera": {"name": "front", "jpeg_quality": 70}})
    cam = cfg.camera
    assert (cam.name, cam.info_topic, cam.frame_id, cam.jpeg_quality) == (
        "front",
        "/front/color/camera_info",
        "front_color_optical_frame",
        70,
    )
    assert cam.extrinsics[0].child == "front_link" and cam.extrinsics[0].rpy_deg[1] == 45.0
    kept = renamed(replace(CameraConfig(), color_topic="/rgb/jpeg"), "b")
    assert (kept.color_topic, kept.info_topic) == ("/rgb/jpeg", "/b/color/camera_info")


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"rig": "tripod"}, r"rig must be one of default, paper, surround; got 'tripod'"),
        (
            {"rig": "paper", "camera": {"rate_hz": 15.0}},
            r"rig paper has 2 \(cam_upper, cam_lower\)",
        ),
        ({"camera": {}, "cameras": []}, r"camera and cameras are both set"),
        ({"cameras": []}, r"cameras must be a non-empty list"),
        ({"cameras": ["cam"]}, r"cameras\[0\] must be a mapping"),
        ({"cameras": [{"name": "a"}, {"name": "a"}]}, r"camera name 'a' is used twice"),
        ({"cameras": [{"name": "thermal"}]}, r"cameras\[thermal\].name 'thermal' is taken"),
        ({"cameras": [{"name": "2cam"}]}, r"camera name '2cam' must start with a letter"),
        ({"cameras": [{"name": "a", "rate": 3}]}, r"cameras\[0\].rate is not a known setting"),
        (
            {"cameras": [{"name": "a", "jpeg_quality": 0}]},
            r"cameras\[a\].jpeg_quality must lie in \[1, 100\]",
        ),
        (
            {
                "cameras": [
                    {"name": "a", "color_topic": "/b/color/image_raw/compressed"},
                    {"name": "b"},
                ]
            },
            r"topic '/b/color/image_raw/compressed' is used twice",
        ),
        (
            {"cameras": [{"name": "a", "frame_id": "b_color_optical_frame"}, {"name": "b"}]},
            r"frame_id 'b_color_optical_frame' is used twice",
        ),
    ],
)
def test_bad_rig_settings_name_the_key(data: dict[str, Any], match: str) -> None:
    with pytest.raises(SimConfigError, match=match):
        SimConfig.from_dict(data)


def test_one_link_placed_twice_is_an_error() -> None:
    a = CameraConfig(name="a")
    b = CameraConfig(
        name="b",
        extrinsics=(
            Extrinsic("base_link", "a_link", (0.0, 0.0, 0.3)),
            Extrinsic("a_link", "b_color_optical_frame"),
        ),
    )
    with pytest.raises(SimConfigError, match=r"the TF frame 'a_link' is placed twice"):
        SimConfig(cameras=(a, b))
    with pytest.raises(SimConfigError, match="cameras must list at least one camera"):
        SimConfig(cameras=())


def test_the_paper_rig_has_no_car_lidar() -> None:
    with pytest.raises(SimConfigError, match="rig paper is the paper's UAV"):
        preset_config(rig="paper", lidar="hdl-64")
    car = preset_config(rig="surround", lidar="hdl-64")
    assert car.lidar.model == "HDL-64E" and car.lidar.extrinsics[0].xyz[2] > 1.8


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    return int(done.value.code or 0), capsys.readouterr().err


def test_the_cli_rig_and_the_configs_rig_must_agree(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "sim.yaml"
    config.write_text("rig: surround\n")
    out = str(tmp_path / "x.mcap")
    code, err = _run(["simulate", out, "--rig", "paper", "--config", str(config)], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "--rig paper and the config's rig: surround disagree" in err
    code, err = _run(["simulate", out, "--rig", "tripod"], capsys)
    assert code == 2 and "rig must be one of default, paper, surround" in err
    config.write_text("- rig\n")
    code, err = _run(["simulate", out, "--config", str(config)], capsys)
    assert code == 2 and "must be a mapping of settings, got list" in err
    assert not (tmp_path / "x.mcap").exists()
