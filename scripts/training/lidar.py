"""LiDAR segmentation: train :class:`LidarNet` on the car's HDL-64 range images, export,
and evaluate on a held-out car flight and on the UAV's OS0-128, raw and with the paper's
z/intensity normalization adaptation.

Example::

    result = train_lidar_segmentation(
        car_flights, car_heldout, uav_heldout, out_dir, Schedule(steps=2000, seed=0)
    )
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, U8, Bool
from semfuse_cli.evaluation import ConfusionMatrix
from semfuse_cli.frames import LidarScan
from semfuse_cli.geometry.range_image import build_range_image
from semfuse_cli.models import load_lidar_segmentation_model
from semfuse_cli.models.lidar_input import (
    ChannelStatisticsAccumulator,
    Normalization,
    channel_stack,
)
from semfuse_cli.models.manifest import LIDAR_CHANNELS
from semfuse_cli.taxonomy import load_taxonomy
from training.common import Schedule, export_onnx, fit
from training.metrics import held_out_iou
from training.nets import LidarNet
from training.segmentation import class_weights
from training.timing import median_ms

WIDTH, HEIGHT = 512, 64


def scans(flight: dict[str, NDArray[Any]]) -> list[LidarScan]:
    """The flight's organized scans as semfuse ``LidarScan`` records."""
    h, w = (int(v) for v in flight["lidar_shape"])
    return [
        LidarScan(0, "lidar", xyz, inten, valid, shape=(h, w))
        for xyz, inten, valid in zip(
            flight["lidar_xyz"], flight["lidar_intensity"], flight["lidar_valid"], strict=True
        )
    ]


def range_images(
    flight: dict[str, NDArray[Any]], acc: ChannelStatisticsAccumulator
) -> tuple[F32, Bool, U8]:
    """Raw ``(n, 5, 64, 512)`` channels, valid masks and pixel labels (255 where empty);
    the range images are added to ``acc`` (the training normalization)."""
    xs, vs, ys = [], [], []
    for scan, labels in zip(scans(flight), flight["lidar_labels"], strict=True):
        img = build_range_image(scan, HEIGHT, WIDTH)
        acc.add(img)
        xs.append(channel_stack(img, LIDAR_CHANNELS))
        vs.append(img.valid)
        lab = np.full((HEIGHT, WIDTH), 255, np.uint8)
        lab[img.valid] = labels[img.point_index[img.valid]]
        ys.append(lab)
    return np.stack(xs), np.stack(vs), np.stack(ys)


def manifest_text(name: str, norm: Normalization) -> str:
    """The manifest: training (car) normalization, adaptation on z and intensity."""
    tax = load_taxonomy()
    label_map = "{" + ", ".join(f"{i}: {tax.classes[i].name}" for i in range(tax.num_classes)) + "}"
    mean = ", ".join(f"{m:.6g}" for m in norm.mean)
    std = ", ".join(f"{s:.6g}" for s in norm.std)
    return f"""name: {name}
role: lidar_segmentation
description: "SalsaNext-lite range-image segmenter (residual dilated context blocks, two
  down/up stages with skips), trained on the simulator's car-mounted HDL-64 (ground-vehicle
  domain); mean/std below are the car training data's; adapt z and intensity on a UAV"
input:
  name: range_image
  width: {WIDTH}
  height: {HEIGHT}
  layout: nchw
  channels: [range, x, y, z, intensity]
  dtype: float32
  mean: [{mean}]
  std: [{std}]
  adapt_normalization: true
  adapt_channels: [z, intensity]
decoder:
  name: segmentation_logits
  params: {{output: logits}}
label_map: {label_map}
license: BSD-3-Clause
attribution: "semfuse developers; trained on semfuse's own simulator by scripts/train_models.py"
"""


