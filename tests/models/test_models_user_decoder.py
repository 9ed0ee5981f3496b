"""User decoders named ``package.module:function`` in the manifest."""

from __future__ import annotations

import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from models_testdata import constant_graph, write_manifest

from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import (
    DecoderError,
    load_detection_model,
    load_model,
    load_segmentation_model,
)
from semfuse_cli.models.model import DetectionModel
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()

USER_MODULE = '''
import numpy as np
from semfuse_cli.models import BoxDetections, ClassProbabilities

def decode_rows(outputs, context):
    """rows of x0, y0, x1, y1, score, class in units of params.scale pixels"""
    rows = outputs["dets"][0]
    scale = float(context.params["scale"])
    return BoxDetections(
        boxes=rows[:, :4] * scale,
        class_ids=rows[:, 5].astype(np.int64),
        scores=rows[:, 4],
    )

def uniform_two(outputs, context):
    k, h, w = 2, context.input_height // 2, context.input_width // 2
    return ClassProbabilities(np.full((k, h, w), 0.5, np.float32))

def wrong_type(outputs, context):
    return {"boxes": []}

def mismatched(outputs, context):
    boxes, scores = np.zeros((2, 4), np.float32), np.zeros(2, np.float32)
    return BoxDetections(boxes, np.zeros(1, np.int64), scores)

def three_coordinates(outputs, context):
    boxes, scores = np.ones((2, 3), np.float32), np.zeros(2, np.float32)
    return BoxDetections(boxes, np.zeros(2, np.int64), scores)

def explodes(outputs, context):
    raise ValueError("boom")

NOT_CALLABLE = 3
'''


@pytest.fixture
def user_package(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    package = tmp_path / "site" / "acme_decoders"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "heads.py").write_text(textwrap.dedent(USER_MODULE))
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    yield "acme_decoders.heads"
    for name in [m for m in sys.modules if m.startswith("acme_decoders")]:
        del sys.modules[name]


def _detector(tmp_path: Path, decoder: str) -> Path:
    rows = np.array(
        [[[1, 2, 3, 4, 0.9, 1], [0, 0, 1, 1, 0.8, 2], [0, 0, 2, 2, 0.7, 0]]], np.float32
    )
    constant_graph(tmp_path / "model.onnx", {"dets": rows}, input_shape=(1, 3, 32, 32))
    return write_manifest(
        tmp_path / "manifest.yaml",
        f"""\
        role: detection
        input: {{width: 32, height: 32}}
        decoder: {{name: "{decoder}", params: {{scale: 4}}}}
        label_map: {{0: person, 1: car, 2: unlabeled}}
        """,
    )


def _frame() -> ImageFrame:
    return ImageFrame(9, "cam", np.zeros((64, 64, 3), np.uint8), "rgb8", "rgb8")


def test_user_detection_decoder_plugs_in(tmp_path: Path, user_package: str) -> None:
    model = load_model(_detector(tmp_path, f"{user_package}:decode_rows"))
    assert isinstance(model, DetectionModel)
    dets = model.predict(_frame())
    # rows scaled by 4 into the 32 x 32 input, then x2 into the 64 x 64 image; class 2 dropped
    np.testing.assert_allclose(dets.boxes, [[8, 16, 24, 32], [0, 0, 16, 16]])
    assert dets.class_ids.tolist() == [TAX.id_of("car"), TAX.id_of("person")]


def test_user_segmentation_decoder(tmp_path: Path, user_package: str) -> None:
    constant_graph(
        tmp_path / "model.onnx", {"x": np.zeros((1,), np.float32)}, input_shape=(1, 3, 8, 8)
    )
    write_manifest(
        tmp_path / "manifest.yaml",
        f"""\
        role: image_segmentation
        input: {{width: 8, height: 8}}
        decoder: "{user_package}:uniform_two"
        label_map: {{0: road, 1: sky}}
        """,
    )
    scores = load_segmentation_model(tmp_path / "manifest.yaml").predict(_frame())
    assert scores.shape == (64, 64, TAX.num_classes)
    np.testing.assert_allclose(scores[..., TAX.id_of("road")], 0.5)


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ("acme_decoders.missing:decode", "cannot import module 'acme_decoders.missing'"),
        ("acme_decoders.heads:nope", "has no callable 'nope'; its callables are.*decode_rows"),
        ("acme_decoders.heads:NOT_CALLABLE", "has no callable 'NOT_CALLABLE'"),
        ("acme_decoders.heads:", "must look like 'package.module:function'"),
    ],
)
def test_bad_user_entries_are_clear_errors(
    tmp_path: Path, user_package: str, entry: str, message: str
) -> None:
    with pytest.raises(DecoderError, match=message):
        load_model(_detector(tmp_path, entry))


def test_user_decoder_results_are_checked(tmp_path: Path, user_package: str) -> None:
    model = load_detection_model(_detector(tmp_path, f"{user_package}:wrong_type"))
    with pytest.raises(
        DecoderError, match="returned dict; a detection decoder must return BoxDetections"
    ):
        model.predict(_frame())
    model = load_detection_model(_detector(tmp_path, f"{user_package}:mismatched"))
    with pytest.raises(DecoderError, match="2 boxes, 1 class ids and 2 scores; they must match"):
        model.predict(_frame())
    model = load_detection_model(_detector(tmp_path, f"{user_package}:three_coordinates"))
    with pytest.raises(DecoderError, match=r"boxes of shape \(2, 3\); expected \(M, 4\)"):
        model.predict(_frame())
    model = load_detection_model(_detector(tmp_path, f"{user_package}:explodes"))
    with pytest.raises(
        DecoderError, match=r"decoder 'acme_decoders.heads:explodes' failed .*ValueError: boom"
    ):
        model.predict(_frame())
    model = load_detection_model(_detector(tmp_path, f"{user_package}:uniform_two"))
    with pytest.raises(
        DecoderError, match="returned ClassProbabilities; a detection decoder must return"
    ):
        model.predict(_frame())
