"""Point ranges, the norms every range image and the fusion's depth tests start from.

The range images themselves (organized subsampling, beam-angle projection, real scans) are
tested with their back-projection in ``tests/models/test_models_range_image.py``."""

from __future__ import annotations

import numpy as np

from semfuse_cli.geometry import point_ranges


def test_point_ranges_equal_numpy_norms() -> None:
    rng = np.random.default_rng(3)
    points = rng.normal(0.0, 20.0, (1000, 3)).astype(np.float32)
    got = point_ranges(points)
    assert got.dtype == np.float32 and got.shape == (1000,)
    np.testing.assert_allclose(got, np.linalg.norm(points, axis=1), rtol=1e-6)
    grid = points.reshape(10, 100, 3).astype(np.float64)
    np.testing.assert_allclose(point_ranges(grid), np.linalg.norm(grid, axis=2), rtol=1e-12)
    assert point_ranges(np.array([[3.0, 4.0, 12.0]]))[0] == 13.0
