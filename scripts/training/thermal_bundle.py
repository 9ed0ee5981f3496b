"""Bundle a checkpoint of the real thermal detector: ``model.onnx`` (640 x 512, raw YOLOX
layout), ``manifest.yaml``, ``metrics.json`` (val AP50 through semfuse's runtime, latency),
``MODEL_CARD.md`` and ``NOTICE`` (data and weight licences).

Example::

    out = Path("semfuse_cli/models/bundled/real/thermal_detection")
    bundle(Path("/work/thermal_run"), "best", out)
"""

from __future__ import annotations

import json
import math
import os
import platform
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort
import torch

from training.hituav import CLASSES, HEIGHT, WIDTH, evaluate, load_split, manifest_text
from training.thermal_real import export
from training.timing import median_ms
from training.yolox import YoloxNano

NAME = "hituav_thermal_yolox"
SCORE_THRESHOLD = 0.3
CITATION = (
    'J. Suo, T. Wang, X. Zhang, H. Chen, W. Zhou, W. Shi, "HIT-UAV: A high-altitude infrared '
    'thermal dataset for Unmanned Aerial Vehicle-based object detection", Scientific Data 10, '
    "227 (2023)"
)
TARGETS = {"person": 75.0, "car": 85.0, "bicycle": 60.0}

NOTICE = f"""semfuse bundled model: thermal_detection (real data)

Weights: fine-tuned from YOLOX-nano (COCO) by Megvii, Apache License 2.0
  (https://github.com/Megvii-BaseDetection/YOLOX). The COCO export used as initialization
  came from Bigisland1729/object-detection-models @ 7f3f2fa3, yolox_nano.onnx (no licence
  file there; upstream YOLOX is Apache-2.0). This fine-tuned model is distributed under
  Apache-2.0 with this notice.

Training data: HIT-UAV (suojiashun/HIT-UAV-Infrared-Thermal-Dataset @ f8100db), licence
  Creative Commons Attribution 4.0 International (CC BY 4.0,
  https://creativecommons.org/licenses/by/4.0/). Attribution: {CITATION}.
  No image of the data set is included here; the model was trained on it.
"""


def load_checkpoint(run: Path, which: str) -> tuple[YoloxNano, dict[str, Any]]:
    """The net of ``run/<which>.pt`` (``best`` or ``last``) and its saved state."""
    ckpt = torch.load(run / f"{which}.pt", weights_only=False)
    net = YoloxNano(len(CLASSES), 1)
    net.load_state_dict(ckpt["model"])
    net.eval()
    return net, ckpt["state"]


def latency_ms(onnx_path: Path, threads: int = 2) -> float:
    """Median ms of the graph alone at 640 x 512 on onnxruntime with ``threads`` threads."""
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(str(onnx_path), opts, providers=["CPUExecutionProvider"])
    x = np.random.default_rng(0).uniform(0, 255, (1, 1, HEIGHT, WIDTH)).astype(np.float32)
    return median_ms(lambda: sess.run(None, {"image": x}), runs=50, warmup=5)


def _curve_summary(run: Path) -> list[str]:
    data = json.loads((run / "curve.json").read_text(encoding="utf-8"))
    curve, vals = data["curve"], data["vals"]
    lines = [
        "| epoch | mean loss | box | obj | cls | val AP50 person / car / bicycle % |",
        "|---|---|---|---|---|---|",
    ]
    by_epoch = {v["epoch"]: v for v in vals}
    n = len(curve)
    picks = sorted({0, 1, 2, 4, 9, 19, 29, 49, 74, 99, 124, 149, 199, n - 1} & set(range(n)))
    for e in picks:
        c = curve[e]
        v = by_epoch.get(c["epoch"])
        ap = " / ".join(f"{100 * v['ap50'][k]:.1f}" for k in CLASSES) if v else "-"
        lines.append(
            f"| {c['epoch']} | {c['loss']:.3f} | {c['box']:.3f} | {c['obj']:.3f} | "
            f"{c['cls']:.3f} | {ap} |"
        )
    return lines


def _card(metrics: dict[str, Any], run: Path) -> str:
    """The card: what the model is, its data and training, its accuracy and latency."""
    cfg = metrics["train_config"]
    ap = metrics["ap50"]
    rows = "\n".join(
        f"| {k} | {metrics['gt_boxes'][k]} | {100 * ap[k]:.1f} | {TARGETS[k]:.0f} | "
        f"{_pct(metrics['precision'][k])} | {_pct(metrics['recall'][k])} |"
        for k in CLASSES
    )
    command = (
        "python scripts/train_thermal_real.py --out /work/thermal_run "
        f"--crop {cfg['crop_width']} {cfg['crop_height']} --batch {cfg['batch']} --lr {cfg['lr']} "
        f"--epochs {cfg['epochs']} --seed {cfg['seed']} --threads {cfg['threads']} "
        "[--minutes M] [--resume]"
    )
    running = ""
    if metrics["step"] < metrics["total_steps"]:
        running = "; training was still running when it was bundled"
    return (
        _card_model(metrics)
        + _card_training(metrics, cfg, command, running)
        + _card_results(metrics, rows, run)
    )


