"""Late fusion (paper Sec. III-C): semantic point clouds (Eq. 2-3) and fused masks (Eq. 4-5).

* :class:`CloudFuser` labels each LiDAR scan from its LiDAR segmentation, the RGB
  segmentation and the RGB and thermal detections: deskewed projection, occlusion tests,
  ``c = (1 - w_img) c_LiDAR + w_img c_img`` inside the camera's view (Eq. 2), and
  Gaussian-weighted detections on each box's depth foreground (Eq. 3).
* :class:`ImageFuser` fuses each RGB frame: the previous fused frame warped in with depth
  and pose and blended per class (Eq. 4), then RGB and (through depth) thermal detections
  (Eq. 5).

The flight measurements (Table II layout, clustering and occlusion ablations, flicker with
and without smoothing) are ``semfuse_cli.evaluation.fusion_measure``. See ``docs/fusion.md``.

Example::

    fuser = CloudFuser(cfg.cloud, taxonomy, trajectory, tf, rgb_camera=rgb, thermal_camera=th)
    cloud = fuser.fuse(scan, lidar_scores,
                       rgb=CameraObservation(t_rgb, rgb_scores, rgb_dets, depth),
                       thermal=CameraObservation(t_th, detections=thermal_dets))
    cloud.labels, cloud.colors, cloud.in_fov, cloud.modalities, cloud.entropy
"""

from semfuse_cli.fusion.cloud import CloudFuser, PointView, fuse_point_sources
from semfuse_cli.fusion.config import CloudFusionConfig, FusionConfig, ImageFusionConfig
from semfuse_cli.fusion.detections import (
    Boxes,
    DetectionVotes,
    combine_votes,
    gaussian_weights,
    points_in_boxes,
    validated_boxes,
)
from semfuse_cli.fusion.errors import FusionConfigError, FusionError, FusionInputError
from semfuse_cli.fusion.foreground import foreground_limits
from semfuse_cli.fusion.image import ImageFuser, ImageRig, class_alpha
from semfuse_cli.fusion.overlay import overlay_labels
from semfuse_cli.fusion.records import (
    CameraObservation,
    FusedCloud,
    FusedImage,
    ImageObservation,
    Modality,
)
from semfuse_cli.fusion.warp import Correspondence, PixelWarper, clean_depth, relative_pose

__all__ = [
    "Boxes",
    "CameraObservation",
    "CloudFuser",
    "CloudFusionConfig",
    "Correspondence",
    "DetectionVotes",
    "FusedCloud",
    "FusedImage",
    "FusionConfig",
    "FusionConfigError",
    "FusionError",
    "FusionInputError",
    "ImageFuser",
    "ImageFusionConfig",
    "ImageObservation",
    "ImageRig",
    "Modality",
    "PixelWarper",
    "PointView",
    "class_alpha",
    "clean_depth",
    "combine_votes",
    "foreground_limits",
    "fuse_point_sources",
    "gaussian_weights",
    "overlay_labels",
    "points_in_boxes",
    "relative_pose",
    "validated_boxes",
]
