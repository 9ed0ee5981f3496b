"""``sensor_msgs/PointCloud2`` of any layout to :class:`LidarScan`."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, I64, Bool
from semfuse_cli.frames import LidarScan, TimeLayout, TimeReading
from semfuse_cli.logs.decode._common import stamp_ns
from semfuse_cli.logs.encode import POINTFIELD_DTYPES
from semfuse_cli.logs.errors import DecodeError
from semfuse_cli.logs.records import LogMessage

TIME_FIELDS = ("t", "time", "timestamp", "time_offset", "offset_time", "time_stamp")
INTENSITY_FIELDS = ("intensity", "reflectivity", "remission", "i", "signal")
RING_FIELDS = ("ring", "channel", "laser_id")
# Points whose median tells the unit and reference of the per-point times.
_MEDIAN_SAMPLE = 4096


def _point_dtype(cloud: Any, where: str) -> np.dtype[Any]:
    order = ">" if cloud.is_bigendian else "<"
    names, formats, offsets = [], [], []
    for f in cloud.fields:
        if not f.name or f.name in names:
            continue  # unnamed padding or a repeated name
        code = POINTFIELD_DTYPES.get(int(f.datatype))
        if code is None:
            raise DecodeError(f"{where}: field {f.name!r} has unknown datatype {f.datatype}")
        count = max(int(f.count), 1)
        end = int(f.offset) + np.dtype(code).itemsize * count
        if end > int(cloud.point_step):
            raise DecodeError(
                f"{where}: field {f.name!r} spans bytes {f.offset}-{end} of each point, but "
                f"point_step is {cloud.point_step}; the message's point_step or fields are wrong"
            )
        names.append(f.name)
        formats.append((order + code, (count,)) if count > 1 else order + code)
        offsets.append(int(f.offset))
    try:
        return np.dtype(
            {
                "names": names,
                "formats": formats,
                "offsets": offsets,
                "itemsize": int(cloud.point_step),
            }
        )
    except ValueError as err:
        raise DecodeError(
            f"{where}: fields do not fit point_step {cloud.point_step}: {err}"
        ) from err


def _check_sizes(
    where: str, width: int, height: int, *, point_step: int, row_step: int, size: int
) -> None:
    """The declared layout must describe the data exactly: ``height`` rows of ``row_step``
    bytes, each ``width`` points of ``point_step`` bytes and less than one point of padding
    (a wrong point_step that still fits the fields would read every point at the wrong
    place)."""
    if width < 0 or height < 0 or point_step < 0 or row_step < 0:
        raise DecodeError(
            f"{where}: PointCloud2 declares a negative size ({width}x{height} points, "
            f"point_step {point_step}, row_step {row_step})"
        )
    if width * height and point_step == 0:
        raise DecodeError(f"{where}: PointCloud2 declares {width}x{height} points of 0 bytes")
    needed = width * point_step
    if row_step < needed or (point_step and row_step - needed >= point_step):
        raise DecodeError(
            f"{where}: PointCloud2 rows disagree with point_step: {width} points of "
            f"{point_step} bytes need rows of {needed} bytes, but row_step is {row_step}; "
            "the message's point_step, width or row_step is wrong"
        )
    if size != row_step * height:
        raise DecodeError(
            f"{where}: PointCloud2 data is {'shorter' if size < row_step * height else 'longer'}"
            " than width x height x point_step: "
            f"{width}x{height} points of {point_step} bytes (row_step {row_step}) need "
            f"{row_step * height} bytes, data has {size}"
        )


#: The per-point time of the common drivers, from their point definitions (docs/logs.md).
DRIVER_TIME_LAYOUTS: tuple[TimeLayout, ...] = (
    TimeLayout("Ouster", ("t",), "uint32", "ns", "ouster-ros ouster_ros::Point"),
    TimeLayout("Velodyne", ("time",), "float32", "s", "velodyne_pointcloud PointXYZIRT"),
    TimeLayout(
        "Hesai / Robosense",
        ("timestamp",),
        "float64",
        "s",
        "HesaiLidar_General_ROS PointXYZIT, rslidar_sdk PointXYZIRT",
    ),
    TimeLayout("Livox", ("offset_time",), "uint32", "ns", "livox_ros_driver CustomPoint"),
    TimeLayout("Luminar", ("time_sec", "time_nsec"), "uint32", "s+ns", "Luminar ROS driver point"),
)


def time_layout(fields: dict[str, Any]) -> TimeLayout | None:
    """The per-point time layout of a cloud's fields (name -> array), or None.

    A driver's layout matches by its field names and types; otherwise the first field of
    :data:`TIME_FIELDS`, whose unit follows its type (floats seconds, integers ns).
    """
    for layout in DRIVER_TIME_LAYOUTS:
        if all(f in fields and fields[f].dtype == np.dtype(layout.datatype) for f in layout.fields):
            return layout
    name = _first(TIME_FIELDS, fields)
    if name is None:
        return None
    dtype = fields[name].dtype
    unit = "s" if np.issubdtype(dtype, np.floating) else "ns"
    return TimeLayout("generic", (name,), dtype.name, unit, "semfuse's default by type")


def _time_offsets(layout: TimeLayout, fields: dict[str, Any], stamp: int) -> tuple[I64, bool]:
    """Per-point times in ns relative to the scan stamp, and whether they were absolute.

    The unit is the layout's; the reference is told from the median of an evenly strided
    sample of at most ~4k points (the whole-scan median costs a partition of every point
    and decides the same): absolute when closer to the stamp than to
    zero.
    """
    raw = fields[layout.fields[0]].reshape(-1)
    if raw.size == 0:
        return np.zeros(0, np.int64), False
    step = max(1, raw.size // _MEDIAN_SAMPLE)
    if layout.unit == "s+ns":
        nsec = fields[layout.fields[1]].reshape(-1)
        values = raw.astype(np.int64) * 1_000_000_000 + nsec.astype(np.int64)
        return _relative_ints(values, values[::step], stamp)
    if np.issubdtype(raw.dtype, np.floating):
        ns = raw.astype(np.float64)
        picked = ns[::step].copy()
        # Seconds; a float field too large to be seconds since the epoch holds ns
        # (livox_ros_driver2 publishes float64 ns in its timestamp).
        if layout.unit == "s" and abs(float(np.nanmedian(picked))) < 1e12:
            ns *= 1e9
            picked *= 1e9
        median = float(np.nanmedian(picked))
        absolute = abs(median - stamp) < abs(median)
        # Absolute float stamps lose precision in float32; subtract in float64 before rounding.
        rel = ns - stamp if absolute else ns
        return np.rint(np.nan_to_num(rel)).astype(np.int64), absolute
    values = raw.astype(np.int64)  # a copy of our own (uint64 ns stamps fit until 2262)
    return _relative_ints(values, values[::step], stamp)


def _relative_ints(values: I64, sample: I64, stamp: int) -> tuple[I64, bool]:
    median = int(np.median(sample))
    absolute = abs(median - stamp) < abs(median)
    if absolute:
        values -= np.int64(stamp)
    return values, absolute


def _first(names: tuple[str, ...], available: dict[str, Any]) -> str | None:
    return next((n for n in names if n in available), None)


def _point_fields(cloud: Any, where: str) -> dict[str, NDArray[Any]]:
    """Every field of the cloud's points, flat, in native byte order."""
    height, width = int(cloud.height), int(cloud.width)
    point_step, row_step = int(cloud.point_step), int(cloud.row_step)
    data = np.asarray(cloud.data, dtype=np.uint8)
    _check_sizes(where, width, height, point_step=point_step, row_step=row_step, size=data.size)
    needed = width * point_step
    dtype = _point_dtype(cloud, where)
    missing = [c for c in "xyz" if c not in (dtype.names or ())]
    if missing:
        raise DecodeError(
            f"{where}: PointCloud2 has no {'/'.join(missing)} field "
            f"(fields: {', '.join(dtype.names or ())})"
        )
    rows = data[: row_step * height].reshape(height, row_step)[:, :needed]
    points = np.ascontiguousarray(rows).reshape(-1).view(dtype)
    # Strided views into the message's points where the byte order is native already: the
    # fields semfuse uses are converted (copied) below, the others stay views.
    return {
        n: points[n].astype(points[n].dtype.newbyteorder("="), copy=False)
        for n in dtype.names or ()
    }