def _card_model(metrics: dict[str, Any]) -> str:
    return f"""# Model card: `{NAME}` (real data)

Thermal person / car / bicycle detector for UAV thermal cameras, trained on **real** UAV
thermal images (HIT-UAV). Input: one 640 x 512 8-bit thermal frame (16-bit raw frames go
through semfuse's plateau AGC first, as the paper's FLIR AGC). Output: boxes of the fused
classes person, car, bicycle (label map `detection3`).

## Architecture

YOLOX-nano (Megvii; depth 0.33, width 0.25, depthwise convolutions, CSPDarknet + PAFPN,
decoupled head, anchor-free, strides 8 / 16 / 32), written in torch in
`scripts/training/yolox.py`, **warm-started from the COCO `yolox_nano.onnx`** (all 113
convolutions mapped by graph order and shape; the export has its BatchNorms folded into the
convolutions, so the net is conv-with-bias + SiLU with COCO's normalization frozen; the port
matches onnxruntime to 2.4e-5 on a random image). The first conv's weights are summed over
the 3 colour channels (one grey channel = 3 equal channels), the class head keeps the COCO
rows of person, car and bicycle. Pixel scale as in the COCO model: 0-255, no mean/std.

- `model.onnx`: {metrics["onnx_bytes"] / 1e6:.2f} MB, opset 17, input `image` (1, 1, 512, 640)
  float32 0-255, output `output` (1, 6720, 8) in the **raw YOLOX layout** (not grid-decoded):
  `x, y, w, h, objectness (sigmoid), person, car, bicycle (sigmoid)`; semfuse's built-in
  decoder `yolox` (`decoded: false`, strides 8, 16, 32) computes
  `cx, cy = (x, y + cell) * stride`, `w, h = exp(w, h) * stride`, score = objectness x class,
  and runs NMS. The same decoder reads the COCO `yolox_nano.onnx`.
- {metrics["parameters"]:,} parameters.

"""


def _card_training(metrics: dict[str, Any], cfg: dict[str, Any], command: str, running: str) -> str:
    return f"""## Data

HIT-UAV (suojiashun/HIT-UAV-Infrared-Thermal-Dataset @ f8100db, `normal_json/`), licence
**CC BY 4.0**. Cite: {CITATION}.
2,029 train and 290 val images, 640 x 512 8-bit, UAV at 60-130 m, day and night. The val
split is used for model selection and reported here; the data set's test split was not used.

- Classes: Person -> person, Car -> car, Bicycle -> bicycle, **OtherVehicle counts as car**.
- **DontCare regions are ignored**: in the loss, cells whose centre lies in a DontCare box get
  no negative (background) objectness loss; in the AP, a prediction whose centre lies in a
  DontCare box is neither a true nor a false positive (it is dropped before matching).
- Training at the camera's native scale (no resizing; persons are 5-15 px):
  {cfg["crop_width"]} x {cfg["crop_height"]} random crops of the 640 x 512 frames, random
  horizontal and vertical flips, contrast x U(0.8, 1.2) about grey 128 and brightness
  +-16 levels. A box the crop cuts to under 40 % of its area becomes an ignore region too.
  Evaluation on the full 640 x 512 frames.

## Training

- Loss: YOLOX (objectness BCE, class BCE against one-hot x IoU, 5 x GIoU loss; L1 on the raw
  offsets in the last {cfg["l1_last_epochs"]} epochs), SimOTA assignment (candidates: cell centre
  in the box or within 2.5 strides of its centre; a box can use stride 16 only from a longer
  side of 16 px and stride 32 from 32 px, so small persons get their positives at stride 8;
  dynamic k from the top-10 IoUs, at least 2).
- AdamW (lr {cfg["lr"]}, weight decay {cfg["weight_decay"]} on weights), {cfg["warmup_steps"]}
  warm-up steps, cosine to {cfg["final_lr_fraction"]} x lr over {cfg["epochs"]} epochs of
  {metrics["steps_per_epoch"]} steps (batch {cfg["batch"]}, one crop per image per epoch);
  gradient-norm clip 10; torch CPU, {cfg["threads"]} thread, seed {cfg["seed"]}.
- This checkpoint: `{metrics["checkpoint"]}` at step {metrics["step"]} (epoch
  {metrics["epoch"]} of {cfg["epochs"]}){running}.
- Reproduce: `{command}`; then `python scripts/train_thermal_real.py --out /work/thermal_run
  --bundle semfuse_cli/models/bundled/real/thermal_detection` exports the best checkpoint.

"""


