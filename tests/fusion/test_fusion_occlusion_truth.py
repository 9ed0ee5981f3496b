"""The occlusion test against the simulator's ground truth and on a KITTI frame (the
measurement of scripts/measure_occlusion.py, on fewer scans), and its geometry: angles,
not pixels."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from semfuse_cli.fusion.config import CloudFusionConfig
from semfuse_cli.geometry import angular_buffer_visible
from semfuse_cli.geometry.lidar_spacing import angular_spacing

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "measure_occlusion.py"


def _measure() -> ModuleType:
    spec = importlib.util.spec_from_file_location("measure_occlusion", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_simulated_car_visible_kept_and_hidden_hidden() -> None:
    report = _measure().measure_sim(3, "hdl-64", 2, [424, 0], CloudFusionConfig())
    for width in ("424", "0"):  # the default working width and native
        score = report[width]
        assert score["hidden"] > 300  # enough truly hidden returns to score
        assert score["visible_kept_pct"] >= 95.0, (width, score)
        assert score["hidden_hidden_pct"] >= 90.0, (width, score)


def test_kitti_frame_hides_few_of_its_in_view_points() -> None:
    module = _measure()
    if not module.REAL.is_dir():
        pytest.skip(f"{module.REAL} is absent")
    report = module.measure_kitti([424, 0], CloudFusionConfig())
    assert report["424"]["in_view"] > 15_000
    for width in ("424", "0"):
        assert report[width]["hidden_pct"] <= 15.0, report


def test_the_angular_buffer_ignores_the_working_resolution() -> None:
    rng = np.random.default_rng(2)
    # A wall at 20 m with a box at 8 m in front of part of it, seen by a 90 deg camera.
    angles = rng.uniform(-0.6, 0.6, (20_000, 2))
    depth = np.where((np.abs(angles[:, 0]) < 0.2) & (np.abs(angles[:, 1]) < 0.2), 8.0, 20.0)
    masks = []
    for scale in (0.212, 0.424, 1.0):  # a 2000 px wide camera at 424, 848 and 2000 px
        fx = 1000.0 * scale
        cx = (1000.0 + 0.5) * scale - 0.5  # pixel centres kept aligned (resolution.py)
        uv = np.tan(angles) * fx + cx
        masks.append(angular_buffer_visible(uv, depth, (fx, fx), (0.01, 0.01), tolerance_rel=0.1))
    assert np.count_nonzero(masks[0] != masks[1]) <= 20  # rounding at cell borders only
    assert np.count_nonzero(masks[1] != masks[2]) <= 20
    near = depth == 8.0
    assert masks[1][near].all() and masks[1][~near].mean() > 0.9


def test_angular_spacing_of_an_organized_lidar() -> None:
    rows, columns = 64, 1024
    el = np.radians(np.repeat(np.linspace(16.6, -16.6, rows), columns))
    az = np.tile(np.linspace(-np.pi, np.pi, columns, endpoint=False), rows)
    rays = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)
    spacing = angular_spacing(rays * 10.0)
    assert spacing is not None
    assert np.degrees(spacing.horizontal_rad) == pytest.approx(360 / columns, rel=0.02)
    assert np.degrees(spacing.vertical_rad) == pytest.approx(33.2 / 63, rel=0.02)
    assert angular_spacing(rays[:50] * 10.0) is None  # too few returns to tell
