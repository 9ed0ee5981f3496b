"""``resize: tile``: a wide frame through a square segmentation input in overlapping tiles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from models_testdata import conv1x1_graph, write_manifest

from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import ManifestError, load_manifest, load_segmentation_model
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


def test_tiles_are_for_segmentation_only(tmp_path: Path) -> None:
    conv1x1_graph(
        tmp_path / "model.onnx", np.eye(3, dtype=np.float32), np.zeros(3, np.float32), 8, 8
    )
    write_manifest(
        tmp_path / "manifest.yaml",
        """\
        role: detection
        input: {width: 8, height: 8, resize: tile}
        label_map: detection3
        """,
    )
    with pytest.raises(ManifestError, match=r"input.resize.*only segmentation models"):
        load_manifest(tmp_path / "manifest.yaml")
