"""Damaged logs and messages that declare more than they hold: each one clean error (or a
counted drop), never a traceback, never a decoder that allocates what a header claims."""

from __future__ import annotations

import resource
import struct
import time
import zlib
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from _logdata import T0, camera_info, write_noise_log, write_sample_log

from semfuse_cli.cli import main
from semfuse_cli.frames import ImageFrame
from semfuse_cli.logs import (
    CorruptLogError,
    DecodeError,
    ImageBounds,
    decode_message,
    encode,
    open_log,
    open_writer,
)
from semfuse_cli.logs.decode import compressed_size, decode_camera_info, decode_pointcloud2
from semfuse_cli.logs.records import LogMessage


def _png_chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def png_bomb(width: int, height: int) -> bytes:
    """A valid PNG signature and IHDR declaring ``width x height`` RGB, a tiny IDAT."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    idat = zlib.compress(bytes(1 + 3 * 64) * 64)
    return (
        b"\x89PNG\r\n\x1a\n"
        + _png_chunk(b"IHDR", ihdr)
        + _png_chunk(b"IDAT", idat)
        + _png_chunk(b"IEND", b"")
    )


def _compressed(data: bytes, fmt: str = "png", frame_id: str = "cam") -> LogMessage:
    msg = encode.compressed_image(T0, frame_id, np.zeros((2, 2, 3), np.uint8), "png")
    msg.data = np.frombuffer(data, np.uint8).copy()
    msg.format = fmt
    return LogMessage("/camera/image/compressed", "sensor_msgs/msg/CompressedImage", T0, msg, 2)


def _shape(msg: LogMessage, bounds: ImageBounds | None = None) -> tuple[int, ...]:
    frame = decode_message(msg) if bounds is None else decode_message(msg, bounds)
    assert isinstance(frame, ImageFrame)
    return tuple(frame.pixels.shape)


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux


def test_a_png_bomb_in_a_log_is_rejected_before_decoding(tmp_path: Path) -> None:
    path = tmp_path / "bomb.mcap"
    bomb = _compressed(png_bomb(30000, 30000))
    with open_writer(path, "mcap") as w:
        w.write(bomb.topic, bomb.msgtype, T0, bomb.data)
    with open_log(path) as log:
        (msg,) = list(log.messages())
    before, start = _peak_mb(), time.perf_counter()
    with pytest.raises(DecodeError, match=r"declares 30000x30000 = 900\.0 Mpx, more than"):
        decode_message(msg)
    assert time.perf_counter() - start < 0.5
    assert _peak_mb() - before < 100  # a decode would have taken 2.7 GB


def test_the_cap_and_the_camera_info_bound_the_header() -> None:
    ok, buf = cv2.imencode(".png", np.zeros((48, 64, 3), np.uint8))
    assert ok
    msg = _compressed(buf.tobytes())
    assert _shape(msg) == (48, 64, 3)
    with pytest.raises(DecodeError, match="CameraInfo of frame 'cam' says 640x480"):
        decode_message(msg, ImageBounds(sizes={"cam": (640, 480)}))
    assert _shape(msg, ImageBounds(sizes={"other": (640, 480)})) == (48, 64, 3)
    with pytest.raises(DecodeError, match=r"max_image_megapixels \(0\.001\)"):
        decode_message(msg, ImageBounds(max_pixels=1000))


@pytest.mark.parametrize("progressive", [False, True])
def test_jpeg_sizes_are_read_from_the_frame_header(progressive: bool) -> None:
    pixels = np.random.default_rng(0).integers(0, 255, (40, 72, 3), np.uint8)
    params = [cv2.IMWRITE_JPEG_PROGRESSIVE, int(progressive)]
    ok, buf = cv2.imencode(".jpg", pixels, params)
    assert ok
    data = bytearray(buf.tobytes())
    assert compressed_size(data) == (72, 40)
    sof = next(i for i in range(2, len(data)) if data[i] == 0xFF and data[i + 1] in (0xC0, 0xC2))
    data[sof + 5 : sof + 9] = struct.pack(">HH", 60000, 60000)
    with pytest.raises(DecodeError, match="declares 60000x60000"):
        decode_message(_compressed(bytes(data), "jpeg"))


def test_compressed_depth_is_bounded_after_its_config_header() -> None:
    msg = _compressed(bytes(12) + png_bomb(20000, 20000), "16UC1; compressedDepth png")
    with pytest.raises(DecodeError, match="declares 20000x20000"):
        decode_message(msg)


def test_data_without_an_image_header_is_an_error() -> None:
    with pytest.raises(DecodeError, match="no PNG or JPEG header"):
        decode_message(_compressed(b"GIF89a" + bytes(64)))


def _raw_image(width: int, height: int, step: int, size: int) -> LogMessage:
    msg = encode.image(T0, "cam", np.zeros((2, 2, 3), np.uint8), "rgb8")
    msg.width, msg.height, msg.step = width, height, step
    msg.data = np.zeros(size, np.uint8)
    return LogMessage("/camera/image_raw", "sensor_msgs/msg/Image", T0, msg, 2)


def test_raw_images_must_hold_height_times_step_bytes() -> None:
    assert _shape(_raw_image(4, 3, 12, 36)) == (3, 4, 3)
    with pytest.raises(DecodeError, match=r"data has 48 bytes \(height x step = 36\)"):
        decode_message(_raw_image(4, 3, 12, 48))
    with pytest.raises(DecodeError, match="declares 30000x30000"):
        decode_message(_raw_image(30000, 30000, 90000, 36))


def _cloud(**changes: Any) -> LogMessage:
    xyz = np.arange(1, 25, dtype=np.float32).reshape(8, 3)
    fields = {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], "t": np.arange(8, dtype=np.uint32)}
    cloud = encode.pointcloud2(T0, "lidar", fields, 1, 8)
    for key, value in changes.items():
        setattr(cloud, key, value)
    return LogMessage("/points", "sensor_msgs/msg/PointCloud2", T0, cloud, 2)


def test_a_point_step_that_still_fits_the_fields_is_an_error() -> None:
    assert decode_pointcloud2(_cloud()).num_valid == 8  # 16-byte points, 128-byte rows
    with pytest.raises(DecodeError, match="rows disagree with point_step: 8 points of 12"):
        decode_pointcloud2(_cloud(point_step=12, fields=_cloud().data.fields[:3]))
    with pytest.raises(DecodeError, match=r"field 't' spans bytes 12-16 of each point"):
        decode_pointcloud2(_cloud(point_step=14, row_step=112, data=np.zeros(112, np.uint8)))
    with pytest.raises(DecodeError, match="longer than width x height x point_step"):
        decode_pointcloud2(_cloud(width=6, row_step=96))
    with pytest.raises(DecodeError, match="8x1 points of 0 bytes"):
        decode_pointcloud2(_cloud(point_step=0, row_step=0))


def _camera_info_msg(**matrices: Any) -> LogMessage:
    msg = encode.camera_info(camera_info(T0))
    for key, value in matrices.items():
        setattr(msg, key, np.asarray(value, np.float64))
    return LogMessage("/camera/camera_info", "sensor_msgs/msg/CameraInfo", T0, msg, 2)


@pytest.mark.parametrize("name", ["k", "d", "p"])
def test_a_camera_info_with_nan_is_an_error(name: str) -> None:
    values = np.asarray(getattr(_camera_info_msg().data, name), np.float64).copy()
    values[1] = np.nan
    with pytest.raises(DecodeError, match=rf"{name.upper()} holds non-finite values"):
        decode_camera_info(_camera_info_msg(**{name: values}))


# --------------------------------------------------------------------------- damaged logs


def _mcap_chunk_records(path: Path) -> tuple[int, int, int]:
    """(offset of the first chunk, of its compressed records, their length)."""
    from mcap.reader import make_reader

    with path.open("rb") as fh:
        ci = make_reader(fh).get_summary().chunk_indexes[0]  # type: ignore[union-attr]
    head = 1 + 8 + 8 + 8 + 8 + 4  # opcode, length, start, end, size, crc
    data = path.read_bytes()
    (n,) = struct.unpack_from("<I", data, ci.chunk_start_offset + head)
    pos = ci.chunk_start_offset + head + 4 + n
    (length,) = struct.unpack_from("<Q", data, pos)
    return ci.chunk_start_offset, pos + 8, length


def _zero(path: Path, offset: int, size: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset : offset + size] = bytes(len(data[offset : offset + size]))
    path.write_bytes(bytes(data))


def _info(path: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> tuple[int, str]:
    with pytest.raises(SystemExit) as exc:
        main(["info", str(path), *extra])
    code = exc.value.code
    return (code if isinstance(code, int) else 1), capsys.readouterr().err


def test_a_damaged_zstd_chunk_is_a_damage_error_in_every_reader(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "z.mcap"
    write_noise_log(path, "mcap", count=40)
    chunk, offset, length = _mcap_chunk_records(path)
    _zero(path, offset, min(4096, length))  # the zstd frame header among them
    code, err = _info(path, capsys)
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"semfuse: error: {path}: the log is damaged (")
    assert "rerun with --skip-corrupt" in err
    with (
        pytest.raises(
            CorruptLogError, match=rf"the zstd chunk at offset {chunk} does not decompress"
        ),
        open_log(path, mcap_library=True) as log,
    ):
        list(log.messages())


def _bag_chunk_data(path: Path) -> tuple[int, int]:
    """Offset and length of the first lz4 chunk's compressed data in a ROS 1 bag."""
    data = path.read_bytes()
    pos = len(b"#ROSBAG V2.0\n")
    while pos < len(data):
        (hlen,) = struct.unpack_from("<I", data, pos)
        header = data[pos + 4 : pos + 4 + hlen]
        (dlen,) = struct.unpack_from("<I", data, pos + 4 + hlen)
        body = pos + 8 + hlen
        if b"op=\x05" in header and b"compression=lz4" in header:
            return body, dlen
        pos = body + dlen
    raise AssertionError("no lz4 chunk")


