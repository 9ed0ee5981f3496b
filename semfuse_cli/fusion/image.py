"""Image fusion: the RGB segmentation smoothed over time and fused with detections (Eq. 4-5).

Per RGB frame, the recipe is:

1. warp the previous fused scores into this frame (:mod:`.warp`: backward warp with this
   frame's depth and the relative camera pose, each pixel taking the scores of the
   previous pixel its depth was matched against; disoccluded and moved pixels unmatched);
2. smooth (Eq. 4): ``c_s = alpha * c_img + (1 - alpha) * c_prev`` per class, with the
   taxonomy's ``alpha`` (0.8 for dynamic classes such as person and car, so they follow
   motion, 0.3 for static ones); unmatched pixels take ``c_img``; renormalize;
3. fuse the RGB boxes, and the thermal boxes mapped through the depth, with the Gaussian
   weights (Eq. 5): ``c = (1 - w_det) c_s + w_det c_det``, boxes combined as in
   :mod:`.detections`, each box restricted to its depth foreground;
4. labels and the modalities; keep the result, the depth and the pose for the next frame.
   The per-pixel entropy is computed when :attr:`FusedImage.entropy` is first read.

Steps 2-4 are one compiled pass over the pixels (:mod:`._kernels`): each pixel's scores
are read once from the segmentation's interleaved ``(H, W, C)`` array, its previous scores
gathered from the previous result at the matched pixel, and the result written once,
interleaved too. That result is the next frame's previous scores (records are immutable).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import F32, F64, U8, Floats, Index
from semfuse_cli.frames import Detections
from semfuse_cli.fusion._kernels import fuse_pixels
from semfuse_cli.fusion.config import ImageFusionConfig
from semfuse_cli.fusion.detections import compact_votes, validated_boxes
from semfuse_cli.fusion.errors import FusionConfigError, FusionInputError
from semfuse_cli.fusion.image_detections import (
    PixelVotes,
    ThermalProjector,
    combine_pixel_votes,
    rgb_box_pairs,
)
from semfuse_cli.fusion.records import FusedImage, ImageObservation, Modality
from semfuse_cli.fusion.warp import (
    Correspondence,
    PixelWarper,
    clean_depth,
    relative_pose,
)
from semfuse_cli.geometry import CameraModel, MotionChain, TfTree, Trajectory
from semfuse_cli.sync import SyncedImage
from semfuse_cli.taxonomy import Taxonomy


def class_alpha(taxonomy: Taxonomy, overrides: dict[str, float] | None = None) -> F32:
    """``(C,) float32`` Eq. 4's ``alpha``: the taxonomy's, with per-name overrides.

    Raises:
        FusionConfigError: an override names a class the taxonomy does not have.
    """
    alpha = taxonomy.smoothing_alpha.copy()
    for name, value in (overrides or {}).items():
        if name not in taxonomy.names:
            raise FusionConfigError(
                f"fusion.image.alpha.{name}: no such class; the classes are "
                f"{', '.join(taxonomy.names)}."
            )
        alpha[taxonomy.names.index(name)] = value
    return alpha


@dataclass(frozen=True, slots=True, eq=False)
class _Previous:
    """What the next frame needs: the fused scores, depth, pose and stamp of this one."""

    scores: F32  # (H*W, C) the fused scores (FusedImage.scores's memory)
    depth: F32
    pose: F64
    stamp_ns: int


def _pose(value: Floats | None, what: str) -> F64 | None:
    if value is None:
        return None
    pose = np.asarray(value, dtype=np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise FusionInputError(f"{what} must be a finite (4, 4) transform, got {pose.shape}.")
    return pose


class ImageFuser:
    """Fuses the RGB frames of one camera in time order (recipe above); keeps state.

    Example::

        fuser = ImageFuser(config.image, taxonomy, rgb_camera, thermal_camera)
        for obs in observations:            # ImageObservation per RGB frame, in time order
            fused = fuser.fuse(obs)         # FusedImage
    """

    def __init__(
        self,
        config: ImageFusionConfig,
        taxonomy: Taxonomy,
        camera: CameraModel,
        thermal_camera: CameraModel | None = None,
    ) -> None:
        """Precompute the per-pixel rays, the lens table and the class weights.

        Raises:
            FusionConfigError: ``alpha`` names an unknown class.
            FusionInputError: the camera cannot be warped (see :class:`PixelWarper`).
        """
        self.config = config
        self.taxonomy = taxonomy
        self.camera = camera
        self.alpha = class_alpha(taxonomy, dict(config.alpha))
        self.warper = PixelWarper(
            camera,
            tolerance_m=config.warp_tolerance_m,
            tolerance_rel=config.warp_tolerance_rel,
            min_depth_m=config.min_depth_m,
            missing_depth_at_infinity=config.warp_missing_depth,
        )
        self.thermal = (
            None
            if thermal_camera is None
            else ThermalProjector(
                camera,
                self.warper.rays,
                thermal_camera,
                config.thermal_grid_stride,
                config.min_depth_m,
            )
        )
        self._previous: _Previous | None = None
        # The kernel's positions when there is nothing to warp from (never read then).
        self._unmatched = Correspondence(
            np.zeros((1, 1), np.float32), np.zeros((1, 1), np.float32), np.zeros((1, 1), bool)
        )

    def reset(self) -> None:
        """Forget the previous frame (a new sequence, or after a gap)."""
        self._previous = None

    # -------------------------------------------------------------------------- steps
    def _check(self, obs: ImageObservation) -> tuple[F32, F32 | None]:
        h, w, c = self.camera.height, self.camera.width, self.taxonomy.num_classes
        scores = np.ascontiguousarray(obs.scores, dtype=np.float32)
        if scores.shape != (h, w, c):
            raise FusionInputError(
                f"RGB scores have shape {scores.shape}, the camera and taxonomy need "
                f"{(h, w, c)}; resize the segmentation to the camera image."
            )
        depth = None
        if obs.depth is not None:
            if obs.depth.shape != (h, w):
                raise FusionInputError(
                    f"the depth image is {obs.depth.shape[1]}x{obs.depth.shape[0]}, the RGB "
                    f"camera {w}x{h}; use the depth aligned to the colour image."
                )
            depth = clean_depth(obs.depth, self.config.min_depth_m)
        return scores, depth

    def _correspondence(
        self, depth: F32 | None, pose: F64 | None, stamp_ns: int
    ) -> Correspondence | None:
        """Step 1: the match to the previous frame, or None (no smoothing)."""
        prev = self._previous
        if not self.config.temporal_smoothing or prev is None or depth is None or pose is None:
            return None
        if not 0 < stamp_ns - prev.stamp_ns <= self.config.max_gap_ns:
            return None
        corr = self.warper.correspondence(depth, relative_pose(prev.pose, pose), prev.depth)
        if not corr.valid.any():
            return None
        return corr

    def _votes(self, obs: ImageObservation, depth: F32 | None, modalities: U8) -> PixelVotes | None:
        """Step 3's evidence: the combined RGB and thermal box weights per pixel."""
        cfg = self.config
        if not cfg.use_detections:
            return None
        c = self.taxonomy.num_classes
        shape = (self.camera.height, self.camera.width)
        pairs: list[tuple[Index, Index, F64, Modality]] = []
        rgb = validated_boxes(obs.rgb_detections, c, "RGB detections")
        if len(rgb):
            pixel, cls, weight = rgb_box_pairs(rgb, shape, depth, cfg)
            pairs.append((pixel, cls, weight, Modality.RGB_DET))
        thermal = validated_boxes(obs.thermal_detections, c, "thermal detections")
        if len(thermal) and depth is not None and self.thermal is not None:
            t_th = _pose(obs.t_thermal_rgb, "t_thermal_rgb")
            if t_th is not None:
                pixel, cls, weight = self.thermal.pairs(thermal, depth, t_th, cfg)
                pairs.append((pixel, cls, weight, Modality.THERMAL_DET))
        if not pairs:
            return None
        for pixel, _, weight, bit in pairs:
            modalities[pixel[weight > 0.0]] |= np.uint8(bit)
        compact = compact_votes(
            np.concatenate([p[0] for p in pairs]),
            np.concatenate([p[1] for p in pairs]),
            np.concatenate([p[2] for p in pairs]),
            modalities.size,
        )
        return combine_pixel_votes(
            compact, num_classes=c, label_smoothing=cfg.detection_label_smoothing
        )

    # ---------------------------------------------------------------------------- API
    def fuse(self, obs: ImageObservation, *, input_labels: bool = False) -> FusedImage:
        """Fuse one RGB frame (frames must come in time order; see :meth:`reset`).

        ``input_labels``: also return the argmax of ``obs.scores`` themselves
        (:attr:`FusedImage.input_labels`), at the cost of that argmax alone.

        Raises:
            FusionInputError: scores, depth, poses or detections of the wrong shape.
        """
        scores, depth = self._check(obs)
        pose = _pose(obs.t_world_camera, "t_world_camera")
        h, w, c = scores.shape
        modalities = np.full(h * w, Modality.RGB_SEG, dtype=np.uint8)
        corr = self._correspondence(depth, pose, obs.stamp_ns)
        previous = np.zeros((0, c), dtype=np.float32)  # the kernel's "no previous frame"
        if corr is not None and self._previous is not None:
            temporal = corr.valid.reshape(-1).view(np.uint8) * np.uint8(Modality.TEMPORAL)
            np.bitwise_or(modalities, temporal, out=modalities)
            previous = self._previous.scores
        else:
            corr = self._unmatched
        votes = _VoteArrays.of(self._votes(obs, depth, modalities))
        out = np.empty((h * w, c), dtype=np.float32)
        labels = np.empty(h * w, dtype=np.uint8)
        first_labels = np.empty(h * w if input_labels else 0, dtype=np.uint8)
        fuse_pixels(
            scores.reshape(h * w, c),
            previous,
            corr.map_x.reshape(-1),
            corr.map_y.reshape(-1),
            corr.valid.reshape(-1),
            w,
            self.alpha,
            previous.shape[0] > 0 and self.config.normalize,
            votes.targets,
            votes.keep,
            votes.classes,
            votes.adds,
            out,
            labels,
            first_labels,
        )
        if depth is not None and pose is not None and self.config.temporal_smoothing:
            self._previous = _Previous(out, depth, pose, obs.stamp_ns)
        else:
            self._previous = None
        return FusedImage(
            out.reshape(h, w, c),
            labels.reshape(h, w),
            modalities.reshape(h, w),
            obs.stamp_ns,
            first_labels.reshape(h, w) if input_labels else None,
        )


