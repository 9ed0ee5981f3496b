"""Per-point / per-pixel reductions over the class axis: argmax, entropy, normalization.

numpy reduces a short last axis (``C = 15``) slowly. Transposed to one contiguous plane
per class (one ``cv2.transpose``), every reduction becomes ``C`` element-wise OpenCV calls
on long rows, 3-5x faster than ``argmax(axis=-1)`` and its kin. The functions here take
and return such ``(C, M)`` planes.

Every OpenCV call gets 2-D ``(1, M)`` row views: the Python bindings read a 1-D array of
up to four elements as a ``Scalar``, which would silently break small inputs.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from semfuse_cli._arrays import F32, U8
from semfuse_cli._opencv import maximum

# p log p is evaluated as p log(p + tiny), so p = 0 contributes exactly 0.
_TINY = 1e-30
#: Rows per chunk of :func:`labels_and_entropy` (15 planes of 16k floats: ~1 MB, in L2).
CHUNK = 16384


def to_planes(scores: F32) -> F32:
    """``(M, C)`` scores as ``(C, M)`` contiguous class planes (a copy)."""
    m, c = scores.shape
    if m == 0:
        return np.zeros((c, 0), dtype=np.float32)
    return np.asarray(cv2.transpose(np.ascontiguousarray(scores, dtype=np.float32)), np.float32)


def argmax_planes(planes: F32, out: U8 | None = None) -> U8:
    """``(M,) uint8`` index of the largest plane per column; the first one wins ties.

    The column maxima come from one reduction; one ``cv2.compare`` per class marks the
    classes equal to it (255), masked to ``255 - k``, so the largest of those per column
    is 255 minus the lowest tied index. numpy reduces the short class axis of uint8 and
    float planes faster than ``cv2.reduce`` here (measured). ``C <= 255``; a column with a
    NaN matches no class and gets 0. ``out``: an optional ``(1, M)`` uint8 row to write
    into (returned flattened).
    """
    c, m = planes.shape
    labels = np.zeros((1, m), dtype=np.uint8) if out is None else out
    if m == 0:
        return labels.reshape(m)
    if c == 1:
        labels.fill(0)
        return labels.reshape(m)
    best = np.max(planes, axis=0, keepdims=True)
    hits = np.empty((c, m), dtype=np.uint8)
    for k in range(c):
        cv2.compare(planes[k : k + 1], best, cv2.CMP_EQ, dst=hits[k : k + 1])
    cv2.bitwise_and(hits, _inverted_classes(c, m), dst=hits)
    flat = labels.reshape(m)
    np.max(hits, axis=0, out=flat)
    cv2.bitwise_not(labels, dst=labels)
    flat[flat == 255] = 0  # no class equal to the maximum: NaN
    return flat


@functools.lru_cache(maxsize=8)
def _inverted_classes(c: int, m: int) -> U8:
    """``(C, M) uint8``, row ``k`` filled with ``255 - k`` (read-only, shared)."""
    rows = np.repeat((255 - np.arange(c)).astype(np.uint8)[:, None], m, axis=1)
    rows.flags.writeable = False
    return rows


def plane_sum(planes: F32) -> F32:
    """``(M,) float32`` sum over the class planes."""
    if planes.shape[1] == 0:
        return np.zeros(0, dtype=np.float32)
    total = np.asarray(cv2.reduce(planes, 0, cv2.REDUCE_SUM, dtype=cv2.CV_32F), np.float32)
    return total.reshape(-1)


def entropy_planes(planes: F32, work: F32 | None = None) -> F32:
    """``(M,) float32`` Shannon entropy of each column divided by ``log C`` (in ``[0, 1]``).

    The columns must be probability vectors (sum one). ``work``: an optional ``(C, M)``
    float32 scratch array (saves an allocation per call).
    """
    c, m = planes.shape
    if m == 0 or c == 1:
        return np.zeros(m, dtype=np.float32)
    flat = planes.reshape(c, m)
    logs = np.empty((c, m), dtype=np.float32) if work is None else work
    cv2.log(flat, dst=logs)
    cv2.multiply(logs, flat, dst=logs)
    out = plane_sum(logs)
    bad = np.flatnonzero(np.isnan(out))
    if bad.size:
        # p = 0 somewhere: log 0 is -inf and 0 * -inf NaN. Such columns again with
        # max(p, tiny), which keeps the log finite (any p above 1e-23 is unchanged, as with
        # p + tiny in float32); softmax scores rarely hold an exact 0, so the extra pass
        # is not paid on every column.
        if bad.size * 8 < m:
            out[bad] = _plogp_sums(flat[:, bad])
        else:
            out = _plogp_sums(flat)
    out *= np.float32(-1.0 / math.log(c))
    np.clip(out, 0.0, 1.0, out=out)
    out += np.float32(0.0)  # -0.0 (a one-hot column) reads as 0.0
    return out


def _plogp_sums(planes: F32) -> F32:
    """``(M,)`` column sums of ``p log max(p, tiny)`` of ``(C, M)`` planes."""
    p = np.ascontiguousarray(planes, dtype=np.float32)
    logs = maximum(p, _TINY)
    cv2.log(logs, dst=logs)
    cv2.multiply(logs, p, dst=logs)
    return plane_sum(logs)


def labels_and_entropy(scores: F32) -> tuple[U8, F32]:
    """``(M,) uint8`` argmax and ``(M,) float32`` normalized entropy of ``(M, C)`` scores.

    Runs over chunks of ``CHUNK`` rows, whose class planes stay in the CPU cache (the
    entropy of 131k points is ~30 % faster so).
    """
    m = scores.shape[0]
    labels = np.empty(m, dtype=np.uint8)
    entropy = np.empty(m, dtype=np.float32)
    for start in range(0, max(m, 1), CHUNK):
        planes = to_planes(scores[start : start + CHUNK])
        labels[start : start + CHUNK] = argmax_planes(planes)
        entropy[start : start + CHUNK] = entropy_planes(planes)
    return labels, entropy


def image_entropy(scores: F32) -> F32:
    """``(H, W) float32`` normalized entropy of ``(H, W, C)`` scores.

    Scores that are a view of ``(C, H, W)`` class planes are read in place; interleaved
    ones (:class:`~.records.FusedImage`'s) are transposed a chunk at a time.
    """
    h, w, c = scores.shape
    planes = scores.transpose(2, 0, 1)
    out = np.empty(h * w, dtype=np.float32)
    if planes.flags.c_contiguous and planes.dtype == np.float32:
        flat = planes.reshape(c, h * w)
        work = np.empty((c, min(CHUNK, h * w)), dtype=np.float32)
        for start in range(0, h * w, CHUNK):
            chunk = flat[:, start : start + CHUNK]
            if chunk.shape[1] != work.shape[1]:  # the last chunk: a contiguous scratch of its own
                work = np.empty(chunk.shape, dtype=np.float32)
            out[start : start + CHUNK] = entropy_planes(chunk, work)
    else:
        rows = scores.reshape(h * w, c)
        for start in range(0, h * w, CHUNK):
            out[start : start + CHUNK] = entropy_planes(to_planes(rows[start : start + CHUNK]))
    return out.reshape(h, w)


def plane_labels(planes: F32) -> U8:
    """``(M,) uint8`` argmax of ``(C, M)`` class planes, ``CHUNK`` columns at a time."""
    m = planes.shape[1]
    labels = np.empty((1, m), dtype=np.uint8)
    for start in range(0, m, CHUNK):
        stop = min(start + CHUNK, m)
        argmax_planes(planes[:, start:stop], out=labels[:, start:stop])
    return labels.reshape(m)


def argmax_labels(scores: F32) -> U8:
    """``(M,) uint8`` argmax of ``(M, C)`` scores (as :func:`labels_and_entropy`, no entropy)."""
    m = scores.shape[0]
    labels = np.empty(m, dtype=np.uint8)
    for start in range(0, max(m, 1), CHUNK):
        labels[start : start + CHUNK] = argmax_planes(to_planes(scores[start : start + CHUNK]))
    return labels
