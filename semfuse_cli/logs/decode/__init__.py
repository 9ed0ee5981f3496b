"""Decoders from ROS messages to semfuse's typed frames, chosen by message type."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from semfuse_cli.frames import CameraInfo, ImageFrame, LidarScan, PoseStamped, Transform
from semfuse_cli.logs.decode.bounds import DEFAULT_BOUNDS, ImageBounds, compressed_size
from semfuse_cli.logs.decode.camera_info import decode_camera_info
from semfuse_cli.logs.decode.image import decode_compressed_image, decode_image, depth_from_image
from semfuse_cli.logs.decode.pointcloud import decode_pointcloud2
from semfuse_cli.logs.decode.pose import decode_odometry, decode_pose_stamped, decode_tf
from semfuse_cli.logs.errors import UnknownMessageTypeError
from semfuse_cli.logs.records import LogMessage

Frame = LidarScan | ImageFrame | CameraInfo | PoseStamped | tuple[Transform, ...]

DECODERS: dict[str, Callable[[LogMessage], Any]] = {
    "sensor_msgs/msg/PointCloud2": decode_pointcloud2,
    "sensor_msgs/msg/Image": decode_image,
    "sensor_msgs/msg/CompressedImage": decode_compressed_image,
    "sensor_msgs/msg/CameraInfo": decode_camera_info,
    "nav_msgs/msg/Odometry": decode_odometry,
    "geometry_msgs/msg/PoseStamped": decode_pose_stamped,
    "geometry_msgs/msg/PoseWithCovarianceStamped": decode_pose_stamped,
    "tf2_msgs/msg/TFMessage": decode_tf,
    "tf/msg/tfMessage": decode_tf,  # ROS 1's tf: the same transforms
}


def decode_message(msg: LogMessage, bounds: ImageBounds = DEFAULT_BOUNDS) -> Frame:
    """The frame of one message; :class:`UnknownMessageTypeError` for other types.

    ``bounds``: the largest image an image message may declare (checked before decoding).
    """
    if msg.msgtype == "sensor_msgs/msg/Image":
        return decode_image(msg, bounds)
    if msg.msgtype == "sensor_msgs/msg/CompressedImage":
        return decode_compressed_image(msg, bounds=bounds)
    decoder = DECODERS.get(msg.msgtype)
    if decoder is None:
        raise UnknownMessageTypeError(
            f"topic {msg.topic}: no decoder for message type {msg.msgtype}; semfuse decodes "
            + ", ".join(sorted(DECODERS))
        )
    frame: Frame = decoder(msg)
    return frame


__all__ = [
    "DECODERS",
    "DEFAULT_BOUNDS",
    "Frame",
    "ImageBounds",
    "compressed_size",
    "decode_camera_info",
    "decode_compressed_image",
    "decode_image",
    "decode_message",
    "decode_odometry",
    "decode_pointcloud2",
    "decode_pose_stamped",
    "decode_tf",
    "depth_from_image",
]
