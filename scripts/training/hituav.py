"""HIT-UAV thermal boxes (``../shared/real/hituav``): splits, native-scale training crops, and
val AP50 through semfuse's runtime with the DontCare rule.

Classes: 0 person, 1 car, 2 bicycle (the ``detection3`` label map's order).
**OtherVehicle counts as car. DontCare regions are ignored**: cells whose centre lies in one
get no negative objectness loss, and in the AP a prediction whose centre lies in one is
neither a true nor a false positive (it is dropped before matching).

Example::

    train = load_split(HITUAV, "train")
    crop = random_crop(read_image(train[0]), train[0], 320, 320, rng)
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from semfuse_cli._arrays import F32, I64, U8, Bool

HITUAV = Path(__file__).resolve().parents[3] / "shared" / "real" / "hituav"
CLASSES = ("person", "car", "bicycle")
CATEGORY_TO_CLASS = {0: 0, 1: 1, 2: 2, 3: 1}  # Person, Car, Bicycle, OtherVehicle -> car
DONT_CARE = 4
MIN_KEPT_FRACTION = 0.4  # a box the crop cuts to less than this of its area becomes ignored
WIDTH, HEIGHT = 640, 512


@dataclass(frozen=True, slots=True)
class Sample:
    """One image: ``boxes (G, 4)`` x0, y0, x1, y1 px, ``classes (G,)``, ``ignore (D, 4)``."""

    path: Path
    boxes: F32
    classes: I64
    ignore: F32


@dataclass(frozen=True, slots=True)
class Crop:
    """A training crop: ``image (h, w) float32`` 0-255 and its boxes in crop pixels."""

    image: F32
    boxes: F32
    classes: I64
    ignore: F32


def load_split(root: Path, split: str) -> list[Sample]:
    """The images of ``split`` (``train`` or ``val``) with their boxes, in file order."""
    data = json.loads((root / "annotations" / f"{split}.json").read_text(encoding="utf-8"))
    per_image: dict[int, list[dict[str, Any]]] = {im["id"]: [] for im in data["images"]}
    for ann in data["annotation"]:  # HIT-UAV's key, not COCO's "annotations"
        per_image[ann["image_id"]].append(ann)
    out = []
    for im in sorted(data["images"], key=lambda i: i["filename"]):
        anns = per_image[im["id"]]
        xyxy = np.array(
            [
                [
                    a["bbox"][0],
                    a["bbox"][1],
                    a["bbox"][0] + a["bbox"][2],
                    a["bbox"][1] + a["bbox"][3],
                ]
                for a in anns
            ],
            np.float32,
        ).reshape(-1, 4)
        cat = np.array([a["category_id"] for a in anns], np.int64)
        keep = np.isin(cat, list(CATEGORY_TO_CLASS))
        classes = np.array([CATEGORY_TO_CLASS[int(c)] for c in cat[keep]], np.int64)
        out.append(
            Sample(root / split / im["filename"], xyxy[keep], classes, xyxy[cat == DONT_CARE])
        )
    return out


def read_image(sample: Sample) -> U8:
    """The 8-bit single-channel ``(512, 640)`` frame."""
    im = cv2.imread(str(sample.path), cv2.IMREAD_GRAYSCALE)
    if im is None:
        raise FileNotFoundError(sample.path)
    return np.asarray(im, np.uint8)


def random_crop(
    image: U8,
    sample: Sample,
    width: int,
    height: int,
    rng: np.random.Generator,
    *,
    flip_h: float = 0.5,
    flip_v: float = 0.5,
    gain: float = 0.2,
    bias: float = 16.0,
) -> Crop:
    """A native-scale ``width x height`` crop (no resizing), random flips and a mild
    brightness/contrast jitter; boxes cut to under :data:`MIN_KEPT_FRACTION` become ignore
    regions."""
    h, w = image.shape
    x0 = int(rng.integers(0, w - width + 1))
    y0 = int(rng.integers(0, h - height + 1))
    im = image[y0 : y0 + height, x0 : x0 + width].astype(np.float32)
    shift = np.array([x0, y0, x0, y0], np.float32)
    lim = np.array([width, height, width, height], np.float32)
    boxes = np.clip(sample.boxes - shift, 0, lim)
    ignore = np.clip(sample.ignore - shift, 0, lim)
    area = np.prod(sample.boxes[:, 2:] - sample.boxes[:, :2], axis=1)
    kept = np.prod(boxes[:, 2:] - boxes[:, :2], axis=1)
    full = (kept >= MIN_KEPT_FRACTION * np.maximum(area, 1)) & (kept > 0)
    cut = (~full) & (kept > 0)
    ignore = np.concatenate([ignore, boxes[cut]])
    boxes, classes = boxes[full], sample.classes[full]
    ignore = ignore[np.prod(ignore[:, 2:] - ignore[:, :2], axis=1) > 0]
    if rng.random() < flip_h:
        im = im[:, ::-1]
        boxes = np.c_[width - boxes[:, 2], boxes[:, 1], width - boxes[:, 0], boxes[:, 3]]
        ignore = np.c_[width - ignore[:, 2], ignore[:, 1], width - ignore[:, 0], ignore[:, 3]]
    if rng.random() < flip_v:
        im = im[::-1]
        boxes = np.c_[boxes[:, 0], height - boxes[:, 3], boxes[:, 2], height - boxes[:, 1]]
        ignore = np.c_[ignore[:, 0], height - ignore[:, 3], ignore[:, 2], height - ignore[:, 1]]
    g = rng.uniform(1 - gain, 1 + gain)
    im = np.clip((im - 128.0) * g + 128.0 + rng.uniform(-bias, bias), 0, 255)
    return Crop(
        np.ascontiguousarray(im, np.float32),
        boxes.astype(np.float32).reshape(-1, 4),
        classes,
        ignore.astype(np.float32).reshape(-1, 4),
    )


def manifest_text(name: str, score_threshold: float = 0.3, max_detections: int = 300) -> str:
    """The real thermal detector's manifest (640 x 512 grey 0-255, decoder ``yolox``)."""
    return f"""name: {name}
role: detection
description: "YOLOX-nano thermal detector fine-tuned on HIT-UAV (real UAV thermal, 8-bit):
  person, car (incl. other vehicles), bicycle; 16-bit raw frames go through the AGC first"
input:
  name: image
  width: {WIDTH}
  height: {HEIGHT}
  layout: nchw
  channels: 1
  dtype: float32
  pixel_scale: 1.0
  mean: [0.0]
  std: [1.0]
  resize: resize
  interpolation: linear
  agc: {{method: plateau, tail_rejection: 0.005, plateau: 0.07, linear_percent: 0.2}}
decoder:
  name: yolox
  params: {{output: output, strides: [8, 16, 32], decoded: false}}
label_map: detection3
license: Apache-2.0
attribution: "semfuse developers: YOLOX-nano (Megvii, COCO weights) fine-tuned on HIT-UAV
  (Suo et al., Scientific Data 10, 227, 2023; CC BY 4.0) by scripts/train_thermal_real.py"
postprocess:
  score_threshold: {score_threshold}
  nms_iou_threshold: 0.5
  max_detections: {max_detections}
"""


