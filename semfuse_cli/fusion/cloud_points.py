"""Cloud fusion on points already in the cameras' frames (steps 2-5 of :mod:`.cloud`).

Each camera's view of a scan (:class:`PointView`) is projected and occlusion-tested on its
own. Where several RGB cameras see a point, their image scores are combined by the
**least-entropy rule**: the point takes the class scores of the camera whose sampled
distribution is the most certain (lowest Shannon entropy; the first camera on a tie), and
Eq. 2 blends those once: ``c = (1 - w_img) c_LiDAR + w_img c_img``. Detections of every
camera vote together (Eq. 3, :mod:`.detections`). Every camera's geometric hits
(``in_image``: the point projects into its image) and its occlusion-tested ones
(``visible``) are kept per camera name in :attr:`FusedCloud.cameras`.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import cv2
import numpy as np

from semfuse_cli._arrays import F32, F64, U8, Array, Bool, Floats, Index
from semfuse_cli.frames import Detections
from semfuse_cli.fusion._scores import argmax_labels, labels_and_entropy
from semfuse_cli.fusion.config import CloudFusionConfig
from semfuse_cli.fusion.detections import combine_votes, points_in_boxes, validated_boxes
from semfuse_cli.fusion.errors import FusionInputError
from semfuse_cli.fusion.foreground import foreground_mask
from semfuse_cli.fusion.records import CameraHits, CameraObservation, FusedCloud, Modality
from semfuse_cli.fusion.visibility import depth_image_visible, frustum_candidates, frustum_tangents
from semfuse_cli.geometry import (
    CameraModel,
    Projection,
    ProjectionConfig,
    project_points,
    sample_bilinear,
)
from semfuse_cli.geometry.lidar_spacing import AngularSpacing
from semfuse_cli.geometry.visibility import angular_buffer_visible
from semfuse_cli.taxonomy import Taxonomy

ViewKind = Literal["rgb", "thermal"]
_DETECTION_BIT = {"rgb": Modality.RGB_DET, "thermal": Modality.THERMAL_DET}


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
        name: the camera's name (its hits are kept under it; default: ``kind``).
    """

    kind: ViewKind
    camera: CameraModel
    points: F64
    observation: CameraObservation
    transform: F64 | None = None
    tangents: tuple[float, float] | None = None
    candidates: Index | None = None
    name: str = ""


@dataclass(frozen=True, slots=True, eq=False)
class _Hits:
    """The scan points one camera sees (indices into the full scan)."""

    in_image: Index
    visible: Index
    uv: F64
    depth: F64


def _check_image(array: Array, shape: tuple[int, ...], what: str) -> None:
    if array.shape != shape:
        raise FusionInputError(
            f"{what} has shape {array.shape}, but the camera model expects {shape}; "
            "resize the model output to the camera image or use that camera's CameraInfo."
        )


