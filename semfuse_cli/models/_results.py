"""Checks of what a decoder returned, before semfuse maps or fuses it.

A decoder (a user's above all) may return arrays of the wrong shape, NaN from a broken
graph, scores outside ``[0, 1]`` or class ids its label map does not have; any of them
would reach the clouds, the map and the PLY files unnoticed. Each is a
:class:`DecoderError` that names the manifest and the decoder instead.

The full checks of dense probabilities (finite, non-negative, summing to 1 over the
classes) cost a pass over the ``(K, h, w)`` array and run for user decoders only; the
built-in decoders normalize by construction, and a NaN from the graph itself is caught by
:meth:`ClassMapping._sum_into_fused` on the per-pixel sums it computes anyway.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, I64
from semfuse_cli.models.decoding import BoxDetections
from semfuse_cli.models.errors import DecoderError
from semfuse_cli.models.labels import ClassMapping

#: How far a score or a probability sum may stray from its range (float32 rounding).
TOLERANCE = 1e-3


class ResultCheck:
    """The checks of one model's decoder results; messages name the manifest and decoder."""

    def __init__(self, manifest_path: Path, decoder: str, mapping: ClassMapping) -> None:
        self.where = f"{manifest_path}: decoder '{decoder}'"
        self.mapping = mapping

    def _fail(self, problem: str) -> DecoderError:
        return DecoderError(
            f"{self.where} returned {problem} (see docs/models.md, 'User decoders')."
        )

    def detections(self, decoded: BoxDetections) -> tuple[F32, I64, F32]:
        """Boxes ``(M, 4)``, class ids ``(M,)`` and scores ``(M,)`` of a detection result."""
        boxes = np.asarray(decoded.boxes, dtype=np.float32)
        if boxes.size == 0:
            boxes = np.zeros((0, 4), np.float32)
        elif boxes.ndim != 2 or boxes.shape[1] != 4:
            raise self._fail(
                f"boxes of shape {boxes.shape}; expected (M, 4) as x_min, y_min, x_max, y_max"
            )
        raw_ids, scores = np.asarray(decoded.class_ids), np.asarray(decoded.scores, np.float32)
        if raw_ids.size == 0 and boxes.shape[0] == 0:
            raw_ids = raw_ids.reshape(0)
        if scores.size == 0 and boxes.shape[0] == 0:
            scores = scores.reshape(0)
        if raw_ids.ndim != 1 or scores.ndim != 1:
            raise self._fail(
                f"class ids of shape {raw_ids.shape} and scores of shape {scores.shape}; "
                "expected (M,) each"
            )
        if not boxes.shape[0] == raw_ids.shape[0] == scores.shape[0]:
            raise self._fail(
                f"{boxes.shape[0]} boxes, {raw_ids.shape[0]} class ids and {scores.shape[0]} "
                "scores; they must match"
            )
        if not np.isfinite(boxes).all():
            raise self._fail(f"box coordinates that are not finite ({_count_bad(boxes)})")
        if not np.isfinite(scores).all():
            raise self._fail(f"scores that are not finite ({_count_bad(scores)})")
        if scores.size and (scores.min() < -TOLERANCE or scores.max() > 1 + TOLERANCE):
            raise self._fail(
                f"scores from {scores.min():g} to {scores.max():g}; a detection score is a "
                "probability in [0, 1] (apply the sigmoid in the model or the decoder)"
            )
        return boxes, self._class_ids(raw_ids), scores

    def _class_ids(self, raw: NDArray[Any]) -> I64:
        if raw.dtype.kind == "f":
            if not np.isfinite(raw).all() or not np.array_equal(raw, np.rint(raw)):
                raise self._fail("class ids that are not whole numbers")
        elif raw.dtype.kind not in "iub":
            raise self._fail(f"class ids of type {raw.dtype}; expected integers")
        ids = raw.astype(np.int64)
        if ids.size and ids.min() < 0:
            raise self._fail(f"class id {int(ids.min())}; model class ids start at 0")
        k = self.mapping.num_model_classes
        if ids.size and not self.mapping.extendable and ids.max() >= k:
            raise self._fail(
                f"class id {int(ids.max())}, but label map '{self.mapping.source}' covers {k} "
                "classes; pick the label map of the model's training set"
            )
        return ids

    def probabilities(self, probs: NDArray[Any]) -> F32:
        """``(K, h, w)`` probabilities: finite, non-negative, summing to 1 over ``K``."""
        if probs.ndim != 3:
            raise self._fail(f"probabilities of shape {probs.shape}; expected (K, h, w)")
        values = np.asarray(probs, dtype=np.float32)
        if not np.isfinite(values).all():
            raise self._fail(f"probabilities that are not finite ({_count_bad(values)})")
        if values.size and values.min() < 0:
            raise self._fail(f"negative probabilities (down to {values.min():g})")
        sums = values.sum(axis=0)
        worst = float(np.abs(sums - 1.0).max()) if sums.size else 0.0
        if worst > TOLERANCE:
            raise self._fail(
                f"probabilities whose sums over the {values.shape[0]} classes differ from 1 by "
                f"up to {worst:g}; apply the soft-max in the decoder, or return logits to the "
                "built-in segmentation_logits decoder"
            )
        return values

    def labels(self, labels: NDArray[Any], confidence: float) -> I64:
        """``(h, w)`` model class indices (negative: no class) and a confidence in (0, 1]."""
        raw = np.asarray(labels)
        if raw.ndim != 2:
            raise self._fail(f"labels of shape {raw.shape}; expected (h, w)")
        if raw.dtype.kind == "f":
            if not np.isfinite(raw).all() or not np.array_equal(raw, np.rint(raw)):
                raise self._fail("labels that are not whole numbers")
        elif raw.dtype.kind not in "iub":
            raise self._fail(f"labels of type {raw.dtype}; expected integers")
        if not 0.0 < float(confidence) <= 1.0:
            raise self._fail(f"a label confidence of {confidence}; use (0, 1]")
        return raw.astype(np.int64, copy=False)


def _count_bad(values: NDArray[Any]) -> str:
    bad = int(np.count_nonzero(~np.isfinite(values)))
    return f"{bad} of {values.size}"
