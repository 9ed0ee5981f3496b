"""Letterbox or tiles: how a real-set image model should take a 16:9 camera frame.

The DeepLab's input is 513 x 513 and YOLOX-nano's 416 x 416. A letterbox scales the whole
frame into it (a 16:9 frame fills 513 x 289, or 416 x 234); ``resize: tile`` scales the frame
to the input height and runs overlapping input-sized tiles (two for 16:9). This processes
``../shared/real/nuscenes_sample.mcap`` (all six cameras) once per mode, with the real set
(its segmenter ``--segmenter``: ``default``, the ESPNetv2, or an alternative's name such as
``deeplab``; with ``--role rgb_segmentation`` that segmenter is the model whose
``input.resize`` changes) and the ``--role`` model's ``input.resize`` set to that mode, and
prints the in-box painting
of each camera and of all of them (``scripts/measure_nuscenes_painting.py``): the share of
camera-visible LiDAR points in pedestrian and car boxes painted with the box's class, and
the share of visible points outside every box painted person or car; then the per-frame
latency of that model in the run (``run.json``, mean over the six cameras).

Example::

    python scripts/measure_input_fit.py --role rgb_detection --segmenter deeplab --work /tmp/fit
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import yaml

from semfuse_cli.models import BUNDLED_DIR
from semfuse_cli.models.catalog import bundled_alternatives
from semfuse_cli.pipeline.config import ProcessConfig
from semfuse_cli.pipeline.run import ProcessOptions, process_log

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measure_lidar_reliability import REAL
from measure_nuscenes_painting import painting

ROLES = ("rgb_segmentation", "rgb_detection")


def model_folder(role: str, name: str = "default") -> Path:
    """The real set's ``role`` model (``name``: ``default`` or an alternative's name)."""
    if name == "default":
        return BUNDLED_DIR / "real" / role
    return bundled_alternatives(role, "real")[name].parent


def model_copy(source: Path, mode: str, folder: Path) -> Path:
    """A copy of the model folder ``source`` with ``input.resize: mode``."""
    shutil.copytree(source, folder)
    manifest = folder / "manifest.yaml"
    data = yaml.safe_load(manifest.read_text())
    data["input"]["resize"] = mode
    manifest.write_text(yaml.safe_dump(data, sort_keys=False))
    return manifest


def mean_latency_ms(run: Path, role: str) -> float:
    """The role's mean per-frame latency over the run's cameras."""
    cameras = json.loads((run / "run.json").read_text())["cameras"].values()
    means = [c["timing_ms"][role]["mean_ms"] for c in cameras if role in c["timing_ms"]]
    return sum(means) / max(len(means), 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--role", choices=ROLES, default="rgb_segmentation")
    parser.add_argument("--work", type=Path, default=Path(tempfile.gettempdir()) / "semfuse_fit")
    parser.add_argument("--width", type=int, default=None, help="resolution.rgb_max_width")
    segmenters = ["default", *bundled_alternatives("rgb_segmentation", "real")]
    parser.add_argument(
        "--segmenter", choices=segmenters, default="default", help="the real set's segmenter"
    )
    args = parser.parse_args()
    segmenter = model_folder("rgb_segmentation", args.segmenter)
    log, boxes = REAL / "nuscenes_sample.mcap", REAL / "nuscenes_sample_boxes.json"
    shutil.rmtree(args.work, ignore_errors=True)
    print(
        f"{'mode':<10}{'camera':<17}{'ped pts':>8}{'ped %':>7}{'car pts':>8}{'car %':>7}"
        f"{'out person %':>13}{'out car %':>10}"
    )
    for mode in ("letterbox", "tile"):
        source = segmenter if args.role == "rgb_segmentation" else model_folder(args.role)
        manifest = model_copy(source, mode, args.work / mode / "model")
        models = {"rgb_segmentation": str(segmenter / "manifest.yaml"), args.role: str(manifest)}
        data: dict[str, object] = {"models": models, "output": {"videos": False}}
        if args.width is not None:
            data["resolution"] = {"rgb_max_width": args.width}
        run = args.work / mode / "run"
        process_log(log, run, ProcessConfig.from_dict(data), ProcessOptions())
        for camera, f in painting(run, log, boxes).items():
            print(
                f"{mode:<10}{camera:<17}{f['pedestrian_points']:>8}"
                f"{f['pedestrian_painted_percent']:>7.1f}{f['car_points']:>8}"
                f"{f['car_painted_percent']:>7.1f}{f['outside_person_percent']:>13.1f}"
                f"{f['outside_car_percent']:>10.1f}"
            )
        print(f"{mode:<10}{args.role} {mean_latency_ms(run, args.role):.0f} ms per frame")


if __name__ == "__main__":
    main()
