"""Bad messages inside a valid log: clouds, images, camera models, odometry and TF.

Each case rewrites the base flight with one topic's messages changed (all of them, or one:
the memory criterion is about a single bad message) and runs ``semfuse process`` on it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from faults import commands, mutate, payloads
from faults.assets import (
    DEPTH_TOPIC,
    LIDAR_TOPIC,
    ODOM_TOPIC,
    RGB_INFO_TOPIC,
    RGB_TOPIC,
    TF_TOPIC,
    THERMAL_INFO_TOPIC,
    THERMAL_TOPIC,
    Assets,
)
from faults.case import EITHER, ERROR, Case, Plan

#: Changes a decoded message in place (or returns another; None drops it).
Edit = Callable[[Any], Any | None]
TEN_YEARS_NS = 10 * 365 * 86400 * 1_000_000_000
#: The message a "one message" case changes: the fourth of its topic, which the pipeline
#: reads (the camera frame nearest to the second scan; the image path skips the others).
ONE = 3


def _bytes(data: bytes | np.ndarray) -> np.ndarray:
    return np.frombuffer(bytes(data), dtype=np.uint8).copy()


def _set_stamp(msg: Any, stamp_ns: int) -> Any:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


# --------------------------------------------------------------------------- clouds
def _cloud_fields(msg: Any, names: tuple[str, ...], value: float) -> Any:
    """Set float32 fields of every point to ``value``."""
    data = np.asarray(msg.data, np.uint8).copy()
    count = len(data) // msg.point_step
    records = data[: count * msg.point_step].reshape(count, msg.point_step)
    for field in msg.fields:
        if field.name in names:
            view = records[:, field.offset : field.offset + 4].copy().view(np.float32)
            view[:] = value
            records[:, field.offset : field.offset + 4] = view.view(np.uint8)
    msg.data = data
    return msg


def _empty_cloud(msg: Any) -> Any:
    msg.height, msg.width, msg.row_step = 0, 0, 0
    msg.data = _bytes(b"")
    return msg


def _point_step(step: int) -> Edit:
    def edit(msg: Any) -> Any:
        msg.point_step = step
        msg.row_step = step * msg.width
        return msg

    return edit


def _short_data(msg: Any) -> Any:
    msg.data = np.asarray(msg.data, np.uint8)[: len(msg.data) // 2].copy()
    return msg


def _declared_size(height: int, width: int) -> Edit:
    def edit(msg: Any) -> Any:
        msg.height, msg.width = height, width
        msg.row_step = msg.point_step * width
        return msg

    return edit


def _field_type(datatype: int) -> Edit:
    def edit(msg: Any) -> Any:
        msg.fields[0].datatype = datatype
        return msg

    return edit


def _drop_field(name: str) -> Edit:
    def edit(msg: Any) -> Any:
        msg.fields = [f for f in msg.fields if f.name != name]
        return msg

    return edit


def _field_offset(offset: int) -> Edit:
    def edit(msg: Any) -> Any:
        msg.fields[1].offset = offset
        return msg

    return edit


def _big_endian(msg: Any) -> Any:
    msg.is_bigendian = True
    return msg


def _cloud_edits() -> dict[str, tuple[Edit, str, frozenset[int]]]:
    """name -> (edit, which messages: all / one, right exit codes)."""
    nan, inf = float("nan"), float("inf")
    return {
        "all-nan": (lambda m: _cloud_fields(m, ("x", "y", "z"), nan), "all", ERROR),
        "one-all-nan": (lambda m: _cloud_fields(m, ("x", "y", "z"), nan), "one", EITHER),
        "all-inf": (lambda m: _cloud_fields(m, ("x", "y", "z"), inf), "all", ERROR),
        "nan-intensity": (lambda m: _cloud_fields(m, ("intensity",), nan), "all", EITHER),
        "zero-points": (_empty_cloud, "all", ERROR),
        "one-zero-points": (_empty_cloud, "one", EITHER),
        "wrong-point-step": (_point_step(44), "all", ERROR),
        "point-step-too-big": (_point_step(96), "all", ERROR),
        "data-too-short": (_short_data, "all", ERROR),
        "one-data-too-short": (_short_data, "one", EITHER),
        "declares-2g-points": (_declared_size(65536, 32768), "one", EITHER),
        "bad-field-datatype": (_field_type(99), "all", ERROR),
        "no-x-field": (_drop_field("x"), "all", ERROR),
        "field-offset-past-point": (_field_offset(4000), "all", ERROR),
        "big-endian-flag": (_big_endian, "all", EITHER),
        "stamp-zero": (lambda m: _set_stamp(m, 0), "all", ERROR),
        "stamp-ten-years-ahead": (
            lambda m: _set_stamp(m, _stamp_ns(m) + TEN_YEARS_NS),
            "all",
            ERROR,
        ),
        "one-stamp-zero": (lambda m: _set_stamp(m, 0), "one", EITHER),
    }


# --------------------------------------------------------------------------- images
def _compressed(data: bytes, fmt: str | None = None) -> Edit:
    def edit(msg: Any) -> Any:
        msg.data = _bytes(data)
        if fmt is not None:
            msg.format = fmt
        return msg

    return edit


def _truncated_jpeg(msg: Any) -> Any:
    msg.data = np.asarray(msg.data, np.uint8)[: len(msg.data) // 3].copy()
    return msg


def _rgb_edits() -> dict[str, tuple[Edit, str, frozenset[int]]]:
    rng = np.random.default_rng(11)
    noise = rng.integers(0, 256, 20000, dtype=np.uint8).tobytes()
    small = payloads.jpeg(np.full((120, 212, 3), 90, np.uint8))
    grey = payloads.jpeg(np.full((240, 424), 90, np.uint8))
    return {
        "undecodable-jpeg": (_compressed(noise), "all", EITHER),
        "one-undecodable-jpeg": (_compressed(noise), "one", EITHER),
        "truncated-jpeg": (_truncated_jpeg, "all", EITHER),
        "empty-jpeg": (_compressed(b""), "all", EITHER),
        # The bomb: 2.6 MB of PNG, 2.7 GB of pixels.
        "png-bomb-30000": (_compressed(payloads.png_bomb(30000, 30000), "png"), "one", EITHER),
        "png-header-30000-tiny-body": (
            _compressed(payloads.png_bomb(30000, 30000, complete=False), "png"),
            "one",
            EITHER,
        ),
        "png-header-65535-tiny-body": (
            _compressed(payloads.png_bomb(65535, 65535, complete=False), "png"),
            "one",
            EITHER,
        ),
        "jpeg-header-30000-tiny-body": (
            _compressed(payloads.jpeg_declaring(30000, 30000)),
            "one",
            EITHER,
        ),
        "jpeg-header-65000x20000": (
            _compressed(payloads.jpeg_declaring(65000, 20000)),
            "one",
            EITHER,
        ),
        "unknown-format-webp": (_compressed(noise, "webp"), "all", EITHER),
        "jpeg-of-half-size": (_compressed(small), "all", EITHER),
        "grey-jpeg": (_compressed(grey), "all", EITHER),
    }


def _raw_step(delta: int) -> Edit:
    def edit(msg: Any) -> Any:
        msg.step = int(msg.step) + delta
        return msg

    return edit


def _raw_short(msg: Any) -> Any:
    msg.data = np.asarray(msg.data, np.uint8)[: len(msg.data) // 2].copy()
    return msg


def _raw_resized(height: int, width: int, dtype: str) -> Edit:
    def edit(msg: Any) -> Any:
        itemsize = np.dtype(dtype).itemsize
        msg.height, msg.width, msg.step = height, width, width * itemsize
        msg.data = _bytes(np.full((height, width), 1500, dtype).tobytes())
        return msg

    return edit


def _raw_declares(height: int, width: int) -> Edit:
    def edit(msg: Any) -> Any:
        itemsize = int(msg.step) // max(1, int(msg.width))
        msg.height, msg.width, msg.step = height, width, width * itemsize
        return msg

    return edit


def _encoding(name: str) -> Edit:
    def edit(msg: Any) -> Any:
        msg.encoding = name
        return msg

    return edit


def _raw_empty(msg: Any) -> Any:
    msg.height = msg.width = msg.step = 0
    msg.data = _bytes(b"")
    return msg


def _float_nan_depth(msg: Any) -> Any:
    msg.encoding, msg.step = "32FC1", msg.width * 4
    msg.data = _bytes(np.full((msg.height, msg.width), np.nan, np.float32).tobytes())
    return msg


def _raw_edits(dtype: str, small: tuple[int, int]) -> dict[str, tuple[Edit, str, frozenset[int]]]:
    return {
        "step-too-small": (_raw_step(-2), "all", EITHER),
        "step-not-a-row": (_raw_step(3), "all", EITHER),
        "data-too-short": (_raw_short, "all", EITHER),
        "half-size": (_raw_resized(small[0], small[1], dtype), "all", EITHER),
        "declares-60000x60000": (_raw_declares(60000, 60000), "one", EITHER),
        "zero-size": (_raw_empty, "all", EITHER),
        "unknown-encoding": (_encoding("yuv422_weird"), "all", EITHER),
        "rgb8-encoding": (_encoding("rgb8"), "all", EITHER),
    }


# --------------------------------------------------------------------------- camera models
def _camera_info(**values: Any) -> Edit:
    def edit(msg: Any) -> Any:
        for key, value in values.items():
            current = getattr(msg, key)
            setattr(
                msg, key, np.full_like(current, value) if isinstance(current, np.ndarray) else value
            )
        return msg

    return edit


def _info_edits() -> dict[str, tuple[Edit, str, frozenset[int]]]:
    nan = float("nan")
    return {
        "nan-k": (_camera_info(k=nan), "all", ERROR),
        "zero-k": (_camera_info(k=0.0), "all", ERROR),
        "nan-distortion": (_camera_info(d=nan), "all", ERROR),
        "zero-size": (_camera_info(width=0, height=0), "all", ERROR),
        "huge-size": (_camera_info(width=200000, height=200000), "all", ERROR),
        "double-size": (_camera_info(width=848, height=480), "all", EITHER),
        "unknown-distortion-model": (_camera_info(distortion_model="banana"), "all", EITHER),
        "one-nan-k": (_camera_info(k=nan), "one", EITHER),
    }


# --------------------------------------------------------------------------- odometry, TF
def _orientation(x: float, y: float, z: float, w: float) -> Edit:
    def edit(msg: Any) -> Any:
        q = msg.pose.pose.orientation
        q.x, q.y, q.z, q.w = x, y, z, w
        return msg

    return edit


def _position_nan(msg: Any) -> Any:
    p = msg.pose.pose.position
    p.x = p.y = p.z = float("nan")
    return msg


def _odometry_edits() -> dict[str, tuple[Edit, str, frozenset[int]]]:
    nan = float("nan")
    return {
        "nan-quaternion": (_orientation(nan, nan, nan, nan), "all", ERROR),
        "zero-quaternion": (_orientation(0, 0, 0, 0), "all", ERROR),
        "one-nan-quaternion": (_orientation(nan, nan, nan, nan), "one", EITHER),
        "nan-position": (_position_nan, "all", ERROR),
        "stamps-zero": (lambda m: _set_stamp(m, 0), "all", ERROR),
        "dropped": (lambda m: None, "all", EITHER),
    }


def _tf_rotation_nan(msg: Any) -> Any:
    for t in msg.transforms:
        r = t.transform.rotation
        r.x = r.y = r.z = r.w = float("nan")
    return msg


def _tf_rename(child: str, new: str) -> Edit:
    def edit(msg: Any) -> Any:
        for t in msg.transforms:
            if t.child_frame_id == child:
                t.child_frame_id = new
        return msg

    return edit


def _tf_loop(msg: Any) -> Any:
    for t in msg.transforms:
        if t.child_frame_id == "os_sensor":
            t.header.frame_id = "os_lidar"
    return msg


def _tf_edits() -> dict[str, tuple[Edit, str, frozenset[int]]]:
    return {
        "missing": (lambda m: None, "all", ERROR),
        "nan-rotation": (_tf_rotation_nan, "all", ERROR),
        "no-lidar-frame": (_tf_rename("os_lidar", "os_lidar_renamed"), "all", ERROR),
        "no-camera-frame": (_tf_rename("camera_color_optical_frame", "elsewhere"), "all", EITHER),
        "loop": (_tf_loop, "all", ERROR),
    }


# --------------------------------------------------------------------------- cases
def _on_topic(topic: str, edit: Edit, which: str) -> mutate.MessageEdit:
    def apply(name: str, msgtype: str, msg: Any, index: int) -> Any | None:
        if name != topic or (which == "one" and index != ONE):
            return msg
        return edit(msg)

    return apply


def _case(
    name: str,
    what: str,
    topic: str,
    change: tuple[Edit, str, frozenset[int]],
    *,
    videos: bool,
) -> Case:
    edit, which, expect = change

    def build(assets: Assets, folder: Path) -> Plan:
        log = folder / "flight.mcap"
        on_topic = _on_topic(topic, edit, which)
        mutate.rewrite_mcap(assets.flight("mcap"), log, on_topic, topics=frozenset({topic}))
        return Plan([commands.process(log, folder / "run", expect=expect, videos=videos)])

    scope = "one message" if which == "one" else "every message"
    return Case(name, "messages", f"{what} ({scope} on {topic})", build)


def cases() -> list[Case]:
    nan = float("nan")
    groups: list[tuple[str, str, str, dict[str, tuple[Edit, str, frozenset[int]]], bool]] = [
        ("cloud", "PointCloud2", LIDAR_TOPIC, _cloud_edits(), False),
        ("rgb", "CompressedImage", RGB_TOPIC, _rgb_edits(), True),
        ("depth", "depth Image", DEPTH_TOPIC, _raw_edits("<u2", (120, 212)), False),
        ("thermal", "thermal Image", THERMAL_TOPIC, _raw_edits("<u2", (128, 160)), False),
        (
            "depth",
            "depth Image",
            DEPTH_TOPIC,
            {"nan-32fc1": (_float_nan_depth, "all", EITHER)},
            False,
        ),
        ("camera-info", "CameraInfo", RGB_INFO_TOPIC, _info_edits(), True),
        (
            "thermal-info",
            "thermal CameraInfo",
            THERMAL_INFO_TOPIC,
            {"nan-k": (_camera_info(k=nan), "all", ERROR)},
            True,
        ),
        ("odometry", "Odometry", ODOM_TOPIC, _odometry_edits(), False),
        ("tf", "/tf_static", TF_TOPIC, _tf_edits(), False),
    ]
    return [
        _case(f"{prefix}-{name}", f"{kind} {name}", topic, change, videos=videos)
        for prefix, kind, topic, edits, videos in groups
        for name, change in edits.items()
    ]
