"""Simulator settings: the paper's defaults, presets, and every validation error."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import pytest

from semfuse_cli.errors import ConfigError
from semfuse_cli.sim import SimConfigError
from semfuse_cli.sim.config import (
    CameraConfig,
    Extrinsic,
    LidarConfig,
    PinholeConfig,
    PlatformConfig,
    SceneConfig,
    SimConfig,
    preset_config,
)
from semfuse_cli.sim.rig import build_rig


def test_defaults_are_the_papers_platform() -> None:
    cfg = SimConfig()
    assert (cfg.lidar.beams, cfg.lidar.columns, cfg.lidar.rate_hz) == (128, 1024, 10.0)
    assert cfg.lidar.beam_altitudes_deg[0] == 45.0 and cfg.lidar.beam_altitudes_deg[-1] == -45.0
    cam, th = cfg.camera.intrinsics, cfg.thermal.intrinsics
    assert (cam.width, cam.height, cfg.camera.rate_hz) == (848, 480, 30.0)
    assert (th.width, th.height, cfg.thermal.rate_hz) == (640, 512, 9.0)
    assert cfg.odometry.rate_hz == 100.0 and cfg.platform.kind == "uav"
    assert cfg.lidar.period_ns == 100_000_000 and cfg.camera.period_ns == 33_333_333
    assert cfg.duration_ns == 10_000_000_000


def test_tf_static_has_the_driver_frame_chains() -> None:
    edges = {
        (t.parent_frame_id, t.child_frame_id) for t in build_rig(SimConfig()).static_transforms
    }
    assert edges == {
        ("base_link", "os_sensor"),
        ("os_sensor", "os_lidar"),
        ("base_link", "camera_link"),
        ("camera_link", "camera_color_optical_frame"),
        ("base_link", "thermal_link"),
        ("thermal_link", "thermal_optical_frame"),
    }
    no_thermal = build_rig(preset_config(thermal=False)).static_transforms
    assert "thermal_optical_frame" not in {t.child_frame_id for t in no_thermal}


def test_cameras_look_forward_and_down() -> None:
    rig = build_rig(SimConfig())
    optical_axis = rig.t_base_camera[:3, 2]
    assert optical_axis[0] > 0.5 and optical_axis[2] < -0.5  # 45 deg down, ahead
    assert rig.t_base_camera[:3, 0] == pytest.approx([0.0, -1.0, 0.0], abs=1e-9)  # x right


def test_preset_flags() -> None:
    cfg = preset_config(duration_s=3.0, seed=5, fmt="bag", columns=2048, thermal=False)
    assert (cfg.duration_s, cfg.seed, cfg.format, cfg.lidar.columns) == (3.0, 5, "bag", 2048)
    assert not cfg.thermal.enabled and cfg.camera.enabled
    car = preset_config(lidar="hdl-64")
    assert car.lidar.topic == "/velodyne_points" and car.lidar.frame_id == "velodyne"


def test_from_dict_reads_sections_and_lists() -> None:
    cfg = SimConfig.from_dict(
        {
            "duration_s": 2.5,
            "lidar": {"columns": 512, "beam_altitudes_deg": [10.0, 0.0, -10.0]},
            "camera": {
                "intrinsics": {
                    "width": 100,
                    "height": 50,
                    "fx": 50.0,
                    "fy": 50.0,
                    "cx": 50.0,
                    "cy": 25.0,
                }
            },
            "thermal": {
                "extrinsics": [
                    {
                        "parent": "base_link",
                        "child": "thermal_optical_frame",
                        "rpy_deg": [-90, 0, -90],
                    }
                ]
            },
        }
    )
    assert cfg.lidar.beam_altitudes_deg == (10.0, 0.0, -10.0) and cfg.lidar.columns == 512
    assert cfg.camera.intrinsics.width == 100
    assert cfg.thermal.extrinsics[0].rpy_deg == (-90, 0, -90)


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: SimConfig(duration_s=0.0), r"duration_s must be > 0"),
        (lambda: SimConfig(format="zip"), r"format must be one of mcap, bag, ros2"),  # type: ignore[arg-type]
        (lambda: LidarConfig(columns=700), r"lidar.columns must be one of 512, 1024, 2048"),
        (lambda: LidarConfig(beam_altitudes_deg=(0.0, 5.0)), r"must decrease from row 0"),
        (lambda: LidarConfig(rate_hz=-1.0), r"lidar.rate_hz must be > 0"),
        (
            lambda: LidarConfig(extrinsics=(Extrinsic("base_link", "x"),)),
            r"lidar.extrinsics must be a chain base_link -> ... -> os_lidar; got base_link -> x",
        ),
        (lambda: CameraConfig(jpeg_quality=0), r"camera.jpeg_quality must lie in \[1, 100\]"),
        (
            lambda: CameraConfig(intrinsics=PinholeConfig(64, 48, 40, 40, 99, 24)),
            r"camera.intrinsics.cx must be <= 64",
        ),
        (lambda: SceneConfig(blocks=(0, 2)), r"scene.blocks\[0\] must lie in"),
        (lambda: SceneConfig(block_size_m=(80.0, 40.0)), r"scene.block_size_m must be"),
        (lambda: PlatformConfig(kind="boat"), r"platform.kind must be one of uav, car"),  # type: ignore[arg-type]
        (
            lambda: SimConfig(platform=PlatformConfig(route_origin_block=(3, 0))),
            r"does not fit the scene.blocks grid \(3, 3\)",
        ),
        (lambda: SimConfig(seed=True), r"seed must be an integer"),
        (
            lambda: SimConfig.from_dict({"lidar": {"colums": 512}}),
            r"lidar.colums is not a known setting; lidar accepts: model, ",
        ),
        (lambda: SimConfig.from_dict({"sensors": {}}), r"sensors is not a known simulator setting"),
        (lambda: SimConfig.from_dict({"lidar": 5}), r"lidar must be a mapping"),
        (
            lambda: SimConfig.from_dict({"camera": {"intrinsics": {"width": 5, "w": 1}}}),
            r"camera.intrinsics must be a mapping with keys width, height",
        ),
        (lambda: preset_config(lidar="vlp-16"), r"lidar must be one of os0-128, hdl-64"),
        (lambda: preset_config(columns=4096), r"columns must be one of 512, 1024, 2048"),
    ],
)
def test_bad_values_name_the_key(build: Any, match: str) -> None:
    with pytest.raises(SimConfigError, match=match) as err:
        build()
    assert isinstance(err.value, ConfigError)


def test_frame_ids_must_differ() -> None:
    base = SimConfig()
    camera = replace(
        base.camera, frame_id="os_lidar", extrinsics=(Extrinsic("base_link", "os_lidar"),)
    )
    with pytest.raises(SimConfigError, match="must differ"):
        replace(base, cameras=(camera,))
