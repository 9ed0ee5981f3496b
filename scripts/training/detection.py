"""RGB and thermal detection (person, vehicle, bicycle): train :class:`DetNet`, export,
evaluate AP at IoU 0.5 per class through semfuse's runtime.

Ground-truth fused ids map to the ``detection3`` classes: person 9 -> 0, car 11 and truck
12 -> 1 (vehicle), bicycle 10 -> 2.

Example::

    result = train_detector("rgb", flights, heldout, out_dir, Schedule(steps=1500, seed=0))
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from numpy.typing import NDArray

from semfuse_cli._arrays import F32
from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import load_detection_model
from semfuse_cli.models.thermal import AgcParams, agc_to_uint8
from training.common import Schedule, export_onnx, fit
from training.metrics import ap_at_threshold
from training.nets import DetNet, ExportWrapper
from training.timing import median_ms

CLASSES = ("person", "vehicle", "bicycle")
FUSED_TO_DET = {9: 0, 11: 1, 12: 1, 10: 2}
DET_TO_FUSED_NAME = {0: "person", 1: "car", 2: "bicycle"}
MEAN, STD = 0.5, 0.25
SCORE_THRESHOLD = 0.35
LEVEL_SPLIT = 40.0  # boxes whose longer side (input px) is below go to stride 8
RADIUS = 1.25  # positive cells: centre within this many strides of the box centre


@dataclass(frozen=True, slots=True)
class DetTask:
    """One detector: which frames, network input size and channels."""

    key: str  # "rgb" or "thermal"
    width: int
    height: int
    channels: int

    @property
    def images(self) -> str:
        return "rgb" if self.key == "rgb" else "thermal"


TASKS = {"rgb": DetTask("rgb", 320, 192, 3), "thermal": DetTask("thermal", 320, 256, 1)}


def manifest_text(task: DetTask, name: str, score_threshold: float = SCORE_THRESHOLD) -> str:
    """The manifest of a detector (``detection3`` label map, YOLOv8-layout output)."""
    what = "RGB" if task.key == "rgb" else "thermal (8-bit after the runtime's AGC)"
    colour = "  color_order: rgb\n" if task.channels == 3 else ""
    ch = ", ".join([str(MEAN)] * task.channels)
    sd = ", ".join([str(STD)] * task.channels)
    agc = "  agc: {method: plateau, tail_rejection: 0.005, plateau: 0.07, linear_percent: 0.2}\n"
    return f"""name: {name}
role: detection
description: "SSD/MobileDet-style single-shot {what} detector: depthwise-separable encoder,
  FPN-lite, one default box per cell at strides 8/16; person, vehicle, bicycle"
input:
  name: image
  width: {task.width}
  height: {task.height}
  layout: nchw
  channels: {task.channels}
{colour}  dtype: float32
  pixel_scale: 0.00392156862745098
  mean: [{ch}]
  std: [{sd}]
  resize: resize
  interpolation: linear
{agc if task.channels == 1 else ""}decoder:
  name: yolov8
  params: {{output: detections, normalized: false}}
label_map: detection3
license: BSD-3-Clause
attribution: "semfuse developers; trained on semfuse's own simulator by scripts/train_models.py"
postprocess:
  score_threshold: {score_threshold}
  nms_iou_threshold: 0.5
  max_detections: 100
