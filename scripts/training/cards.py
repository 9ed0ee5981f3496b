"""MODEL_CARD.md of each bundled model, written from the figures measured in training.

Example::

    write_card("rgb_segmentation", result, Path("semfuse_cli/models/bundled/sim/rgb_segmentation"))
"""

from __future__ import annotations

import math
import platform
from pathlib import Path
from typing import Any

import onnxruntime as ort
import torch

from training.data import FLIGHTS, SAMPLE_SEED, TRAIN_SEEDS

PAPER_TABLE_I = {
    "rgb_segmentation": "DeepLabv3+ MobileNetV3 (Mapillary), 849 x 481: 40.5 ms EdgeTPU, "
    "50.0 ms iGPU",
    "rgb_detection": "MobileDet (COCO), 848 x 480: 17.5 ms EdgeTPU, 24.0 ms iGPU",
    "thermal_detection": "MobileDet (FLIR ADAS), 640 x 512: 12.0 ms EdgeTPU, 18.0 ms iGPU",
    "lidar_segmentation": "SalsaNext (SemanticKITTI), 64 x 512: 32.0 ms iGPU (no EdgeTPU)",
}

ARCH = {
    "rgb_segmentation": (
        "DeepLabv3+-lite: stem conv 3x3/2 (16), MobileNet-style depthwise-separable blocks to "
        "stride 16 (24-48-64 channels, last block dilated 2), ASPP-lite (1x1, a depthwise "
        "dilated-4 branch, image pooling) projected to 64, decoder: upsample x4, concat a "
        "stride-4 skip (24), two depthwise-separable blocks, 1x1 to 15 classes. Logits at 1/4 "
        "input resolution; semfuse's decoder maps them back to the image (bilinear remap)."
    ),
    "rgb_detection": (
        "SSD/MobileDet-style single-shot detector: the same depthwise-separable encoder to "
        "stride 16, FPN-lite (stride-16 lateral upsampled onto stride 8), one default box per "
        "cell at strides 8 (24 px) and 16 (64 px); SSD box encoding (centre offsets in "
        "strides, log size ratio to the default box), sigmoid class scores trained with "
        "focal loss, centre-sampled assignment. The graph decodes the boxes and outputs the "
        "YOLOv8 layout (1, 4 + 3, N), so semfuse's `yolov8` decoder does the NMS."
    ),
    "lidar_segmentation": (
        "SalsaNext-lite: 3x3 stem (16) at 64 x 512, residual depthwise-separable dilated "
        "context blocks at 32 x 256 (32 ch) and 16 x 128 (64 ch, dilations 2/4/8), decoder "
        "with skips at both scales (bilinear up), 1x1 to 15 classes at full resolution."
    ),
}
ARCH["thermal_detection"] = ARCH["rgb_detection"].replace(
    "detector:", "detector on 1-channel 8-bit thermal images:"
)


def _f(v: float, pct: bool = True) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    return f"{100 * v:.1f}" if pct else f"{v:.2f}"


def _iou_table(cols: dict[str, dict[str, float]]) -> str:
    names = list(next(iter(cols.values())))
    head = "| class | " + " | ".join(cols) + " |\n|---|" + "---|" * len(cols) + "\n"
    rows = [f"| {n} | " + " | ".join(_f(c[n]) for c in cols.values()) + " |" for n in names]
    return head + "\n".join(rows)


