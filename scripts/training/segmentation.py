"""RGB segmentation: train :class:`SegNet` on simulated colour frames, export, evaluate.

Example::

    result = train_rgb_segmentation(flights, heldout, out_dir, Schedule(steps=1500, seed=0))
    result["miou"]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from numpy.typing import NDArray

from semfuse_cli._arrays import U8
from semfuse_cli.evaluation import ConfusionMatrix
from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import load_segmentation_model
from semfuse_cli.taxonomy import load_taxonomy
from training.common import Schedule, export_onnx, fit
from training.metrics import held_out_iou
from training.nets import SegNet
from training.timing import median_ms

WIDTH, HEIGHT = 320, 192
MEAN, STD = 0.5, 0.25


def manifest_text(name: str) -> str:
    """The bundled manifest of the RGB segmenter."""
    return f"""name: {name}
role: image_segmentation
description: "DeepLabv3+-lite (MobileNet-style depthwise-separable encoder, ASPP-lite, stride-4
  skip decoder), trained on semfuse's simulator; 15 fused classes; logits at 1/4 resolution"
input:
  name: image
  width: {WIDTH}
  height: {HEIGHT}
  layout: nchw
  channels: 3
  color_order: rgb
  dtype: float32
  pixel_scale: 0.00392156862745098
  mean: [{MEAN}, {MEAN}, {MEAN}]
  std: [{STD}, {STD}, {STD}]
  resize: resize
  interpolation: linear
decoder:
  name: segmentation_logits
  params: {{output: logits}}
label_map: {_identity_map()}
license: BSD-3-Clause
attribution: "semfuse developers; trained on semfuse's own simulator by scripts/train_models.py"
"""


def _identity_map() -> str:
    tax = load_taxonomy()
    items = ", ".join(f"{i}: {tax.classes[i].name}" for i in range(tax.num_classes))
    return "{" + items + "}"


def _prepare(rgb: U8, labels: U8) -> tuple[Any, Any]:
    x = np.stack([cv2.resize(im, (WIDTH, HEIGHT), interpolation=cv2.INTER_LINEAR) for im in rgb])
    y = np.stack(
        [cv2.resize(lb, (WIDTH, HEIGHT), interpolation=cv2.INTER_NEAREST) for lb in labels]
    )
    return x, y


def class_weights(labels: U8, k: int) -> torch.Tensor:
    """``1 / sqrt(frequency)``, normalized to mean 1 over present classes, capped at 10."""
    freq = np.bincount(labels.reshape(-1), minlength=256)[:k].astype(np.float64)
    w = np.where(freq > 0, 1.0 / np.sqrt(np.maximum(freq, 1) / freq.sum()), 0.0)
    w = w / w[freq > 0].mean()
    return torch.tensor(np.minimum(w, 10.0), dtype=torch.float32)


def train_rgb_segmentation(
    train: list[dict[str, NDArray[Any]]],
    heldout: dict[str, NDArray[Any]],
    out_dir: Path,
    schedule: Schedule,
) -> dict[str, Any]:
    """Train, export to ``out_dir/model.onnx`` with its manifest, evaluate on ``heldout``."""
    k = load_taxonomy().num_classes
    x, y = _prepare(
        np.concatenate([f["rgb"] for f in train]), np.concatenate([f["rgb_labels"] for f in train])
    )
    weights = class_weights(y, k)
    net = SegNet(k)
    rng, it = schedule.draws(len(x))

    def step_loss(_: int) -> torch.Tensor:
        idx = next(it)
        xb = x[idx].astype(np.float32) / 255.0
        yb = y[idx].astype(np.int64)
        flip = rng.random(len(idx)) < 0.5
        xb[flip] = xb[flip, :, ::-1]
        yb[flip] = yb[flip, :, ::-1]
        gain = rng.uniform(0.75, 1.25, (len(idx), 1, 1, 1)).astype(np.float32)
        bias = rng.uniform(-0.08, 0.08, (len(idx), 1, 1, 1)).astype(np.float32)
        xb = np.clip(xb * gain + bias, 0.0, 1.0)
        xt = torch.from_numpy((xb - MEAN) / STD).permute(0, 3, 1, 2).contiguous()
        logits = F.interpolate(net(xt), size=(HEIGHT, WIDTH), mode="bilinear", align_corners=False)
        return F.cross_entropy(logits, torch.from_numpy(yb), weight=weights, ignore_index=255)

    seconds = fit(net, schedule.steps, 4e-3, step_loss, "rgb_segmentation")
    onnx_path = out_dir / "model.onnx"
    diff = export_onnx(net, torch.zeros(1, 3, HEIGHT, WIDTH), onnx_path, "image", "logits")
    (out_dir / "manifest.yaml").write_text(manifest_text(out_dir.name), encoding="utf-8")
    metrics = evaluate_rgb_segmentation(out_dir / "manifest.yaml", heldout)
    return {
        "train_seconds": seconds,
        "onnx_max_abs_diff": diff,
        "train_frames": len(x),
        **schedule.record(),
        **metrics,
    }


def evaluate_rgb_segmentation(manifest: Path, flight: dict[str, NDArray[Any]]) -> dict[str, Any]:
    """mIoU of the exported model (through semfuse's runtime) on a flight's frames."""
    model = load_segmentation_model(manifest)
    k = model.taxonomy.num_classes
    cm = ConfusionMatrix(k)
    frames = [ImageFrame(0, "camera", im, "rgb8", "rgb8") for im in flight["rgb"]]
    for frame, labels in zip(frames, flight["rgb_labels"], strict=True):
        cm.add(labels.ravel(), model.predict(frame).argmax(-1).ravel())
    iou, miou = held_out_iou(cm)
    tensor = np.zeros((1, 3, HEIGHT, WIDTH), np.float32)
    return {
        "miou": miou,
        "iou": {model.taxonomy.classes[i].name: float(v) for i, v in enumerate(iou)},
        "pixel_accuracy": float(np.trace(cm.counts[:, :k]) / max(cm.total, 1)),
        "eval_frames": len(frames),
        "graph_ms": median_ms(lambda: model.run(tensor)),
        "predict_ms": median_ms(lambda: model.predict(frames[0])),
        "eval_resolution": f"{frames[0].width} x {frames[0].height}",
    }
