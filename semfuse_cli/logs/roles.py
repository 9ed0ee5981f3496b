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
    #: A LiDAR driver's rendering of its scan as an image (Ouster ``img_node``: range,
    #: signal, reflectivity, near-IR), never a camera input.
    LIDAR_IMAGE = "lidar_image"


_IMAGE_TYPES = {"sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage"}
TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")  # ROS 2 / ROS 1 (and ROS 1 tf2)
_BY_TYPE: dict[str, Role] = {
    "sensor_msgs/msg/PointCloud2": Role.LIDAR,
    "sensor_msgs/msg/CameraInfo": Role.CAMERA_INFO,
    "nav_msgs/msg/Odometry": Role.ODOMETRY,
    "geometry_msgs/msg/PoseStamped": Role.ODOMETRY,
    "geometry_msgs/msg/PoseWithCovarianceStamped": Role.ODOMETRY,
    **dict.fromkeys(TF_TYPES, Role.TF),
}
_THERMAL_NAME = re.compile(r"(thermal|lwir|flir|boson|infra_?red|/ir/|_ir\b|seek)", re.I)
_DEPTH_NAME = re.compile(r"depth", re.I)
# RealSense's near-infrared stereo imagers (/camera/infra1/...): neither colour nor thermal.
_STEREO_IR_NAME = re.compile(r"/infra\d+(/|$)", re.I)
# Ouster's img_node (ouster-ros: /ouster/range_image, signal_image, reflec_image,
# nearir_image; older drivers: /img_node/range_image, intensity_image, noise_image) and
# other drivers' range images.
LIDAR_IMAGE_NAME = re.compile(
    r"(/img_node/|/(range|signal|reflec|reflectivity|nearir|near_ir|ambient|intensity|noise)"
    r"_?image(/|$)|range_?image)",
    re.I,
)
_DEPTH_ENCODINGS = {"16UC1", "32FC1"}
GROUND_TRUTH_PREFIX = "/ground_truth/"


def topic_roles(topic: str, msgtype: str, encoding: str | None = None) -> tuple[Role, ...]:
    """Roles a topic can serve; ``encoding`` is an image topic's first encoding, if known.

    Topics under ``/ground_truth/`` (written by ``semfuse simulate``) serve no role.
    Image topics are classified by name first (a LiDAR image such as ``range_image``,
    ``depth``, ``thermal``/``lwir``/``flir``...), then by encoding: 16UC1/32FC1 look like
    depth, mono16 like raw thermal, others like RGB.
    """
    if topic.startswith(GROUND_TRUTH_PREFIX):
        return ()  # a simulator's answers, never a sensor input
    if msgtype in _BY_TYPE:
        return (_BY_TYPE[msgtype],)
    if msgtype not in _IMAGE_TYPES:
        return ()
    enc = (encoding or "").strip()
    if LIDAR_IMAGE_NAME.search(topic):
        return (Role.LIDAR_IMAGE,)
    if _STEREO_IR_NAME.search(topic):
        return ()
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
