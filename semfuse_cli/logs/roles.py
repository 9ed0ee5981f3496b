"""Which sensor role a topic can serve, from its message type and common names."""

from __future__ import annotations

import re
from enum import StrEnum


class Role(StrEnum):
    LIDAR = "lidar"
    RGB = "rgb"
    DEPTH = "depth"
    THERMAL = "thermal"
    CAMERA_INFO = "camera_info"
    ODOMETRY = "odometry"
    TF = "tf"


_IMAGE_TYPES = {"sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage"}
_BY_TYPE: dict[str, Role] = {
    "sensor_msgs/msg/PointCloud2": Role.LIDAR,
    "sensor_msgs/msg/CameraInfo": Role.CAMERA_INFO,
    "nav_msgs/msg/Odometry": Role.ODOMETRY,
    "geometry_msgs/msg/PoseStamped": Role.ODOMETRY,
    "geometry_msgs/msg/PoseWithCovarianceStamped": Role.ODOMETRY,
    "tf2_msgs/msg/TFMessage": Role.TF,
}
_THERMAL_NAME = re.compile(r"(thermal|lwir|flir|boson|infra_?red|/ir/|_ir\b|seek)", re.I)
_DEPTH_NAME = re.compile(r"depth", re.I)
_DEPTH_ENCODINGS = {"16UC1", "32FC1"}
GROUND_TRUTH_PREFIX = "/ground_truth/"


def topic_roles(topic: str, msgtype: str, encoding: str | None = None) -> tuple[Role, ...]:
    """Roles a topic can serve; ``encoding`` is an image topic's first encoding, if known.

    Topics under ``/ground_truth/`` (written by ``semfuse simulate``) serve no role.
    Image topics are classified by name first (``depth``, ``thermal``/``lwir``/``flir``...),
    then by encoding: 16UC1/32FC1 look like depth, mono16 like raw thermal, others like RGB.
    """
    if topic.startswith(GROUND_TRUTH_PREFIX):
        return ()  # a simulator's answers, never a sensor input
    if msgtype in _BY_TYPE:
        return (_BY_TYPE[msgtype],)
    if msgtype not in _IMAGE_TYPES:
        return ()
    enc = (encoding or "").strip()
    if _DEPTH_NAME.search(topic) or "compresseddepth" in enc.lower():
        return (Role.DEPTH,)
    if _THERMAL_NAME.search(topic):
        return (Role.THERMAL,)
    if enc in _DEPTH_ENCODINGS:
        return (Role.DEPTH,)
    if enc == "mono16":
        return (Role.THERMAL,)
    if enc in ("mono8", "8UC1"):
        return (Role.THERMAL, Role.RGB)
    return (Role.RGB,)
