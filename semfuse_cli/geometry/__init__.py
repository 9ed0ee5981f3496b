"""Geometry: SE(3), quaternions, trajectories, TF, camera models, range images (paper Eq. 1).

Free of I/O: everything here works on the typed frames of :mod:`semfuse_cli.frames` and on
numpy arrays. Poses are ``(4, 4) float64 T_target_source``; quaternions are ``(x, y, z, w)``
(ROS order); time is ``int`` nanoseconds.
"""

from semfuse_cli.geometry.camera import CameraModel
from semfuse_cli.geometry.config import (
    ExtrinsicOverride,
    GeometryConfig,
    ProjectionConfig,
    TfConfig,
    TrajectoryConfig,
)
from semfuse_cli.geometry.distortion import SUPPORTED_MODELS, Distortion
from semfuse_cli.geometry.errors import (
    CameraModelError,
    ExtrapolationError,
    FrameLookupError,
    GeometryError,
    TrajectoryError,
    TrajectoryGapError,
)
from semfuse_cli.geometry.motion import MotionChain, apply_per_point, unique_stamps
from semfuse_cli.geometry.overlay import depth_colours, draw_points
from semfuse_cli.geometry.quaternion import (
    matrix_to_quat,
    quat_conjugate,
    quat_exp,
    quat_log,
    quat_multiply,
    quat_normalize,
    quat_rotate,
    quat_slerp,
    quat_to_matrix,
)
from semfuse_cli.geometry.range_image import RangeImage, build_range_image, point_ranges
from semfuse_cli.geometry.sampling import sample_bilinear
from semfuse_cli.geometry.se3 import (
    invert_transform,
    is_rigid,
    make_transform,
    so3_exp,
    so3_log,
    transform_from_quat,
    transform_points,
    transform_to_quat,
)
from semfuse_cli.geometry.tf_tree import TfTree
from semfuse_cli.geometry.trajectory import TimeGap, Trajectory
from semfuse_cli.geometry.visibility import (
    Projection,
    angular_buffer_visible,
    depth_buffer_visible,
    inside_image,
    project_points,
)

__all__ = [
    "SUPPORTED_MODELS",
    "CameraModel",
    "CameraModelError",
    "Distortion",
    "ExtrapolationError",
    "ExtrinsicOverride",
    "FrameLookupError",
    "GeometryConfig",
    "GeometryError",
    "MotionChain",
    "Projection",
    "ProjectionConfig",
    "RangeImage",
    "TfConfig",
    "TfTree",
    "TimeGap",
    "Trajectory",
    "TrajectoryConfig",
    "TrajectoryError",
    "TrajectoryGapError",
    "angular_buffer_visible",
    "apply_per_point",
    "build_range_image",
    "depth_buffer_visible",
    "depth_colours",
    "draw_points",
    "inside_image",
    "invert_transform",
    "is_rigid",
    "make_transform",
    "matrix_to_quat",
    "point_ranges",
    "project_points",
    "quat_conjugate",
    "quat_exp",
    "quat_log",
    "quat_multiply",
    "quat_normalize",
    "quat_rotate",
    "quat_slerp",
    "quat_to_matrix",
    "sample_bilinear",
    "so3_exp",
    "so3_log",
    "transform_from_quat",
    "transform_points",
    "transform_to_quat",
    "unique_stamps",
]
