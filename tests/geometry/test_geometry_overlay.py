"""Depth-coloured point overlays."""

from __future__ import annotations

import numpy as np

from semfuse_cli.geometry import depth_colours, draw_points


def test_colour_scale_runs_red_to_blue() -> None:
    near, far = depth_colours([0.0, 50.0], 50.0)
    assert near[0] > 100 and near[2] < 50  # red
    assert far[2] > 100 and far[0] < 50  # blue


def test_nearest_point_wins_regardless_of_order() -> None:
    grey = np.full((20, 20), 7, np.uint8)
    uv = np.array([[5.0, 5.0], [6.0, 5.0], [50.0, 50.0], [np.nan, 1.0]])
    depth = np.array([40.0, 1.0, 1.0, 1.0])
    a = draw_points(grey, uv, depth, radius_px=1)
    b = draw_points(grey, uv[::-1], depth[::-1], radius_px=1)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (20, 20, 3)
    np.testing.assert_array_equal(a[5, 6], depth_colours([1.0], 50.0)[0])
    np.testing.assert_array_equal(a[5, 5], depth_colours([1.0], 50.0)[0])  # overlap: near
    np.testing.assert_array_equal(a[5, 4], depth_colours([40.0], 50.0)[0])
    assert np.all(a[15, 15] == 7)
    assert np.all(grey == 7)  # the input is not modified
