"""Fine-tuning the LiDAR network on pseudo-labeled range images.

The recipe, per step:

1. draw a batch of images (any subsampling phase of a scan, ``RangeSpec.phases``: every
   labeled point of a scan is in one of them), rare classes oversampled: a class is rare
   when it holds less than ``rare_share`` of all pseudo-labeled pixels (persons,
   bicycles), and an image with at least ``min_rare_pixels`` of one is drawn
   ``rare_boost`` times as often;
2. paste rare-class instances of other images into them (:mod:`.paste`, with
   probability ``paste_prob`` per image);
3. augment each image: a random rotation about the sensor's z axis (the columns rolled,
   ``x``/``y`` rotated with them) and a left-right mirror (columns reversed, ``y``
   negated). The cameras see one sector of each scan; rotating the scans makes the network
   learn what it sees there for every azimuth, which is where it must label alone;
4. normalize: ``z`` and ``intensity`` with the image's own run's statistics, the other
   channels with all runs' (:meth:`TrainingSet.normalization_arrays`); empty pixels 0;
5. cross-entropy over the labeled pixels, each class weighted by the inverse square root of
   its pixel share as drawn (oversampling included, the pasted pixels not; normalized to
   a mean weight of 1 per labeled pixel), so a rare class's emphasis is
   ``sqrt(rare_boost / share)`` in all;
6. AdamW, one-cycle learning rate (:func:`one_cycle`); BatchNorm stays in eval mode (the
   warm start folded it into the convolutions, see :mod:`.net`).

Example::

    result = fine_tune(net, data, mean, std, options=TrainOptions(epochs=8))
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from torch import nn

from semfuse_cli._arrays import F32, F64, I64, U8, Bool
from semfuse_cli.adaptation.dataset import TrainingSet
from semfuse_cli.adaptation.errors import AdaptationError
from semfuse_cli.adaptation.net import freeze_batchnorm
from semfuse_cli.adaptation.paste import InstanceBank, paste_instances, rare_classes, turn
from semfuse_cli.adaptation.pseudo_labels import IGNORE
from semfuse_cli.models.manifest import LIDAR_CHANNELS

_X, _Y = LIDAR_CHANNELS.index("x"), LIDAR_CHANNELS.index("y")


@dataclass(frozen=True, slots=True)
class TrainOptions:
    """Fine-tuning settings (module doc)."""

    epochs: int = 8
    batch: int = 8
    lr: float = 2e-3
    weight_decay: float = 1e-4
    seed: int = 0
    threads: int = 1
    rare_share: float = 0.02
    rare_boost: float = 4.0
    min_rare_pixels: int = 10
    rotate: bool = True
    mirror: bool = True
    paste_prob: float = 0.5
    weight_power: float = 0.5
    weight_floor: float = 0.0

    def __post_init__(self) -> None:
        for option in ("epochs", "batch", "threads"):
            value = getattr(self, option)
            if value < 1:
                raise AdaptationError(f"--{option} must be >= 1, got {value}.")
        if not 0.0 <= self.paste_prob <= 1.0:
            raise AdaptationError(f"paste_prob must be in [0, 1], got {self.paste_prob}.")
        if not self.lr > 0:
            raise AdaptationError(f"the learning rate must be > 0, got {self.lr}.")


@dataclass(frozen=True, slots=True)
class EpochStats:
    """One epoch: mean loss, the share of labeled pixels predicted right (training
    batches, before the step), wall seconds and the last learning rate."""

    epoch: int
    loss: float
    pixel_accuracy: float
    seconds: float
    lr: float


@dataclass(frozen=True, slots=True)
class TrainResult:
    """The training curve, the loss's class weights, and the last epoch's ``(C, C)`` counts
    of labeled pixels by pseudo-label (rows) and prediction (columns): the precision against
    the training runs' own pseudo-labels, when there is no validation run."""

    curve: list[EpochStats]
    class_weights: F32
    last_epoch_counts: I64
    seconds: float


