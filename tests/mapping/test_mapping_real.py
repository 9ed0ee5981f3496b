"""The map reproduces the annotated SemanticKITTI voxel map from its own labelled scan.

The annotated map of ``../shared/real/semantickitti_000000`` holds, per 0.25 m voxel, the
centroid of the scan's points and their majority label (ties to the smaller id). Integrating
the scan with one-hot scores must give exactly those voxels, means and labels: with clamped
one-hot scores the log-space product is a vote count.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from semfuse_cli.mapping import MapConfig, SemanticVoxelMap

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "real" / "semantickitti_000000"
MOVING_TO_STATIC = {252: 10, 253: 31, 254: 30, 255: 32, 256: 16, 257: 13, 258: 18, 259: 20}


@pytest.mark.real
def test_semantickitti_annotated_map_is_reproduced() -> None:
    if not (REAL / "000000.bin").is_file() or not (REAL / "annotated_map_25cm.ply").is_file():
        pytest.skip(f"SemanticKITTI sample not found in {REAL}")
    xyz = np.fromfile(REAL / "000000.bin", dtype=np.float32).reshape(-1, 4)[:, :3]
    labels = np.fromfile(REAL / "000000.label", dtype=np.uint32) & 0xFFFF
    for moving, static in MOVING_TO_STATIC.items():
        labels[labels == moving] = static
    ids, compact = np.unique(labels, return_inverse=True)  # sorted: ties go to smaller ids
    one_hot = np.zeros((labels.shape[0], ids.shape[0]), dtype=np.float32)
    one_hot[np.arange(labels.shape[0]), compact] = 1.0

    voxel_map = SemanticVoxelMap(ids.shape[0], MapConfig(voxel_size=0.25))
    voxel_map.integrate(xyz, one_hot, stamp_ns=1_000_000_000)
    snap = voxel_map.snapshot("long")

    raw = (REAL / "annotated_map_25cm.ply").read_bytes()
    body = raw[raw.index(b"end_header\n") + len(b"end_header\n") :]
    truth = np.frombuffer(body, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "<u2")])
    centroids = np.stack([truth["x"], truth["y"], truth["z"]], axis=1)
    truth_keys = np.floor(centroids.astype(np.float64) / 0.25).astype(np.int64)
    order = np.lexsort((truth_keys[:, 2], truth_keys[:, 1], truth_keys[:, 0]))

    assert snap.num_voxels == truth.shape[0] == 34_436
    np.testing.assert_array_equal(snap.keys, truth_keys[order])
    np.testing.assert_allclose(snap.means, centroids[order], atol=1e-5)
    np.testing.assert_array_equal(ids[snap.labels], truth["label"][order])
    assert int(snap.counts.sum()) == xyz.shape[0]
