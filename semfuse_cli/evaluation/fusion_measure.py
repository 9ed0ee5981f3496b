"""Measurements of the fusion on a flight with ground truth (``scripts/measure_fusion.py``).

Two drivers, fed with per-frame samples (model outputs plus ground-truth labels, e.g. from
a simulated flight's ``/ground_truth/...`` topics):

* :func:`measure_cloud_fusion` runs the cloud fusion as configured and its ablations on
  every scan and accumulates IoU in the layout of the paper's Table II: LiDAR-only, fused,
  both inside the camera FoV, the image overlay alone, the fusion without clustering and
  without the occlusion test; plus the person false positives inside the FoV (points
  labeled person whose truth is not) with and without clustering and occlusion test.
* :func:`measure_image_fusion` runs the image fusion with and without temporal smoothing
  and measures IoU per class and the label flicker on static classes: the fraction of
  pixels of a static ground-truth class, showing the same scene point as in the previous
  frame (matched by the warp on the ground-truth depth, same ground-truth label), whose
  fused label changes; and person IoU, so that smoothing does not lag behind people.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from semfuse_cli._arrays import F32, F64, I64, U8, Bool, Floats, Ints
from semfuse_cli.evaluation.confusion import confusion_matrix, iou_from_counts
from semfuse_cli.evaluation.tables import table_ii
from semfuse_cli.frames import LidarScan
from semfuse_cli.fusion._scores import labels_and_entropy
from semfuse_cli.fusion.cloud import CloudFuser
from semfuse_cli.fusion.config import ImageFusionConfig
from semfuse_cli.fusion.image import ImageFuser
from semfuse_cli.fusion.records import CameraObservation, ImageObservation
from semfuse_cli.fusion.warp import Correspondence, PixelWarper, clean_depth, relative_pose
from semfuse_cli.geometry import CameraModel
from semfuse_cli.taxonomy import Taxonomy


@dataclass(frozen=True, slots=True, eq=False)
class CloudSample:
    """One scan with its model outputs and per-point ground truth.

    Attributes:
        scan: the LiDAR scan.
        lidar_scores: ``(N, C) float32`` LiDAR segmentation.
        truth: ``(N,) uint8`` fused-class ground truth (``unlabeled`` ignored).
        rgb, thermal: the camera observations (as for :meth:`CloudFuser.fuse`).
    """

    scan: LidarScan
    lidar_scores: F32
    truth: U8
    rgb: CameraObservation | None = None
    thermal: CameraObservation | None = None


@dataclass(slots=True)
class _Confusions:
    num_classes: int
    tables: dict[str, I64] = field(default_factory=dict)

    def add(
        self,
        name: str,
        predicted: Ints,
        truth: Ints,
        mask: Bool | None = None,
    ) -> None:
        conf = confusion_matrix(predicted, truth, self.num_classes, mask)
        self.tables[name] = self.tables.get(name, 0) + conf

    def iou(self) -> dict[str, F64]:
        return {name: iou_from_counts(conf) for name, conf in self.tables.items()}


@dataclass(frozen=True, slots=True)
class CloudFusionReport:
    """Accumulated cloud-fusion figures of one flight.

    Attributes:
        iou: method -> ``(C,)`` IoU (NaN for absent classes), Table II rows first.
        person_false_positives: variant -> points labeled person whose truth is not,
            inside the camera FoV.
        person_points: ground-truth person points inside the camera FoV.
        scans: scans measured.
        person_false_positives_behind: variant -> those false positives that lie behind a
            person (:func:`behind_persons`): the background a loose person box paints.
    """

    iou: dict[str, F64]
    person_false_positives: dict[str, int]
    person_points: int
    scans: int
    person_false_positives_behind: dict[str, int] = dataclasses.field(default_factory=dict)

    def table(self, taxonomy: Taxonomy) -> str:
        """The IoU rows as a Markdown table in Table II's layout."""
        return table_ii(list(self.iou.items()), taxonomy)


