"""Per-point times of the common LiDAR drivers: each field's type and unit from the
driver's point definition, the reference (absolute or relative) from the values."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from semfuse_cli.frames import LidarScan
from semfuse_cli.logs import decode_message, encode
from semfuse_cli.logs.records import LogMessage

STAMP = 1_700_000_000_123_456_789
N = 64
# Offsets of 0 .. 99.2 ms in 1.6 ms steps (exact in float32 seconds to the microsecond).
OFFSETS = (np.arange(N, dtype=np.int64) * 1_600_000).astype(np.int64)


def _xyz() -> dict[str, NDArray[Any]]:
    rng = np.random.default_rng(1)
    xyz = rng.uniform(1, 10, (N, 3)).astype(np.float32)
    return {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]}


def _times(driver: str, absolute: bool) -> dict[str, NDArray[Any]]:
    t = OFFSETS + (STAMP if absolute else 0)
    if driver == "ouster":
        return {"intensity": np.ones(N, np.float32), "t": t.astype(np.uint32)}
    if driver == "velodyne":
        return {
            "intensity": np.ones(N, np.float32),
            "ring": np.zeros(N, np.uint16),
            "time": (t * 1e-9).astype(np.float32),
        }
    if driver in ("hesai", "robosense"):
        return {"intensity": np.ones(N, np.float32), "timestamp": t * 1e-9}
    if driver == "livox":
        return {"intensity": np.ones(N, np.float32), "offset_time": t.astype(np.uint32)}
    if driver == "luminar":
        return {
            "intensity": np.ones(N, np.float32),
            "time_sec": (t // 1_000_000_000).astype(np.uint32),
            "time_nsec": (t % 1_000_000_000).astype(np.uint32),
        }
    assert driver == "generic"  # another driver's name, read by its type
    return {"time_stamp": t * 1e-9}


def _decode(fields: dict[str, NDArray[Any]]) -> LidarScan:
    cloud = encode.pointcloud2(STAMP, "lidar", fields, 1, N)
    scan = decode_message(LogMessage("/points", "sensor_msgs/msg/PointCloud2", STAMP, cloud, 2))
    assert isinstance(scan, LidarScan)
    return scan


@pytest.mark.parametrize(
    ("driver", "absolute", "layout", "unit", "datatype"),
    [
        ("ouster", False, "Ouster", "ns", "uint32"),
        ("velodyne", False, "Velodyne", "s", "float32"),
        ("hesai", True, "Hesai / Robosense", "s", "float64"),
        ("hesai", False, "Hesai / Robosense", "s", "float64"),
        ("robosense", True, "Hesai / Robosense", "s", "float64"),
        ("livox", False, "Livox", "ns", "uint32"),
        ("luminar", True, "Luminar", "s+ns", "uint32"),
        ("luminar", False, "Luminar", "s+ns", "uint32"),
        ("generic", True, "generic", "s", "float64"),
    ],
)
def test_driver_time_fields(
    driver: str, absolute: bool, layout: str, unit: str, datatype: str
) -> None:
    scan = _decode({**_xyz(), **_times(driver, absolute)})
    assert scan.time_offset_ns is not None and scan.time_reading is not None
    # float32 seconds round to the ~0.1 us; everything else is exact to the ns or us.
    floats = ("hesai", "robosense", "generic")
    tolerance = 200 if driver == "velodyne" else (1000 if driver in floats else 0)
    np.testing.assert_allclose(scan.time_offset_ns, OFFSETS, atol=tolerance)
    reading = scan.time_reading
    assert reading.layout.driver == layout and reading.layout.unit == unit
    assert reading.layout.datatype == datatype and reading.absolute is absolute
    assert layout.split(" ", maxsplit=1)[0] in reading.describe()


def test_a_cloud_without_a_time_field_has_no_reading() -> None:
    scan = _decode({**_xyz(), "intensity": np.ones(N, np.float32)})
    assert scan.time_offset_ns is None and scan.time_reading is None


def test_livox_driver2_float64_ns_timestamp() -> None:
    scan = _decode({**_xyz(), "timestamp": (OFFSETS + STAMP).astype(np.float64)})
    assert scan.time_offset_ns is not None and scan.time_reading is not None
    # float64 ns of 2023 carry ~256 ns of rounding
    np.testing.assert_allclose(scan.time_offset_ns, OFFSETS, atol=512)
    assert scan.time_reading.absolute