def _in_front(view: PointView, cfg: CloudFusionConfig) -> tuple[Index, F64]:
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
    points: F64,
    depth_image: Floats | None,
    cfg: CloudFusionConfig,
    spacing: AngularSpacing,
) -> tuple[Projection, Bool]:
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
    points: F64,
    depth_image: Floats | None,
    config: CloudFusionConfig,
    spacing: AngularSpacing | None = None,
) -> Bool:
    """``(M,) bool``: which camera-frame points ``(M, 3)`` the camera sees, by the
    configured occlusion tests (in the image, not behind nearer scan points, not behind
    the depth image): the test of :func:`fuse_point_sources` on its own. ``spacing``: the LiDAR's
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
) -> tuple[Index, Index, F64]:
    """Step 4 for one camera: ``(point, class, weight)`` of the foreground pairs."""
    boxes = validated_boxes(detections, taxonomy.num_classes, f"{kind} detections")
    if len(boxes) == 0 or hits.visible.size == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty, np.zeros(0)
    point, box, weight = points_in_boxes(hits.uv, boxes)
    if cfg.use_clustering:
        keep = foreground_mask(hits.depth[point], box, len(boxes), cfg)
        point, box, weight = point[keep], box[keep], weight[keep]
    return hits.visible[point], boxes.class_ids[box], weight


def fuse_point_sources(
    lidar_scores: Floats,
    views: Sequence[PointView],
    config: CloudFusionConfig,
    taxonomy: Taxonomy,
    *,
    valid: Bool | None = None,
    stamp_ns: int = 0,
    frame_id: str = "",
    image_only: bool = True,
    spacing: AngularSpacing | None = None,
) -> tuple[FusedCloud, FusedCloud | None]:
    """Fuse one scan's LiDAR scores with the camera views (recipe steps 2-5), and with
    ``image_only`` the image-only cloud from the same projection: ``w_img = 1`` over uniform
    LiDAR scores (see :meth:`CloudFuser.fuse_sources`); its entropy is not computed (zeros).

    Args:
        lidar_scores: ``(N, C)`` LiDAR segmentation probabilities of every point.
        views: the cameras; each view's ``points`` has one row per valid point.
        config: the fusion settings.
        taxonomy: the fused class set (``C``, colours, ``unlabeled_id``).
        valid: ``(N,) bool`` the scan's valid returns (default: all). Invalid points keep
            their LiDAR scores, get the ``unlabeled_id`` and no modality bits.
        stamp_ns, frame_id: copied into the result.
        image_only: also return the image-only cloud (else None).
        spacing: the LiDAR's angular spacing, for the occlusion test (see
            :func:`spacing_of`).

    Raises:
        FusionInputError: scores, points, depth or detections of the wrong shape or value.
    """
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
    blend = _Blend.start(scores, index, image_only)
    seen = _seen_by(
        views, index, config, taxonomy, spacing=spacing_of(config, spacing), in_fov=blend.in_fov
    )
    if seen.samples:  # Eq. 2, where some camera's segmentation sees the point
        blend.images(seen.samples, config.w_img)
    if seen.pairs:  # Eq. 3, every camera's boxes voting together
        blend.detections(seen.pairs, config.detection_label_smoothing)
    return blend.clouds(taxonomy, ok, stamp_ns, frame_id, seen.cameras)


@dataclass(slots=True)
class _Seen:
    """What the cameras saw of a scan: per segmenting camera its visible points and their
    sampled scores, the detection pairs, and per camera its hits."""

    samples: list[tuple[Index, F32]]
    pairs: list[tuple[Index, Index, F64, Modality]]
    cameras: dict[str, CameraHits]


def _seen_by(
    views: Sequence[PointView],
    index: Index,
    config: CloudFusionConfig,
    taxonomy: Taxonomy,
    *,
    spacing: AngularSpacing,
    in_fov: Bool,
) -> _Seen:
    """Project every view (steps 2 and 4 of the recipe); sets ``in_fov`` where a
    segmenting camera's image holds the point."""
    c = taxonomy.num_classes
    seen = _Seen([], [], {})
    for view in views:
        rows = index.size if view.candidates is None else view.candidates.size
        if view.points.shape != (rows, 3):
            what = "valid point of the scan" if view.candidates is None else "candidate"
            raise FusionInputError(
                f"the {view.kind} view has points of shape {view.points.shape}; it needs "
                f"({rows}, 3), one row per {what}."
            )
        hits = _project(view, index, config, spacing)
        seen.cameras[view.name or view.kind] = CameraHits(
            view.kind, np.sort(hits.in_image), np.sort(hits.visible)
        )
        obs = view.observation
        if obs.scores is not None:
            cam = view.camera
            _check_image(obs.scores, (cam.height, cam.width, c), f"the {view.kind} scores")
            in_fov[hits.in_image] = True
            if hits.visible.size:
                c_img = sample_bilinear(obs.scores, hits.uv, config.sampling)
                seen.samples.append((hits.visible, c_img))
        if config.use_detections and obs.detections is not None:
            point, cls, weight = _detection_pairs(hits, obs.detections, config, taxonomy, view.kind)
            seen.pairs.append((point, cls, weight, _DETECTION_BIT[view.kind]))
    return seen