"""


def to_input(task: DetTask, frames: NDArray[Any]) -> NDArray[Any]:
    """Frames as uint8 network-size images, as the runtime prepares them (AGC for thermal)."""
    out = []
    for frame in frames:
        im = agc_to_uint8(frame, AgcParams()) if task.channels == 1 else frame
        out.append(cv2.resize(im, (task.width, task.height), interpolation=cv2.INTER_LINEAR))
    arr = np.stack(out)
    return arr[..., None] if task.channels == 1 else arr


def _targets(net: DetNet, boxes: F32) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per cell: class target ``(N, K)``, box target ``(N, 4)``, positive mask ``(N,)``."""
    cells, anchors = net.get_buffer("cells").numpy(), net.get_buffer("anchors").numpy()
    n = cells.shape[0]
    cls = np.zeros((n, net.k), np.float32)
    reg = np.zeros((n, 4), np.float32)
    pos = np.zeros(n, bool)
    if len(boxes):
        cx, cy = (boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2
        w, h = boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]
        level_stride = np.where(np.maximum(w, h) < LEVEL_SPLIT, 8.0, 16.0)
        s = cells[:, 2:3]
        near = (
            (np.abs(cells[:, 0:1] - cx[None]) < RADIUS * s)
            & (np.abs(cells[:, 1:2] - cy[None]) < RADIUS * s)
            & (s == level_stride[None])
        )
        area = np.where(near, (w * h)[None], np.inf)
        best = np.argmin(area, axis=1)
        pos = np.isfinite(area[np.arange(n), best])
        j = best[pos]
        cls[pos, boxes[j, 4].astype(np.int64)] = 1.0
        reg[pos, 0] = (cx[j] - cells[pos, 0]) / cells[pos, 2]
        reg[pos, 1] = (cy[j] - cells[pos, 1]) / cells[pos, 2]
        reg[pos, 2] = np.log(np.maximum(w[j], 1.0) / anchors[pos])
        reg[pos, 3] = np.log(np.maximum(h[j], 1.0) / anchors[pos])
    return torch.from_numpy(cls), torch.from_numpy(reg), torch.from_numpy(pos)


def _det_boxes(task: DetTask, flight: dict[str, NDArray[Any]], n: int) -> list[F32]:
    """Per frame ``(M, 5)`` boxes x0, y0, x1, y1, det class in network-input pixels."""
    rows = flight[f"{task.images}_boxes"]
    h, w = flight[task.images].shape[1:3]
    sx, sy = task.width / w, task.height / h
    out = []
    for i in range(n):
        r = rows[rows[:, 0] == i]
        keep = np.isin(r[:, 5], list(FUSED_TO_DET))
        r = r[keep]
        b = np.c_[
            r[:, 1] * sx,
            r[:, 2] * sy,
            r[:, 3] * sx,
            r[:, 4] * sy,
            np.vectorize(FUSED_TO_DET.get)(r[:, 5]) if len(r) else np.zeros(0),
        ]
        out.append(b.astype(np.float32).reshape(-1, 5))
    return out