def _card_results(metrics: dict[str, Any], rows: str, run: Path) -> str:
    title = (
        f"## Val accuracy (HIT-UAV val, {metrics['frames']} frames at 640 x 512, "
        "through semfuse's runtime)"
    )
    return f"""{title}

AP at IoU 0.5 (VOC all-point, candidates above score 0.01, DontCare rule), precision / recall
at the manifest's score threshold {SCORE_THRESHOLD}; mAP50 **{100 * metrics["map50"]:.1f} %**.
Targets of issue 16 for comparison. The checkpoint was chosen by val mAP50 among the
per-epoch validations, so these val figures are slightly optimistic; HIT-UAV's test split,
kept apart, is the unbiased measure.

| class | GT boxes | AP50 % | target % | precision % | recall % |
|---|---|---|---|---|---|
{rows}

Before fine-tuning (COCO weights as above, zero-shot on thermal): AP50 person / car / bicycle
6.2 / 12.2 / 0.0 %.

## Training curve (`curve.json` of the run)

{chr(10).join(_curve_summary(run))}

## CPU latency (this machine)

Graph alone at 640 x 512, onnxruntime {ort.__version__}, CPU provider, 2 intra-op threads,
median of 50 runs: **{metrics["latency_ms_2_threads"]:.1f} ms** (target <= 25 ms); with 1
thread {metrics["latency_ms_1_thread"]:.1f} ms. Measured on a shared 2-core x86_64 VM (Python
{platform.python_version()}) while training and other work ran on it (1-minute load average
{metrics["load_average_1min"]:.1f}), so these are upper bounds: a second thread that has to
wait for a busy core makes 2 threads slower than 1; re-measure on an idle machine.

## Licences

Weights Apache-2.0 (YOLOX); training data CC BY 4.0 (HIT-UAV, attribution above). See
`NOTICE` beside this card.
"""


def bundle(run: Path, which: str, out: Path, threads: int = 2) -> dict[str, Any]:
    """Export ``run/<which>.pt`` into ``out`` with manifest, metrics, card and notice."""
    net, state = load_checkpoint(run, which)
    out.mkdir(parents=True, exist_ok=True)
    diff = export(net, out / "model.onnx")
    (out / "manifest.yaml").write_text(manifest_text(NAME, SCORE_THRESHOLD), encoding="utf-8")
    curve = json.loads((run / "curve.json").read_text(encoding="utf-8"))
    cfg = curve["config"]
    val = load_split(Path(cfg["data"]), "val")
    m = evaluate(out / "model.onnx", val, threads=threads, score_threshold=SCORE_THRESHOLD)
    n_train = len(load_split(Path(cfg["data"]), "train"))
    steps_per_epoch = n_train // int(cfg["batch"])
    step = int(state["step"])
    metrics: dict[str, Any] = {
        **m,
        "checkpoint": f"{which}.pt",
        "step": step,
        "epoch": step // steps_per_epoch,
        "steps_per_epoch": steps_per_epoch,
        "total_steps": steps_per_epoch * int(cfg["epochs"]),
        "onnx_max_abs_diff": diff,
        "onnx_bytes": (out / "model.onnx").stat().st_size,
        "parameters": sum(p.numel() for p in net.parameters()),
        "latency_ms_2_threads": latency_ms(out / "model.onnx", threads),
        "latency_ms_1_thread": latency_ms(out / "model.onnx", 1),
        "load_average_1min": os.getloadavg()[0],
        "eval_resolution": f"{WIDTH} x {HEIGHT}",
        "train_config": {k: _num(v) for k, v in cfg.items()},
    }
    text = json.dumps(_finite(metrics), indent=1, allow_nan=False)
    (out / "metrics.json").write_text(text + "\n", encoding="utf-8")
    (out / "MODEL_CARD.md").write_text(_card(metrics, run), encoding="utf-8")
    (out / "NOTICE").write_text(NOTICE, encoding="utf-8")
    shutil.copyfile(out.parent / "rgb_detection" / "LICENSE", out / "LICENSE")  # Apache-2.0
    return metrics


def _finite(v: Any) -> Any:
    """NaN (a class with no prediction above the threshold) as JSON null."""
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _pct(v: float) -> str:
    return f"{100 * v:.1f}" if math.isfinite(v) else "-"


def _num(v: str) -> Any:
    for cast in (int, float):
        try:
            return cast(v)
        except ValueError:
            pass
    return v
