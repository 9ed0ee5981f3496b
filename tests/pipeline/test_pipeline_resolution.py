"""The working resolution: scaled frames and calibration stay consistent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from models_testdata import conv1x1_graph, write_manifest
from pipeline_testdata import SAMPLE, standin_config

from semfuse_cli.errors import ConfigError
from semfuse_cli.frames import CameraInfo, DepthFrame, ImageFrame
from semfuse_cli.geometry import CameraModel
from semfuse_cli.logs.decode import depth_from_image
from semfuse_cli.pipeline.config import load_process_config
from semfuse_cli.pipeline.resolution import (
    FrameScaler,
    ResolutionConfig,
    scale_camera_info,
    target_size,
)
from semfuse_cli.pipeline.run import ProcessOptions, process_log


def _info(width: int = 848, height: int = 480) -> CameraInfo:
    k = np.array([[425.8, 0.0, 423.1], [0.0, 425.3, 241.6], [0.0, 0.0, 1.0]])
    p = np.hstack([k, np.zeros((3, 1))])
    d = np.array([-0.0553, 0.0652, 0.00031, 0.00058, -0.0207])
    return CameraInfo(0, "cam", width, height, "plumb_bob", k, d, np.eye(3), p)


def test_target_size_keeps_the_aspect_and_never_upscales() -> None:
    assert target_size(848, 480, 424) == (424, 240)
    assert target_size(640, 512, 320) == (320, 256)
    assert target_size(320, 240, 424) == (320, 240)
    assert target_size(1600, 900, 0) == (1600, 900)


def test_scaled_intrinsics_project_to_the_scaled_pixel_centres() -> None:
    full = _info()
    half = scale_camera_info(full, 424, 240)
    assert (half.width, half.height) == (424, 240)
    np.testing.assert_allclose(half.k[0, 0], 425.8 / 2)
    np.testing.assert_allclose(half.k[0, 2], (423.1 + 0.5) / 2 - 0.5)
    np.testing.assert_array_equal(half.d, full.d)
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(-3, 3, 50), rng.uniform(-2, 2, 50), rng.uniform(4, 30, 50)])
    uv_full, _ = CameraModel.from_camera_info(full).project(pts)
    uv_half, _ = CameraModel.from_camera_info(half).project(pts)
    # pixel u of the full image is at (u + 0.5) / 2 - 0.5 in the half-size one
    np.testing.assert_allclose(uv_half, (uv_full + 0.5) / 2 - 0.5, atol=1e-9)


def test_frames_scale_with_area_averaging_and_nearest_depth() -> None:
    scaler = FrameScaler(424)
    rgb = ImageFrame(0, "cam", np.full((480, 848, 3), 7, np.uint8), "rgb8", "rgb8")
    out = scaler.image(rgb)
    assert out.pixels.shape == (240, 424, 3) and out.pixels.dtype == np.uint8
    assert np.all(out.pixels == 7)
    depth = np.full((480, 848), np.nan, np.float32)
    depth[:, :424] = 5.0
    small = scaler.depth(DepthFrame(0, "cam", depth))
    assert small.depth.shape == (240, 424)
    assert np.all(small.depth[:, :212] == 5.0) and np.all(np.isnan(small.depth[:, 213:]))
    thermal = ImageFrame(0, "th", np.full((512, 640), 30000, np.uint16), "mono16", "mono16")
    assert FrameScaler(320).image(thermal).pixels.dtype == np.uint16
    assert FrameScaler(0).image(rgb) is rgb


@pytest.mark.parametrize("encoding", ["16UC1", "32FC1"])
def test_depth_scaled_before_conversion_equals_converted_then_scaled(encoding: str) -> None:
    rng = np.random.default_rng(3)
    if encoding == "16UC1":
        raw: np.ndarray = rng.integers(0, 9000, (480, 848)).astype(np.uint16)
        raw[rng.random(raw.shape) < 0.2] = 0  # no return
    else:
        raw = rng.uniform(0.2, 9.0, (480, 848)).astype(np.float32)
        raw[rng.random(raw.shape) < 0.1] = np.nan
        raw[rng.random(raw.shape) < 0.1] = np.inf
        raw[rng.random(raw.shape) < 0.1] = -1.0
    image = ImageFrame(5, "depth", raw, encoding, encoding)
    scaler = FrameScaler(424)
    late = scaler.depth(depth_from_image(image))
    early = depth_from_image(scaler.depth_image(image))
    assert early.depth.shape == (240, 424)
    np.testing.assert_array_equal(early.depth, late.depth)  # NaN where NaN, equal elsewhere
    assert (early.stamp_ns, early.frame_id) == (5, "depth")
    assert FrameScaler(0).depth_image(image) is image


def test_config_rejects_tiny_widths() -> None:
    with pytest.raises(ConfigError, match=r"resolution\.rgb_max_width"):
        ResolutionConfig(rgb_max_width=8)


def test_native_width_runs_a_model_with_a_large_input(tmp_path: Path) -> None:
    """``resolution.rgb_max_width: 0`` (native frames) with a segmenter whose input is
    larger than the camera's frames: the scores come back at the frame's size."""
    rng = np.random.default_rng(0)
    big = conv1x1_graph(
        tmp_path / "big" / "model.onnx",
        rng.normal(0, 1, (15, 3)).astype(np.float32),
        np.zeros(15, np.float32),
        576,
        1024,
    )
    manifest = write_manifest(
        big.parent / "manifest.yaml",
        """\
        role: image_segmentation
        input: {width: 1024, height: 576}
        label_map: {0: road, 1: sidewalk, 2: building, 3: barrier, 4: pole, 5: traffic_sign,
                    6: vegetation, 7: terrain, 8: sky, 9: person, 10: bicycle, 11: car,
                    12: truck, 13: water, 14: other_object}
        """,
    )
    cfg = standin_config(
        tmp_path,
        models={"rgb_segmentation": str(manifest)},
        resolution={"rgb_max_width": 0},
        output={"videos": False},
    )
    summary = process_log(
        SAMPLE, tmp_path / "run", load_process_config(cfg), ProcessOptions(max_scans=2)
    )
    counts = summary.report["counts"]
    assert summary.report["status"] == "complete"
    assert counts["scans"] == 2 and counts["image_frames_processed"] >= 1
    assert counts["points_in_camera_fov"] > 0
