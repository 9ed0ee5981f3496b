"""``resize: tile``: a wide frame through a square segmentation or detection input in
overlapping tiles."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from models_testdata import constant_graph, conv1x1_graph, write_manifest

from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import (
    load_detection_model,
    load_segmentation_model,
)
from semfuse_cli.models.tiling import tile_offsets
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()


def test_tiles_cover_the_width_from_edge_to_edge() -> None:
    assert tile_offsets(513, 513) == [0]
    assert tile_offsets(912, 513) == [0, 399]  # a 16:9 frame at height 513: two tiles
    assert tile_offsets(2000, 513) == [0, 496, 991, 1487]
    assert tile_offsets(100, 513) == [0]


def _segmenter(folder: Path, resize: str) -> Path:
    conv1x1_graph(
        folder / "model.onnx", 10 * np.eye(3, dtype=np.float32), np.zeros(3, np.float32), 8, 8
    )
    return write_manifest(
        folder / "manifest.yaml",
        f"""\
        role: image_segmentation
        input: {{width: 8, height: 8, resize: {resize}}}
        label_map: {{0: road, 1: building, 2: person}}
        """,
    )


def test_tiled_scores_follow_the_frame_where_a_letterbox_blurs_it(tmp_path: Path) -> None:
    pixels = np.zeros((16, 64, 3), np.uint8)  # a 4:1 frame: 8 tiles at height 8
    pixels[:, :30, 0] = 255  # red: road
    pixels[:, 30:, 2] = 255  # blue: person
    frame = ImageFrame(0, "camera", pixels, "rgb8", "rgb8")
    tiled = load_segmentation_model(_segmenter(tmp_path / "t", "tile")).predict(frame)
    assert tiled.shape == (16, 64, TAX.num_classes)
    labels = tiled.argmax(-1)
    road, person = TAX.id_of("road"), TAX.id_of("person")
    assert np.all(labels[:, :29] == road) and np.all(labels[:, 31:] == person)
    np.testing.assert_allclose(tiled.sum(-1), 1.0, rtol=1e-5)
    # the letterbox sees the frame at 8 x 2 pixels: the edge spreads over 4 image pixels
    boxed = load_segmentation_model(_segmenter(tmp_path / "l", "letterbox")).predict(frame)
    assert np.abs(boxed[..., person] - tiled[..., person]).max() > 0.2


def test_tiles_run_on_threads_give_what_they_give_one_after_the_other(tmp_path: Path) -> None:
    pixels = np.random.default_rng(1).integers(0, 256, (16, 64, 3), dtype=np.uint8)
    frame = ImageFrame(0, "camera", pixels, "rgb8", "rgb8")
    model = load_segmentation_model(_segmenter(tmp_path / "t", "tile"))
    alone = model.predict(frame)
    threads: set[str] = set()

    def on_tile_threads(run: Any, tiles: Any) -> Any:
        def noted(tile: Any) -> Any:
            threads.add(threading.current_thread().name)
            return run(tile)

        return pool.map(noted, tiles)

    with ThreadPoolExecutor(2, thread_name_prefix="tiles") as pool:
        model.tile_map = on_tile_threads
        threaded = model.predict(frame)
    assert threads and all(name.startswith("tiles") for name in threads)
    np.testing.assert_array_equal(threaded, alone)


def _detector(folder: Path, resize: str) -> Path:
    """A 64 x 32 detector that finds one person at (20, 6)-(36, 14) of its input, whatever
    it is shown (YOLOX rows already decoded: cx, cy, w, h, objectness, 3 class scores)."""
    rows = np.array([[[28.0, 10.0, 16.0, 8.0, 0.9, 1.0, 0.0, 0.0]]], np.float32)
    constant_graph(folder / "model.onnx", {"output": rows}, input_shape=(1, 3, 32, 64))
    return write_manifest(
        folder / "manifest.yaml",
        f"""\
        role: detection
        input: {{width: 64, height: 32, pixel_scale: 1.0, resize: {resize}}}
        decoder: {{name: yolox, params: {{decoded: true}}}}
        label_map: detection3
        postprocess: {{score_threshold: 0.5, nms_iou_threshold: 0.45}}
        """,
    )


def _grey(height: int, width: int) -> ImageFrame:
    return ImageFrame(3, "camera", np.full((height, width, 3), 90, np.uint8), "rgb8", "rgb8")


def test_tiled_detections_return_to_frame_pixels(tmp_path: Path) -> None:
    model = load_detection_model(_detector(tmp_path, "tile"))
    # 256 x 64 at input height 32: scale 0.5, 128 px wide, tiles at 0 and 64
    dets = model.predict(_grey(64, 256))
    boxes = sorted(dets.boxes.tolist())
    np.testing.assert_allclose(boxes, [[40, 12, 72, 28], [168, 12, 200, 28]], atol=1e-4)
    assert dets.class_ids.tolist() == [TAX.id_of("person")] * 2
    np.testing.assert_allclose(dets.scores, [0.9, 0.9], rtol=1e-6)
    assert (dets.stamp_ns, dets.frame_id) == (3, "camera")


def test_one_object_in_two_tiles_is_one_detection(tmp_path: Path) -> None:
    model = load_detection_model(_detector(tmp_path, "tile"))
    # 65 px: tiles at 0 and 1 see the person at x 20-36 and 21-37 (IoU 0.89): NMS merges
    dets = model.predict(_grey(32, 65))
    assert len(dets) == 1
    np.testing.assert_allclose(dets.boxes[0, [1, 3]], [6, 14], atol=1e-4)
    assert dets.boxes[0, 0] in (20.0, 21.0)


def test_a_letterboxed_detector_sees_the_wide_frame_once(tmp_path: Path) -> None:
    model = load_detection_model(_detector(tmp_path, "letterbox"))
    # 256 x 64 into 64 x 32: scale 0.25, 16 px high, 8 px of padding above
    dets = model.predict(_grey(64, 256))
    np.testing.assert_allclose(dets.boxes, [[80, 0, 144, 24]], atol=1e-4)