def _xyz_and_valid(
    fields: dict[str, NDArray[Any]],
) -> tuple[F32, Bool]:
    """``(N, 3) float32`` points (x, y, z popped from ``fields``) and which are returns:
    finite and not exactly at the origin."""
    # Each coordinate gathered once into a contiguous column; the tests run on those and
    # OpenCV interleaves them (numpy reduces the short axis of an (N, 3) array slowly).
    x, y, z = (np.ascontiguousarray(fields.pop(c).reshape(-1), dtype=np.float32) for c in "xyz")
    if x.size:
        xyz = np.asarray(cv2.merge([x, y, z]), dtype=np.float32).reshape(-1, 3)
    else:
        xyz = np.zeros((0, 3), dtype=np.float32)
    valid = np.isfinite(x)
    valid &= np.isfinite(y)
    valid &= np.isfinite(z)
    nonzero = x != 0
    nonzero |= y != 0
    nonzero |= z != 0
    valid &= nonzero
    return xyz, valid


def _intensity(fields: dict[str, NDArray[Any]], n: int) -> F32:
    """``(N,) float32`` intensity (reflectivity when intensity is all zero), 0 without."""
    name = _first(INTENSITY_FIELDS, fields)
    if name == "intensity" and "reflectivity" in fields and not np.any(fields["intensity"]):
        name = "reflectivity"
    if not name:
        return np.zeros(n, np.float32)
    intensity = fields[name].astype(np.float32).reshape(-1)  # a copy of our own
    if fields[name].dtype.kind == "f":  # integers are finite
        np.nan_to_num(intensity, copy=False)
    return intensity


def decode_pointcloud2(msg: LogMessage) -> LidarScan:
    """Any field layout/datatype/endianness; organized clouds keep their ``(H, W)`` shape.

    Invalid returns (non-finite or exactly zero xyz) stay in place with ``valid == False``.
    When ``intensity`` is all zero but ``reflectivity`` exists (Ouster low-bandwidth
    profiles), reflectivity is used as intensity.
    """
    cloud = msg.data
    where = f"topic {msg.topic} at {msg.log_time_ns} ns"
    height, width = int(cloud.height), int(cloud.width)
    fields = _point_fields(cloud, where)
    xyz, valid = _xyz_and_valid(fields)
    stamp = stamp_ns(cloud.header.stamp)
    intensity = _intensity(fields, len(xyz))
    layout = time_layout(fields)
    offsets = reading = None
    if layout is not None:
        offsets, absolute = _time_offsets(layout, fields, stamp)
        reading = TimeReading(layout, absolute)
    ring_name = _first(RING_FIELDS, fields)
    return LidarScan(
        stamp_ns=stamp,
        frame_id=cloud.header.frame_id.lstrip("/"),
        xyz=xyz,
        intensity=intensity,
        valid=valid,
        time_offset_ns=offsets,
        shape=(height, width) if height > 1 else None,
        ring=fields[ring_name].reshape(-1).astype(np.uint16) if ring_name else None,
        fields=fields,
        time_reading=reading,
    )
