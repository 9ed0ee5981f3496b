"""Image, CompressedImage and CameraInfo decoding."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from semfuse_cli.frames import CameraInfo
from semfuse_cli.logs import DecodeError, encode
from semfuse_cli.logs.decode import (
    decode_camera_info,
    decode_compressed_image,
    decode_image,
    depth_from_image,
)
from semfuse_cli.logs.records import LogMessage

RNG = np.random.default_rng(1)
RGB = RNG.integers(0, 255, (5, 7, 3), dtype=np.uint8)


def _msg(data: Any, msgtype: str = "sensor_msgs/msg/Image") -> LogMessage:
    return LogMessage("/cam", msgtype, 10, data, 2)


@pytest.mark.parametrize(
    ("encoding", "pixels"),
    [
        ("rgb8", RGB),
        ("bgr8", RGB[..., ::-1]),
        ("rgba8", np.dstack([RGB, np.full((5, 7), 9, np.uint8)])),
        ("bgra8", np.dstack([RGB[..., ::-1], np.full((5, 7), 9, np.uint8)])),
    ],
)
@pytest.mark.parametrize("padding", [0, 3])
def test_colour_encodings_become_rgb(encoding: str, pixels: Any, padding: int) -> None:
    frame = decode_image(_msg(encode.image(10, "cam", pixels, encoding, row_padding=padding)))
    assert frame.encoding == "rgb8" and frame.source_encoding == encoding
    np.testing.assert_array_equal(frame.pixels, RGB)


@pytest.mark.parametrize(
    ("encoding", "dtype"),
    [("mono8", np.uint8), ("mono16", np.uint16), ("16UC1", np.uint16), ("32FC1", np.float32)],
)
def test_single_channel_encodings(encoding: str, dtype: type) -> None:
    pixels: NDArray[Any] = (np.arange(35).reshape(5, 7) * 3).astype(dtype)
    frame = decode_image(_msg(encode.image(10, "cam", pixels, encoding, row_padding=2)))
    assert frame.pixels.dtype == dtype
    np.testing.assert_array_equal(frame.pixels, pixels)


def test_big_endian_mono16_is_swapped() -> None:
    pixels = np.array([[1, 256, 4660]], np.uint16)
    msg = encode.image(10, "cam", pixels, "mono16")
    msg.data = pixels.astype(">u2").view(np.uint8).reshape(-1)
    msg.is_bigendian = 1
    assert decode_image(_msg(msg)).pixels.tolist() == [[1, 256, 4660]]


def test_depth_in_metres() -> None:
    mm = decode_image(_msg(encode.image(10, "d", np.array([[0, 1500]], np.uint16), "16UC1")))
    assert np.isnan(depth_from_image(mm).depth[0, 0])
    assert depth_from_image(mm).depth[0, 1] == pytest.approx(1.5)
    m = decode_image(_msg(encode.image(10, "d", np.array([[np.nan, 2.25]], np.float32), "32FC1")))
    depth = depth_from_image(m).depth
    assert np.isnan(depth[0, 0]) and depth[0, 1] == 2.25
    with pytest.raises(DecodeError, match="must be 16UC1"):
        depth_from_image(decode_image(_msg(encode.image(10, "c", RGB, "rgb8"))))


def test_step_disagreeing_with_size_is_an_error() -> None:
    msg = encode.image(10, "cam", RGB, "rgb8")
    msg.step = 10
    with pytest.raises(DecodeError, match="image size disagrees with its step"):
        decode_image(_msg(msg))
    msg = encode.image(10, "cam", RGB, "rgb8")
    msg.data = np.asarray(msg.data)[:-1]
    with pytest.raises(DecodeError, match="data has 104 bytes"):
        decode_image(_msg(msg))


def test_unknown_encoding_is_an_error() -> None:
    msg = encode.image(10, "cam", RGB, "rgb8")
    msg.encoding = "yuv422"
    with pytest.raises(DecodeError, match="unsupported image encoding 'yuv422'"):
        decode_image(_msg(msg))


def test_compressed_jpeg_png_and_16bit_png() -> None:
    smooth = np.zeros((16, 16, 3), np.uint8)
    smooth[..., 1] = 120
    jpeg = decode_compressed_image(
        _msg(
            encode.compressed_image(10, "c", smooth, "jpeg", 95), "sensor_msgs/msg/CompressedImage"
        )
    )
    assert jpeg.encoding == "rgb8"
    assert np.abs(jpeg.pixels.astype(int) - smooth).max() <= 2
    png = decode_compressed_image(
        _msg(encode.compressed_image(10, "c", RGB, "png"), "sensor_msgs/msg/CompressedImage")
    )
    np.testing.assert_array_equal(png.pixels, RGB)
    deep = np.array([[0, 1000, 65535]], np.uint16)
    raw16 = decode_compressed_image(
        _msg(encode.compressed_image(10, "c", deep, "png"), "sensor_msgs/msg/CompressedImage")
    )
    assert raw16.encoding == "mono16" and raw16.pixels.tolist() == deep.tolist()


def test_compressed_depth_transport_header() -> None:
    deep = np.array([[0, 1234]], np.uint16)
    ok, buf = cv2.imencode(".png", deep)
    assert ok
    msg = encode.compressed_image(10, "c", deep, "png")
    msg.format = "16UC1; compressedDepth png"
    msg.data = np.concatenate([np.zeros(12, np.uint8), buf.reshape(-1)])
    frame = decode_compressed_image(_msg(msg, "sensor_msgs/msg/CompressedImage"))
    assert frame.encoding == "16UC1"
    assert depth_from_image(frame).depth[0, 1] == pytest.approx(1.234)


def test_broken_compressed_data_is_an_error() -> None:
    msg = encode.compressed_image(10, "c", RGB, "jpeg")
    msg.data = np.asarray(msg.data)[:20]
    with pytest.raises(DecodeError, match="does not decode"):
        decode_compressed_image(_msg(msg, "sensor_msgs/msg/CompressedImage"))


def _info(model: str, d: list[float]) -> CameraInfo:
    k = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    return CameraInfo(
        0, "cam", 640, 480, model, k, np.array(d), np.eye(3), np.hstack([k, np.zeros((3, 1))])
    )


@pytest.mark.parametrize(
    ("model", "d"),
    [
        ("plumb_bob", [0.1, 0.01, 0.001, 0.002, 0.0003]),
        ("rational_polynomial", [0.1, 0.01, 0.001, 0.002, 0.0003, 0.2, 0.02, 0.002]),
        ("equidistant", [0.1, 0.01, 0.001, 0.0001]),
    ],
)
def test_camera_info_models(model: str, d: list[float]) -> None:
    info = decode_camera_info(
        _msg(encode.camera_info(_info(model, d)), "sensor_msgs/msg/CameraInfo")
    )
    assert info.distortion_model == model
    np.testing.assert_array_equal(info.d, d)
    assert info.k[0, 0] == 500.0 and info.p.shape == (3, 4) and info.r.shape == (3, 3)
    assert (info.width, info.height) == (640, 480)


def test_camera_info_errors() -> None:
    bad = encode.camera_info(_info("plumb_bob", [0.1, 0.2, 0.0, 0.0, 0.0]))
    bad.distortion_model = "fisheye62"
    with pytest.raises(DecodeError, match="unknown distortion model 'fisheye62'"):
        decode_camera_info(_msg(bad, "sensor_msgs/msg/CameraInfo"))
    short = encode.camera_info(_info("rational_polynomial", [0.1, 0.2, 0.0, 0.0, 0.1]))
    with pytest.raises(DecodeError, match="needs 8 coefficients, D has 5"):
        decode_camera_info(_msg(short, "sensor_msgs/msg/CameraInfo"))
    uncalibrated = encode.camera_info(_info("plumb_bob", [0.0] * 5))
    uncalibrated.k = np.zeros(9)
    with pytest.raises(DecodeError, match="uncalibrated camera"):
        decode_camera_info(_msg(uncalibrated, "sensor_msgs/msg/CameraInfo"))


def test_jpeg_decodes_reduced_in_the_dct_domain() -> None:
    left_right = np.zeros((32, 64, 3), np.uint8)
    left_right[:, 32:] = (200, 40, 10)
    msg = _msg(
        encode.compressed_image(10, "c", left_right, "jpeg", 95), "sensor_msgs/msg/CompressedImage"
    )
    half = decode_compressed_image(msg, reduction=2)
    assert half.pixels.shape == (16, 32, 3) and half.encoding == "rgb8"
    assert np.abs(half.pixels[:, :14].astype(int)).max() <= 6
    assert np.abs(half.pixels[:, 18:].astype(int) - (200, 40, 10)).max() <= 8
    png = _msg(encode.compressed_image(10, "c", RGB, "png"), "sensor_msgs/msg/CompressedImage")
    np.testing.assert_array_equal(decode_compressed_image(png, reduction=2).pixels, RGB)
