"""The image fusion's per-pixel pass, compiled (numba): Eq. 4, the renormalization, Eq. 5
and the argmax in one loop over the pixels.

Why compiled: with OpenCV every step is one call per class plane, so a frame went through
its 15 class planes about ten times (a transpose in, one nearest-pixel ``cv2.remap`` per
plane, the smoothing, the class sums, the scaling, the argmax's compares and maxima), each
pass streaming the 24 MB of an 848x480 frame's scores through the cache. Here each pixel's
scores are read once and written once, interleaved ``(H*W, C)`` as the segmentation gives
them, and the previous frame's scores are gathered a pixel (60 bytes) at a time instead
of a float at a time per plane. The loop is plain arithmetic in the order the OpenCV steps
used (float32, no reassociation: the class sum runs class by class), so its values are the
same up to float32 rounding.

numba compiles the kernel on its first call (about a second) and keeps the machine code in
the package's ``__pycache__`` (or the user's cache directory when that is read-only), so
later runs load it. The kernel releases the GIL (``nogil``): the pipeline's image thread
fuses while the others run Python.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

F32 = NDArray[np.float32]
_TINY = np.float32(np.finfo(np.float32).tiny)


def _argmax_py(scores: F32, p: int) -> int:
    """Index of the largest of ``scores[p]``, the first one of ties; 0 when it holds a NaN.

    Compare-and-branch per class (a branch-free select chain measured slower), the NaN
    test folded in without a branch.
    """
    best = scores[p, 0]
    nan = np.isnan(best)
    at = 0
    for k in range(1, scores.shape[1]):
        value = scores[p, k]
        nan |= np.isnan(value)
        if value > best:
            best = value
            at = k
    return 0 if nan else at


def _argmax_finite_py(scores: F32, p: int) -> int:
    """:func:`_argmax_py` of a row without NaN: the running maximum as ``max`` and the
    index as a select, so the compiled loop has no branch (twice as fast on the bench's
    random scores, whose argmax a branch cannot predict)."""
    best = scores[p, 0]
    at = 0
    for k in range(1, scores.shape[1]):
        value = scores[p, k]
        at = k if value > best else at
        best = max(best, value)
    return at


_inline = numba.njit(nogil=True, cache=True, boundscheck=False, inline="always")
_argmax = _inline(_argmax_py)
_argmax_finite = _inline(_argmax_finite_py)


def _fuse_pixels_py(  # noqa: PLR0917 (numba: no keyword-only parameters)
    current: F32,
    previous: F32,
    map_x: F32,
    map_y: F32,
    valid: NDArray[np.bool_],
    width: int,
    alpha: F32,
    normalize: bool,
    targets: NDArray[np.intp],
    keep: F32,
    vote_classes: NDArray[np.intp],
    vote_adds: F32,
    out: F32,
    labels: NDArray[np.uint8],
    input_labels: NDArray[np.uint8],
) -> None:
    """Fuse ``M`` pixels (see :meth:`~.image.ImageFuser.fuse`), into ``out`` and ``labels``.

    Args:
        current: ``(M, C)`` this frame's segmentation scores.
        previous: ``(N, C)`` the previous fused scores, an image ``width`` pixels wide;
            ``(0, C)``: no smoothing.
        map_x, map_y, valid: ``(M,)`` the pixels' previous positions (rounded to the nearest
            pixel, half to even as ``cv2.remap`` does) and whether they matched; only read
            with ``previous``.
        alpha: ``(C,)`` Eq. 4's weights of the current scores.
        normalize: scale each pixel's scores to sum one after Eq. 4.
        targets: ``(T,)`` sorted pixels with a detection vote; ``keep``: ``(T,)`` their
            ``1 - W``; ``vote_classes``: ``(A,)`` the voted classes; ``vote_adds``:
            ``(A, T)`` ``W c_det`` of those classes.
        out: ``(M, C)`` the fused scores; ``labels``: ``(M,)`` their argmax.
        input_labels: ``(M,)`` the argmax of ``current``, or ``(0,)``: not wanted.

    Every array is indexed in two dimensions in place (row views per pixel cost 2x).
    """
    m, c = current.shape
    smooth = previous.shape[0] > 0
    with_input = input_labels.shape[0] > 0
    beta = np.float32(1.0) - alpha
    t, n_targets, n_votes = 0, targets.shape[0], vote_classes.shape[0]
    for p in range(m):
        total = np.float32(0.0)
        if smooth and valid[p]:
            j = int(np.rint(map_y[p])) * width + int(np.rint(map_x[p]))
            for k in range(c):
                value = alpha[k] * current[p, k] + beta[k] * previous[j, k]  # Eq. 4
                out[p, k] = value
                total += value
        else:
            for k in range(c):
                value = current[p, k]
                out[p, k] = value
                total += value
        scale = np.float32(1.0)
        if normalize:
            scale = np.float32(1.0) / max(total, _TINY)  # an all-zero pixel stays zero
        if t < n_targets and targets[t] == p:  # Eq. 5: (1 - W) c + W c_det
            scale *= keep[t]
            for k in range(c):
                out[p, k] *= scale
            for a in range(n_votes):
                out[p, vote_classes[a]] += vote_adds[a, t]
            t += 1
        elif normalize:
            for k in range(c):
                out[p, k] *= scale
        # A finite sum means no NaN in the current scores nor in the fused ones (an
        # infinite or NaN score makes the sum so; the scale and votes are finite).
        finite = np.isfinite(total)
        labels[p] = _argmax_finite(out, p) if finite else _argmax(out, p)
        if with_input:
            input_labels[p] = _argmax_finite(current, p) if finite else _argmax(current, p)


fuse_pixels = numba.njit(nogil=True, cache=True, boundscheck=False)(_fuse_pixels_py)
