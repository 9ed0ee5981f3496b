"""Instance paste on hand-made range images: what is pasted, where, and what it hides."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from numpy.typing import NDArray

from semfuse_cli.adaptation.paste import (
    InstanceBank,
    paste_instances,
    rare_classes,
    turn,
)

H, W, PERSON, ROAD = 2, 8, 9, 0


@dataclass
class _Images:
    x: NDArray[np.float32]
    y: NDArray[np.uint8]


def _image(rng_m: float, label: int) -> tuple[NDArray[np.float32], NDArray[np.uint8]]:
    """A scan of points at ``rng_m`` m on every column's own azimuth, all ``label``."""
    az = np.pi * (1 - 2 * (np.arange(W) + 0.5) / W)
    x = np.zeros((5, H, W), np.float32)
    x[0], x[1], x[2] = rng_m, rng_m * np.cos(az), rng_m * np.sin(az)
    return x, np.full((H, W), label, np.uint8)


def test_rare_classes_are_the_few_labeled_ones() -> None:
    pixels = np.zeros((2, 15), np.int64)
    pixels[:, ROAD], pixels[0, PERSON] = 990, 10
    assert np.flatnonzero(rare_classes(pixels, 0.02)).tolist() == [PERSON]
    bank = InstanceBank.of(pixels, rare_classes(pixels, 0.02), min_pixels=10)
    assert bank.images.tolist() == [0]
    assert InstanceBank.of(pixels, rare_classes(pixels, 0.02), 11).images.size == 0


def test_turning_keeps_every_point_on_its_columns_azimuth() -> None:
    unit, _ = _image(1.0, ROAD)
    x = (unit * np.arange(1.0, W + 1.0)).astype(np.float32)  # a range of its own per column
    turned = turn(x, 3)
    assert np.allclose(turned[0], np.roll(x[0], 3, axis=-1))  # each point 3 columns on
    assert np.allclose(turned[1:3], turned[0] * unit[1:3], atol=1e-5)  # at that azimuth


def test_a_pasted_instance_hides_what_is_behind_it_only() -> None:
    src_x, src_y = _image(5.0, ROAD)
    src_y[1, 2] = PERSON  # one person pixel, 5 m away
    rare = np.zeros(15, bool)
    rare[PERSON] = True
    bank = InstanceBank(np.array([0]), rare)
    data = _Images(src_x[None], src_y[None])
    for far, want in ((8.0, 1), (3.0, 0)):
        x, y = _image(far, ROAD)
        x, y, valid = x[None].copy(), y[None].copy(), np.ones((1, H, W), bool)
        valid[0, 0] = False  # the first row shows nothing
        got = paste_instances(x, y, valid, data, bank, rng=np.random.default_rng(1), prob=1.0)
        assert got == want, far
        assert int((y == PERSON).sum()) == want
        if want:  # the person's point, turned with its column, replaced the far one
            r, c = np.argwhere(y[0] == PERSON)[0]
            assert r == 1 and x[0, 0, r, c] == pytest.approx(5.0)
            assert np.hypot(x[0, 1, r, c], x[0, 2, r, c]) == pytest.approx(5.0)
        assert not valid[0, 0].any()  # no road pasted: only the rare class


def test_nothing_is_pasted_without_a_bank_or_a_chance() -> None:
    x, y = _image(8.0, ROAD)
    x, y, valid = x[None], y[None], np.ones((1, H, W), bool)
    data = _Images(x.copy(), y.copy())
    empty = InstanceBank(np.zeros(0, np.int64), np.zeros(15, bool))
    rng = np.random.default_rng(0)
    assert paste_instances(x, y, valid, data, empty, rng=rng, prob=1.0) == 0
    full = InstanceBank(np.array([0]), np.ones(15, bool))
    assert paste_instances(x, y, valid, data, full, rng=rng, prob=0.0) == 0
