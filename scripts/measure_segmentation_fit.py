"""Letterbox or tiles: how the real set's DeepLab should take a 16:9 camera frame.

DeepLab's input is 513 x 513. A letterbox scales the whole frame into it (a 16:9 frame fills
513 x 289); ``resize: tile`` scales the frame to height 513 and runs overlapping 513 x 513
tiles (two for 16:9). This processes ``../shared/real/nuscenes_sample.mcap`` once per camera
and per mode with the real set, and prints the in-box painting of each
(``scripts/measure_nuscenes_painting.py``): the share of camera-visible LiDAR points in
pedestrian and car boxes painted with the box's class, and the share of visible points
outside every box painted person or car; then the totals over the six cameras.

Example::

    python scripts/measure_segmentation_fit.py --work /tmp/fit
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

import yaml

from semfuse_cli.models import BUNDLED_DIR
from semfuse_cli.pipeline.config import ProcessConfig
from semfuse_cli.pipeline.run import ProcessOptions, process_log

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measure_lidar_reliability import REAL
from measure_nuscenes_painting import painting

CAMERAS = (
    "CAM_FRONT",
    "CAM_FRONT_LEFT",
    "CAM_FRONT_RIGHT",
    "CAM_BACK",
    "CAM_BACK_LEFT",
    "CAM_BACK_RIGHT",
)


def segmenter(mode: str, folder: Path) -> Path:
    """The real set's segmenter with ``input.resize: mode``."""
    shutil.copytree(BUNDLED_DIR / "real" / "rgb_segmentation", folder)
    manifest = folder / "manifest.yaml"
    data = yaml.safe_load(manifest.read_text())
    data["input"]["resize"] = mode
    manifest.write_text(yaml.safe_dump(data, sort_keys=False))
    return manifest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--work", type=Path, default=Path(tempfile.gettempdir()) / "semfuse_fit")
    parser.add_argument("--width", type=int, default=None, help="resolution.rgb_max_width")
    args = parser.parse_args()
    log, boxes = REAL / "nuscenes_sample.mcap", REAL / "nuscenes_sample_boxes.json"
    shutil.rmtree(args.work, ignore_errors=True)
    print(
        f"{'mode':<10}{'camera':<17}{'ped pts':>8}{'ped %':>7}{'car pts':>8}{'car %':>7}"
        f"{'out person %':>13}{'out car %':>10}"
    )
    for mode in ("letterbox", "tile"):
        manifest = segmenter(mode, args.work / mode / "model")
        hits = {"pedestrian": 0.0, "car": 0.0}
        points = {"pedestrian": 0, "car": 0}
        for camera in CAMERAS:
            data: dict[str, object] = {
                "topics": {
                    "rgb": f"/{camera}/image_rect_compressed",
                    "rgb_info": f"/{camera}/camera_info",
                },
                "models": {"rgb_segmentation": str(manifest)},
                "output": {"videos": False},
            }
            if args.width is not None:
                data["resolution"] = {"rgb_max_width": args.width}
            run = args.work / mode / camera
            process_log(log, run, ProcessConfig.from_dict(data), ProcessOptions())
            f = painting(run, log, boxes)
            for box in hits:
                points[box] += int(f[f"{box}_points"])
                hits[box] += float(f[f"{box}_painted_percent"]) * int(f[f"{box}_points"]) / 100
            print(
                f"{mode:<10}{camera:<17}{f['pedestrian_points']:>8}{f['pedestrian_painted_percent']:>7.1f}"
                f"{f['car_points']:>8}{f['car_painted_percent']:>7.1f}"
                f"{f['outside_person_percent']:>13.1f}{f['outside_car_percent']:>10.1f}"
            )
        print(
            f"{mode:<10}{'all six':<17}{points['pedestrian']:>8}"
            f"{100 * hits['pedestrian'] / max(points['pedestrian'], 1):>7.1f}{points['car']:>8}"
            f"{100 * hits['car'] / max(points['car'], 1):>7.1f}"
        )


if __name__ == "__main__":
    main()
