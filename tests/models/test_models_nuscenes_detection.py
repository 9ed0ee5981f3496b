"""The real set's RGB detector on the nuScenes sample's 1600 x 900 cameras at the 424 px
working width (``../shared/real``, skipped where it is absent): in tiles it finds the
pedestrians that a letterboxed frame leaves below the score threshold, and a run of the
sample paints them (``scripts/measure_nuscenes_painting.py``'s figures)."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import BUNDLED_DIR, DetectionModel, load_detection_model
from semfuse_cli.pipeline.resolution import FrameScaler
from semfuse_cli.taxonomy import load_taxonomy

LOG = Path(__file__).resolve().parents[2].parent / "shared" / "real" / "nuscenes_sample.mcap"
MANIFEST = BUNDLED_DIR / "real" / "rgb_detection" / "manifest.yaml"
PERSON = load_taxonomy().id_of("person")
SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"  # measure_nuscenes_painting.py


def _frame(camera: str) -> ImageFrame:
    from semfuse_cli.logs import decode_message, open_log

    with open_log(LOG) as reader:
        for msg in reader.messages():
            if msg.topic == f"/{camera}/image_rect_compressed":
                frame = decode_message(msg)
                assert isinstance(frame, ImageFrame)
                return FrameScaler(424).image(frame)
    raise AssertionError(f"{LOG} has no {camera} image")


def _persons(model: DetectionModel, frame: ImageFrame) -> np.ndarray:
    dets = model.predict(frame)
    return np.sort(dets.scores[dets.class_ids == PERSON])[::-1]


@pytest.mark.skipif(not LOG.exists(), reason=f"real recording {LOG} is absent")
@pytest.mark.parametrize(
    ("camera", "pedestrians"), [("CAM_BACK", 2), ("CAM_BACK_RIGHT", 2), ("CAM_FRONT_LEFT", 1)]
)
def test_tiles_find_the_pedestrians_a_letterbox_misses(camera: str, pedestrians: int) -> None:
    frame = _frame(camera)
    assert frame.pixels.shape == (238, 424, 3)
    tiled = load_detection_model(MANIFEST)
    assert tiled.spec.resize == "tile"
    boxed_spec = dataclasses.replace(tiled.spec, resize="letterbox")
    boxed = DetectionModel(
        dataclasses.replace(tiled.manifest, input=boxed_spec),
        tiled.session,
        tiled.class_mapping,
        tiled.decoder,
        tiled.taxonomy,
    )
    found = _persons(tiled, frame)  # 0.67 0.60 | 0.79 0.76 | 0.42 when written
    assert found.size == pedestrians and found.min() >= 0.38, found
    assert _persons(boxed, frame).size == 0  # every one of them under the 0.3 threshold


@pytest.mark.slow
@pytest.mark.skipif(not LOG.exists(), reason=f"real recording {LOG} is absent")
@pytest.mark.parametrize(
    ("segmenter", "least", "outside_car"),
    [("bundled", (45.0, 88.0), 3.0), ("deeplab", (54.0, 78.0), 1.0)],
)
def test_a_run_of_the_sample_paints_its_pedestrians_and_cars(
    tmp_path: Path, segmenter: str, least: tuple[float, float], outside_car: float
) -> None:
    from semfuse_cli.pipeline.config import ProcessConfig
    from semfuse_cli.pipeline.run import ProcessOptions, process_log

    models = {"rgb_segmentation": segmenter}
    config = ProcessConfig.from_dict({"output": {"videos": False}, "models": models})
    process_log(LOG, tmp_path / "run", config, ProcessOptions())
    sys.path.insert(0, str(SCRIPTS))  # the scripts import each other so
    from measure_nuscenes_painting import painting

    figures = painting(tmp_path / "run", LOG, LOG.with_name("nuscenes_sample_boxes.json"))
    # when written: ESPNetv2 46.8 / 91.1 / 0.2 / 2.1 %, the DeepLab 56.0 / 81.0 / 0.4 / 0.6 %
    # (and 42.2 % pedestrians with a letterboxed detector)
    every = figures["all"]
    assert (every["pedestrian_points"], every["car_points"]) == (109, 79)
    assert every["pedestrian_painted_percent"] >= least[0], every
    assert every["car_painted_percent"] >= least[1], every
    assert every["outside_person_percent"] < 1.0, every
    assert every["outside_car_percent"] < outside_car, every
    assert figures["CAM_BACK"]["pedestrian_painted_percent"] >= 70.0, figures["CAM_BACK"]
    if segmenter == "deeplab":
        for camera in ("CAM_FRONT_LEFT", "CAM_BACK_RIGHT"):  # 0 and 42.9 % letterboxed
            assert figures[camera]["pedestrian_painted_percent"] >= 70.0, figures[camera]