def _data(name: str) -> str:
    train = ", ".join(str(s) for s in TRAIN_SEEDS)
    uav = FLIGHTS["uav_s11"]
    car = FLIGHTS["car_s12"]
    if name == "lidar_segmentation":
        c0 = FLIGHTS["car_s1"]
        return (
            f"- Training: {len(TRAIN_SEEDS)} simulated car flights (`--lidar hdl-64`, the "
            f"ground-vehicle domain; seeds {train}), {c0.duration_s:g} s each, HDL-64E-like "
            f"64 beams x 512 columns at {c0.lidar_hz:g} sweeps/s, per-point ground truth "
            "(`/ground_truth/lidar/labels`). Augmentation: left-right mirror (y negated).\n"
            f"- Held out: car flight seed {car.seed} ({car.duration_s:g} s, "
            f"{car.lidar_hz:g} sweeps/s) and UAV flight seed {uav.seed} (OS0-128 x 1024, "
            f"{uav.lidar_hz:g} sweeps/s, subsampled 2x to 64 x 512 as in the paper). The "
            f"sample flight (seed {SAMPLE_SEED}) is never trained on."
        )
    u0 = FLIGHTS["uav_s1"]
    sensor = "colour 424 x 240" if name != "thermal_detection" else "thermal 320 x 256 mono16"
    topic = "/ground_truth/camera/" if name != "thermal_detection" else "/ground_truth/thermal/"
    return (
        f"- Training: {len(TRAIN_SEEDS)} simulated UAV flights (seeds {train}, different "
        f"procedural cities and route starts), {u0.duration_s:g} s each, {sensor} frames at "
        f"{u0.camera_hz:g} Hz, ground truth from `{topic}labels` / `{topic}boxes`. "
        "Augmentation: horizontal flip, gain/offset jitter.\n"
        f"- Held out: UAV flight seed {uav.seed} ({uav.duration_s:g} s at {uav.camera_hz:g} Hz), "
        f"evaluated at the frames' native size through semfuse's runtime (manifest "
        f"pre-processing, decoder, label map). The sample flight (seed {SAMPLE_SEED}) is never "
        "trained on."
    )


def _card_head(name: str, r: dict[str, Any], size: int, command: str) -> list[str]:
    """The card's title, architecture, data and training sections."""
    env = (
        f"torch {torch.__version__}, onnxruntime {ort.__version__}, Python "
        f"{platform.python_version()}, {platform.machine()}; shared 2-core CPU"
    )
    return [
        f"# Model card: `{name}`",
        "",
        "Bundled with semfuse; trained by `scripts/train_models.py` on semfuse's own simulator "
        "(`semfuse_cli.sim`), so it knows the simulator's procedural city, not the real world. "
        "Use it to exercise the pipeline; for real logs plug in a model trained on real data "
        "(see `docs/models.md`).",
        "",
        "## Architecture",
        "",
        ARCH[name],
        "",
        f"- File: `model.onnx`, {size / 1e6:.2f} MB, opset 17; `manifest.yaml` beside it.",
        f"- Paper counterpart (Table I): {PAPER_TABLE_I[name]}.",
        "",
        "## Data",
        "",
        _data(name),
        "",
        "## Training",
        "",
        f"- {r['steps']} steps, batch {r['batch']}, AdamW, one-cycle LR (max 4e-3), seed "
        f"{r['seed']}; torch CPU with {r.get('threads', 2)} thread(s), deterministic algorithms.",
        f"- Wall time: {r['train_seconds'] / 60:.1f} min of optimization (data preparation and "
        f"evaluation excluded) on this machine ({env}).",
        f"- Export check: onnxruntime vs torch max abs difference {r['onnx_max_abs_diff']:.2e}.",
        f"- Reproduce: `{command}`",
        "",
    ]


def _segmentation_section(r: dict[str, Any]) -> list[str]:
    return [
        "## Classes",
        "",
        "The 15 fused classes directly (identity label map, `docs/taxonomy.md`).",
        "",
        f"## Held-out accuracy (UAV seed 11, {r['eval_frames']} frames at {r['eval_resolution']})",
        "",
        f"- **mIoU {_f(r['miou'])} %** over the classes present in the ground truth; pixel "
        f"accuracy {_f(r['pixel_accuracy'])} %.",
        "",
        _iou_table({"IoU %": r["iou"]}),
        "",
    ]


