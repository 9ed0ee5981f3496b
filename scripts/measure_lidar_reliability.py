"""Measure the reliability prior of a LiDAR model on real scans, and write it into a manifest.

The prior is the model's per-class precision on real data (see
``semfuse_cli/models/reliability.py``): of the points it labels ``c``, the share whose truth
is ``c``. Two real recordings by others carry truth here:

* SemanticKITTI scan 000000 (HDL-64, per-point labels): every class;
* the nuScenes keyframe (32-beam LIDAR_TOP, 3D boxes): person and car, as the points
  inside pedestrian and car boxes (a point labeled person outside every pedestrian box is
  wrong; inside a box of its class, right).

Counts are pooled over both and shrunk towards 0 by a pseudo-count (``--prior-points``): a
class the model predicts on few real points earns little trust, ``r_c = tp_c / (n_c + k)``.
Classes with no truth in either recording get ``--unmeasured`` (default 0: no evidence).
The model runs with the paper's adapted normalization on each scan, as ``process`` does.

Example::

    python scripts/measure_lidar_reliability.py \\
        --model semfuse_cli/models/bundled/sim/lidar_segmentation/manifest.yaml \\
        --write semfuse_cli/models/bundled/real/lidar_segmentation/manifest.yaml
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np

from semfuse_cli._arrays import F32, I64, Bool, Index
from semfuse_cli.frames import LidarScan
from semfuse_cli.logs import decode_message, open_log
from semfuse_cli.models import LidarSegmentationModel, load_model
from semfuse_cli.taxonomy import Taxonomy, load_taxonomy

REAL = Path(__file__).resolve().parents[2] / "shared" / "real"
BOX_CLASSES = {"pedestrian": "person", "car": "car"}


def kitti_scan(folder: Path) -> tuple[LidarScan, I64]:
    """SemanticKITTI's scan and its raw semantic ids (lower 16 bits of the labels)."""
    raw = np.fromfile(folder / "000000.bin", dtype=np.float32).reshape(-1, 4)
    labels = (np.fromfile(folder / "000000.label", dtype=np.uint32) & 0xFFFF).astype(np.int64)
    scan = LidarScan(
        stamp_ns=0,
        frame_id="velodyne",
        xyz=np.ascontiguousarray(raw[:, :3]),
        intensity=np.ascontiguousarray(raw[:, 3]),
        valid=np.ones(raw.shape[0], dtype=bool),
    )
    return scan, labels


def nuscenes_scan(log: Path) -> LidarScan:
    """The nuScenes keyframe's LIDAR_TOP scan."""
    with open_log(log) as reader:
        for msg in reader.messages():
            if msg.topic.endswith("LIDAR_TOP"):
                frame = decode_message(msg)
                if isinstance(frame, LidarScan):
                    return frame
    raise SystemExit(f"{log} has no LIDAR_TOP scan")


def in_boxes(xyz: F32, boxes: list[dict[str, object]]) -> Bool:
    """Whether each point is inside any of ``boxes`` (centre, size l/w/h, yaw about +z)."""
    inside = np.zeros(xyz.shape[0], dtype=bool)
    for box in boxes:
        centre = np.asarray(box["center"], np.float64)
        size = np.asarray(box["size"], np.float64)
        yaw = float(box["yaw"])  # type: ignore[arg-type]
        c, s = np.cos(yaw), np.sin(yaw)
        d = xyz.astype(np.float64) - centre
        local = np.c_[c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]]
        inside |= np.all(np.abs(local) <= size / 2.0, axis=1)
    return inside


def labels_of(model: LidarSegmentationModel, scan: LidarScan) -> Index:
    """Fused labels of every valid point, with the normalization adapted to this scan."""
    adapted = model.adapted(model.statistics([scan]))
    return np.asarray(adapted.predict(scan).argmax(axis=1), dtype=np.intp)


def counts(model: LidarSegmentationModel, taxonomy: Taxonomy) -> tuple[I64, I64, list[str]]:
    """Predicted and correct points per fused class, pooled over the real recordings."""
    c = taxonomy.num_classes
    predicted, correct = np.zeros(c, np.int64), np.zeros(c, np.int64)
    used: list[str] = []
    kitti = REAL / "semantickitti_000000"
    if kitti.is_dir():
        scan, raw = kitti_scan(kitti)
        truth = np.asarray(taxonomy.label_map("semantickitti").lut)[raw]
        pred = labels_of(model, scan)
        keep = truth != taxonomy.unlabeled_id
        predicted += np.bincount(pred[keep], minlength=c)
        correct += np.bincount(pred[keep & (pred == truth)], minlength=c)
        used.append(f"SemanticKITTI 000000 ({int(keep.sum())} labeled points)")
    log, boxes_file = REAL / "nuscenes_sample.mcap", REAL / "nuscenes_sample_boxes.json"
    if log.is_file() and boxes_file.is_file():
        scan = nuscenes_scan(log)
        boxes = json.loads(boxes_file.read_text())["boxes"]
        pred = labels_of(model, scan)[scan.valid]
        xyz = scan.xyz[scan.valid]
        for box_class, fused in BOX_CLASSES.items():
            cid = taxonomy.id_of(fused)
            inside = in_boxes(xyz, [b for b in boxes if b["class_name"] == box_class])
            predicted[cid] += int(np.count_nonzero(pred == cid))
            correct[cid] += int(np.count_nonzero((pred == cid) & inside))
        used.append(f"nuScenes keyframe ({xyz.shape[0]} points, pedestrian and car boxes)")
    if not used:
        raise SystemExit(f"no real recording with truth under {REAL}")
    return predicted, correct, used


def reliability_block(values: dict[str, float]) -> str:
    items = ", ".join(f"{k}: {v:.2f}" for k, v in values.items())
    return f"reliability: {{{items}}}\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, required=True, help="LiDAR model manifest")
    parser.add_argument("--write", type=Path, help="manifest whose 'reliability:' line to set")
    parser.add_argument("--prior-points", type=float, default=200.0)
    parser.add_argument("--unmeasured", type=float, default=0.0)
    args = parser.parse_args()
    taxonomy = load_taxonomy()
    model = load_model(args.model, taxonomy=taxonomy)
    assert isinstance(model, LidarSegmentationModel)
    predicted, correct, used = counts(model, taxonomy)
    values = {"default": args.unmeasured}
    print(f"truth: {'; '.join(used)}; pseudo-count {args.prior_points:g}")
    print(f"{'class':<14}{'predicted':>10}{'correct':>9}{'precision':>11}{'reliability':>13}")
    for cid, name in enumerate(taxonomy.names):
        n, tp = int(predicted[cid]), int(correct[cid])
        r = tp / (n + args.prior_points) if n else args.unmeasured
        precision = f"{100 * tp / n:.1f} %" if n else "-"
        print(f"{name:<14}{n:>10}{tp:>9}{precision:>11}{r:>13.2f}")
        if n:
            values[name] = round(r, 2)
    if args.write:
        text = args.write.read_text()
        block = reliability_block(values)
        text, found = re.subn(r"^reliability:.*\n", block, text, flags=re.M)
        args.write.write_text(text if found else text + block)
        print(f"wrote {args.write}")


if __name__ == "__main__":
    main()