#: Called after every step: (epoch, step, steps per epoch, running loss).
StepProgress = Callable[[int, int, int, float], None]


def class_weights(pixels: I64 | F64, power: float = 0.5, floor: float = 0.0) -> F32:
    """``(C,)`` loss weights ``(share_c + floor) ** -power``, scaled to a mean of 1 per
    labeled pixel; 0 for classes without pixels."""
    total = pixels.sum()
    share = pixels / max(total, 1)
    w = np.where(pixels > 0, np.maximum(share + floor, 1e-12) ** -power, 0.0)
    scale = (share * w).sum()
    return (w / scale if scale > 0 else w).astype(np.float32)


def sample_weights(class_pixels: I64, options: TrainOptions) -> F64:
    """``(n,)`` drawing probabilities of the images (rare classes oversampled; the phases
    of a scan are images of their own, each drawn by its own pixels)."""
    rare = rare_classes(class_pixels, options.rare_share)
    has_rare = (class_pixels[:, rare] >= options.min_rare_pixels).any(axis=1)
    w = np.where(has_rare, options.rare_boost, 1.0)
    return np.asarray(w / w.sum(), dtype=np.float64)


def one_cycle(total: int, warmup: float = 0.1, final: float = 0.01) -> Callable[[int], float]:
    """The learning-rate factor of each step: a linear warm-up over the first ``warmup`` of
    the ``total`` steps (at least one), then a cosine down to ``final`` (torch's
    ``OneCycleLR`` fails on runs of a few steps, e.g. one scan)."""
    rise = max(1, round(warmup * total))

    def factor(step: int) -> float:
        if step < rise:
            return (step + 1) / rise
        t = (step - rise) / max(1, total - rise)
        return final + (1.0 - final) * 0.5 * (1.0 + math.cos(math.pi * min(t, 1.0)))

    return factor


def drawn_pixels(class_pixels: I64, draw: F64) -> F64:
    """``(C,)`` expected labeled pixels per class of one image drawn with ``draw``."""
    return np.asarray(draw @ class_pixels, dtype=np.float64)


def augment(
    x: F32,
    y: U8,
    valid: Bool,
    rng: np.random.Generator,
    options: TrainOptions,
) -> tuple[F32, U8, Bool]:
    """Rotated and mirrored copies of a batch of raw images (module doc, step 3)."""
    x, y, valid = x.copy(), y.copy(), valid.copy()
    width = x.shape[-1]
    for i in range(x.shape[0]):
        if options.rotate:
            k = int(rng.integers(width))
            x[i] = turn(x[i], k)
            y[i] = np.roll(y[i], k, axis=-1)
            valid[i] = np.roll(valid[i], k, axis=-1)
        if options.mirror and rng.random() < 0.5:
            x[i] = x[i, :, :, ::-1]
            x[i, _Y] = -x[i, _Y]
            y[i] = y[i, :, ::-1]
            valid[i] = valid[i, :, ::-1]
    return x, y, valid


def normalize(
    x: F32,
    valid: Bool,
    mean: F32,
    std: F32,
) -> F32:
    """``(x - mean) / std`` per image and channel, 0 in empty pixels."""
    out = (x - mean[:, :, None, None]) / std[:, :, None, None]
    out *= valid[:, None]
    return np.ascontiguousarray(out, dtype=np.float32)


def _sampling(data: TrainingSet, options: TrainOptions) -> tuple[F64, torch.Tensor, InstanceBank]:
    """The images' drawing probabilities, the loss's class weights and the paste bank."""
    draw = sample_weights(data.class_pixels, options)
    rare = rare_classes(data.class_pixels, options.rare_share)
    bank = InstanceBank.of(data.class_pixels, rare, options.min_rare_pixels)
    # Weights from the pixel shares as drawn (oversampling included), so the two do not
    # compound: a class's total emphasis is sqrt(boost / share), not boost / sqrt(share).
    # The pasted pixels are not counted: counting them lowered person IoU (docs).
    drawn = drawn_pixels(data.class_pixels, draw)
    weights = torch.from_numpy(class_weights(drawn, options.weight_power, options.weight_floor))
    return draw, weights, bank


