"""Cloud fusion: one LiDAR scan labeled from LiDAR, RGB and thermal (paper Eq. 2-3).

Per scan, the recipe is:

1. move the scan's points into each camera's frame at that camera's capture time, per
   point deskewed (Eq. 1 with per-point times; one deskew into the base frame, then one
   rigid transform per camera);
2. project them; keep those the camera sees (in the image, and not hidden behind nearer
   scan points or behind the aligned depth image);
3. inside the RGB camera's view, sample its class scores bilinearly and blend:
   ``c = (1 - w_img) c_LiDAR + w_img c_img`` (Eq. 2); elsewhere keep the LiDAR scores;
4. for every RGB and thermal box, take the points inside it, keep the box's depth
   foreground (:mod:`.foreground`), weight them with the box's Gaussian and blend the
   detected class in: ``c = (1 - w_det) c + w_det c_det`` (Eq. 3, boxes combined as in
   :mod:`.detections`);
5. label (argmax), colour, entropy, and the modalities that contributed.

:func:`fuse_points` is steps 2-5 on points already in the camera frames;
:class:`CloudFuser` adds step 1 from the trajectory and the TF tree.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from semfuse_cli.frames import Detections, LidarScan
from semfuse_cli.fusion._scores import argmax_labels, labels_and_entropy
from semfuse_cli.fusion.config import CloudFusionConfig
from semfuse_cli.fusion.detections import combine_votes, points_in_boxes, validated_boxes
from semfuse_cli.fusion.errors import FusionInputError
from semfuse_cli.fusion.foreground import foreground_limits
from semfuse_cli.fusion.records import CameraObservation, FusedCloud, Modality
from semfuse_cli.fusion.visibility import (
    depth_image_visible,
    frustum_candidates,
    frustum_tangents,
    swept_frustum_candidates,
)
from semfuse_cli.geometry import (
    CameraModel,
    MotionChain,
    Projection,
    ProjectionConfig,
    TfTree,
    Trajectory,
    apply_per_point,
    invert_transform,
    project_points,
    sample_bilinear,
    unique_stamps,
)
from semfuse_cli.geometry.lidar_spacing import AngularSpacing, angular_spacing
from semfuse_cli.geometry.visibility import angular_buffer_visible
from semfuse_cli.sync import SyncedScan
from semfuse_cli.taxonomy import Taxonomy

ViewKind = Literal["rgb", "thermal"]
Index = NDArray[np.intp]
_DETECTION_BIT = {"rgb": Modality.RGB_DET, "thermal": Modality.THERMAL_DET}
# The deskew motion bound samples the sweep at this many instants and is widened by the
# factor (room for accelerations within a sweep; the samples are ~3 ms apart).
_MOTION_SAMPLES = 33
_SLACK_FACTOR = 1.5


@dataclass(frozen=True, slots=True, eq=False)
class PointView:
    """One camera's view of a scan's points.

    Attributes:
        kind: ``rgb`` (its detections count as RGB_DET) or ``thermal`` (THERMAL_DET).
        camera: the camera model (its image size fixes the score and depth image sizes).
        points: ``(M, 3) float64`` the scan's valid points in this camera's optical frame at
            ``observation.stamp_ns``, or in any frame when ``transform`` is given; NaN rows
            are never visible. With ``candidates``, one row per candidate instead.
        observation: the camera's scores, detections and depth.
        transform: ``(4, 4)`` from the frame of ``points`` to the camera frame, or None
            (``points`` are camera-frame already). Points are then transformed only
            where they lie in front of the camera, which saves work for wide scans.
        tangents: the cull cone of :func:`.visibility.frustum_tangents`; computed from
            the camera when not given.
        candidates: ``(K,) intp`` the valid points (indices into the scan's valid points)
            that may be visible, or None (all of them); ``points`` then holds just these
            ``K`` points. :class:`CloudFuser` passes the points its conservative cull keeps.
    """

    kind: ViewKind
    camera: CameraModel
    points: NDArray[np.float64]
    observation: CameraObservation
    transform: NDArray[np.float64] | None = None
    tangents: tuple[float, float] | None = None
    candidates: Index | None = None


@dataclass(frozen=True, slots=True, eq=False)
class _Hits:
    """The scan points one camera sees (indices into the full scan)."""

    in_image: Index
    visible: Index
    uv: NDArray[np.float64]
    depth: NDArray[np.float64]


def _check_image(array: NDArray[np.generic], shape: tuple[int, ...], what: str) -> None:
    if array.shape != shape:
        raise FusionInputError(
            f"{what} has shape {array.shape}, but the camera model expects {shape}; "
            "resize the model output to the camera image or use that camera's CameraInfo."
        )


def _in_front(view: PointView, cfg: CloudFusionConfig) -> tuple[Index, NDArray[np.float64]]:
    """Indices (into the valid points) of the view's points within the depth range, and
    those points in the camera frame."""
    points = np.asarray(view.points, dtype=np.float64)
    if view.transform is not None and points.shape[0]:
        t = np.asarray(view.transform, dtype=np.float64)
        # cv2.transform, not a BLAS product: OpenBLAS threads make tall-skinny products slow.
        moved = cv2.transform(np.ascontiguousarray(points).reshape(-1, 1, 3), t[:3, :])
        points = np.asarray(moved, dtype=np.float64).reshape(-1, 3)
    z = points[:, 2]
    keep = np.flatnonzero((z >= cfg.min_depth_m) & (z <= cfg.max_depth_m))
    rows = view.candidates
    return (keep if rows is None else rows[keep]), points[keep]


def _project(
    view: PointView, index: Index, cfg: CloudFusionConfig, spacing: AngularSpacing
) -> _Hits:
    """Steps 2 of the recipe: which of the scan points ``index`` this camera sees."""
    cam = view.camera
    tangents = view.tangents if view.tangents is not None else frustum_tangents(cam)
    cand, points = _in_front(view, cfg)
    keep = frustum_candidates(points, tangents, cfg.min_depth_m, cfg.max_depth_m)
    cand = cand[keep]
    depth_img = view.observation.depth
    if cfg.depth_check and depth_img is not None:
        _check_image(depth_img, (cam.height, cam.width), f"the {view.kind} depth image")
    proj, visible = _visibility(cam, points[keep], depth_img, cfg, spacing)
    seen = np.flatnonzero(visible)
    return _Hits(
        in_image=index[cand[proj.in_image]],
        visible=index[cand[seen]],
        uv=proj.uv[seen],
        depth=proj.depth[seen],
    )


def occlusion_tolerance_rel(cfg: CloudFusionConfig, spacing: AngularSpacing) -> float:
    """The depth buffer's relative tolerance: how much deeper than the nearest return in
    the window a surface seen at ``occlusion_grazing_deg`` from grazing gets over the
    window's vertical half-angle (its own samples must not hide it)."""
    half = cfg.occlusion_radius_cells * cfg.occlusion_cell * spacing.vertical_rad
    return float(half / np.tan(np.radians(cfg.occlusion_grazing_deg)))


def _visibility(
    camera: CameraModel,
    points: NDArray[np.float64],
    depth_image: NDArray[np.floating] | None,
    cfg: CloudFusionConfig,
    spacing: AngularSpacing,
) -> tuple[Projection, NDArray[np.bool_]]:
    proj = project_points(
        camera,
        points,
        ProjectionConfig(
            deskew=cfg.deskew, min_depth_m=cfg.min_depth_m, max_depth_m=cfg.max_depth_m
        ),
    )
    visible = proj.visible.copy()
    fx, fy = float(camera.k[0, 0]), float(camera.k[1, 1])
    if cfg.zbuffer:
        idx = np.flatnonzero(visible)
        cell = cfg.occlusion_cell
        visible[idx] = angular_buffer_visible(
            proj.uv[idx],
            proj.depth[idx],
            (fx, fy),
            (cell * spacing.horizontal_rad, cell * spacing.vertical_rad),
            radius_cells=cfg.occlusion_radius_cells,
            tolerance_m=cfg.occlusion_tolerance_m,
            tolerance_rel=occlusion_tolerance_rel(cfg, spacing),
        )
    if cfg.depth_check and depth_image is not None:
        idx = np.flatnonzero(visible)
        visible[idx] = depth_image_visible(
            proj.uv[idx],
            proj.depth[idx],
            depth_image,
            radius_px=round(float(np.radians(cfg.depth_radius_deg)) * fx),
            tolerance_m=cfg.depth_tolerance_m,
            tolerance_rel=cfg.depth_tolerance_rel,
        )
    return proj, visible


def occlusion_visible(
    camera: CameraModel,
    points: NDArray[np.float64],
    depth_image: NDArray[np.floating] | None,
    config: CloudFusionConfig,
    spacing: AngularSpacing | None = None,
) -> NDArray[np.bool_]:
    """``(M,) bool``: which camera-frame points ``(M, 3)`` the camera sees, by the
    configured occlusion tests (in the image, not behind nearer scan points, not behind
    the depth image): the test of :func:`fuse_points` on its own. ``spacing``: the LiDAR's
    (default: ``lidar_spacing_deg``, else :data:`DEFAULT_SPACING`)."""
    return _visibility(camera, points, depth_image, config, spacing_of(config, spacing))[1]


#: The angular spacing assumed where neither the config nor a scan says (an HDL-64's).
DEFAULT_SPACING = AngularSpacing(float(np.radians(0.17)), float(np.radians(0.42)))


def spacing_of(config: CloudFusionConfig, measured: AngularSpacing | None) -> AngularSpacing:
    """The configured spacing, else the measured one, else :data:`DEFAULT_SPACING`."""
    if config.lidar_spacing_deg is not None:
        h, v = config.lidar_spacing_deg
        return AngularSpacing(float(np.radians(h)), float(np.radians(v)))
    return measured if measured is not None else DEFAULT_SPACING


def _detection_pairs(
    hits: _Hits,
    detections: Detections | None,
    cfg: CloudFusionConfig,
    taxonomy: Taxonomy,
    kind: str,
) -> tuple[Index, Index, NDArray[np.float64]]:
    """Step 4 for one camera: ``(point, class, weight)`` of the foreground pairs."""
    boxes = validated_boxes(detections, taxonomy.num_classes, f"{kind} detections")
    if len(boxes) == 0 or hits.visible.size == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty, np.zeros(0)
    point, box, weight = points_in_boxes(hits.uv, boxes)
    if cfg.use_clustering:
        depth = hits.depth[point]
        limits = foreground_limits(
            depth,
            box,
            len(boxes),
            quantile=cfg.quantile,
            gap_m=cfg.cluster_gap_m,
            gap_rel=cfg.cluster_gap_rel,
            min_points=cfg.cluster_min_points,
        )
        keep = depth <= limits[box]
        point, box, weight = point[keep], box[keep], weight[keep]
    return hits.visible[point], boxes.class_ids[box], weight


def fuse_points(
    lidar_scores: NDArray[np.floating],
    views: Sequence[PointView],
    config: CloudFusionConfig,
    taxonomy: Taxonomy,
    *,
    valid: NDArray[np.bool_] | None = None,
    stamp_ns: int = 0,
    frame_id: str = "",
    spacing: AngularSpacing | None = None,
) -> FusedCloud:
    """Fuse one scan's LiDAR scores with the camera views (recipe steps 2-5).

    Args:
        lidar_scores: ``(N, C)`` LiDAR segmentation probabilities of every point.
        views: the cameras; each view's ``points`` has one row per valid point.
        config: the fusion settings.
        taxonomy: the fused class set (``C``, colours, ``unlabeled_id``).
        valid: ``(N,) bool`` the scan's valid returns (default: all). Invalid points keep
            their LiDAR scores, get the ``unlabeled_id`` and no modality bits.
        stamp_ns, frame_id: copied into the result.
        spacing: the LiDAR's angular spacing, for the occlusion test (see
            :func:`spacing_of`).

    Raises:
        FusionInputError: scores, points, depth or detections of the wrong shape or value.
    """
    fused, _ = fuse_point_sources(
        lidar_scores,
        views,
        config,
        taxonomy,
        valid=valid,
        stamp_ns=stamp_ns,
        frame_id=frame_id,
        image_only=False,
        spacing=spacing,
    )
    return fused


def fuse_point_sources(
    lidar_scores: NDArray[np.floating],
    views: Sequence[PointView],
    config: CloudFusionConfig,
    taxonomy: Taxonomy,
    *,
    valid: NDArray[np.bool_] | None = None,
    stamp_ns: int = 0,
    frame_id: str = "",
    image_only: bool = True,
    spacing: AngularSpacing | None = None,
) -> tuple[FusedCloud, FusedCloud | None]:
    """:func:`fuse_points`, and with ``image_only`` the image-only cloud from the same
    projection: ``w_img = 1`` over uniform LiDAR scores (see
    :meth:`CloudFuser.fuse_sources`); its entropy is not computed (zeros)."""
    c = taxonomy.num_classes
    scores = np.array(lidar_scores, dtype=np.float32, copy=True)
    if scores.ndim != 2 or scores.shape[1] != c:
        raise FusionInputError(
            f"LiDAR scores must be (N, {c}) for the {c}-class taxonomy, got {scores.shape}."
        )
    n = scores.shape[0]
    ok = np.ones(n, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    if ok.shape != (n,):
        raise FusionInputError(f"the valid mask must be ({n},), got {ok.shape}.")
    index = np.flatnonzero(ok)
    in_fov = np.zeros(n, dtype=bool)
    modalities = np.zeros(n, dtype=np.uint8)
    modalities[index] = Modality.LIDAR
    only = np.full((n, c), 1.0 / c, dtype=np.float32) if image_only else None
    only_modalities = modalities.copy() if image_only else None
    touched = np.zeros(n, dtype=bool)  # points whose image-only scores are not uniform
    spacing = spacing_of(config, spacing)
    pairs: list[tuple[Index, Index, NDArray[np.float64], Modality]] = []
    for view in views:
        rows = index.size if view.candidates is None else view.candidates.size
        if view.points.shape != (rows, 3):
            what = "valid point of the scan" if view.candidates is None else "candidate"
            raise FusionInputError(
                f"the {view.kind} view has points of shape {view.points.shape}; it needs "
                f"({rows}, 3), one row per {what}."
            )
        hits = _project(view, index, config, spacing)
        obs = view.observation
        if obs.scores is not None:
            cam = view.camera
            _check_image(obs.scores, (cam.height, cam.width, c), f"the {view.kind} scores")
            in_fov[hits.in_image] = True
            if hits.visible.size:
                c_img = sample_bilinear(obs.scores, hits.uv, config.sampling)
                w = np.float32(config.w_img)
                scores[hits.visible] = (1.0 - w) * scores[hits.visible] + w * c_img  # Eq. 2
                modalities[hits.visible] |= np.uint8(Modality.RGB_SEG)
                if config.w_img == 1.0:  # the LiDAR no longer contributes there
                    modalities[hits.visible] &= np.uint8(0xFF ^ Modality.LIDAR)
                if only is not None and only_modalities is not None:
                    only[hits.visible] = c_img
                    only_modalities[hits.visible] = Modality.RGB_SEG
                    touched[hits.visible] = True
        if config.use_detections and obs.detections is not None:
            point, cls, weight = _detection_pairs(hits, obs.detections, config, taxonomy, view.kind)
            pairs.append((point, cls, weight, _DETECTION_BIT[view.kind]))
    if pairs:
        votes = combine_votes(
            np.concatenate([p[0] for p in pairs]),
            np.concatenate([p[1] for p in pairs]),
            np.concatenate([p[2] for p in pairs]),
            num_targets=n,
            num_classes=c,
            label_smoothing=config.detection_label_smoothing,
        )
        votes.apply(scores)  # Eq. 3
        if only is not None:
            votes.apply(only)
            touched[votes.targets] = True
        for point, _, weight, bit in pairs:
            modalities[point[weight > 0.0]] |= np.uint8(bit)
            if only_modalities is not None:
                only_modalities[point[weight > 0.0]] |= np.uint8(bit)
    labels, entropy = labels_and_entropy(scores)
    labels[~ok] = taxonomy.unlabeled_id
    fused = FusedCloud(
        scores=scores,
        labels=labels,
        colors=taxonomy.colorize(labels),
        in_fov=in_fov,
        modalities=modalities,
        entropy=entropy,
        stamp_ns=stamp_ns,
        frame_id=frame_id,
    )
    if only is None or only_modalities is None:
        return fused, None
    # The argmax of the points the cameras touched; the others' uniform scores give 0.
    only_labels = np.zeros(n, dtype=np.uint8)
    seen = np.flatnonzero(touched)
    only_labels[seen] = argmax_labels(only[seen])
    only_labels[~ok] = taxonomy.unlabeled_id
    return fused, FusedCloud(
        scores=only,
        labels=only_labels,
        colors=taxonomy.colorize(only_labels),
        in_fov=in_fov,
        modalities=only_modalities,
        entropy=np.zeros(n, dtype=np.float32),
        stamp_ns=stamp_ns,
        frame_id=frame_id,
    )


class CloudFuser:
    """Fuses every scan of a flight (recipe steps 1-5) for one camera rig.

    Example::

        fuser = CloudFuser(config.cloud, taxonomy, trajectory, tf,
                           rgb_camera=CameraModel.from_camera_info(rgb_info),
                           thermal_camera=CameraModel.from_camera_info(thermal_info))
        for synced in scan_synchronizer.run(frames):
            cloud = fuser.fuse_synced(synced, lidar_model.predict(synced.scan),
                                      rgb_scores=..., rgb_detections=...,
                                      thermal_detections=...)
    """

    def __init__(
        self,
        config: CloudFusionConfig,
        taxonomy: Taxonomy,
        trajectory: Trajectory,
        tf: TfTree,
        *,
        rgb_camera: CameraModel | None = None,
        thermal_camera: CameraModel | None = None,
    ) -> None:
        """Keep the rig; camera frames are the cameras' ``frame_id``.

        Raises:
            FrameLookupError: a camera frame is not connected to the odometry base frame.
        """
        self.config = config
        self.taxonomy = taxonomy
        self.trajectory = trajectory
        self.tf = tf
        self.base_frame = trajectory.child_frame_id
        self.cameras: dict[ViewKind, CameraModel] = {}
        self._from_base: dict[ViewKind, MotionChain] = {}
        self._tangents: dict[ViewKind, tuple[float, float] | None] = {}
        rig: tuple[tuple[ViewKind, CameraModel | None], ...] = (
            ("rgb", rgb_camera),
            ("thermal", thermal_camera),
        )
        for kind, cam in rig:
            if cam is None:
                continue
            self.cameras[kind] = cam
            self._from_base[kind] = MotionChain(trajectory, tf, self.base_frame, cam.frame_id)
            self._tangents[kind] = frustum_tangents(cam)
        self._to_base: dict[str, MotionChain] = {}
        # Each LiDAR's angular spacing, measured on its first scan (the occlusion test).
        self._spacings: dict[str, AngularSpacing | None] = {}
        # The cull cones of cameras given with observations (calibration changes).
        self._other_tangents: dict[int, tuple[CameraModel, tuple[float, float] | None]] = {}

    def with_config(self, config: CloudFusionConfig) -> CloudFuser:
        """The same rig with other settings (e.g. clustering off, for an ablation)."""
        return CloudFuser(
            config,
            self.taxonomy,
            self.trajectory,
            self.tf,
            rgb_camera=self.cameras.get("rgb"),
            thermal_camera=self.cameras.get("thermal"),
        )

    def _chain_to_base(self, frame_id: str) -> MotionChain:
        chain = self._to_base.get(frame_id)
        if chain is None:
            chain = MotionChain(self.trajectory, self.tf, frame_id, self.base_frame)
            self._to_base[frame_id] = chain
        return chain

    def _points_in_base(self, scan: LidarScan, index: Index) -> NDArray[np.float64]:
        chain = self._chain_to_base(scan.frame_id)
        return chain.points_in_camera(scan, scan.stamp_ns, deskew=self.config.deskew, index=index)

    def _views(
        self, scan: LidarScan, index: Index, observations: list[tuple[ViewKind, CameraObservation]]
    ) -> list[PointView]:
        """Step 1: each camera's view, with only the points it may see deskewed.

        A float32 cull of the raw points, moved with the base pose at mid-sweep, keeps a
        superset of the points in each camera's cone: each point gets a slack that bounds
        how far deskewing moves it (base motion rates times its time from mid-sweep, 1.5x).
        Only the union of the kept points is deskewed; on an OS0-128 most of the 131k points
        lie outside both cameras' views. All poses come from two trajectory look-ups (one
        costs ~0.5 ms however few stamps it has).
        """
        cfg = self.config
        t_l = scan.stamp_ns
        t_base_lidar = self._chain_to_base(scan.frame_id).t_base_lidar(t_l)
        everything = index.size == scan.xyz.shape[0]
        xyz = np.ascontiguousarray(scan.xyz if everything else scan.xyz[index], np.float32)
        x, y, z = cv2.split(xyz.reshape(-1, 1, 3))
        radius = np.asarray(cv2.magnitude(cv2.magnitude(x, y), z), dtype=np.float32).reshape(-1)
        radius += np.float32(np.linalg.norm(t_base_lidar[:3, 3]))
        # 1e-4 r + 1 mm cover the float32 rounding of the cull.
        slack = radius * np.float32(1e-4)
        slack += np.float32(1e-3)
        offsets = scan.time_offset_ns
        used = None
        mid = 0
        samples = np.zeros(0, dtype=np.int64)
        if cfg.deskew and offsets is not None and index.size:
            used = offsets if everything else offsets[index]
            lo, hi = int(used.min()), int(used.max())
            mid = (lo + hi) // 2
            samples = np.unique(np.rint(np.linspace(lo, hi, _MOTION_SAMPLES)).astype(np.int64))
            samples = samples[samples != mid]
        cams = len(observations)
        stamps = [t_l, t_l + mid, *(obs.stamp_ns for _, obs in observations)]
        poses = self.trajectory.poses_at(np.concatenate([stamps, t_l + samples]))
        base_world = invert_transform(poses[0])
        if used is not None and samples.size:
            # Base motion from mid-sweep to each sample, as rates (exact for constant ones).
            rel = invert_transform(poses[1])[None] @ poses[2 + cams :]
            dt = np.abs(samples - mid).astype(np.float64) * 1e-9
            cos = (np.trace(rel[:, :3, :3], axis1=1, axis2=2) - 1.0) / 2.0
            rotation = float(np.max(np.arccos(np.clip(cos, -1.0, 1.0)) / dt))
            translation = float(np.max(np.linalg.norm(rel[:, :3, 3], axis=1) / dt))
            motion = radius * np.float32(rotation)
            motion += np.float32(translation)
            motion *= np.abs((used - mid).astype(np.float32)) * np.float32(_SLACK_FACTOR * 1e-9)
            slack += motion
        # Raw points -> base at the scan stamp, as if measured at mid-sweep.
        t_ref_lidar = base_world @ poses[1] @ t_base_lidar
        culled: list[tuple[ViewKind, CameraObservation, NDArray[np.float64], Index]] = []
        for i, (key, obs) in enumerate(observations):
            # Eq. 1 without the LiDAR mount: camera at t_c <- base at t_l.
            chain = self._from_base[key]
            t_cam_base = chain.t_cam_base(obs.stamp_ns) @ invert_transform(poses[2 + i]) @ poses[0]
            rows = swept_frustum_candidates(
                xyz,
                t_cam_base @ t_ref_lidar,
                self._tangents_of(key, obs),
                min_depth_m=cfg.min_depth_m,
                max_depth_m=cfg.max_depth_m,
                slack=slack,
            )
            culled.append((key, obs, t_cam_base, rows))
        wanted = np.zeros(index.size, dtype=bool)
        for *_, rows in culled:
            wanted[rows] = True
        union = np.flatnonzero(wanted)
        if not union.size:
            in_base = np.zeros((0, 3))
        elif used is not None:
            times, inverse = unique_stamps(t_l + used[union].astype(np.int64))
            per_time = base_world[None] @ self.trajectory.poses_at(times) @ t_base_lidar[None]
            in_base = apply_per_point(per_time, inverse, xyz[union])
        else:
            in_base = self._points_in_base(scan, index[union])
        slot = np.cumsum(wanted) - 1  # row of each wanted point in `in_base`
        return [
            PointView(
                key,
                self._camera_of(key, obs),
                in_base[slot[rows]],
                obs,
                t_cb,
                self._tangents_of(key, obs),
                rows,
            )
            for key, obs, t_cb, rows in culled
        ]

    def _camera_of(self, key: ViewKind, obs: CameraObservation) -> CameraModel:
        """The observation's camera model (its calibration at that stamp), else the rig's."""
        cam = obs.camera
        if cam is None:
            return self.cameras[key]
        if cam.frame_id != self.cameras[key].frame_id:
            raise FusionInputError(
                f"the {key} observation's camera is frame {cam.frame_id!r}, but this "
                f"CloudFuser's {key} camera is {self.cameras[key].frame_id!r}."
            )
        return cam

    def _tangents_of(self, key: ViewKind, obs: CameraObservation) -> tuple[float, float] | None:
        cam = obs.camera
        if cam is None:
            return self._tangents[key]
        cached = self._other_tangents.get(id(cam))
        if cached is None or cached[0] is not cam:
            cached = (cam, frustum_tangents(cam))
            self._other_tangents[id(cam)] = cached
        return cached[1]

    def _observed(
        self, rgb: CameraObservation | None, thermal: CameraObservation | None
    ) -> list[tuple[ViewKind, CameraObservation]]:
        observations: list[tuple[ViewKind, CameraObservation]] = []
        given: tuple[tuple[ViewKind, CameraObservation | None], ...] = (
            ("rgb", rgb),
            ("thermal", thermal),
        )
        for key, obs in given:
            if obs is None:
                continue
            if key not in self.cameras:
                raise FusionInputError(
                    f"a {key} observation was given, but this CloudFuser has no {key} camera; "
                    f"pass {key}_camera=CameraModel.from_camera_info(...) when creating it."
                )
            observations.append((key, obs))
        return observations

    def fuse(
        self,
        scan: LidarScan,
        lidar_scores: NDArray[np.floating],
        rgb: CameraObservation | None = None,
        thermal: CameraObservation | None = None,
    ) -> FusedCloud:
        """Fuse one scan with what the RGB and thermal cameras contributed.

        Raises:
            FusionInputError: an observation for a camera the rig does not have, or inputs
                of the wrong shape.
            ExtrapolationError, TrajectoryGapError: odometry does not cover the scan's
                points or a camera stamp.
        """
        return self.fuse_sources(scan, lidar_scores, rgb, thermal, image_only=False)[0]

    def fuse_sources(
        self,
        scan: LidarScan,
        lidar_scores: NDArray[np.floating],
        rgb: CameraObservation | None = None,
        thermal: CameraObservation | None = None,
        *,
        image_only: bool = True,
    ) -> tuple[FusedCloud, FusedCloud | None]:
        """:meth:`fuse`, and with ``image_only`` also the cloud labeled from the cameras alone.

        The image-only cloud (the paper's "semantic cloud from image overlay", Table II) is
        the same projection with ``w_img = 1`` over uniform LiDAR scores: image scores and
        detections decide every point a camera sees; its ``modalities`` tell which points
        those are (no camera bit: the camera said nothing). The projection, deskewing and
        occlusion tests are computed once for both.
        """
        observations = self._observed(rgb, thermal)
        index = np.flatnonzero(scan.valid)
        # A scan without valid points has nothing to project (its cloud is empty).
        views = self._views(scan, index, observations) if observations and index.size else []

        return fuse_point_sources(
            lidar_scores,
            views,
            self.config,
            self.taxonomy,
            valid=scan.valid,
            stamp_ns=scan.stamp_ns,
            frame_id=scan.frame_id,
            image_only=image_only,
            spacing=self.spacing(scan) if views else None,
        )

    def spacing(self, scan: LidarScan) -> AngularSpacing | None:
        """The angular spacing of ``scan``'s LiDAR, measured once per frame id (None: too
        few returns; the default applies)."""
        if scan.frame_id not in self._spacings:
            found = None
            if self.config.lidar_spacing_deg is None:
                found = angular_spacing(scan.xyz[scan.valid])
            self._spacings[scan.frame_id] = found
        return self._spacings[scan.frame_id]

    def observations(
        self,
        synced: SyncedScan,
        *,
        rgb_scores: NDArray[np.float32] | None = None,
        rgb_detections: Detections | None = None,
        thermal_detections: Detections | None = None,
        rgb_camera: CameraModel | None = None,
        thermal_camera: CameraModel | None = None,
    ) -> tuple[CameraObservation | None, CameraObservation | None]:
        """The RGB and thermal observations of a synced scan and the model outputs on it.

        The RGB (and its aligned depth) and thermal stamps come from the synced frames; a
        camera whose frame is missing contributes nothing. ``rgb_camera``,
        ``thermal_camera``: the models in effect at the frames' stamps, where a calibration
        changes during the log (None: the rig's).
        """
        rgb = thermal = None
        if synced.rgb is not None and "rgb" in self.cameras:
            depth = synced.depth.depth if synced.depth is not None else None
            rgb = CameraObservation(
                synced.rgb.stamp_ns, rgb_scores, rgb_detections, depth, rgb_camera
            )
        elif rgb_scores is not None or rgb_detections is not None:
            raise FusionInputError(
                "RGB scores or detections were given for a scan without an RGB frame (or a "
                "fuser without an RGB camera); they cannot be projected without its stamp."
            )
        if synced.thermal is not None and "thermal" in self.cameras:
            thermal = CameraObservation(
                synced.thermal.stamp_ns, detections=thermal_detections, camera=thermal_camera
            )
        elif thermal_detections is not None:
            raise FusionInputError(
                "thermal detections were given for a scan without a thermal frame (or a "
                "fuser without a thermal camera); they cannot be projected without its stamp."
            )
        return rgb, thermal

    def fuse_synced(
        self,
        synced: SyncedScan,
        lidar_scores: NDArray[np.floating],
        *,
        rgb_scores: NDArray[np.float32] | None = None,
        rgb_detections: Detections | None = None,
        thermal_detections: Detections | None = None,
    ) -> FusedCloud:
        """:meth:`fuse` for a :class:`~semfuse_cli.sync.SyncedScan` and the model outputs
        (see :meth:`observations`)."""
        rgb, thermal = self.observations(
            synced,
            rgb_scores=rgb_scores,
            rgb_detections=rgb_detections,
            thermal_detections=thermal_detections,
        )
        return self.fuse(synced.scan, lidar_scores, rgb, thermal)
