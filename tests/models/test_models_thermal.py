"""AGC: 16-bit raw thermal to 8 bit, with hand-computed look-up values."""

from __future__ import annotations

import numpy as np
import pytest

from semfuse_cli.models import AgcParams, ModelError, agc_to_uint8

LINEAR = AgcParams(method="linear", tail_rejection=0.0)
EQUALIZE = AgcParams(method="plateau", tail_rejection=0.0, plateau=1.0, linear_percent=0.0)


def _image(values: list[int], counts: list[int]) -> np.ndarray:
    flat = np.repeat(np.array(values, dtype=np.uint16), counts)
    return flat.reshape(1, -1)


def test_linear_stretch_maps_min_mid_max_to_0_128_255() -> None:
    raw = np.array([[1000, 2000, 3000]], dtype=np.uint16)
    out = agc_to_uint8(raw, LINEAR)
    assert out.dtype == np.uint8
    # (2000 - 1000) / 2000 * 255 = 127.5 -> 128 (round half to even)
    np.testing.assert_array_equal(out, [[0, 128, 255]])


def test_equalization_spaces_equally_frequent_values_evenly_whatever_their_gaps() -> None:
    raw = _image([0, 10, 1000, 60000], [25, 25, 25, 25])
    out = agc_to_uint8(raw, EQUALIZE)
    # cdf over the four values: 25, 50, 75, 100 -> (cdf - 25) / 75 = 0, 1/3, 2/3, 1
    np.testing.assert_array_equal(np.unique(out), [0, 85, 170, 255])
    # A linear stretch crushes the three low values: 10 / 60000 * 255 = 0.04 -> 0,
    # 1000 / 60000 * 255 = 4.25 -> 4.
    assert np.unique(agc_to_uint8(raw, LINEAR)).tolist() == [0, 4, 255]


def test_plateau_limits_the_grey_levels_a_large_background_takes() -> None:
    raw = _image([100, 200, 300, 400], [5, 85, 5, 5])
    uncapped = agc_to_uint8(raw, EQUALIZE)
    # cdf 5, 90, 95, 100: (90 - 5) / 95 * 255 = 228.2 -> 228, (95 - 5) / 95 * 255 = 241.6 -> 242
    assert np.unique(uncapped).tolist() == [0, 228, 242, 255]
    capped = agc_to_uint8(raw, AgcParams("plateau", 0.0, plateau=0.07, linear_percent=0.0))
    # bins capped at 7: cdf 5, 12, 17, 22 -> 7/17 * 255 = 105, 12/17 * 255 = 180
    assert np.unique(capped).tolist() == [0, 105, 180, 255]


def test_linear_percent_blends_the_two_maps() -> None:
    raw = _image([100, 200, 300, 400], [5, 85, 5, 5])
    out = agc_to_uint8(raw, AgcParams("plateau", 0.0, plateau=1.0, linear_percent=0.5))
    # value 200: 0.5 * (100 / 300) + 0.5 * (85 / 95) = 0.614035 -> 156.6 -> 157
    assert out[0, 5] == 157


def test_tail_rejection_clips_outliers() -> None:
    values = np.full((1, 1000), 5000, dtype=np.uint16)
    values[0, 500:] = 6000
    values[0, 0] = 0  # a dead pixel
    values[0, -1] = 65535  # the sun
    out = agc_to_uint8(values, AgcParams(method="linear", tail_rejection=0.005))
    # lo = 5000, hi = 6000: the outliers saturate and the scene uses the full range
    assert out[0, 0] == 0 and out[0, -1] == 255
    assert out[0, 1] == 0 and out[0, 600] == 255


def test_constant_image_is_mid_grey_and_uint8_passes_through() -> None:
    assert np.all(agc_to_uint8(np.full((4, 4), 7000, np.uint16)) == 128)
    eight = np.arange(16, dtype=np.uint8).reshape(4, 4)
    np.testing.assert_array_equal(agc_to_uint8(eight), eight)


def test_float_input_is_quantized_first() -> None:
    kelvin = np.array([[280.0, 290.0, np.nan, 300.0]], dtype=np.float32)
    out = agc_to_uint8(kelvin, LINEAR)
    np.testing.assert_array_equal(out, [[0, 128, 0, 255]])


def test_default_plateau_agc_uses_full_range_and_is_monotonic() -> None:
    rng = np.random.default_rng(1)
    raw = (rng.normal(20000, 300, size=(64, 80))).astype(np.uint16)
    out = agc_to_uint8(raw)
    assert out.min() == 0 and out.max() == 255
    order = np.argsort(raw.ravel(), kind="stable")
    assert np.all(np.diff(out.ravel()[order].astype(int)) >= 0)


def test_agc_errors() -> None:
    with pytest.raises(ModelError, match="single-channel"):
        agc_to_uint8(np.zeros((2, 2, 3), np.uint16))
    with pytest.raises(ModelError, match="dtype complex64"):
        agc_to_uint8(np.zeros((2, 2), np.complex64))
    with pytest.raises(ModelError, match="tail_rejection"):
        AgcParams(tail_rejection=0.5)
    with pytest.raises(ModelError, match="plateau"):
        AgcParams(plateau=0.0)
    with pytest.raises(ModelError, match="linear_percent"):
        AgcParams(linear_percent=2.0)
    with pytest.raises(ModelError, match="method"):
        AgcParams(method="gamma")  # type: ignore[arg-type]
