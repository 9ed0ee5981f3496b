"""Train semfuse's real thermal detector: YOLOX-nano, warm-started from COCO
``yolox_nano.onnx``, fine-tuned on HIT-UAV at native scale; resumable.

Usage::

    python scripts/train_thermal_real.py --out /work/thermal_run --minutes 170
    python scripts/train_thermal_real.py --out /work/thermal_run --resume --minutes 170
    python scripts/train_thermal_real.py --time-steps 5          # s/step, then exit
    python scripts/train_thermal_real.py --out /work/thermal_run \
        --bundle semfuse_cli/models/bundled/real/thermal_detection  # export best.pt + card

Outputs (checkpoints, ``curve.json``, ONNX exports) go to ``--out``; 1 torch thread by
default. Needs the ``train`` extra (torch, onnx).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from training.thermal_real import TrainConfig, make_batch, train


def _args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    d = TrainConfig(out=Path("/work/thermal_run"))
    p.add_argument("--out", type=Path, default=d.out)
    p.add_argument(
        "--crop",
        type=int,
        nargs=2,
        default=(d.crop_width, d.crop_height),
        metavar=("W", "H"),
        help="native-scale training crop (default 384 320)",
    )
    p.add_argument("--batch", type=int, default=d.batch)
    p.add_argument("--lr", type=float, default=d.lr)
    p.add_argument("--epochs", type=int, default=d.epochs, help="length of the LR schedule")
    p.add_argument("--minutes", type=float, default=d.minutes, help="time budget of this run")
    p.add_argument("--save-minutes", type=float, default=d.save_minutes)
    p.add_argument("--val-every", type=int, default=d.val_every, help="epochs")
    p.add_argument("--val-limit", type=int, default=d.val_limit, help="0: all 290 val images")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--threads", type=int, default=d.threads)
    p.add_argument("--data", type=Path, default=d.data)
    p.add_argument("--init-onnx", type=Path, default=d.init_onnx)
    p.add_argument("--resume", action="store_true", help="continue from --out/last.pt")
    p.add_argument("--time-steps", type=int, default=0, help="time N steps and exit")
    p.add_argument("--bundle", type=Path, help="export a checkpoint of --out into this folder")
    p.add_argument(
        "--checkpoint",
        default="best",
        choices=("best", "last"),
        help="which checkpoint --bundle exports",
    )
    return p.parse_args()


def _time_steps(cfg: TrainConfig, n: int) -> None:
    import torch
    from training.hituav import load_split
    from training.yolox import grid_and_strides, warm_started
    from training.yolox_loss import yolox_loss

    torch.set_num_threads(cfg.threads)
    net = warm_started(cfg.init_onnx)
    opt = torch.optim.AdamW(net.parameters(), lr=1e-4)
    samples = load_split(cfg.data, "train")
    grid, strides = grid_and_strides(cfg.crop_height, cfg.crop_width)
    times = []
    for i in range(n + 1):
        t0 = time.perf_counter()
        x, targets = make_batch(cfg, samples, 0, i * cfg.batch)
        t1 = time.perf_counter()
        loss, parts = yolox_loss(net(x), grid, strides, targets)
        opt.zero_grad()
        loss.backward()  # type: ignore[no-untyped-call]
        opt.step()
        times.append(time.perf_counter() - t0)
        print(f"step {i}: {times[-1]:.2f} s (data {t1 - t0:.2f} s) loss {float(loss):.3f} {parts}")
    per = sorted(times[1:])[len(times[1:]) // 2]
    steps_per_epoch = len(samples) // cfg.batch
    print(
        f"median {per:.2f} s/step at batch {cfg.batch}, crop {cfg.crop_width}x{cfg.crop_height},"
        f" {cfg.threads} thread(s): {steps_per_epoch} steps/epoch, "
        f"{3600 / (per * steps_per_epoch):.2f} epochs/hour"
    )


def main() -> None:
    a = _args()
    given = {
        f.name: getattr(a, f.name) for f in dataclasses.fields(TrainConfig) if f.name in vars(a)
    }
    cfg = TrainConfig(crop_width=a.crop[0], crop_height=a.crop[1], **given)
    if a.bundle:
        import torch
        from training.thermal_bundle import bundle

        torch.set_num_threads(a.threads)
        m = bundle(a.out, a.checkpoint, a.bundle)
        print(
            f"{a.bundle}: step {m['step']}, AP50 {m['ap50']}, mAP50 {m['map50']:.4f}, "
            f"{m['latency_ms_2_threads']:.1f} ms (2 threads), {m['onnx_bytes']} bytes"
        )
        return
    if a.time_steps:
        _time_steps(cfg, a.time_steps)
        return
    train(cfg, resume=a.resume)


if __name__ == "__main__":
    main()