@dataclass(frozen=True, slots=True, eq=False)
class _VoteArrays:
    """:class:`PixelVotes` as the kernel takes them (empty arrays: no votes)."""

    targets: Index
    keep: F32  # (T,) 1 - W
    classes: Index  # (A,)
    adds: F32  # (A, T) W c_det of those classes

    @staticmethod
    def of(votes: PixelVotes | None) -> _VoteArrays:
        if votes is None or votes.targets.size == 0:
            none = np.zeros(0, dtype=np.intp)
            return _VoteArrays(none, np.zeros(0, np.float32), none, np.zeros((0, 0), np.float32))
        classes = np.array([k for k, _ in votes.adds], dtype=np.intp)
        adds = np.zeros((classes.size, votes.targets.size), dtype=np.float32)
        for row, (_, add) in enumerate(votes.adds):
            adds[row] = add
        return _VoteArrays(votes.targets, np.float32(1.0) - votes.weight, classes, adds)


class ImageRig:
    """Builds :class:`ImageObservation` records from synced frames and the odometry.

    ``t_world_camera = T_world_base(t_rgb) @ T_base_rgb``; ``t_thermal_rgb`` is Eq. 1
    between the two cameras, from the RGB stamp to the thermal stamp.
    """

    def __init__(
        self, trajectory: Trajectory, tf: TfTree, rgb_frame: str, thermal_frame: str | None = None
    ) -> None:
        """Raises ``FrameLookupError`` when a camera frame is not connected to the base."""
        self.trajectory = trajectory
        self.tf = tf
        self.base_frame = trajectory.child_frame_id
        self.rgb_frame = rgb_frame
        self._rgb_static = tf.is_static(self.base_frame, rgb_frame)
        self._thermal = (
            None if thermal_frame is None else MotionChain(trajectory, tf, rgb_frame, thermal_frame)
        )

    def observation(
        self,
        synced: SyncedImage,
        scores: F32,
        rgb_detections: Detections | None = None,
        thermal_detections: Detections | None = None,
    ) -> ImageObservation:
        """The fuser's input for one synced RGB frame and the model outputs on it.

        Raises:
            ExtrapolationError, TrajectoryGapError: odometry does not cover a stamp.
        """
        t_rgb = synced.rgb.stamp_ns
        pose = None
        if synced.pose is not None:
            stamp = None if self._rgb_static else t_rgb
            pose = synced.pose @ self.tf.lookup(self.base_frame, self.rgb_frame, stamp)
        t_thermal_rgb = None
        if self._thermal is not None and synced.thermal is not None:
            t_thermal_rgb = self._thermal.transform(t_rgb, synced.thermal.stamp_ns)
        return ImageObservation(
            stamp_ns=t_rgb,
            scores=scores,
            depth=synced.depth.depth if synced.depth is not None else None,
            t_world_camera=pose,
            rgb_detections=rgb_detections,
            thermal_detections=thermal_detections if t_thermal_rgb is not None else None,
            t_thermal_rgb=t_thermal_rgb,
        )
