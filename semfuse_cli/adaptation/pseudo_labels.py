"""Pseudo-labels: the fused labels a camera vouches for, as training targets.

A point of a run's cloud becomes a pseudo-label when

1. a camera saw it (``in_fov``) and the fusion labeled it;
2. the cameras' own label (``label_image``) is the fused label: the LiDAR network being
   adapted never decides a pseudo-label on its own;
3. and either the LiDAR network agrees (``label_lidar`` is the fused label too) and the
   fused label is confident, ``1 - H >= min_confidence`` (``H`` the normalized entropy of
   the fused scores the cloud stores), or the image source alone is confident: its own
   probability of the label is at least ``min_confidence`` (bounded below, see next).

Why the image's own confidence and not the fused entropy when the LiDAR disagrees: the
fused scores carry the LiDAR's share ``1 - w``, so a LiDAR that is unsure by design (a
model with a reliability prior: the real set's) caps the fused confidence, ``1 - H`` of
``0.7 e_k + 0.3 u`` is 0.51 however sure the image is, and a fused-entropy test would
select nothing there.

**The image's own confidence** is not stored in a cloud, but the fused scores bound it.
The cloud fusion blends ``c = (1 - w) c_lidar + w c_img`` (Eq. 2, ``w`` = the run's
``fusion.cloud.w_img``), so for the fused label ``k``

    c_img[k] >= (c[k] - (1 - w) m) / w,

with ``m`` the most ``c_lidar[k]`` can be: 1, or 1/2 when the LiDAR's label is another class
(a class that is not the argmax holds at most half the mass). The image counts as
confident when that bound is at least ``min_confidence``. Detections blended in (Eq. 3) are
image evidence too and raise ``c[k]`` the same way. A run written without scores
(``output.cloud_scores: false``) has no bound: only rule 4's agreement selects there.

Example::

    rule = SelectionRule(min_confidence=0.7, w_img=0.7)
    labels = select_pseudo_labels(record, rule)  # (N,) uint8, 255 = no pseudo-label
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import F32, U8, Bool
from semfuse_cli.adaptation.errors import AdaptationError
from semfuse_cli.adaptation.runs import CloudRecord

#: The label of points without a pseudo-label (the taxonomy's unlabeled id).
IGNORE = 255


@dataclass(frozen=True, slots=True)
class SelectionRule:
    """When a fused label becomes a pseudo-label (module doc).

    Attributes:
        min_confidence: least ``1 - H`` of the fused scores where the LiDAR agrees, and
            least bound on the image's probability of the label otherwise; in ``[0, 1]``.
        w_img: the run's image weight in the cloud fusion (Eq. 2), in ``(0, 1]``.
    """

    min_confidence: float = 0.7
    w_img: float = 0.7

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_confidence <= 1.0:
            raise AdaptationError(
                f"--min-confidence must be between 0 and 1, got {self.min_confidence}."
            )
        if not 0.0 < self.w_img <= 1.0:
            raise AdaptationError(f"fusion.cloud.w_img must be in (0, 1], got {self.w_img}.")


@dataclass(frozen=True, slots=True, eq=False)
class Selection:
    """Pseudo-labels of one cloud: ``labels (N,) uint8`` (255 none) and which rule chose
    each, ``agreed (N,) bool`` (LiDAR and camera agree) and ``image_only (N,) bool``."""

    labels: U8
    agreed: Bool
    image_only: Bool


def image_confidence_bound(
    scores: F32,
    labels: U8,
    lidar_agrees: Bool,
    w_img: float,
) -> F32:
    """``(N,)`` lower bound on the image's probability of each point's fused label (module
    doc); 0 for unlabeled points."""
    n, c = scores.shape
    ok = labels < c
    p = np.zeros(n, np.float32)
    p[ok] = scores[np.flatnonzero(ok), labels[ok]]
    most_lidar = np.where(lidar_agrees, np.float32(1.0), np.float32(0.5))
    bound = (p - (1.0 - w_img) * most_lidar) / w_img
    return np.where(ok, np.clip(bound, 0.0, 1.0), 0.0).astype(np.float32)


def select_pseudo_labels(record: CloudRecord, rule: SelectionRule) -> Selection:
    """The pseudo-labels of one cloud (module doc).

    Raises:
        AdaptationError: the cloud has no ``label_image`` (the run kept no image source).
    """
    if record.label_image is None:
        raise AdaptationError(
            "the run's clouds have no label_image, so semfuse adapt cannot tell what the "
            "cameras saw; rerun `semfuse process` with the image source (--sources "
            "lidar,image,fused)."
        )
    labels = record.labels
    base = record.in_fov & (labels != IGNORE) & (record.label_image == labels)
    if record.label_lidar is not None:
        lidar_agrees = record.label_lidar == labels
    else:
        lidar_agrees = np.zeros(record.num_points, dtype=bool)
    confident = (1.0 - record.entropy) >= rule.min_confidence
    agreed = base & lidar_agrees & confident
    if record.scores is not None:
        bound = image_confidence_bound(record.scores, labels, lidar_agrees, rule.w_img)
        image_only = base & ~agreed & (bound >= rule.min_confidence)
    else:
        image_only = np.zeros(record.num_points, dtype=bool)
    chosen = agreed | image_only
    out = np.where(chosen, labels, np.uint8(IGNORE)).astype(np.uint8)
    return Selection(out, agreed, image_only)
