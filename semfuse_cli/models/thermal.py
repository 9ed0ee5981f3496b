"""Automatic gain control (AGC): 16-bit raw thermal images to 8-bit.

The paper enables the FLIR camera's AGC so that the thermal detector sees images like the
8-bit FLIR ADAS training set (Sec. III-B). FLIR's AGC is a *plateau histogram equalization*
blended with a linear stretch; this module implements that algorithm on the raw counts:

1. **Tail rejection.** ``lo`` and ``hi`` are the ``tail_rejection`` and
   ``1 - tail_rejection`` quantiles of the raw values (outliers such as the sun or a dead
   pixel would otherwise own the whole range).
2. **Plateau equalization.** The histogram of the raw values in ``[lo, hi]`` (one bin per
   raw count) is clipped at ``plateau * N`` pixels per bin, so a large uniform background
   cannot take most of the grey levels, and its cumulative sum gives the mapping
   ``eq(v) = (cdf(v) - cdf(lo)) / (cdf(hi) - cdf(lo))``.
3. **Linear blend.** ``m(v) = a * lin(v) + (1 - a) * eq(v)`` with
   ``lin(v) = (v - lo) / (hi - lo)`` and ``a = linear_percent`` (1 for ``method="linear"``,
   a percentile stretch), clipped to ``[0, 1]``, and ``out = round(255 * m(v))``.

The mapping is computed once per image as a 65536-entry look-up table and applied with one
gather, so the cost is a ``bincount`` and a ``take`` (vectorized, no per-pixel Python).
A constant image maps to mid-grey 128. 8-bit images pass through unchanged; float images
(e.g. ``32FC1`` temperatures) are first quantized linearly to 16 bit between their minimum
and maximum.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from semfuse_cli._arrays import I64, U8, U16, Array
from semfuse_cli.models.errors import ModelError

_LEVELS = 1 << 16
_MID_GREY = 128


@dataclass(frozen=True, slots=True)
class AgcParams:
    """Parameters of :func:`agc_to_uint8` (defaults close to FLIR Boson/ADK factory AGC).

    Attributes:
        method: ``plateau`` (histogram equalization blended with a linear stretch) or
            ``linear`` (percentile stretch only).
        tail_rejection: fraction of pixels clipped at each end, in ``[0, 0.5)``.
        plateau: maximum pixels per histogram bin as a fraction of all pixels, in ``(0, 1]``.
        linear_percent: weight of the linear stretch in the ``plateau`` method, in ``[0, 1]``.
    """

    method: Literal["plateau", "linear"] = "plateau"
    tail_rejection: float = 0.005
    plateau: float = 0.07
    linear_percent: float = 0.2

    def __post_init__(self) -> None:
        if self.method not in ("plateau", "linear"):
            raise ModelError(f"AGC method '{self.method}' is not one of plateau, linear.")
        if not 0.0 <= self.tail_rejection < 0.5:
            raise ModelError(f"AGC tail_rejection {self.tail_rejection} must be in [0, 0.5).")
        if not 0.0 < self.plateau <= 1.0:
            raise ModelError(f"AGC plateau {self.plateau} must be in (0, 1].")
        if not 0.0 <= self.linear_percent <= 1.0:
            raise ModelError(f"AGC linear_percent {self.linear_percent} must be in [0, 1].")


def agc_to_uint8(pixels: Array, params: AgcParams | None = None) -> U8:
    """Map a thermal image to 8 bit with automatic gain control (see the module doc).

    Args:
        pixels: ``(H, W)`` image: ``uint8`` (returned as is), ``uint16`` raw counts, another
            integer type (clipped to 0..65535) or a float type (quantized to 16 bit).
        params: AGC parameters; the defaults when None.

    Returns:
        ``(H, W) uint8`` image using the full 0..255 range.

    Raises:
        ModelError: the image is not 2-D or has an unsupported dtype.
    """
    if pixels.ndim != 2:
        raise ModelError(f"AGC needs a single-channel (H, W) image, got shape {pixels.shape}.")
    if pixels.dtype == np.uint8:
        return np.asarray(pixels, dtype=np.uint8)
    params = params or AgcParams()
    raw = _as_uint16(pixels)
    lut = agc_lut(np.bincount(raw.ravel(), minlength=_LEVELS), params)
    return lut[raw]


def agc_lut(histogram: I64, params: AgcParams) -> U8:
    """The ``(65536,) uint8`` AGC look-up table for a histogram of 16-bit raw counts."""
    cdf = np.cumsum(histogram)
    total = int(cdf[-1])
    if total == 0:
        return np.full(_LEVELS, _MID_GREY, dtype=np.uint8)
    # Smallest value whose cdf exceeds the lower tail, smallest whose cdf reaches the upper.
    lo = int(np.searchsorted(cdf, params.tail_rejection * total, side="right"))
    hi = int(np.searchsorted(cdf, (1.0 - params.tail_rejection) * total, side="left"))
    if hi <= lo:
        return np.full(_LEVELS, _MID_GREY, dtype=np.uint8)
    values = np.arange(_LEVELS, dtype=np.float64)
    linear = np.clip((values - lo) / (hi - lo), 0.0, 1.0)
    weight = 1.0 if params.method == "linear" else params.linear_percent
    if weight < 1.0:
        clipped = np.minimum(histogram[lo : hi + 1], max(1.0, params.plateau * total))
        cum = np.cumsum(clipped, dtype=np.float64)
        span = cum[-1] - cum[0]
        equalized = np.empty(_LEVELS, dtype=np.float64)
        equalized[:lo] = 0.0
        equalized[lo : hi + 1] = (cum - cum[0]) / span if span > 0 else linear[lo : hi + 1]
        equalized[hi + 1 :] = 1.0
        mapping = weight * linear + (1.0 - weight) * equalized
    else:
        mapping = linear
    return np.round(255.0 * mapping).astype(np.uint8)


def _as_uint16(pixels: Array) -> U16:
    if pixels.dtype == np.uint16:
        return np.asarray(pixels, dtype=np.uint16)
    if pixels.dtype.kind in "iu":
        return np.asarray(np.clip(pixels, 0, _LEVELS - 1), dtype=np.uint16)
    if pixels.dtype.kind == "f":
        values = np.asarray(pixels, dtype=np.float64)
        finite = np.isfinite(values)
        if not finite.any():
            return np.zeros(values.shape, dtype=np.uint16)
        lo, hi = float(values[finite].min()), float(values[finite].max())
        scale = (_LEVELS - 1) / (hi - lo) if hi > lo else 0.0
        # Non-finite pixels (no measurement) go to the cold end.
        filled = np.where(finite, values, lo)
        return np.round((filled - lo) * scale).astype(np.uint16)
    raise ModelError(
        f"AGC cannot handle images of dtype {pixels.dtype}; pass uint8, uint16 or float."
    )
