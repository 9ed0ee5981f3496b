"""Builders from numpy arrays and frames to ROS 2 message objects.

The messages are instances of the rosbags ROS 2 Humble type store; the writers serialize them
for every format (migrating to ROS 1 definitions for ``.bag``). Used by the simulator and by
tests to make logs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F64, Array
from semfuse_cli.frames import CameraInfo, PoseStamped, Transform
from semfuse_cli.geometry.quaternion import matrix_to_quat
from semfuse_cli.logs._typestores import ros2_store
from semfuse_cli.logs.errors import LogWriteError

# sensor_msgs/PointField datatypes.
POINTFIELD_DTYPES: Mapping[int, str] = {
    1: "i1",
    2: "u1",
    3: "i2",
    4: "u2",
    5: "i4",
    6: "u4",
    7: "f4",
    8: "f8",
}
_DTYPE_TO_POINTFIELD = {np.dtype(v).str[1:]: k for k, v in POINTFIELD_DTYPES.items()}

# sensor_msgs/Image encodings: (channels, numpy dtype)
IMAGE_ENCODINGS: Mapping[str, tuple[int, str]] = {
    "rgb8": (3, "u1"),
    "bgr8": (3, "u1"),
    "rgba8": (4, "u1"),
    "bgra8": (4, "u1"),
    "mono8": (1, "u1"),
    "8UC1": (1, "u1"),
    "mono16": (1, "u2"),
    "16UC1": (1, "u2"),
    "32FC1": (1, "f4"),
}


def _types() -> Any:
    return ros2_store().types


def stamp(stamp_ns: int) -> Any:
    """``builtin_interfaces/Time`` of a nanosecond stamp."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return _types()["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def header(stamp_ns: int, frame_id: str) -> Any:
    return _types()["std_msgs/msg/Header"](stamp=stamp(stamp_ns), frame_id=frame_id)


def _point_arrays(fields: Mapping[str, Array], count: int) -> list[NDArray[Any]]:
    """The fields as flat arrays, each checked to hold ``count`` values of a PointField type."""
    names = list(fields)
    arrays = [np.asarray(fields[n]).reshape(-1) for n in names]
    if any(a.shape[0] != count for a in arrays):
        sizes = {n: int(a.shape[0]) for n, a in zip(names, arrays, strict=True)}
        raise LogWriteError(f"point fields must have height*width={count} values, got {sizes}")
    unsupported = {
        n: str(a.dtype)
        for n, a in zip(names, arrays, strict=True)
        if a.dtype.str[1:] not in _DTYPE_TO_POINTFIELD
    }
    if unsupported:
        raise LogWriteError(
            f"PointField has no datatype for {unsupported}; use (u)int8-32, float32 or float64"
        )
    return arrays


def pointcloud2(
    stamp_ns: int,
    frame_id: str,
    fields: Mapping[str, Array],
    height: int,
    width: int,
    *,
    offsets: Mapping[str, int] | None = None,
    point_step: int | None = None,
    is_dense: bool = True,
    bigendian: bool = False,
) -> Any:
    """A ``PointCloud2`` with one point field per entry of ``fields`` (each ``(H*W,)``).

    Fields are packed in the given order at ``offsets`` (default: tightly, in order) into
    records of ``point_step`` bytes (default: the packed size), so any driver layout — padding
    included — can be reproduced.
    """
    count = height * width
    names = list(fields)
    arrays = _point_arrays(fields, count)
    order = ">" if bigendian else "<"
    formats = [order + a.dtype.str[1:] for a in arrays]
    if offsets is None:
        offs, pos = [], 0
        for a in arrays:
            offs.append(pos)
            pos += a.dtype.itemsize
    else:
        offs = [int(offsets[n]) for n in names]
    itemsize = point_step or max(o + a.dtype.itemsize for o, a in zip(offs, arrays, strict=True))
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offs, "itemsize": itemsize})
    packed = np.zeros(count, dtype=dtype)
    for n, a in zip(names, arrays, strict=True):
        packed[n] = a
    point_field = _types()["sensor_msgs/msg/PointField"]
    field_msgs = [
        point_field(name=n, offset=o, datatype=_DTYPE_TO_POINTFIELD[a.dtype.str[1:]], count=1)
        for n, o, a in zip(names, offs, arrays, strict=True)
    ]
    return _types()["sensor_msgs/msg/PointCloud2"](
        header=header(stamp_ns, frame_id),
        height=height,
        width=width,
        fields=field_msgs,
        is_bigendian=bigendian,
        point_step=itemsize,
        row_step=itemsize * width,
        data=np.frombuffer(packed.tobytes(), dtype=np.uint8),
        is_dense=is_dense,
    )


def image(
    stamp_ns: int,
    frame_id: str,
    pixels: Array,
    encoding: str,
    *,
    row_padding: int = 0,
) -> Any:
    """A raw ``sensor_msgs/Image``; ``row_padding`` extra bytes end each row, as some drivers do."""
    if encoding not in IMAGE_ENCODINGS:
        raise LogWriteError(
            f"cannot write image encoding {encoding!r}; use one of {', '.join(IMAGE_ENCODINGS)}"
        )
    channels, dtype = IMAGE_ENCODINGS[encoding]
    arr = np.ascontiguousarray(pixels, dtype=np.dtype("<" + dtype))
    height, width = arr.shape[:2]
    rows = arr.reshape(height, -1).view(np.uint8).reshape(height, -1)
    if rows.shape[1] != width * channels * arr.dtype.itemsize:
        raise LogWriteError(f"pixels of shape {arr.shape} do not match encoding {encoding!r}")
    if row_padding:
        rows = np.hstack([rows, np.zeros((height, row_padding), np.uint8)])
    return _types()["sensor_msgs/msg/Image"](
        header=header(stamp_ns, frame_id),
        height=height,
        width=width,
        encoding=encoding,
        is_bigendian=0,
        step=rows.shape[1],
        data=rows.reshape(-1).copy(),
    )