def focal_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Sigmoid focal loss (alpha 0.25, gamma 2), summed."""
    p = torch.sigmoid(logits)
    ce = F.binary_cross_entropy_with_logits(logits, target, reduction="none")
    pt = p * target + (1 - p) * (1 - target)
    alpha = 0.25 * target + 0.75 * (1 - target)
    return (alpha * (1 - pt) ** 2 * ce).sum()


def train_detector(
    key: str,
    train: list[dict[str, NDArray[Any]]],
    heldout: dict[str, NDArray[Any]],
    out_dir: Path,
    schedule: Schedule,
) -> dict[str, Any]:
    """Train, export to ``out_dir/model.onnx`` with its manifest, evaluate on ``heldout``."""
    task = TASKS[key]
    x = np.concatenate([to_input(task, f[task.images]) for f in train])
    boxes: list[F32] = []
    for f in train:
        boxes += _det_boxes(task, f, len(f[task.images]))
    net = DetNet(len(CLASSES), task.channels, task.height, task.width)
    rng, it = schedule.draws(len(x))

    def step_loss(_: int) -> torch.Tensor:
        idx = next(it)
        xb = x[idx].astype(np.float32) / 255.0
        gain = rng.uniform(0.75, 1.25, (len(idx), 1, 1, 1)).astype(np.float32)
        bias = rng.uniform(-0.08, 0.08, (len(idx), 1, 1, 1)).astype(np.float32)
        xb = np.clip(xb * gain + bias, 0.0, 1.0)
        cls_t, reg_t, pos_t = [], [], []
        for b, i in enumerate(idx):
            bx = boxes[i].copy()
            if rng.random() < 0.5:
                xb[b] = xb[b, :, ::-1]
                bx[:, [0, 2]] = task.width - bx[:, [2, 0]]
            c, r, p = _targets(net, bx)
            cls_t.append(c)
            reg_t.append(r)
            pos_t.append(p)
        xt = torch.from_numpy((xb - MEAN) / STD).permute(0, 3, 1, 2).contiguous()
        raw = net(xt)
        cls, reg, pos = torch.stack(cls_t), torch.stack(reg_t), torch.stack(pos_t)
        npos = max(float(pos.sum()), 1.0)
        loss_cls = focal_loss(raw[..., 4:], cls) / npos
        loss_reg = F.smooth_l1_loss(raw[..., :4][pos], reg[pos], beta=0.1, reduction="sum") / npos
        return loss_cls + loss_reg

    seconds = fit(net, schedule.steps, 4e-3, step_loss, f"{key}_detection")
    onnx_path = out_dir / "model.onnx"
    example = torch.zeros(1, task.channels, task.height, task.width)
    diff = export_onnx(ExportWrapper(net), example, onnx_path, "image", "detections")
    (out_dir / "manifest.yaml").write_text(manifest_text(task, out_dir.name), encoding="utf-8")
    metrics = evaluate_detector(task, out_dir, heldout)
    n_boxes = int(sum(len(b) for b in boxes))
    return {
        "train_seconds": seconds,
        "onnx_max_abs_diff": diff,
        "train_frames": len(x),
        "train_boxes": n_boxes,
        **schedule.record(),
        **metrics,
    }


def _frames(task: DetTask, flight: dict[str, NDArray[Any]]) -> list[ImageFrame]:
    enc = "rgb8" if task.channels == 3 else "mono16"
    return [ImageFrame(0, task.images, im, enc, enc) for im in flight[task.images]]


def evaluate_detector(
    task: DetTask, out_dir: Path, flight: dict[str, NDArray[Any]]
) -> dict[str, Any]:
    """AP@0.5 per class (score threshold 0.01), plus precision/recall at the manifest's
    threshold, through semfuse's runtime, on a flight's frames at their native size."""
    frames = _frames(task, flight)
    rows = flight[f"{task.images}_boxes"]
    with tempfile.TemporaryDirectory() as tmp:
        low = Path(tmp) / "eval.yaml"
        text = manifest_text(task, out_dir.name, 0.01).replace(
            "name: ", f"onnx: {(out_dir / 'model.onnx').resolve()}\nname: ", 1
        )
        low.write_text(text, encoding="utf-8")
        model = load_detection_model(low)
        dets = [model.predict(f) for f in frames]
    result: dict[str, Any] = {
        "ap50": {},
        "gt_boxes": {},
        "precision_at_threshold": {},
        "recall_at_threshold": {},
    }
    tax = model.taxonomy
    for k, name in enumerate(CLASSES):
        fused = tax.id_of(DET_TO_FUSED_NAME[k])
        gt_ids = [f for f, d in FUSED_TO_DET.items() if d == k]
        per_det, per_gt = [], []
        for i, d in enumerate(dets):
            m = d.class_ids == fused
            per_det.append((d.boxes[m], d.scores[m]))
            r = rows[(rows[:, 0] == i) & np.isin(rows[:, 5], gt_ids)]
            per_gt.append(r[:, 1:5].astype(np.float32))
        ap, n_gt, precision, recall = ap_at_threshold(per_det, per_gt, SCORE_THRESHOLD)
        result["ap50"][name] = ap
        result["gt_boxes"][name] = n_gt
        result["precision_at_threshold"][name] = precision
        result["recall_at_threshold"][name] = recall
    deployed = load_detection_model(out_dir / "manifest.yaml")
    tensor = np.zeros((1, task.channels, task.height, task.width), np.float32)
    result["map50"] = float(np.nanmean(list(result["ap50"].values())))
    result["eval_frames"] = len(frames)
    result["graph_ms"] = median_ms(lambda: deployed.run(tensor))
    result["predict_ms"] = median_ms(lambda: deployed.predict(frames[0]))
    result["eval_resolution"] = f"{frames[0].width} x {frames[0].height}"
    return result
