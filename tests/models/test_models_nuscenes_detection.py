"""The real set's RGB detector on the nuScenes sample's 1600 x 900 cameras at the 424 px
working width (``../shared/real``, skipped where it is absent): in tiles it finds the
pedestrians that a letterboxed frame leaves below the score threshold."""

from __future__ import annotations

import dataclasses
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
