"""OpenCV kernels of the integration hot path, on class-major ``(C, U)`` planes.

numpy's float32 ``exp`` and ``log`` take ~3 ns per value on the development VM (AVX2, no
AVX-512); OpenCV's are 4-5x faster at the same accuracy (both within about 1e-6 absolute of
the float64 logarithm, 3e-7 relative for ``exp``), and its transpose is about 3x faster than
``np.ascontiguousarray(a.T)``. Every call gets a
non-empty 2-D array: the Python bindings read a 1-D array of up to four elements as a
``Scalar``, and a (1, 1) or (4, 1) one too beside a number (:mod:`semfuse_cli._opencv`).
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32
from semfuse_cli._opencv import maximum

# Log-space terms below this add nothing to a sum that holds exp(0) = 1 (float32).
_EXP_FLOOR = -80.0


def transpose(a: NDArray[Any]) -> NDArray[Any]:
    """Contiguous transpose of a 2-D ``float32`` or ``float16`` array (a copy)."""
    if a.size == 0:
        return np.empty(a.shape[::-1], dtype=a.dtype)
    a = np.ascontiguousarray(a)
    if a.dtype == np.float16:  # OpenCV before 5 has no half floats: move the bits as uint16
        return np.asarray(cv2.transpose(a.view(np.uint16))).view(np.float16)
    return np.asarray(cv2.transpose(a), dtype=a.dtype)


def clamped_log(scores: F32, min_probability: float) -> F32:
    """``log(max(p, min_probability))`` of ``(N, C) float32`` scores (Eq. 7-8), a new array.

    NaN and infinite scores stay non-finite.
    """
    if scores.size == 0:
        return np.zeros(scores.shape, dtype=np.float32)
    out = maximum(np.ascontiguousarray(scores, dtype=np.float32), min_probability)
    cv2.log(out, dst=out)
    return out


def clamp_below(a: F32, lowest: float) -> None:
    """``a = max(a, lowest)`` in place, for a 2-D ``float32`` array."""
    if a.size:
        maximum(a, lowest, out=a)


def log_normalize_planes(c: F32) -> F32:
    """:func:`~semfuse_cli.mapping.log_bayes.log_normalize_class_major` of ``(C, U)``
    float32 planes (Eq. 10-12), computed in place and returned."""
    if c.size == 0:
        return c
    top = np.asarray(cv2.reduce(c, 0, cv2.REDUCE_MAX), dtype=np.float32)  # Eq. 10
    c -= top
    # Eq. 11: the maximising class contributes exp(0) = 1 exactly, the "1 +" of the paper.
    # The other terms are summed from max(c, -80): below e^-80 a term cannot change a sum
    # of at least 1 in float32, and exp there is subnormal (or 0), which costs an x86 core
    # 10-100x per value.
    terms = maximum(c, _EXP_FLOOR)  # a 4-class voxel alone is no Scalar (semfuse_cli._opencv)
    cv2.exp(terms, dst=terms)
    total = np.asarray(cv2.reduce(terms, 0, cv2.REDUCE_SUM, dtype=cv2.CV_32F), dtype=np.float32)
    cv2.log(total, dst=total)
    c -= total  # Eq. 12: C - (M + N)
    return c