def _batch(
    data: TrainingSet,
    idx: I64,
    bank: InstanceBank,
    *,
    rng: np.random.Generator,
    options: TrainOptions,
    norm: tuple[F32, F32],
) -> tuple[torch.Tensor, torch.Tensor]:
    """The images ``idx`` pasted into, augmented and normalized, and their targets."""
    xb, yb, vb = data.x[idx], data.y[idx], data.valid[idx]
    paste_instances(xb, yb, vb, data, bank, rng=rng, prob=options.paste_prob)
    xb, yb, vb = augment(xb, yb, vb, rng, options)
    mean, std = norm
    inputs = torch.from_numpy(normalize(xb, vb, mean[idx], std[idx]))
    return inputs, torch.from_numpy(yb.astype(np.int64))


def _tally(target: torch.Tensor, logits: torch.Tensor, counts: I64 | None) -> tuple[int, int]:
    """Labeled pixels predicted right and labeled pixels of a batch; ``counts`` (``(C, C)``,
    pseudo-label by prediction) gets them added when given."""
    with torch.no_grad():
        mask = target != IGNORE
        truth, pred = target[mask], logits.argmax(1)[mask]
        if counts is not None:
            c = counts.shape[0]
            counts += np.bincount((truth * c + pred).numpy(), minlength=c * c).reshape(c, c)
        return int((pred == truth).sum()), int(mask.sum())


def fine_tune(
    net: nn.Module,
    data: TrainingSet,
    mean: F32,
    std: F32,
    *,
    options: TrainOptions,
    progress: StepProgress | None = None,
) -> TrainResult:
    """Fine-tune ``net`` on ``data`` (module doc); ``mean``/``std`` ``(n, 5)`` per image."""
    n = data.size
    # An epoch draws as many images as there are scans (a scan's phases are alternatives).
    steps = max(1, math.ceil(data.num_scans / options.batch))
    rng = np.random.default_rng(options.seed)
    torch.manual_seed(options.seed)
    threads = torch.get_num_threads()
    torch.set_num_threads(options.threads)
    draw, weights, bank = _sampling(data, options)
    opt = torch.optim.AdamW(net.parameters(), lr=options.lr, weight_decay=options.weight_decay)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, one_cycle(steps * options.epochs))
    curve: list[EpochStats] = []
    c = data.num_classes
    counts = np.zeros((c, c), np.int64)
    start = time.perf_counter()
    try:
        net.train()
        freeze_batchnorm(net)
        for epoch in range(1, options.epochs + 1):
            t0 = time.perf_counter()
            losses, right, labeled = [], 0, 0
            for step in range(1, steps + 1):
                idx = np.sort(rng.choice(n, size=min(options.batch, n), p=draw))
                inputs, target = _batch(data, idx, bank, rng=rng, options=options, norm=(mean, std))
                logits = net(inputs)
                loss = F.cross_entropy(logits, target, weight=weights, ignore_index=IGNORE)
                opt.zero_grad(set_to_none=True)
                loss.backward()  # type: ignore[no-untyped-call]
                opt.step()
                sched.step()
                hits, seen = _tally(target, logits, counts if epoch == options.epochs else None)
                right, labeled = right + hits, labeled + seen
                losses.append(float(loss.item()))
                if progress is not None:
                    progress(epoch, step, steps, float(np.mean(losses[-20:])))
            curve.append(
                EpochStats(
                    epoch=epoch,
                    loss=float(np.mean(losses)),
                    pixel_accuracy=right / max(labeled, 1),
                    seconds=time.perf_counter() - t0,
                    lr=float(sched.get_last_lr()[0]),
                )
            )
    finally:
        net.eval()
        torch.set_num_threads(threads)
    return TrainResult(curve, weights.numpy(), counts, time.perf_counter() - start)
