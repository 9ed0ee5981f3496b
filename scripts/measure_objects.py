"""How the objects of ``semfuse export objects`` compare with the ground truth's: the map
figure of ``docs/export.md``.

The annotated map (voxel centres with fused labels) is clustered exactly as the run's map
is (``export.objects.connected_components``: 26-connected voxels of one class). For each
``--min-voxels`` and class it prints the objects of both and two shares: ground-truth
objects with a run object whose centre lies within ``--match-m`` (horizontal distance),
and run objects with a ground-truth object that near.

Example::

    semfuse process sample_logs/urban_flight.mcap -o runs/urban --models sim
    python scripts/measure_objects.py runs/urban sample_logs/urban_flight.ply
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from semfuse_cli._arrays import F64, I64, U8
from semfuse_cli.evaluation import load_annotated_map
from semfuse_cli.export.map_source import default_horizon, map_parts, open_run_map
from semfuse_cli.export.objects import connected_components
from semfuse_cli.mapping._keys import unpack
from semfuse_cli.taxonomy import load_taxonomy


def _centres(
    keys: I64,
    labels: U8,
    centres: F64,
    cls: int,
    m: int,
) -> F64:
    sel = labels == cls
    comp = connected_components(keys[sel], labels[sel])
    ids, inverse, sizes = np.unique(comp, return_inverse=True, return_counts=True)
    sums = np.zeros((ids.shape[0], 3))
    np.add.at(sums, inverse, centres[sel])
    out: F64 = (sums / sizes[:, None])[sizes >= m]
    return out


def _shares(gt: F64, run: F64, match_m: float) -> tuple[float, float]:
    if not (gt.size and run.size):
        return float("nan"), float("nan")
    d = np.linalg.norm(gt[:, None, :2] - run[None, :, :2], axis=2)
    return float((d.min(axis=1) < match_m).mean()), float((d.min(axis=0) < match_m).mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("ground_truth", type=Path)
    parser.add_argument("--min-voxels", type=int, nargs="+", default=[3, 10, 20])
    parser.add_argument("--match-m", type=float, default=1.0)
    args = parser.parse_args()
    tax = load_taxonomy()
    source = open_run_map(args.run / "map")
    parts = list(map_parts(source, default_horizon(source)))
    source.close()
    keys = np.concatenate([p.keys for p in parts]).astype(np.int64)
    labels = np.concatenate([p.labels for p in parts])
    centres = np.concatenate([p.centers for p in parts]).astype(np.float64)
    gt = load_annotated_map(args.ground_truth)
    gt_keys = unpack(gt.keys).astype(np.int64)  # (N, 3) voxel indices
    gt_centres = gt.origin + (gt_keys + 0.5) * gt.voxel_size
    gt_labels = np.asarray(gt.labels, np.uint8)
    print("min_voxels class gt_objects run_objects gt_found run_true")
    for m in args.min_voxels:
        for name in ("person", "car"):
            cls = tax.names.index(name)
            a = _centres(gt_keys, gt_labels, gt_centres, cls, m)
            b = _centres(keys, labels, centres, cls, m)
            found, true = _shares(a, b, args.match_m)
            print(f"{m} {name} {len(a)} {len(b)} {found:.2f} {true:.2f}")


if __name__ == "__main__":
    main()
