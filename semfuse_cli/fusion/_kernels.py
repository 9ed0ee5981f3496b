"""The image fusion's compiled per-pixel passes (numba).

:func:`fuse_pixels` does Eq. 4, the renormalization, Eq. 5 and the argmax in one loop over
the pixels. With OpenCV every step was one call per class plane, so a frame went through
its 15 class planes about ten times (a transpose in, one nearest-pixel ``cv2.remap`` per
plane, the smoothing, the class sums, the scaling, the argmax's compares and maxima), each
pass streaming the 24 MB of an 848x480 frame's scores through the cache. Here each pixel's
scores are read once and written once, interleaved ``(H*W, C)`` as the segmentation gives
them, and the previous frame's scores are gathered a pixel (60 bytes) at a time instead
of a float at a time per plane. The arithmetic is the OpenCV steps' in float32, except
that LLVM may reorder the class sum and fuse multiply-adds to vectorize the loops
(``reassociate``): the values are the same up to float32 rounding (within 6e-8 on the bench
frames, no label changed), and NaN and inf keep their IEEE behaviour.

:func:`match_depths` is the warp's depth test (:meth:`~.warp.PixelWarper.correspondence`),
15 mask operations in OpenCV, one branchy pass here. What stays in OpenCV is what its SIMD
does better than a scalar loop: the per-pixel projection and the lens table's bilinear
look-up (a compiled version of both measured slower than OpenCV's).

numba compiles a kernel on its first call (1.4 s for :func:`fuse_pixels`, 0.3 s for
:func:`match_depths`) and keeps the machine code in the package's ``__pycache__`` (or the
user's cache directory when that is read-only), so later runs load it (0.26 s). The
kernels release the GIL (``nogil``): the pipeline's image thread fuses while the others run
Python.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np

from semfuse_cli._arrays import F32, U8, Bool, Index

T = TypeVar("T", bound=Callable[..., Any])


def compiled(function: T, *, inline: bool = False, reassociate: bool = False) -> T:
    """``function`` compiled by numba (no GIL, no bounds checks), its machine code cached.

    ``reassociate``: let LLVM reorder sums and fuse multiply-adds (``fastmath`` ``reassoc``
    and ``contract``, never ``nnan``/``ninf``: NaN and inf behave as IEEE says), which lets
    it vectorize the per-class loops. Without a writable cache location (a read-only
    install and no writable home), numba refuses to cache; the kernel is then compiled on
    each run instead of failing.
    """
    options: dict[str, Any] = {"nogil": True, "boundscheck": False}
    if inline:
        options["inline"] = "always"
    if reassociate:
        options["fastmath"] = {"reassoc", "contract"}
    try:
        kernel = numba.njit(cache=True, **options)(function)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        kernel = numba.njit(cache=False, **options)(function)
    return cast(T, kernel)


_TINY = np.float32(np.finfo(np.float32).tiny)
#: Map value of unmatched pixels: far outside any image, so cv2.remap never reads there.
OUTSIDE = np.float32(-1.0e5)


def _argmax_py(scores: F32, p: int) -> int:
    """Index of the largest of ``scores[p]``, the first one of ties; 0 when it holds a NaN.

    The exact rule for any row; :func:`_argmax_finite_py` is the fast one for rows
    without NaN.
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


_argmax = compiled(_argmax_py, inline=True)
_argmax_finite = compiled(_argmax_finite_py, inline=True)


def _fuse_pixels_py(  # noqa: PLR0917 (numba: no keyword-only parameters)
    current: F32,
    previous: F32,
    map_x: F32,
    map_y: F32,
    valid: Bool,
    width: int,
    alpha: F32,
    normalize: bool,
    targets: Index,
    keep: F32,
    vote_classes: Index,
    vote_adds: F32,
    out: F32,
    labels: U8,
    input_labels: U8,
) -> None:
    """Fuse ``M`` pixels (see :meth:`~.image.ImageFuser.fuse`) into ``out`` ``(M, C)`` and
    their argmax ``labels``, and the argmax of ``current (M, C)`` into ``input_labels`` unless
    that is ``(0,)``. ``previous (N, C)``: the last fused scores, ``width`` pixels a row, read
    at ``map_x, map_y (M,)`` (nearest pixel, half to even as ``cv2.remap``) where ``valid``;
    ``(0, C)``: no smoothing. ``alpha (C,)``: Eq. 4's weights; ``normalize``: sum one after
    Eq. 4. ``targets (T,)``: sorted pixels with a vote, ``keep (T,)`` their ``1 - W``,
    ``vote_adds (A, T)`` the ``W c_det`` of the classes ``vote_classes (A,)``. Arrays are
    indexed in two dimensions in place (row views per pixel cost 2x)."""
    m, c = current.shape
    smooth, with_input = previous.shape[0] > 0, input_labels.shape[0] > 0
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
        # A finite sum: no NaN nor inf in the current or fused scores (votes are finite).
        finite = np.isfinite(total)
        labels[p] = _argmax_finite(out, p) if finite else _argmax(out, p)
        if with_input:
            input_labels[p] = _argmax_finite(current, p) if finite else _argmax(current, p)


# Reassociated so that the class sum and the scaling vectorize; the scores stay within 6e-8
# of the sequential order, with the same labels.
fuse_pixels = compiled(_fuse_pixels_py, reassociate=True)


def _match_depths_py(  # noqa: PLR0917 (numba: no keyword-only parameters)
    map_x: F32,
    map_y: F32,
    z_prev: F32,
    depth: F32,
    prev_depth: F32,
    tolerance_m: float,
    tolerance_rel: float,
    min_depth_m: float,
    at_infinity: bool,
    valid: Bool,
) -> None:
    """The depth test of :meth:`~.warp.PixelWarper.correspondence`, in place.

    Args:
        map_x, map_y: ``(H, W)`` the pixels' positions in the previous image; set to
            :data:`~.warp.OUTSIDE` where unmatched.
        z_prev: ``(H, W)`` their depths in the previous camera.
        depth, prev_depth: ``(H, W)`` the current and previous cleaned depths (NaN missing).
        valid: ``(H, W)`` output, matched: in the image (rounding to a pixel), in front
            (``z_prev >= min_depth_m``), and ``|z_prev - then| <= m + rel * then`` for the
            previous depth ``then`` at the nearest previous pixel; or, ``at_infinity``, no
            depth now nor then.

    The same tests as the OpenCV calls they replace (one pass instead of 15), in float32:
    identical masks and maps on the bench pairs.
    """
    h, w = depth.shape
    right = np.nextafter(np.float32(w - 0.5), np.float32(0.0))
    bottom = np.nextafter(np.float32(h - 0.5), np.float32(0.0))
    tol_m, tol_rel = np.float32(tolerance_m), np.float32(tolerance_rel)
    for r in range(h):
        for q in range(w):
            u, v, z = map_x[r, q], map_y[r, q], z_prev[r, q]
            matched = False
            if -0.5 <= u <= right and -0.5 <= v <= bottom and z >= min_depth_m:
                then = prev_depth[int(np.rint(v)), int(np.rint(u))]
                if np.isnan(then):
                    matched = at_infinity and np.isnan(depth[r, q])
                else:
                    matched = abs(z - then) <= tol_m + tol_rel * then
            valid[r, q] = matched
            if not matched:
                map_x[r, q] = OUTSIDE
                map_y[r, q] = OUTSIDE


match_depths = compiled(_match_depths_py)