def _outside(boxes: F32, regions: F32) -> Bool:
    """Boxes whose centre lies in none of ``regions``."""
    if not len(regions) or not len(boxes):
        return np.ones(len(boxes), bool)
    c = (boxes[:, :2] + boxes[:, 2:]) / 2
    r = regions[None]
    inside = (
        (c[:, None, 0] >= r[..., 0])
        & (c[:, None, 0] <= r[..., 2])
        & (c[:, None, 1] >= r[..., 1])
        & (c[:, None, 1] <= r[..., 3])
    )
    return np.asarray(~inside.any(1))


def evaluate(
    onnx_path: Path, samples: list[Sample], threads: int = 1, score_threshold: float = 0.3
) -> dict[str, Any]:
    """Val AP50 per class (VOC all-point, IoU 0.5, DontCare rule; candidates from score
    0.01) on full 640 x 512 frames through semfuse's runtime, plus precision/recall at
    ``score_threshold``."""
    from semfuse_cli.frames import ImageFrame
    from semfuse_cli.models import load_detection_model
    from semfuse_cli.models.runtime import RuntimeConfig
    from training.metrics import ap_at_threshold

    runtime = RuntimeConfig(intra_op_num_threads=threads, inter_op_num_threads=1)
    with tempfile.TemporaryDirectory() as tmp:
        manifest = Path(tmp) / "eval.yaml"
        text = manifest_text("eval", 0.01, 300)
        manifest.write_text(f"onnx: {onnx_path.resolve()}\n{text}", encoding="utf-8")
        model = load_detection_model(manifest, runtime=runtime)
        dets = []
        for s in samples:
            frame = ImageFrame(0, "thermal", read_image(s), "mono8", "mono8")
            dets.append(model.predict(frame))
    tax = model.taxonomy
    result: dict[str, Any] = {"ap50": {}, "gt_boxes": {}, "precision": {}, "recall": {}}
    for k, name in enumerate(CLASSES):
        fused = tax.id_of(name)
        per_det, per_gt = [], []
        for d, s in zip(dets, samples, strict=True):
            m = d.class_ids == fused
            boxes, scores = d.boxes[m].astype(np.float32), d.scores[m].astype(np.float32)
            keep = _outside(boxes, s.ignore)
            per_det.append((boxes[keep], scores[keep]))
            per_gt.append(s.boxes[s.classes == k])
        ap, n_gt, precision, recall = ap_at_threshold(per_det, per_gt, score_threshold)
        result["ap50"][name] = ap
        result["gt_boxes"][name] = n_gt
        result["precision"][name] = precision
        result["recall"][name] = recall
    result["map50"] = float(np.nanmean(list(result["ap50"].values())))
    result["frames"] = len(samples)
    result["score_threshold"] = score_threshold
    return result