@dataclass(slots=True)
class _Blend:
    """The scores being fused and the image-only ones (``only``: None without them)."""

    scores: F32
    modalities: U8
    in_fov: Bool
    only: F32 | None
    only_modalities: U8 | None
    touched: Bool  # points whose image-only scores are not uniform

    @classmethod
    def start(cls, scores: F32, index: Index, image_only: bool) -> _Blend:
        n, c = scores.shape
        modalities = np.zeros(n, dtype=np.uint8)
        modalities[index] = Modality.LIDAR
        only = np.full((n, c), 1.0 / c, dtype=np.float32) if image_only else None
        only_modalities = modalities.copy() if image_only else None
        return cls(scores, modalities, np.zeros(n, bool), only, only_modalities, np.zeros(n, bool))

    def images(self, samples: list[tuple[Index, F32]], w_img: float) -> None:
        """Eq. 2 with each point's camera (the least-entropy one where several see it)."""
        n = self.scores.shape[0]
        visible, c_img = samples[0] if len(samples) == 1 else least_entropy_views(samples, n)
        w = np.float32(w_img)
        self.scores[visible] = (1.0 - w) * self.scores[visible] + w * c_img
        self.modalities[visible] |= np.uint8(Modality.RGB_SEG)
        if w_img == 1.0:  # the LiDAR no longer contributes there
            self.modalities[visible] &= np.uint8(0xFF ^ Modality.LIDAR)
        if self.only is not None and self.only_modalities is not None:
            self.only[visible] = c_img
            self.only_modalities[visible] = Modality.RGB_SEG
            self.touched[visible] = True

    def detections(self, pairs: list[tuple[Index, Index, F64, Modality]], smoothing: float) -> None:
        """Eq. 3: the boxes' votes, combined as in :mod:`.detections`."""
        n, c = self.scores.shape
        votes = combine_votes(
            np.concatenate([p[0] for p in pairs]),
            np.concatenate([p[1] for p in pairs]),
            np.concatenate([p[2] for p in pairs]),
            num_targets=n,
            num_classes=c,
            label_smoothing=smoothing,
        )
        votes.apply(self.scores)
        if self.only is not None:
            votes.apply(self.only)
            self.touched[votes.targets] = True
        for point, _, weight, bit in pairs:
            self.modalities[point[weight > 0.0]] |= np.uint8(bit)
            if self.only_modalities is not None:
                self.only_modalities[point[weight > 0.0]] |= np.uint8(bit)

    def clouds(
        self,
        taxonomy: Taxonomy,
        ok: Bool,
        stamp_ns: int,
        frame_id: str,
        cameras: dict[str, CameraHits],
    ) -> tuple[FusedCloud, FusedCloud | None]:
        """Step 5: labels, colours and entropy of the fused (and the image-only) cloud."""
        labels, entropy = labels_and_entropy(self.scores)
        labels[~ok] = taxonomy.unlabeled_id
        made = functools.partial(
            _cloud, taxonomy, self.in_fov, stamp_ns=stamp_ns, frame_id=frame_id, cameras=cameras
        )
        fused = made(scores=self.scores, labels=labels, modalities=self.modalities, entropy=entropy)
        if self.only is None or self.only_modalities is None:
            return fused, None
        # The argmax of the points the cameras touched; the others' uniform scores give 0.
        n = self.scores.shape[0]
        only_labels = np.zeros(n, dtype=np.uint8)
        seen = np.flatnonzero(self.touched)
        only_labels[seen] = argmax_labels(self.only[seen])
        only_labels[~ok] = taxonomy.unlabeled_id
        zeros = np.zeros(n, dtype=np.float32)
        only = made(
            scores=self.only, labels=only_labels, modalities=self.only_modalities, entropy=zeros
        )
        return fused, only


def _cloud(
    taxonomy: Taxonomy,
    in_fov: Bool,
    *,
    scores: F32,
    labels: U8,
    modalities: U8,
    entropy: F32,
    **fields: Any,
) -> FusedCloud:
    return FusedCloud(
        scores=scores,
        labels=labels,
        colors=taxonomy.colorize(labels),
        in_fov=in_fov,
        modalities=modalities,
        entropy=entropy,
        **fields,
    )


def least_entropy_views(seen: Sequence[tuple[Index, F32]], n: int) -> tuple[Index, F32]:
    """The points several cameras' scores reach, each with the scores of the camera whose
    distribution there has the lowest Shannon entropy (the earlier camera on a tie).

    Args:
        seen: per camera, the points it sees (indices into the ``n`` points) and the
            ``(K, C)`` scores it samples there.
    """
    best = np.full(n, np.inf, dtype=np.float32)
    winner = np.full(n, -1, dtype=np.intp)
    row = np.zeros(n, dtype=np.intp)
    for i, (points, scores) in enumerate(seen):
        p = np.clip(scores, np.float32(1e-12), None)
        entropy = -np.einsum("kc,kc->k", scores, np.log(p), dtype=np.float32)
        better = entropy < best[points]
        chosen = points[better]
        best[chosen] = entropy[better]
        winner[chosen] = i
        row[chosen] = np.flatnonzero(better)
    visible = np.flatnonzero(winner >= 0)
    c = seen[0][1].shape[1]
    out = np.empty((visible.size, c), dtype=np.float32)
    for i, (_, scores) in enumerate(seen):
        mine = winner[visible] == i
        out[mine] = scores[row[visible[mine]]]
    return visible, out
