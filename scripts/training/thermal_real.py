"""Train the real thermal detector (YOLOX-nano on HIT-UAV), resumable, with a curve.

Everything lives in ``out`` (outside git): ``last.pt`` (every ``save_minutes`` and at the
end of each run), ``best.pt`` / ``best.onnx`` (best val mAP50), ``last.onnx``, ``curve.json``
(per epoch: mean loss parts; per validation: AP50 per class). The schedule (warm-up, then
cosine to ``final_lr_fraction``) is fixed by ``epochs``; ``minutes`` only bounds one run, so
a killed or time-boxed run resumes with ``--resume`` exactly where ``last.pt`` left it. The
epoch order and every crop are seeded by ``(seed, epoch, position)``, so a resumed run sees
the crops an uninterrupted one would.

Example::

    cfg = TrainConfig(out=Path("/work/thermal_run"), minutes=170)
    train(cfg, resume=True)
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from training.common import export_onnx
from training.hituav import HEIGHT, HITUAV, WIDTH, evaluate, load_split, random_crop, read_image
from training.yolox import RawExport, YoloxNano, grid_and_strides, warm_started
from training.yolox_loss import Targets, yolox_loss

COCO_ONNX = HITUAV.parents[1] / "models" / "yolox_nano.onnx"


@dataclass(frozen=True, slots=True)
class TrainConfig:
    """Training options (see ``scripts/train_thermal_real.py --help``)."""

    out: Path
    crop_width: int = 384
    crop_height: int = 320
    batch: int = 16
    lr: float = 5e-4
    weight_decay: float = 0.05
    epochs: int = 150
    warmup_steps: int = 300
    final_lr_fraction: float = 0.05
    l1_last_epochs: int = 5
    minutes: float = 0.0  # 0: no time limit for this run
    save_minutes: float = 5.0
    val_every: int = 1  # epochs
    val_limit: int = 0  # 0: all val images
    seed: int = 0
    threads: int = 1
    data: Path = HITUAV
    init_onnx: Path = COCO_ONNX


def _atomic_save(obj: Any, path: Path) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _atomic_json(obj: Any, path: Path) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1, default=str), encoding="utf-8")
    os.replace(tmp, path)


SCHEDULE_KEYS = ("crop_width", "crop_height", "batch", "lr", "epochs", "warmup_steps", "seed")


def _check_same_schedule(saved: dict[str, str], cfg: TrainConfig) -> None:
    """A resumed run must keep the options that define the schedule and the crops."""
    now = {k: str(v) for k, v in asdict(cfg).items()}
    diff = [f"{k} {saved[k]} (now {now[k]})" for k in SCHEDULE_KEYS if saved.get(k) != now[k]]
    if diff:
        raise SystemExit(
            f"--resume: the checkpoint was trained with {', '.join(diff)}; pass the same "
            "options (see curve.json's config) or start a new --out."
        )


def lr_at(cfg: TrainConfig, step: int, total: int) -> float:
    """Linear warm-up, then cosine from ``lr`` to ``final_lr_fraction * lr``."""
    if step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    t = min((step - cfg.warmup_steps) / max(total - cfg.warmup_steps, 1), 1.0)
    lo = cfg.final_lr_fraction
    return cfg.lr * (lo + (1 - lo) * 0.5 * (1 + math.cos(math.pi * t)))


def _optimizer(net: YoloxNano, cfg: TrainConfig) -> torch.optim.AdamW:
    decay = [p for n, p in net.named_parameters() if n.endswith("weight")]
    rest = [p for n, p in net.named_parameters() if not n.endswith("weight")]
    return torch.optim.AdamW(
        [
            {"params": decay, "weight_decay": cfg.weight_decay},
            {"params": rest, "weight_decay": 0.0},
        ],
        lr=cfg.lr,
    )


def make_batch(
    cfg: TrainConfig, samples: list[Any], epoch: int, pos: int
) -> tuple[torch.Tensor, list[Targets]]:
    """The batch at ``pos`` of ``epoch``'s seeded order: crops and their targets."""
    order = np.random.default_rng([cfg.seed, epoch]).permutation(len(samples))
    images, targets = [], []
    for j in range(pos, pos + cfg.batch):
        i = int(order[j % len(order)])
        rng = np.random.default_rng([cfg.seed, epoch, j])
        c = random_crop(read_image(samples[i]), samples[i], cfg.crop_width, cfg.crop_height, rng)
        images.append(c.image)
        targets.append(
            Targets(
                torch.from_numpy(c.boxes), torch.from_numpy(c.classes), torch.from_numpy(c.ignore)
            )
        )
    return torch.from_numpy(np.stack(images)[:, None]), targets


def export(net: YoloxNano, path: Path) -> float:
    """ONNX at 640 x 512 in the raw YOLOX layout; returns the onnxruntime-vs-torch diff."""
    net.eval()
    diff = export_onnx(RawExport(net), torch.zeros(1, 1, HEIGHT, WIDTH), path, "image", "output")
    net.train()
    return diff


def _start(cfg: TrainConfig, last: Path, resume: bool) -> tuple[YoloxNano, Any, dict[str, Any]]:
    """The net, its optimizer and the run state: resumed from ``last``, or warm-started."""
    net = YoloxNano(3, 1)
    opt = _optimizer(net, cfg)
    state: dict[str, Any] = {
        "step": 0,
        "best_map50": -1.0,
        "curve": [],
        "vals": [],
        "runs": [],
        "sums": {},
    }
    if resume and last.exists():
        ckpt = torch.load(last, weights_only=False)
        net.load_state_dict(ckpt["model"])
        opt.load_state_dict(ckpt["optimizer"])
        state = ckpt["state"]
        _check_same_schedule(state["config"], cfg)
        print(f"resumed from {last} at step {state['step']}", flush=True)
    else:
        net = warm_started(cfg.init_onnx)
        opt = _optimizer(net, cfg)
        print(f"warm-started from {cfg.init_onnx}", flush=True)
    state["config"] = {k: str(v) for k, v in asdict(cfg).items()}
    state["runs"].append({"start_step": state["step"], "started": time.time()})
    return net, opt, state


