"""How well a run paints the nuScenes sample's pedestrians and cars: the in-box figures.

For the camera-visible LiDAR points (``in_fov``: the point projects into some camera's
image; and per camera, ``in_fov_<camera>``) of a run of
``../shared/real/nuscenes_sample.mcap``, it reports

* per box class (pedestrian -> person, car -> car): the share of the points inside boxes of
  that class whose fused label is the box's class;
* outside every box: the share painted person, and the share painted car.

The boxes (``nuscenes_sample_boxes.json``) are in the LIDAR_TOP frame; the run's clouds are
in the map frame, so the points are matched to the log's own scan by index (the nuScenes
sweep has no invalid returns, so the cloud keeps every point in order) and the match is
checked on the ranges.

Example::

    semfuse process ../shared/real/nuscenes_sample.mcap -o runs/nuscenes
    python scripts/measure_nuscenes_painting.py runs/nuscenes
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from semfuse_cli.io.ply import read_ply
from semfuse_cli.taxonomy import load_taxonomy

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measure_lidar_reliability import REAL, in_boxes, nuscenes_scan

BOX_CLASSES = {"pedestrian": "person", "car": "car"}


def painting(run: Path, log: Path, boxes_file: Path) -> dict[str, dict[str, float | int]]:
    """The in-box figures of the run's first cloud (percent, and the point counts): over
    every camera (``all``, the cloud's ``in_fov``) and per camera (``in_fov_<camera>``)."""
    clouds = sorted((run / "clouds").glob("*.ply"))
    if not clouds:
        raise SystemExit(f"{run} has no clouds")
    cloud = read_ply(clouds[0])
    scan = nuscenes_scan(log)
    xyz = scan.xyz[scan.valid]
    ranges = np.linalg.norm(xyz, axis=1)
    if xyz.shape[0] != cloud["label"].shape[0] or not np.allclose(
        ranges, cloud["range"], atol=1e-3
    ):
        raise SystemExit(f"{clouds[0]} does not hold the log's scan point for point")
    label = cloud["label"].astype(np.int64)
    boxes = json.loads(boxes_file.read_text())["boxes"]
    masks = {"all": cloud["in_fov"].astype(bool)}
    masks.update(
        {k[len("in_fov_") :]: cloud[k].astype(bool) for k in cloud if k.startswith("in_fov_")}
    )
    return {name: _figures(label, xyz, boxes, mask) for name, mask in masks.items()}


def _figures(
    label: np.ndarray, xyz: np.ndarray, boxes: list[dict[str, Any]], visible: np.ndarray
) -> dict[str, float | int]:
    """The in-box and outside-box shares of the points ``visible``."""
    taxonomy = load_taxonomy()
    out: dict[str, float | int] = {"visible_points": int(visible.sum())}
    any_box = in_boxes(xyz, boxes)
    for box_class, fused in BOX_CLASSES.items():
        inside = in_boxes(xyz, [b for b in boxes if b["class_name"] == box_class]) & visible
        hit = np.count_nonzero(label[inside] == taxonomy.id_of(fused))
        out[f"{box_class}_points"] = int(inside.sum())
        out[f"{box_class}_painted_percent"] = 100.0 * hit / max(int(inside.sum()), 1)
    outside = visible & ~any_box
    out["outside_points"] = int(outside.sum())
    for fused in ("person", "car"):
        share = np.count_nonzero(label[outside] == taxonomy.id_of(fused))
        out[f"outside_{fused}_percent"] = 100.0 * share / max(int(outside.sum()), 1)
    return out


def run_arguments(doc: str) -> argparse.Namespace:
    """``run``, ``--log`` and ``--boxes`` of a script that reads a run of the sample."""
    parser = argparse.ArgumentParser(description=doc.split("\n\n", maxsplit=1)[0])
    parser.add_argument("run", type=Path, help="run folder of the nuScenes sample")
    parser.add_argument("--log", type=Path, default=REAL / "nuscenes_sample.mcap")
    parser.add_argument("--boxes", type=Path, default=REAL / "nuscenes_sample_boxes.json")
    return parser.parse_args()


def main() -> None:
    args = run_arguments(__doc__)
    figures = painting(args.run, args.log, args.boxes)
    keys = list(figures["all"])
    print("camera".ljust(16) + "".join(k.replace("_percent", " %").rjust(24) for k in keys))
    for name, row in figures.items():
        cells = (f"{v:.1f}" if isinstance(v, float) else str(v) for v in row.values())
        print(name.ljust(16) + "".join(c.rjust(24) for c in cells))


if __name__ == "__main__":
    main()