def _detection_section(r: dict[str, Any]) -> list[str]:
    lines = [
        "## Classes",
        "",
        "person, vehicle (car and truck in the ground truth), bicycle; label map "
        "`detection3` (person -> person, vehicle -> car, bicycle -> bicycle).",
        "",
        f"## Held-out accuracy (UAV seed 11, {r['eval_frames']} frames at {r['eval_resolution']})",
        "",
        f"AP at IoU 0.5 (VOC all-point, detections above 0.01), and precision / recall at "
        f"the manifest's score threshold {r['score_threshold']}; mAP50 "
        f"**{_f(r['map50'])} %**.",
        "",
        "| class | GT boxes | AP50 % | precision % | recall % |",
        "|---|---|---|---|---|",
    ]
    for c in r["ap50"]:
        lines.append(
            f"| {c} | {r['gt_boxes'][c]} | {_f(r['ap50'][c])} | "
            f"{_f(r['precision_at_threshold'][c])} | {_f(r['recall_at_threshold'][c])} |"
        )
    lines += [
        "",
        "Ground-truth boxes include every object with at least 12 visible pixels, so "
        "many are tiny or mostly hidden; they count as misses when not found.",
        "",
    ]
    return lines


def _lidar_section(r: dict[str, Any]) -> list[str]:
    return [
        "## Classes",
        "",
        "The 15 fused classes directly (identity label map).",
        "",
        "## Normalization",
        "",
        "`manifest.yaml` carries the car training data's mean/std of (range, x, y, z, "
        "intensity): "
        + ", ".join(
            f"{m:.3g}/{s:.3g}" for m, s in zip(r["train_mean"], r["train_std"], strict=True)
        )
        + ". With `adapt_normalization: true` the pipeline recomputes z and intensity from "
        "the log (paper Sec. III-B); on the held-out UAV flight they are "
        + ", ".join(f"{m:.3g}/{s:.3g}" for m, s in zip(r["uav_mean"], r["uav_std"], strict=True))
        + ".",
        "",
        "## Held-out accuracy (mIoU over every valid point, back-projected)",
        "",
        "| evaluation | mIoU % |",
        "|---|---|",
        f"| car flight seed 12 ({r['car_eval_scans']} scans, HDL-64 64 x 512) | "
        f"{_f(r['car_miou'])} |",
        f"| UAV flight seed 11 ({r['uav_eval_scans']} scans, OS0-128 "
        f"{r['uav_scan_shape'][0]} x {r['uav_scan_shape'][1]}), car normalization | "
        f"{_f(r['uav_raw_miou'])} |",
        f"| same UAV flight, z/intensity adapted to the log | {_f(r['uav_adapted_miou'])} |",
        "",
        "This is the paper's domain gap (Fig. 7, Table II rows 1-2): trained on a "
        "ground vehicle, applied to the UAV's OS0-128.",
        "",
        _iou_table(
            {
                "car": r["car_iou"],
                "UAV raw": r["uav_raw_iou"],
                "UAV adapted": r["uav_adapted_iou"],
            }
        ),
        "",
    ]


def _latency_section(name: str, r: dict[str, Any]) -> list[str]:
    extra = {"thermal_detection": ", AGC", "lidar_segmentation": ", range image, back-projection"}
    return [
        "## CPU latency (this machine)",
        "",
        f"onnxruntime {ort.__version__}, default `RuntimeConfig` (CPU provider, onnxruntime's "
        f"default threads), median of 30 runs: graph alone **{r['graph_ms']:.1f} ms**, "
        f"end-to-end `predict` (pre-processing, decoding{extra.get(name, '')}) "
        f"{r['predict_ms']:.1f} ms. The machine is shared, so figures vary by about +-30 %; "
        "`scripts/bench/bench_models.py` re-measures them.",
        "",
    ]


def write_card(name: str, r: dict[str, Any], out_dir: Path, command: str) -> None:
    """Write ``out_dir/MODEL_CARD.md`` from the result dict of a training run."""
    size = (out_dir / "model.onnx").stat().st_size
    lines = _card_head(name, r, size, command)
    if name == "rgb_segmentation":
        lines += _segmentation_section(r)
    elif name.endswith("detection"):
        lines += _detection_section(r)
    else:
        lines += _lidar_section(r)
    lines += _latency_section(name, r)
    (out_dir / "MODEL_CARD.md").write_text("\n".join(lines), encoding="utf-8")