def train_lidar_segmentation(
    train: list[dict[str, NDArray[Any]]],
    car_heldout: dict[str, NDArray[Any]],
    uav_heldout: dict[str, NDArray[Any]],
    out_dir: Path,
    schedule: Schedule,
) -> dict[str, Any]:
    """Train on the car, export with the car's normalization, evaluate car / UAV raw / UAV
    adapted."""
    k = load_taxonomy().num_classes
    acc = ChannelStatisticsAccumulator(LIDAR_CHANNELS)
    parts = [range_images(f, acc) for f in train]
    x = np.concatenate([p[0] for p in parts])
    valid = np.concatenate([p[1] for p in parts])
    y = np.concatenate([p[2] for p in parts])
    stats = acc.result()
    norm = Normalization(
        LIDAR_CHANNELS, tuple(map(float, stats.mean)), tuple(map(float, stats.std))
    )
    mean = np.asarray(norm.mean, np.float32)[None, :, None, None]
    std = np.asarray(norm.std, np.float32)[None, :, None, None]
    x = ((x - mean) / std * valid[:, None]).astype(np.float32)
    weights = class_weights(y, k)
    net = LidarNet(k)
    rng, it = schedule.draws(len(x))
    y_channel = LIDAR_CHANNELS.index("y")

    def step_loss(_: int) -> torch.Tensor:
        idx = next(it)
        xb, yb = x[idx].copy(), y[idx].astype(np.int64)
        flip = rng.random(len(idx)) < 0.5
        xb[flip] = xb[flip, :, :, ::-1]
        xb[flip, y_channel] = -xb[flip, y_channel] - 2 * mean[0, y_channel] / std[0, y_channel]
        xb[flip] *= valid[idx][flip][:, None, :, ::-1]
        yb[flip] = yb[flip, :, ::-1]
        logits = net(torch.from_numpy(np.ascontiguousarray(xb)))
        return F.cross_entropy(logits, torch.from_numpy(yb), weight=weights, ignore_index=255)

    seconds = fit(net, schedule.steps, 4e-3, step_loss, "lidar_segmentation")
    diff = export_onnx(
        net, torch.zeros(1, 5, HEIGHT, WIDTH), out_dir / "model.onnx", "range_image", "logits"
    )
    (out_dir / "manifest.yaml").write_text(manifest_text(out_dir.name, norm), encoding="utf-8")
    result: dict[str, Any] = {
        "train_seconds": seconds,
        "onnx_max_abs_diff": diff,
        "train_scans": len(x),
        **schedule.record(),
        "train_mean": list(norm.mean),
        "train_std": list(norm.std),
    }
    result.update(evaluate_lidar(out_dir / "manifest.yaml", car_heldout, uav_heldout))
    return result


def lidar_miou(model: Any, flight: dict[str, NDArray[Any]]) -> tuple[float, dict[str, float]]:
    """mIoU over every valid point of a flight's scans (back-projected scores)."""
    k = model.taxonomy.num_classes
    cm = ConfusionMatrix(k)
    for scan, labels in zip(scans(flight), flight["lidar_labels"], strict=True):
        pred = model.predict(scan).argmax(-1)
        cm.add(labels[scan.valid], pred[scan.valid])
    iou, miou = held_out_iou(cm)
    return miou, {model.taxonomy.classes[i].name: float(v) for i, v in enumerate(iou)}


def evaluate_lidar(
    manifest: Path, car: dict[str, NDArray[Any]], uav: dict[str, NDArray[Any]]
) -> dict[str, Any]:
    """Held-out mIoU: car; UAV with the car's normalization; UAV adapted to its own log."""
    model = load_lidar_segmentation_model(manifest)
    car_miou, car_iou = lidar_miou(model, car)
    raw_miou, raw_iou = lidar_miou(model, uav)
    uav_stats = model.statistics(scans(uav))
    adapted = model.adapted(uav_stats)
    ad_miou, ad_iou = lidar_miou(adapted, uav)
    tensor = np.zeros((1, 5, HEIGHT, WIDTH), np.float32)
    scan0 = scans(uav)[0]
    return {
        "car_miou": car_miou,
        "car_iou": car_iou,
        "uav_raw_miou": raw_miou,
        "uav_raw_iou": raw_iou,
        "uav_adapted_miou": ad_miou,
        "uav_adapted_iou": ad_iou,
        "uav_mean": [float(v) for v in uav_stats.mean],
        "uav_std": [float(v) for v in uav_stats.std],
        "car_eval_scans": len(car["lidar_xyz"]),
        "uav_eval_scans": len(uav["lidar_xyz"]),
        "uav_scan_shape": [int(v) for v in uav["lidar_shape"]],
        "graph_ms": median_ms(lambda: model.run(tensor)),
        "predict_ms": median_ms(lambda: adapted.predict(scan0)),
    }
