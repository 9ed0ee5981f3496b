"""Why a run of the nuScenes sample misses pedestrians and cars: what reached each box.

For every pedestrian and car box of ``nuscenes_sample_boxes.json`` with camera-visible
LiDAR points in the run's first cloud, one row per camera that sees it: the box's distance,
its points, how many are painted with the box's class, and which inputs reached them
(the cloud's ``modalities`` bits):

* ``det``: a detection box's foreground covered the point (Eq. 3), whatever else did;
* ``seg``: the camera's segmentation, no detection (Eq. 2);
* ``lidar``: the LiDAR network alone (the point projects into the image but the occlusion
  test hid it, or it left the depth range).

Then the totals per distance band and input. A box whose points the detector covers is
painted whenever the detection is right; a class missed on ``seg`` points is a detector miss
(``semfuse models predict MANIFEST IMAGE -o out.png`` shows the boxes on one frame), and one
missed on ``lidar`` points is no camera's to paint.

Example::

    semfuse process ../shared/real/nuscenes_sample.mcap -o runs/nuscenes
    python scripts/diagnose_nuscenes_painting.py runs/nuscenes
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import U8
from semfuse_cli.fusion.records import Modality
from semfuse_cli.io.ply import read_ply
from semfuse_cli.taxonomy import load_taxonomy

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measure_lidar_reliability import in_boxes, nuscenes_scan
from measure_nuscenes_painting import BOX_CLASSES, run_arguments

BANDS_M = (0.0, 20.0, 30.0, 45.0, np.inf)


def reached(modalities: U8) -> NDArray[np.str_]:
    """``det``, ``seg`` or ``lidar`` per point (module docstring)."""
    out = np.full(modalities.shape, "lidar", dtype="<U5")
    out[(modalities & Modality.RGB_SEG) != 0] = "seg"
    out[(modalities & (Modality.RGB_DET | Modality.THERMAL_DET)) != 0] = "det"
    return out


def main() -> None:
    args = run_arguments(__doc__)
    cloud = read_ply(sorted((args.run / "clouds").glob("*.ply"))[0])
    scan = nuscenes_scan(args.log)
    xyz = scan.xyz[scan.valid]
    taxonomy = load_taxonomy()
    cameras = [k[len("in_fov_") :] for k in cloud if k.startswith("in_fov_")]
    source = reached(np.asarray(cloud["modalities"], dtype=np.uint8))
    label = cloud["label"].astype(np.int64)
    totals: Counter[tuple[str, str, str]] = Counter()
    painted: Counter[tuple[str, str, str]] = Counter()
    print(f"{'box':<11}{'camera':<17}{'dist m':>7}{'points':>7}{'painted':>8}  det/seg/lidar")
    for box in json.loads(args.boxes.read_text())["boxes"]:
        fused = BOX_CLASSES.get(box["class_name"])
        if fused is None:
            continue
        inside = in_boxes(xyz, [box]) & cloud["in_fov"].astype(bool)
        if not inside.any():
            continue
        distance = float(np.linalg.norm(box["center"][:2]))
        band = next(f"<{hi:g}" for hi in BANDS_M[1:] if distance < hi)
        hit = inside & (label == taxonomy.id_of(fused))
        for kind in ("det", "seg", "lidar"):
            totals[box["class_name"], band, kind] += int((inside & (source == kind)).sum())
            painted[box["class_name"], band, kind] += int((hit & (source == kind)).sum())
        for camera in cameras:
            seen = inside & cloud[f"in_fov_{camera}"].astype(bool)
            if not seen.any():
                continue
            split = "/".join(
                f"{int((hit & seen & (source == k)).sum())}:{int((seen & (source == k)).sum())}"
                for k in ("det", "seg", "lidar")
            )
            print(
                f"{box['class_name']:<11}{camera:<17}{distance:>7.1f}{int(seen.sum()):>7}"
                f"{int((hit & seen).sum()):>8}  {split}"
            )
    print("\npainted:points per distance band and input (every box's camera-visible points)")
    for key in sorted(totals):
        if totals[key]:
            print(f"{key[0]:<11}{key[1]:>6} m {key[2]:<6}{painted[key]:>4}:{totals[key]}")


if __name__ == "__main__":
    main()
