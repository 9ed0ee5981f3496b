"""OpenCV's element-wise maximum with a number, safe for the smallest arrays.

OpenCV's Python bindings read a ``(1, 1)`` or ``(4, 1)`` float array beside a number as a
``Scalar`` (a one-class point, a four-class voxel or pixel): ``cv2.max`` then returns four
values, or leaves a ``dst`` unclamped. Four values or fewer go to numpy instead; larger
arrays keep OpenCV's speed.
"""

from __future__ import annotations

import cv2
import numpy as np

from semfuse_cli._arrays import F32, Array

#: The largest array OpenCV's bindings may take for a ``Scalar`` beside a number.
SCALAR_SIZE = 4


def takes_number(a: Array) -> bool:
    """Whether OpenCV can pair ``a`` with a number without reading it as a ``Scalar``."""
    return a.size > SCALAR_SIZE


def maximum(a: F32, value: float, out: F32 | None = None) -> F32:
    """``max(a, value)`` element-wise of a 2-D float32 array, into ``out`` (may be ``a``)
    or a new array."""
    if not takes_number(a):
        return np.maximum(a, np.float32(value), out=out)
    if out is None:
        return np.asarray(cv2.max(a, float(value)), dtype=np.float32)
    cv2.max(a, float(value), dst=out)
    return out