def _save(cfg: TrainConfig, net: YoloxNano, opt: Any, state: dict[str, Any]) -> None:
    """``last.pt`` (net, optimizer, state) and ``curve.json``."""
    _atomic_save(
        {"model": net.state_dict(), "optimizer": opt.state_dict(), "state": state},
        cfg.out / "last.pt",
    )
    _atomic_json(
        {"curve": state["curve"], "vals": state["vals"], "config": state["config"]},
        cfg.out / "curve.json",
    )


def _validate(
    cfg: TrainConfig, net: YoloxNano, state: dict[str, Any], val_set: Any, epoch: int
) -> None:
    """Score the net on the val split; keep it as ``best.*`` when its mAP50 is the best."""
    t0 = time.perf_counter()
    diff = export(net, cfg.out / "last.onnx")
    m = evaluate(cfg.out / "last.onnx", val_set, threads=cfg.threads)
    m.update(
        epoch=epoch,
        step=state["step"],
        onnx_max_abs_diff=diff,
        seconds=time.perf_counter() - t0,
    )
    state["vals"].append(m)
    print(
        f"  val epoch {epoch}: AP50 {m['ap50']} mAP50 {m['map50']:.4f} "
        f"({m['seconds']:.0f} s, {m['frames']} frames)",
        flush=True,
    )
    if m["map50"] > state["best_map50"]:
        state["best_map50"] = m["map50"]
        _atomic_save(
            {"model": net.state_dict(), "state": {"step": state["step"], "val": m}},
            cfg.out / "best.pt",
        )
        os.replace(cfg.out / "last.onnx", cfg.out / "best.onnx")
        _atomic_json(m, cfg.out / "best_val.json")


def _optimize(
    net: YoloxNano, opt: Any, batch: tuple[Any, Any], anchors: tuple[Any, Any], *, l1: bool
) -> tuple[Any, dict[str, float]]:
    """One optimizer step on ``batch``: the loss and its parts."""
    x, targets = batch
    loss, parts = yolox_loss(net(x), anchors[0], anchors[1], targets, l1=l1)
    opt.zero_grad(set_to_none=True)
    loss.backward()  # type: ignore[no-untyped-call]
    torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
    opt.step()
    return loss, parts


def _log_step(
    step: int, total: int, epoch: int, loss: Any, parts: dict[str, float], *, lr: float
) -> None:
    print(
        f"step {step + 1}/{total} epoch {epoch} loss {float(loss):.3f} "
        f"box {parts['box']:.3f} obj {parts['obj']:.3f} cls {parts['cls']:.3f} "
        f"fg/img {parts['fg_per_image']:.1f} lr {lr:.2e} "
        f"{parts['seconds']:.2f} s/step",
        flush=True,
    )


def train(cfg: TrainConfig, *, resume: bool) -> dict[str, Any]:
    """Train (or resume) until ``epochs`` are done or ``minutes`` run out; returns the state."""
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    cfg.out.mkdir(parents=True, exist_ok=True)
    train_set = load_split(cfg.data, "train")
    val_set = load_split(cfg.data, "val")
    if cfg.val_limit:
        val_set = val_set[:: max(len(val_set) // cfg.val_limit, 1)][: cfg.val_limit]
    steps_per_epoch = len(train_set) // cfg.batch
    total = steps_per_epoch * cfg.epochs
    net, opt, state = _start(cfg, cfg.out / "last.pt", resume)
    anchors = grid_and_strides(cfg.crop_height, cfg.crop_width)
    t_start = time.perf_counter()
    t_saved = t_start
    net.train()
    sums: dict[str, float] = state["sums"]  # this epoch's running sums, kept in last.pt
    while state["step"] < total:
        step = state["step"]
        epoch, pos = divmod(step, steps_per_epoch)
        for g in opt.param_groups:
            g["lr"] = lr_at(cfg, step, total)
        l1 = epoch >= cfg.epochs - cfg.l1_last_epochs
        t0 = time.perf_counter()
        batch = make_batch(cfg, train_set, epoch, pos * cfg.batch)
        loss, parts = _optimize(net, opt, batch, anchors, l1=l1)
        dt = time.perf_counter() - t0
        parts.update(loss=loss.item(), seconds=dt)
        for k, v in parts.items():
            sums[k] = sums.get(k, 0.0) + v
        sums["n"] = sums.get("n", 0.0) + 1
        state["step"] = step + 1
        if step % 20 == 0:
            _log_step(step, total, epoch, loss, parts, lr=opt.param_groups[0]["lr"])
        if pos == steps_per_epoch - 1:
            n = sums.pop("n")
            state["curve"].append(
                {"epoch": epoch, "steps": int(n), **{k: v / n for k, v in sums.items()}}
            )
            sums.clear()
            if (epoch + 1) % cfg.val_every == 0 or state["step"] >= total:
                _validate(cfg, net, state, val_set, epoch)
            _save(cfg, net, opt, state)
            t_saved = time.perf_counter()
        elif time.perf_counter() - t_saved > 60 * cfg.save_minutes:
            _save(cfg, net, opt, state)
            t_saved = time.perf_counter()
        if cfg.minutes and time.perf_counter() - t_start > 60 * cfg.minutes:
            print(f"time budget of {cfg.minutes} min reached at step {state['step']}", flush=True)
            break
    state["runs"][-1]["end_step"] = state["step"]
    _save(cfg, net, opt, state)
    return state
