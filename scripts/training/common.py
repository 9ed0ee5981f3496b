"""Shared training plumbing: seeding, the optimizer loop, ONNX export with a parity check
(latency: :mod:`training.timing`).

Example::

    seed_everything(0)
    export_onnx(net, torch.zeros(1, 3, 192, 320), Path("model.onnx"), "image", "logits")
"""

from __future__ import annotations

import random
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from semfuse_cli._arrays import I64
from semfuse_cli.adaptation.export import export_checked

MAX_MODEL_BYTES = 5_000_000


def seed_everything(seed: int, threads: int = 2) -> None:
    """Seed Python, numpy and torch; ``threads`` CPU threads; deterministic algorithms."""
    random.seed(seed)
    np.random.seed(seed)  # noqa: NPY002 - legacy global state, for any code that uses it
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)


def batches(n: int, batch: int, steps: int, rng: np.random.Generator) -> Iterator[I64]:
    """``steps`` random index batches over ``n`` samples (epoch-wise permutations)."""
    order = np.zeros(0, np.int64)
    for _ in range(steps):
        if len(order) < batch:
            order = np.concatenate([order, rng.permutation(n)])
        yield order[:batch]
        order = order[batch:]


@dataclass(frozen=True, slots=True)
class Schedule:
    """How a net trains: ``steps`` batches of ``batch`` samples, drawn with ``seed``."""

    steps: int
    seed: int
    batch: int = 8

    def draws(self, n: int) -> tuple[np.random.Generator, Iterator[I64]]:
        """The run's seeded generator and the index batches over ``n`` samples drawn from
        it (lazily: a step's augmentation draws from the same generator in between)."""
        rng = np.random.default_rng(self.seed)
        return rng, batches(n, self.batch, self.steps, rng)

    def record(self) -> dict[str, int]:
        """The schedule as the training result records it."""
        return {"steps": self.steps, "batch": self.batch}


def fit(
    net: nn.Module,
    steps: int,
    lr: float,
    step_loss: Callable[[int], torch.Tensor],
    name: str,
) -> float:
    """AdamW with one-cycle LR for ``steps``; returns the wall time in seconds."""
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.15)
    net.train()
    t0 = time.perf_counter()
    running = 0.0
    for step in range(steps):
        loss = step_loss(step)
        opt.zero_grad(set_to_none=True)
        loss.backward()  # type: ignore[no-untyped-call]
        opt.step()
        sched.step()
        value = loss.item()
        running = 0.95 * running + 0.05 * value if step else value
        if step % 100 == 0 or step == steps - 1:
            print(
                f"  [{name}] step {step + 1}/{steps} loss {running:.4f} "
                f"({time.perf_counter() - t0:.0f} s)",
                flush=True,
            )
    net.eval()
    return time.perf_counter() - t0


def export_onnx(
    net: nn.Module, example: torch.Tensor, path: Path, input_name: str, output_name: str
) -> float:
    """Export with a fixed opset, check onnxruntime against torch (semfuse's
    :func:`~semfuse_cli.adaptation.export.export_checked`) and the size limit; return the max
    abs diff."""
    path.parent.mkdir(parents=True, exist_ok=True)
    diff = export_checked(
        net, example, path, input_name=input_name, output_name=output_name, error=RuntimeError
    )
    size = path.stat().st_size
    if size > MAX_MODEL_BYTES:
        raise RuntimeError(f"{path} is {size} bytes, over the {MAX_MODEL_BYTES} byte limit")
    return diff