@pytest.mark.parametrize("skip", [False, True])
def test_a_zeroed_lz4_chunk_of_a_bag_is_a_damage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], skip: bool
) -> None:
    path = tmp_path / "z.bag"
    write_sample_log(path, "bag", scans=10)
    body, length = _bag_chunk_data(path)
    _zero(path, body + 16, min(4096, length - 32))  # inside the lz4 frame
    code, err = _info(path, capsys, *(["--skip-corrupt"] if skip else []))
    if skip:
        assert code == 0 and err == ""
        return
    assert code == 2 and err.count("\n") == 1
    assert "LZ4F_decompress failed" in err and "rerun with --skip-corrupt" in err


def test_a_damaged_ros2_database_is_a_damage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "bag"
    write_sample_log(folder, "ros2", scans=40)
    (db,) = folder.glob("*.db3")
    _zero(db, db.stat().st_size - 4096, 4096)
    code, err = _info(folder, capsys)
    assert code == 2 and err.count("\n") == 1 and "malformed" in err and str(folder) in err


def test_a_summary_record_longer_than_the_file_is_a_damage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A damaged length makes rosbags' MCAP reader allocate what the length says."""
    path = tmp_path / "s.mcap"
    write_sample_log(path, "mcap", scans=2)
    data = bytearray(path.read_bytes())
    footer = len(data) - 8 - 29  # the magic, after the footer record (opcode, length, 20 B)
    (summary_start,) = struct.unpack_from("<Q", data, footer + 9)
    struct.pack_into("<Q", data, summary_start + 1, 0xFFFF_FFFF_FFFF_FF00)
    path.write_bytes(bytes(data))
    code, err = _info(path, capsys)
    assert code == 2 and err.count("\n") == 1
    assert "a record declares a length larger than the file can hold" in err