def compressed_image(
    stamp_ns: int,
    frame_id: str,
    pixels: Array,
    fmt: str = "jpeg",
    quality: int = 90,
) -> Any:
    """A ``CompressedImage`` of RGB ``(H, W, 3) uint8`` or mono 8/16-bit pixels (16-bit: png)."""
    arr = np.asarray(pixels)
    if arr.ndim == 3:
        arr = cv2.cvtColor(arr, cv2.COLOR_RGB2BGR)
    ext, params = {
        "jpeg": (".jpg", [cv2.IMWRITE_JPEG_QUALITY, int(quality)]),
        "png": (".png", [cv2.IMWRITE_PNG_COMPRESSION, 3]),
    }.get(fmt, (None, []))
    if ext is None:
        raise LogWriteError(f"cannot compress to {fmt!r}; use 'jpeg' or 'png'")
    ok, buf = cv2.imencode(ext, arr, params)
    if not ok:
        raise LogWriteError(f"OpenCV could not encode a {arr.shape} {arr.dtype} image as {fmt}")
    return _types()["sensor_msgs/msg/CompressedImage"](
        header=header(stamp_ns, frame_id), format=fmt, data=buf.reshape(-1)
    )


def camera_info(info: CameraInfo) -> Any:
    """A ``sensor_msgs/CameraInfo`` from our record."""
    types = _types()
    roi = types["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    return types["sensor_msgs/msg/CameraInfo"](
        header=header(info.stamp_ns, info.frame_id),
        height=info.height,
        width=info.width,
        distortion_model=info.distortion_model,
        d=np.asarray(info.d, np.float64).reshape(-1),
        k=np.asarray(info.k, np.float64).reshape(9),
        r=np.asarray(info.r, np.float64).reshape(9),
        p=np.asarray(info.p, np.float64).reshape(12),
        binning_x=0,
        binning_y=0,
        roi=roi,
    )


def _pose(transform: F64) -> Any:
    types = _types()
    t = np.asarray(transform, np.float64)
    qx, qy, qz, qw = (float(v) for v in matrix_to_quat(t[:3, :3]))
    return types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=t[0, 3], y=t[1, 3], z=t[2, 3]),
        orientation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
    )


def _vector3(v: F64 | None) -> Any:
    x, y, z = (0.0, 0.0, 0.0) if v is None else (float(c) for c in v)
    return _types()["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def odometry(pose: PoseStamped) -> Any:
    """A ``nav_msgs/Odometry`` (zero covariances; twist when the record has one)."""
    types = _types()
    zeros = np.zeros(36, np.float64)
    twist = types["geometry_msgs/msg/Twist"](
        linear=_vector3(pose.linear_velocity), angular=_vector3(pose.angular_velocity)
    )
    return types["nav_msgs/msg/Odometry"](
        header=header(pose.stamp_ns, pose.frame_id),
        child_frame_id=pose.child_frame_id,
        pose=types["geometry_msgs/msg/PoseWithCovariance"](
            pose=_pose(pose.transform), covariance=zeros
        ),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=zeros.copy()),
    )


def pose_stamped(pose: PoseStamped) -> Any:
    """A ``geometry_msgs/PoseStamped``."""
    return _types()["geometry_msgs/msg/PoseStamped"](
        header=header(pose.stamp_ns, pose.frame_id), pose=_pose(pose.transform)
    )


def tf_message(transforms: Sequence[Transform]) -> Any:
    """A ``tf2_msgs/TFMessage`` with one ``TransformStamped`` per edge."""
    types = _types()
    stamped = []
    for tf in transforms:
        t = np.asarray(tf.transform, np.float64)
        qx, qy, qz, qw = (float(v) for v in matrix_to_quat(t[:3, :3]))
        stamped.append(
            types["geometry_msgs/msg/TransformStamped"](
                header=header(tf.stamp_ns, tf.parent_frame_id),
                child_frame_id=tf.child_frame_id,
                transform=types["geometry_msgs/msg/Transform"](
                    translation=types["geometry_msgs/msg/Vector3"](x=t[0, 3], y=t[1, 3], z=t[2, 3]),
                    rotation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
                ),
            )
        )
    return types["tf2_msgs/msg/TFMessage"](transforms=stamped)


def string(text: str) -> Any:
    """A ``std_msgs/String``."""
    return _types()["std_msgs/msg/String"](data=text)


def navsat_fix(
    stamp_ns: int, frame_id: str, lat_deg: float, lon_deg: float, height_m: float
) -> Any:
    """A ``sensor_msgs/NavSatFix`` of a GNSS fix (status FIX, GPS, covariance unknown)."""
    types = _types()
    status = types["sensor_msgs/msg/NavSatStatus"](status=0, service=1)
    return types["sensor_msgs/msg/NavSatFix"](
        header=header(stamp_ns, frame_id),
        status=status,
        latitude=float(lat_deg),
        longitude=float(lon_deg),
        altitude=float(height_m),
        position_covariance=np.zeros(9, np.float64),
        position_covariance_type=0,
    )
