"""float32 <-> float16 conversion of the window's observations, faster than ``astype``.

Every scan converts its ``U x C`` observations to half and adds those of the scan leaving the
window, back in float32, to the folded estimates. numpy's half-float casts take 3-6 ns per
value on the development VM (AVX2, no AVX-512). OpenCV bindings that take and return float16
arrays and convert them exactly (OpenCV 5; probed once at import) are 15-20x faster; where
they do not (OpenCV 4), the fallback is exact numpy: ``to_float16`` rounds to nearest even,
subnormal halves included, in a dozen whole-array integer passes (F. Giesen's
``float_to_half_fast3_rtne``, about 2x faster than ``astype``), and the addition looks every
half up in a table of all 65,536. Both paths give bit-identical results to ``astype``.
"""

from __future__ import annotations

import cv2
import numpy as np

from semfuse_cli._arrays import F16, F32
from semfuse_cli._opencv import takes_number

_ABS = np.uint32(0x7FFF_FFFF)
#: float32 bits below this (magnitude under 2^-14) become subnormal (or zero) halves.
_HALF_NORMAL_MIN = np.uint32(113 << 23)
#: ``(15 - 127) << 23`` (the exponent rebias, modulo 2^32) plus the rounding bias ``0xFFF``.
_REBIAS_ROUND = np.uint32((((15 - 127) << 23) + 0xFFF) % (1 << 32))
#: 0.5: adding it to a tiny float aligns the half's 10 subnormal mantissa bits at the bottom.
_SUBNORMAL_MAGIC = np.uint32(126 << 23)
_MANTISSA_SHIFT = np.uint32(13)
_ONE = np.uint32(1)
_SIGN_SHIFT = np.uint32(16)
_HALF_SIGN = np.uint32(0x8000)
_HALF_TO_FLOAT: F32 = (
    np.arange(1 << 16, dtype=np.uint32).astype(np.uint16).view(np.float16).astype(np.float32)
)


def to_float16(values: F32) -> F16:
    """``values.astype(np.float16)`` of a 2-D float32 array of finite values with
    ``|v| <= 65504``."""
    if USE_OPENCV and takes_number(values):
        return np.asarray(cv2.multiply(np.ascontiguousarray(values), 1.0, dtype=cv2.CV_16F))
    return _to_float16_numpy(values)


def add_float16(acc: F32, values: F16) -> None:
    """``acc += values.astype(np.float32)`` in place, for 2-D arrays of one shape."""
    if not acc.size:
        return
    if USE_OPENCV:
        cv2.add(acc, np.ascontiguousarray(values), dst=acc, dtype=cv2.CV_32F)
        return
    acc += _HALF_TO_FLOAT.take(np.ascontiguousarray(values).view(np.uint16))


def _to_float16_numpy(values: F32) -> F16:
    u = np.ascontiguousarray(values, dtype=np.float32).view(np.uint32)
    mag = u & _ABS
    # Normal halves: rebias the exponent, round the mantissa to nearest even, shift.
    half = mag >> _MANTISSA_SHIFT
    half &= _ONE
    half += mag
    half += _REBIAS_ROUND
    half >>= _MANTISSA_SHIFT
    # Subnormal halves: the float addition rounds, and the low bits are the half.
    tiny = mag < _HALF_NORMAL_MIN
    if tiny.any():
        sub = mag.view(np.float32)
        sub += _SUBNORMAL_MAGIC.view(np.float32)
        mag -= _SUBNORMAL_MAGIC
        np.copyto(half, mag, where=tiny)
    sign = u >> _SIGN_SHIFT
    sign &= _HALF_SIGN
    half |= sign
    return half.astype(np.uint16).view(np.float16)


def _opencv_converts_half() -> bool:
    """Whether these OpenCV bindings convert float16 arrays exactly (round to nearest even,
    subnormals)."""
    probe = np.array(
        [[1.0, -(2.0**-20), 65504.0, 1.0 + 2.0**-11, 1.0 + 3 * 2.0**-11, -0.0, 3.1e-5]],
        dtype=np.float32,
    )
    expected = probe.astype(np.float16)
    try:
        half = cv2.multiply(probe, 1.0, dtype=cv2.CV_16F)
        back = probe.copy()
        cv2.add(back, expected, dst=back, dtype=cv2.CV_32F)
    except (AttributeError, TypeError, cv2.error):
        return False
    return (
        isinstance(half, np.ndarray)
        and half.dtype == np.float16
        and np.array_equal(half.view(np.uint16), expected.view(np.uint16))
        and np.array_equal(back, probe + expected.astype(np.float32))
    )


#: Convert with OpenCV (decided once, at import; tests switch it to cover both paths).
USE_OPENCV = _opencv_converts_half()
