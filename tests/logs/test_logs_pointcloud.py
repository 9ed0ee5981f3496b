"""PointCloud2 decoding: layouts, datatypes, endianness, padding and time fields."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from semfuse_cli.logs import DecodeError, encode
from semfuse_cli.logs.decode import decode_pointcloud2
from semfuse_cli.logs.records import LogMessage
from semfuse_cli.sim.lidar import OUSTER_OFFSETS, OUSTER_POINT_STEP

STAMP = 1_600_000_000_500_000_000


def _msg(cloud: Any) -> LogMessage:
    return LogMessage("/points", "sensor_msgs/msg/PointCloud2", STAMP, cloud, 2)


def _xyz(n: int) -> NDArray[np.float32]:
    return np.arange(n * 3, dtype=np.float32).reshape(n, 3) + 1


def _fields(xyz: NDArray[np.float32], **extra: NDArray[Any]) -> dict[str, NDArray[Any]]:
    return {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], **extra}


@pytest.mark.parametrize("bigendian", [False, True])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_xyz_any_dtype_and_endianness(bigendian: bool, dtype: type) -> None:
    xyz = _xyz(6)
    fields: dict[str, NDArray[Any]] = {k: v.astype(dtype) for k, v in _fields(xyz).items()}
    scan = decode_pointcloud2(
        _msg(encode.pointcloud2(STAMP, "l", fields, 1, 6, bigendian=bigendian))
    )
    np.testing.assert_array_equal(scan.xyz, xyz)
    assert scan.xyz.dtype == np.float32 and scan.shape is None and scan.num_valid == 6


def test_ouster_layout_with_padding_and_reflectivity_fallback() -> None:
    n = 8
    xyz = _xyz(n)
    fields = _fields(
        xyz,
        intensity=np.zeros(n, np.float32),
        t=np.arange(n, dtype=np.uint32) * 1000,
        reflectivity=np.arange(n, dtype=np.uint16) * 10,
        ring=np.array([0, 0, 0, 0, 1, 1, 1, 1], np.uint16),
        ambient=np.ones(n, np.uint16),
        range=np.full(n, 5000, np.uint32),
    )
    cloud = encode.pointcloud2(
        STAMP, "os_lidar", fields, 2, 4, offsets=OUSTER_OFFSETS, point_step=OUSTER_POINT_STEP
    )
    assert cloud.point_step == 48
    scan = decode_pointcloud2(_msg(cloud))
    assert scan.shape == (2, 4)
    np.testing.assert_array_equal(scan.xyz, xyz)
    # All-zero intensity (low-bandwidth profile): reflectivity stands in.
    np.testing.assert_array_equal(scan.intensity, np.arange(n) * 10.0)
    assert scan.time_offset_ns is not None
    np.testing.assert_array_equal(scan.time_offset_ns, np.arange(n) * 1000)
    assert scan.ring is not None and scan.ring.tolist() == [0, 0, 0, 0, 1, 1, 1, 1]
    assert set(scan.fields) == {"intensity", "t", "reflectivity", "ring", "ambient", "range"}
    assert scan.fields["range"].dtype == np.uint32


def test_invalid_returns_are_masked_in_place() -> None:
    xyz = _xyz(6)
    xyz[1] = 0.0
    xyz[2, 0] = np.nan
    xyz[4, 2] = np.inf
    scan = decode_pointcloud2(_msg(encode.pointcloud2(STAMP, "l", _fields(xyz), 2, 3)))
    assert scan.valid.tolist() == [True, False, False, True, False, True]
    assert scan.xyz.shape == (6, 3) and scan.shape == (2, 3)


def test_non_finite_intensity_reads_as_finite_and_the_message_is_untouched() -> None:
    xyz = _xyz(4)
    raw = np.array([1.5, np.nan, np.inf, -np.inf], np.float32)
    cloud = encode.pointcloud2(STAMP, "l", _fields(xyz, intensity=raw), 2, 2)
    before = bytes(np.asarray(cloud.data))
    scan = decode_pointcloud2(_msg(cloud))
    big = np.finfo(np.float32).max
    np.testing.assert_array_equal(scan.intensity, [1.5, 0.0, big, -big])
    assert scan.intensity.dtype == np.float32
    assert bytes(np.asarray(cloud.data)) == before  # cleaned in a copy, not in the message


def test_row_padding_is_skipped() -> None:
    xyz = _xyz(6)
    cloud = encode.pointcloud2(STAMP, "l", _fields(xyz), 2, 3)
    rows = np.asarray(cloud.data).reshape(2, 36)
    padded = np.hstack([rows, np.full((2, 4), 255, np.uint8)]).reshape(-1)
    cloud.data = padded
    cloud.row_step = 40
    scan = decode_pointcloud2(_msg(cloud))
    np.testing.assert_array_equal(scan.xyz, xyz)


@pytest.mark.parametrize(
    ("name", "values", "expected"),
    [
        # Velodyne: float32 seconds relative to the stamp.
        ("time", np.array([-0.1, -0.05, 0.0], np.float32), [-100_000_000, -50_000_000, 0]),
        # Hesai: float64 absolute seconds.
        ("timestamp", STAMP * 1e-9 + np.array([0.0, 0.01, 0.02]), [0, 10_000_000, 20_000_000]),
        # Livox: uint32 ns relative.
        ("offset_time", np.array([0, 5, 7], np.uint32), [0, 5, 7]),
        # float64 absolute ns.
        ("time_offset", STAMP + np.array([0, 1000, 2000], np.float64), [0, 1000, 2000]),
        # Ouster: uint32 ns relative.
        ("t", np.array([0, 48_828, 97_656], np.uint32), [0, 48_828, 97_656]),
    ],
)
def test_time_fields_are_normalized_to_relative_ns(
    name: str, values: NDArray[Any], expected: list[int]
) -> None:
    fields = _fields(_xyz(3), **{name: values})
    scan = decode_pointcloud2(_msg(encode.pointcloud2(STAMP, "l", fields, 1, 3)))
    assert scan.time_offset_ns is not None
    assert scan.time_offset_ns.dtype == np.int64
    np.testing.assert_allclose(scan.time_offset_ns, expected, atol=300)  # float64 s: ~240 ns


def test_sensor_clock_absolute_ns() -> None:
    stamp = 3_000_000_000
    fields = _fields(_xyz(3), t=np.array([stamp, stamp + 10, stamp + 20], np.uint32))
    scan = decode_pointcloud2(_msg(encode.pointcloud2(stamp, "l", fields, 1, 3)))
    assert scan.time_offset_ns is not None and scan.time_offset_ns.tolist() == [0, 10, 20]


def test_int64_fields_cannot_be_written() -> None:
    from semfuse_cli.logs import LogWriteError

    with pytest.raises(LogWriteError, match="PointField has no datatype"):
        encode.pointcloud2(STAMP, "l", _fields(_xyz(1), t=np.zeros(1, np.int64)), 1, 1)


def test_no_time_field_gives_none() -> None:
    scan = decode_pointcloud2(_msg(encode.pointcloud2(STAMP, "l", _fields(_xyz(2)), 1, 2)))
    assert scan.time_offset_ns is None and scan.ring is None
    assert scan.intensity.tolist() == [0.0, 0.0]


def test_short_data_is_an_error() -> None:
    cloud = encode.pointcloud2(STAMP, "l", _fields(_xyz(4)), 2, 2)
    cloud.data = np.asarray(cloud.data)[:-5]
    with pytest.raises(DecodeError, match="shorter than width x height x point_step"):
        decode_pointcloud2(_msg(cloud))


def test_missing_xyz_is_an_error() -> None:
    cloud = encode.pointcloud2(STAMP, "l", {"x": np.zeros(2, np.float32)}, 1, 2)
    with pytest.raises(DecodeError, match="has no y/z field"):
        decode_pointcloud2(_msg(cloud))


def test_unknown_datatype_is_an_error() -> None:
    cloud = encode.pointcloud2(STAMP, "l", _fields(_xyz(2)), 1, 2)
    cloud.fields[0].datatype = 42
    with pytest.raises(DecodeError, match="unknown datatype 42"):
        decode_pointcloud2(_msg(cloud))


def test_an_empty_cloud_decodes_to_no_points() -> None:
    scan = decode_pointcloud2(_msg(encode.pointcloud2(STAMP, "l", _fields(_xyz(0)), 1, 0)))
    assert scan.xyz.shape == (0, 3) and scan.xyz.dtype == np.float32
    assert scan.valid.shape == (0,) and scan.num_valid == 0