def measure_cloud_fusion(samples: Iterable[CloudSample], fuser: CloudFuser) -> CloudFusionReport:
    """Fuse every sample as configured and with the ablations; accumulate the figures."""
    tax = fuser.taxonomy
    cfg = fuser.config
    variants = {
        "fused": fuser,
        "no_clustering": fuser.with_config(dataclasses.replace(cfg, use_clustering=False)),
        "no_occlusion": fuser.with_config(dataclasses.replace(cfg, occlusion="none")),
        "image_only": fuser.with_config(dataclasses.replace(cfg, w_img=1.0, use_detections=False)),
    }
    person = tax.id_of("person")
    acc = _Confusions(tax.num_classes)
    false_pos = dict.fromkeys(("fused", "no_clustering", "no_occlusion"), 0)
    behind = dict.fromkeys(false_pos, 0)
    person_points = scans = 0
    for s in samples:
        valid = s.scan.valid
        lidar_labels, _ = labels_and_entropy(np.asarray(s.lidar_scores, dtype=np.float32))
        out = {k: f.fuse(s.scan, s.lidar_scores, s.rgb, s.thermal) for k, f in variants.items()}
        fov = out["fused"].in_fov & valid
        acc.add("point cloud segmentation", lidar_labels, s.truth, valid)
        acc.add("fused semantic cloud", out["fused"].labels, s.truth, valid)
        acc.add("point cloud segmentation (camera FoV)", lidar_labels, s.truth, fov)
        acc.add("fused semantic cloud (camera FoV)", out["fused"].labels, s.truth, fov)
        acc.add(
            "semantic cloud from image overlay (camera FoV)", out["image_only"].labels, s.truth, fov
        )
        acc.add("fused, no clustering (camera FoV)", out["no_clustering"].labels, s.truth, fov)
        acc.add("fused, no occlusion test (camera FoV)", out["no_occlusion"].labels, s.truth, fov)
        not_person = fov & (s.truth != person)
        persons = valid & (s.truth == person)
        for key in false_pos:
            wrong = not_person & (out[key].labels == person)
            false_pos[key] += int(np.count_nonzero(wrong))
            behind[key] += behind_persons(s.scan.xyz, wrong, persons)
        person_points += int(np.count_nonzero(fov & (s.truth == person)))
        scans += 1
    return CloudFusionReport(acc.iou(), false_pos, person_points, scans, behind)


#: A point is behind a person when a person point lies within this angle of its direction
#: from the sensor and at least ``BEHIND_MARGIN_M`` nearer: the background a detection box
#: around the person covers (5 deg: 0.9 m at 10 m, a loose box's margin).
BEHIND_ANGLE_DEG = 5.0
BEHIND_MARGIN_M = 0.5


def behind_persons(xyz: Floats, points: Bool, persons: Bool) -> int:
    """How many of ``points`` lie behind one of ``persons`` as seen from the sensor origin.

    Example: a wall point 3 m behind a person, in nearly the same direction, counts; one
    more than 5 deg to the side, or one within 0.5 m of the person's range, does not.
    """
    p = np.asarray(xyz, dtype=np.float64)
    cand, occ = p[points], p[persons]
    if cand.shape[0] == 0 or occ.shape[0] == 0:
        return 0
    r_c, r_o = np.linalg.norm(cand, axis=1), np.linalg.norm(occ, axis=1)
    u_c = cand / np.maximum(r_c, 1e-9)[:, None]
    u_o = occ / np.maximum(r_o, 1e-9)[:, None]
    cos_max = math.cos(math.radians(BEHIND_ANGLE_DEG))
    count = 0
    for start in range(0, cand.shape[0], 1024):  # (1024, P) blocks bound the memory
        cos = np.einsum("ij,kj->ik", u_c[start : start + 1024], u_o)
        nearer = r_o[None, :] < r_c[start : start + 1024, None] - BEHIND_MARGIN_M
        count += int(np.count_nonzero(np.any((cos > cos_max) & nearer, axis=1)))
    return count


@dataclass(frozen=True, slots=True, eq=False)
class ImageSample:
    """One RGB frame with its inputs and per-pixel ground truth.

    Attributes:
        observation: the fuser's input.
        truth: ``(H, W) uint8`` fused-class ground truth.
        truth_depth: ``(H, W) float32`` ground-truth depth for matching scene points between
            frames (default: the observation's depth).
    """

    observation: ImageObservation
    truth: U8
    truth_depth: F32 | None = None


@dataclass(frozen=True, slots=True)
class ImageFusionReport:
    """Accumulated image-fusion figures of one sequence.

    Attributes:
        iou: method -> ``(C,)`` IoU per class.
        static_flicker: method -> fraction of static same-scene-point pixels whose label
            changed from the previous frame.
        compared_pixels: how many pixel pairs the flicker figure is over.
        frames: frames measured.
    """

    iou: dict[str, F64]
    static_flicker: dict[str, float]
    compared_pixels: int
    frames: int

    def table(self, taxonomy: Taxonomy) -> str:
        """The IoU rows as a Markdown table in Table II's layout."""
        return table_ii(list(self.iou.items()), taxonomy)


