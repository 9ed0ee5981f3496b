"""Small dense products on large arrays without BLAS.

``(N, 3) @ (3, 3)`` through numpy goes to multi-threaded OpenBLAS, whose spinning threads
stall badly when the cores are shared (50-100x slower next to Open3D's threads than
alone). OpenCV's ``transform`` and plain element-wise sums do the same work single-threaded
and are immune to that.
"""

from __future__ import annotations

import cv2
import numpy as np

from semfuse_cli._arrays import Floats


def rotate(vectors: Floats, rotation: Floats) -> Floats:
    """``vectors (N, 3) @ rotation.T``: each row rotated by ``rotation (3, 3)``; keeps dtype."""
    v = np.ascontiguousarray(vectors)
    m = np.asarray(rotation, dtype=v.dtype)
    out = cv2.transform(v.reshape(-1, 1, 3), m)
    return np.asarray(out.reshape(-1, 3))


def dot3(vectors: Floats, w: Floats) -> Floats:
    """``(N,)`` dot products of the rows of ``vectors (N, 3)`` with one ``w (3,)``."""
    x, y, z = (vectors.dtype.type(c) for c in np.asarray(w).ravel())
    return np.asarray(vectors[:, 0] * x + vectors[:, 1] * y + vectors[:, 2] * z)
