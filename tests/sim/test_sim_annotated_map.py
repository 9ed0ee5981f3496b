"""The annotated ground-truth map: voting, centroids, the PLY/YAML files and their readers."""

from __future__ import annotations

from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from semfuse_cli.evaluation import load_annotated_map
from semfuse_cli.sim import SimError, annotated_map
from semfuse_cli.sim.annotated_map import (
    VoxelAccumulator,
    map_paths,
    ply_bytes,
    write_annotated_map,
)


def _read_ply(path: Path) -> tuple[list[str], NDArray[np.void]]:
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    dtype = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "u1")])
    return header, np.frombuffer(data[end:], dtype)


def test_majority_label_and_centroid_per_voxel() -> None:
    acc = VoxelAccumulator(0.25)
    pts = np.array(
        [
            [0.05, 0.05, 0.05],
            [0.10, 0.10, 0.10],
            [0.15, 0.20, 0.05],  # voxel (0,0,0)
            [1.10, 0.00, 0.10],
            [1.20, 0.10, 0.10],  # voxel (4,0,0): tie 7 vs 3
            [-0.1, -0.1, -0.1],
        ],
        np.float32,
    )
    acc.add(pts[:3], np.array([2, 9, 9], np.uint8))
    acc.add(pts[3:], np.array([7, 3, 1], np.uint8))
    amap = acc.result()
    assert amap.num_voxels == 3 and acc.num_points == 6
    order = np.argsort(amap.centroids[:, 0])
    assert amap.labels[order].tolist() == [1, 9, 3]  # the tie goes to the smaller id
    np.testing.assert_allclose(amap.centroids[order][1], [0.1, 0.11666667, 0.0666667], atol=1e-6)
    np.testing.assert_allclose(amap.centroids[order][2], [1.15, 0.05, 0.1], atol=1e-6)
    assert amap.points[order].tolist() == [1, 3, 2]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), size=st.sampled_from([0.1, 0.25, 1.0]))
def test_every_centroid_lies_in_its_voxel_and_merging_is_order_free(seed: int, size: float) -> None:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-20, 20, (500, 3)).astype(np.float32)
    pts[:50] = np.round(pts[:50] / size) * size  # points exactly on voxel faces
    labels = rng.integers(0, 15, 500).astype(np.uint8)
    one, two = VoxelAccumulator(size), VoxelAccumulator(size)
    one.add(pts, labels)
    # Chunks of 77 with a flush every 50 points: two merges its state after every chunk.
    with mock.patch.object(annotated_map, "_FLUSH", 50):
        for k in range(0, 500, 77):
            two.add(pts[k : k + 77], labels[k : k + 77])
            assert two._pending_n < 50  # merged into the state kept so far
    a, b = one.result(), two.result()
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.centroids, b.centroids)
    keys = np.floor(pts.astype(np.float64) / size)
    assert a.num_voxels == np.unique(keys, axis=0).shape[0]
    cells = np.floor(a.centroids.astype(np.float64) / size)
    assert np.unique(cells, axis=0).shape[0] == a.num_voxels  # one centroid per voxel


def test_files_sit_beside_the_log_and_the_evaluation_reads_them(tmp_path: Path) -> None:
    assert map_paths(tmp_path / "f.mcap") == (tmp_path / "f.ply", tmp_path / "f.yaml")
    assert map_paths(tmp_path / "f.bag")[0] == tmp_path / "f.ply"
    assert map_paths(tmp_path / "flight_bag")[0] == tmp_path / "flight_bag.ply"
    acc = VoxelAccumulator(0.25)
    acc.add(np.array([[0.1, 0.1, 0.1], [5.1, 2.0, 0.3]], np.float32), np.array([0, 11], np.uint8))
    ply, side = write_annotated_map(tmp_path / "f.mcap", acc.result(), "a test")
    header, rec = _read_ply(ply)
    assert header[:2] == ["ply", "format binary_little_endian 1.0"]
    assert "property uchar label" in header and "element vertex 2" in header
    assert sorted(rec["label"].tolist()) == [0, 11]
    meta = yaml.safe_load(side.read_text())
    assert meta["voxel_size"] == 0.25 and meta["label_set"] == "fused"
    assert meta["classes"][11] == "car" and meta["num_voxels"] == 2
    loaded = load_annotated_map(ply)
    assert loaded.voxel_size == 0.25 and sorted(loaded.labels.tolist()) == [0, 11]
    assert not list(tmp_path.glob(".*partial"))


def test_points_beyond_the_key_range_are_an_error() -> None:
    acc = VoxelAccumulator(0.25)
    # The voxel map's key: 2^15 voxels up and down (8.2 km at 0.25 m), 2^23 across.
    with pytest.raises(SimError, match="outside voxels"):
        acc.add(np.array([[0.0, 0.0, 9e3]], np.float32), np.array([1], np.uint8))
    with pytest.raises(SimError, match="outside voxels"):
        acc.add(np.array([[3e6, 0.0, 0.0]], np.float32), np.array([1], np.uint8))
    acc.add(np.array([[1e6, 0.0, 8e3]], np.float32), np.array([1], np.uint8))
    assert acc.result().num_voxels == 1


def test_an_unwritable_folder_is_an_error(tmp_path: Path) -> None:
    acc = VoxelAccumulator(0.25)
    acc.add(np.zeros((1, 3), np.float32), np.zeros(1, np.uint8))
    with pytest.raises(SimError, match="cannot write the annotated map"):
        write_annotated_map(tmp_path / "missing" / "f.mcap", acc.result(), "x")
    assert ply_bytes(acc.result(), []).startswith(b"ply\n")
