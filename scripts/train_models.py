"""Train semfuse's four bundled models on the simulator and export them to ONNX.

Usage::

    python scripts/train_models.py                       # all four (make models)
    python scripts/train_models.py --only lidar_segmentation --steps 500
    python scripts/train_models.py --data build/train_data --out semfuse_cli/models/bundled/sim

Flights are simulated once and cached under ``--data`` (``build/train_data``). Each model
is written to ``--out/<name>/`` as ``model.onnx``, ``manifest.yaml``, ``MODEL_CARD.md``
(written from the figures measured here) and ``metrics.json``. Seeded and deterministic
(torch on 2 CPU threads); needs the ``train`` extra (``pip install -e '.[train]'``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from training.cards import write_card
from training.common import Schedule, seed_everything
from training.data import (
    CAR_HELDOUT,
    CAR_TRAIN,
    FLIGHTS,
    UAV_HELDOUT,
    UAV_TRAIN,
    load_flight,
)
from training.detection import SCORE_THRESHOLD, train_detector
from training.lidar import train_lidar_segmentation
from training.segmentation import train_rgb_segmentation

MODELS = ("rgb_segmentation", "rgb_detection", "thermal_detection", "lidar_segmentation")
DEFAULT_STEPS = {
    "rgb_segmentation": 600,
    "rgb_detection": 800,
    "thermal_detection": 600,
    "lidar_segmentation": 500,
}
DEFAULT_BATCH = {
    "rgb_segmentation": 8,
    "rgb_detection": 8,
    "thermal_detection": 8,
    "lidar_segmentation": 6,
}


def _command(name: str, result: dict[str, Any]) -> str:
    """The command line that reproduces one model."""
    return (
        f"python scripts/train_models.py --only {name} --steps {result['steps']} "
        f"--batch {result['batch']} --seed {result['seed']} --threads {result.get('threads', 2)}"
    )


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", action="append", choices=MODELS, help="train only NAME")
    parser.add_argument("--data", type=Path, default=Path("build/train_data"))
    parser.add_argument("--out", type=Path, default=Path("semfuse_cli/models/bundled/sim"))
    parser.add_argument("--steps", type=int, help="optimizer steps (default: per model)")
    parser.add_argument("--batch", type=int, help="batch size (default: per model)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--cards-only",
        action="store_true",
        help="rewrite MODEL_CARD.md from each model's metrics.json, without training",
    )
    parser.add_argument(
        "--threads", type=int, default=2, help="torch CPU threads (1 on a busy shared machine)"
    )
    return parser.parse_args(argv)


def _rewrite_cards(names: list[str], folder: Path, threads: int) -> None:
    """MODEL_CARD.md of each model again, from its metrics.json."""
    for name in names:
        out = folder / name
        saved = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
        saved.setdefault("threads", threads)
        write_card(name, saved, out, _command(name, saved))
        print(f"wrote {out / 'MODEL_CARD.md'}")


def _train(
    name: str, args: argparse.Namespace, data: tuple[Any, Any, Any, Any], out: Path
) -> dict[str, Any]:
    """Train one model into ``out``; its metrics."""
    uav, uav_held, car, car_held = data
    steps = args.steps or DEFAULT_STEPS[name]
    batch = args.batch or DEFAULT_BATCH[name]
    print(f"==> {name}: {steps} steps", flush=True)
    schedule = Schedule(steps, args.seed, batch)
    result: dict[str, Any]
    if name == "rgb_segmentation":
        result = train_rgb_segmentation(uav, uav_held, out, schedule)
    elif name == "lidar_segmentation":
        result = train_lidar_segmentation(car, car_held, uav_held, out, schedule)
    else:
        key = name.split("_", 1)[0]
        result = train_detector(key, uav, uav_held, out, schedule)
        result["score_threshold"] = SCORE_THRESHOLD
    return result


def main(argv: list[str] | None = None) -> int:
    args = _arguments(argv)
    names = args.only or list(MODELS)
    if args.cards_only:
        _rewrite_cards(names, args.out, args.threads)
        return 0
    t0 = time.perf_counter()
    print(f"==> data in {args.data} (simulated on first use)", flush=True)
    uav = (
        [load_flight(args.data, FLIGHTS[n]) for n in UAV_TRAIN]
        if any(n != "lidar_segmentation" for n in names)
        else []
    )
    car = (
        [load_flight(args.data, FLIGHTS[n]) for n in CAR_TRAIN]
        if ("lidar_segmentation" in names)
        else []
    )
    uav_held = load_flight(args.data, FLIGHTS[UAV_HELDOUT])
    car_held = load_flight(args.data, FLIGHTS[CAR_HELDOUT]) if car else {}
    print(f"    data ready in {time.perf_counter() - t0:.0f} s", flush=True)
    for name in names:
        seed_everything(args.seed, args.threads)
        out = args.out / name
        out.mkdir(parents=True, exist_ok=True)
        result = _train(name, args, (uav, uav_held, car, car_held), out)
        result["seed"] = args.seed
        result["threads"] = args.threads
        write_card(name, result, out, _command(name, result))
        (out / "metrics.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
        summary = {k: v for k, v in result.items() if not isinstance(v, dict | list)}
        print(f"    {name}: {json.dumps(summary)}", flush=True)
    print(f"==> done in {(time.perf_counter() - t0) / 60:.1f} min", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