def measure_image_fusion(
    samples: Iterable[ImageSample],
    config: ImageFusionConfig,
    taxonomy: Taxonomy,
    camera: CameraModel,
    thermal_camera: CameraModel | None = None,
) -> ImageFusionReport:
    """Run the image fusion with and without smoothing on a sequence; accumulate figures."""
    names = {
        "image segmentation (CNN)": None,
        "fused, no smoothing": ImageFuser(
            dataclasses.replace(config, temporal_smoothing=False),
            taxonomy,
            camera,
            thermal_camera,
        ),
        "fused with smoothing": ImageFuser(
            dataclasses.replace(config, temporal_smoothing=True),
            taxonomy,
            camera,
            thermal_camera,
        ),
    }
    matcher = PixelWarper(
        camera,
        tolerance_m=0.05,
        tolerance_rel=0.01,
        min_depth_m=config.min_depth_m,
        missing_depth_at_infinity=False,
    )
    static = ~taxonomy.dynamic_mask
    acc = _Confusions(taxonomy.num_classes)
    changed = dict.fromkeys(names, 0)
    compared = frames = 0
    previous: tuple[dict[str, U8], ImageSample] | None = None
    for s in samples:
        obs = s.observation
        labels: dict[str, U8] = {}
        for name, fuser in names.items():
            if fuser is None:
                flat, _ = labels_and_entropy(obs.scores.reshape(-1, taxonomy.num_classes))
                labels[name] = flat.reshape(s.truth.shape)
            else:
                labels[name] = fuser.fuse(obs).labels
            acc.add(name, labels[name], s.truth)
        if previous is not None:
            counts = _flicker(previous, labels, s, matcher, static)
            if counts is not None:
                for name, n in counts[0].items():
                    changed[name] += n
                compared += counts[1]
        previous = (labels, s)
        frames += 1
    flicker = {n: (changed[n] / compared if compared else float("nan")) for n in names}
    return ImageFusionReport(acc.iou(), flicker, compared, frames)


def _flicker(
    previous: tuple[dict[str, U8], ImageSample],
    labels: dict[str, U8],
    sample: ImageSample,
    matcher: PixelWarper,
    static: Bool,
) -> tuple[dict[str, int], int] | None:
    prev_labels, prev = previous
    pose, prev_pose = sample.observation.t_world_camera, prev.observation.t_world_camera
    depth = sample.truth_depth if sample.truth_depth is not None else sample.observation.depth
    prev_depth = prev.truth_depth if prev.truth_depth is not None else prev.observation.depth
    if pose is None or prev_pose is None or depth is None or prev_depth is None:
        return None
    corr = matcher.correspondence(
        clean_depth(depth, matcher.min_depth_m),
        relative_pose(prev_pose, pose),
        clean_depth(prev_depth, matcher.min_depth_m),
    )
    select = same_point_mask(prev.truth, sample.truth, corr, static)
    out: dict[str, int] = {}
    total = 0
    for name, now in labels.items():
        out[name], total = flicker_counts(prev_labels[name], now, corr, select)
    return out, total


def flicker_counts(
    prev_labels: U8,
    labels: U8,
    corr: Correspondence,
    select: Bool,
) -> tuple[int, int]:
    """``(changed, compared)``: matched, selected pixels whose label differs from the one at
    the same scene point in the previous frame (nearest previous pixel).

    ``select`` is ``(H, W) bool``, e.g. pixels whose ground truth is a static class and
    equal to the previous ground truth there (the same scene point).
    """
    use = corr.valid & select
    if not use.any():
        return 0, 0
    col = np.rint(corr.map_x[use]).astype(np.intp)
    row = np.rint(corr.map_y[use]).astype(np.intp)
    changed = labels[use] != prev_labels[row, col]
    return int(np.count_nonzero(changed)), int(changed.size)


def same_point_mask(
    prev_truth: U8,
    truth: U8,
    corr: Correspondence,
    classes: Bool,
) -> Bool:
    """``(H, W) bool``: matched pixels whose ground truth is one of ``classes`` (``(C,)``
    bool) and equal to the previous ground truth at the matched position."""
    h, w = truth.shape
    out = np.zeros((h, w), dtype=bool)
    use = corr.valid.copy()
    col = np.rint(corr.map_x[use]).astype(np.intp)
    row = np.rint(corr.map_y[use]).astype(np.intp)
    now = truth[use].astype(np.intp)
    known = now < classes.size
    ok = known & (prev_truth[row, col] == truth[use])
    ok[known] &= classes[now[known]]
    out[use] = ok
    return out
