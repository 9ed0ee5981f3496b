"""From a model's own K classes to the fused taxonomy's C classes.

Scores: the fused probability of class ``c`` is the sum of the probabilities of the model
classes that map to ``c``,

    p_fused(c) = sum_{k : lut[k] = c} p_model(k) / Z,
    Z = sum_{k : lut[k] != unlabeled} p_model(k),

i.e. model classes that map to *unlabeled* are dropped and the rest renormalized. Where
``Z = 0`` (all mass on dropped classes) the result is uniform, ``1 / C``, which leaves a
Bayesian fusion unchanged. The sum is one vectorized add per model class.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from semfuse_cli._arrays import F32, I64, Ints
from semfuse_cli.models.errors import DecoderError
from semfuse_cli.models.manifest import LabelMapSpec
from semfuse_cli.taxonomy import Taxonomy


@dataclass(frozen=True, slots=True, eq=False)
class ClassMapping:
    """Model class index -> fused class id.

    Attributes:
        lut: ``(K,) int64`` fused id per model class; ``unlabeled_id`` for dropped classes.
        num_fused: ``C``, the number of fused classes.
        unlabeled_id: the taxonomy's ignored id (255).
        extendable: True for inline tables, whose indices beyond ``lut`` also map to
            unlabeled; False for taxonomy maps, where a larger index is a mismatch.
        source: the label map's name, or ``inline``.
    """

    lut: I64
    num_fused: int
    unlabeled_id: int
    extendable: bool
    source: str

    @property
    def num_model_classes(self) -> int:
        """``K``, the classes the label map covers."""
        return int(self.lut.shape[0])

    @property
    def fused_ids(self) -> tuple[int, ...]:
        """The fused ids this model can produce, ascending."""
        return tuple(int(i) for i in np.unique(self.lut) if i != self.unlabeled_id)

    def lut_for(self, num_classes: int) -> I64:
        """The ``(num_classes,)`` LUT for a model output with ``num_classes`` classes.

        Raises:
            DecoderError: the output has more classes than a taxonomy label map covers.
        """
        k = self.num_model_classes
        if num_classes <= k:
            return self.lut[:num_classes]
        if not self.extendable:
            raise DecoderError(
                f"the model outputs {num_classes} classes but label map '{self.source}' covers "
                f"{k}: classes {k}..{num_classes - 1} have no fused class. Pick the label map "
                "of the model's training set, or map every class in an inline label_map "
                "(unlabeled drops one)."
            )
        return np.concatenate([self.lut, np.full(num_classes - k, self.unlabeled_id, np.int64)])

    def map_probabilities(self, probabilities: F32) -> F32:
        """``(K, h, w)`` model probabilities -> ``(h, w, C)`` fused probabilities."""
        _, h, w = probabilities.shape
        fused = self.fused_planes(probabilities)
        if fused.shape[1] == 0:
            return np.zeros((h, w, self.num_fused), dtype=np.float32)
        # OpenCV's transpose of the thin (C, M) planes is ~3x numpy's copy of fused.T.
        return np.asarray(cv2.transpose(fused), np.float32).reshape(h, w, self.num_fused)

    def is_identity(self, num_classes: int) -> bool:
        """Whether a model output with ``num_classes`` classes holds the fused classes
        themselves, in their order (the bundled models): mapping it changes nothing."""
        return self._identity(self.lut_for(num_classes))

    def _identity(self, lut: I64) -> bool:
        return lut.shape[0] == self.num_fused and bool(np.array_equal(lut, np.arange(lut.shape[0])))

    def fused_planes(self, probabilities: F32) -> F32:
        """``(K, h, w)`` model probabilities -> ``(C, h * w)`` fused class planes (the
        values of :meth:`map_probabilities`, class-major: what an argmax over the classes
        reads without a transpose)."""
        k, h, w = probabilities.shape
        return self._sum_into_fused(np.ascontiguousarray(probabilities).reshape(k, h * w))

    def map_point_probabilities(self, probabilities: F32) -> F32:
        """``(..., K)`` model probabilities -> ``(..., C)`` fused probabilities."""
        lead, k = probabilities.shape[:-1], probabilities.shape[-1]
        fused = self._sum_into_fused(probabilities.reshape(-1, k).T)
        return np.ascontiguousarray(fused.T).reshape(*lead, self.num_fused)

    def _sum_into_fused(self, flat: F32) -> F32:
        """``(K, M)`` -> normalized ``(C, M)``. One vectorized add per *model class*: a
        matrix product with the one-hot ``(K, C)`` matrix does the same sums but is several
        times slower for these thin shapes."""
        lut = self.lut_for(flat.shape[0])
        if self._identity(lut):
            # The model's classes are the fused ones, in order (the bundled models): no sums.
            fused = np.array(flat, dtype=np.float32, copy=True)
        else:
            fused = np.zeros((self.num_fused, flat.shape[1]), dtype=np.float32)
            for k in np.flatnonzero(lut != self.unlabeled_id):
                fused[lut[k]] += flat[k]
        total = fused.sum(axis=0)
        if not np.isfinite(total).all():  # NaN or inf anywhere in a pixel's kept classes
            bad = int(np.count_nonzero(~np.isfinite(total)))
            raise DecoderError(
                f"the model's class scores are not finite at {bad} of {total.size} pixels; "
                "check the model (a NaN in its weights or input) and its decoder."
            )
        np.divide(fused, total, out=fused, where=total > 0)
        fused[:, total <= 0] = np.float32(1.0 / self.num_fused)
        return fused

    def map_labels(self, labels: Ints, confidence: float = 1.0) -> F32:
        """``(h, w)`` model class indices -> ``(h, w, C)`` fused probabilities.

        The mapped class gets ``confidence`` and the other classes share ``1 - confidence``;
        pixels of dropped or out-of-range classes are uniform.
        """
        c = self.num_fused
        top = int(labels.max()) + 1 if labels.size else 0
        lut = self.lut_for(max(top, 1))
        rest = (1.0 - confidence) / (c - 1) if c > 1 else 0.0
        table = np.full((lut.shape[0] + 1, c), rest, dtype=np.float32)
        kept = np.flatnonzero(lut != self.unlabeled_id)
        table[kept, lut[kept]] = confidence
        table[np.flatnonzero(lut == self.unlabeled_id)] = 1.0 / c
        table[-1] = 1.0 / c  # negative indices
        index = np.where(labels < 0, lut.shape[0], labels).astype(np.intp)
        return table[index]

    def map_class_ids(self, class_ids: Ints) -> I64:
        """``(M,)`` model class indices -> fused ids; unlabeled for dropped or unknown ones."""
        out = np.full(class_ids.shape, self.unlabeled_id, dtype=np.int64)
        inside = (class_ids >= 0) & (class_ids < self.num_model_classes)
        out[inside] = self.lut[class_ids[inside]]
        return out


def class_mapping(spec: LabelMapSpec, taxonomy: Taxonomy) -> ClassMapping:
    """Build the mapping of a manifest's label map (already validated by the manifest)."""
    uid = taxonomy.unlabeled_id
    if spec.source is not None:
        lut = np.asarray(taxonomy.label_map(spec.source).lut, dtype=np.int64)
        if spec.num_classes is not None:
            lut = lut[: spec.num_classes]
        return ClassMapping(lut, taxonomy.num_classes, uid, extendable=False, source=spec.source)
    table = spec.table or {}
    k = spec.num_classes or (max(table) + 1)
    lut = np.full(k, uid, dtype=np.int64)
    for index, name in table.items():
        lut[index] = taxonomy.id_of(name)
    return ClassMapping(lut, taxonomy.num_classes, uid, extendable=False, source="inline")
