"""``sensor_msgs/CameraInfo`` to :class:`CameraInfo`."""

from __future__ import annotations

import numpy as np

from semfuse_cli.frames import CameraInfo
from semfuse_cli.logs.decode._common import stamp_ns
from semfuse_cli.logs.errors import DecodeError
from semfuse_cli.logs.records import LogMessage

# Number of coefficients each model needs (a longer D is accepted, extra ones ignored).
DISTORTION_MODELS: dict[str, int] = {
    "plumb_bob": 5,
    "rational_polynomial": 8,
    "equidistant": 4,
    "none": 0,
    "": 0,
}


def decode_camera_info(msg: LogMessage) -> CameraInfo:
    """Intrinsics; ROS 1 spells the matrices ``D K R P``, ROS 2 ``d k r p``."""
    data = msg.data
    upper = msg.ros_version == 1
    d, k, r, p = (
        np.asarray(getattr(data, n.upper() if upper else n), np.float64)
        for n in ("d", "k", "r", "p")
    )
    model = str(data.distortion_model)
    where = f"topic {msg.topic}"
    if model not in DISTORTION_MODELS:
        raise DecodeError(
            f"{where}: unknown distortion model {model!r}; semfuse supports "
            + ", ".join(m for m in DISTORTION_MODELS if m)
        )
    need = DISTORTION_MODELS[model]
    if d.size < need and not (d.size == 0 or not np.any(d)):
        raise DecodeError(f"{where}: {model} needs {need} coefficients, D has {d.size}")
    if d.size < need:
        d = np.zeros(need)
    if k.size != 9 or p.size != 12:
        raise DecodeError(f"{where}: K must have 9 and P 12 values, got {k.size} and {p.size}")
    if not r.any():
        r = np.eye(3).reshape(-1)
    if r.size != 9:
        raise DecodeError(f"{where}: R must have 9 values, got {r.size}")
    for name, values in (("K", k), ("D", d), ("R", r), ("P", p)):
        if not np.isfinite(values).all():
            raise DecodeError(
                f"{where}: {name} holds non-finite values ({values.tolist()}); recalibrate "
                "the camera or fix the camera_info topic"
            )
    if int(data.width) <= 0 or int(data.height) <= 0 or k[0] <= 0 or k[4] <= 0:
        raise DecodeError(
            f"{where}: uncalibrated camera (size {data.width}x{data.height}, fx={k[0]}, "
            f"fy={k[4]}); calibrate it or give the intrinsics in the config"
        )
    return CameraInfo(
        stamp_ns=stamp_ns(data.header.stamp),
        frame_id=data.header.frame_id.lstrip("/"),
        width=int(data.width),
        height=int(data.height),
        distortion_model="none" if model == "" else model,
        k=k.reshape(3, 3),
        d=d[: max(need, d.size)] if model else d,
        r=r.reshape(3, 3),
        p=p.reshape(3, 4),
    )
