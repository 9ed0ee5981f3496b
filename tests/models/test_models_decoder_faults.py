"""User decoders that fail at import or at call time, and decoder results that are wrong:
each one DecoderError naming the manifest and the decoder (exit 2 on the command line)."""

from __future__ import annotations

import re
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from models_testdata import constant_graph, write_manifest

from semfuse_cli.cli import main
from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import DecoderError, load_detection_model, load_model
from semfuse_cli.models import load_segmentation_model as load_segmenter

BROKEN = {
    "raises": "raise RuntimeError('no GPU here')\n",
    "syntax": "def decode(outputs, context)\n    return None\n",
    "exits": "import sys\nsys.exit(7)\n",
    "quits": "raise SystemExit\n",
}

HEADS = """
import re
import sys
import numpy as np
from semfuse_cli.models import BoxDetections, ClassLabels, ClassProbabilities

def exits(outputs, context):
    sys.exit(7)

def boxes(outputs, context):
    spec = context.params
    n = int(spec.get("n", 2))
    out = BoxDetections(
        np.tile(np.array([[1, 1, 8, 8]], np.float32), (n, 1)),
        np.asarray(spec.get("ids", [0] * n)),
        np.asarray(spec.get("scores", [0.9] * n), np.float32),
    )
    if spec.get("nan_box"):
        out.boxes[0, 2] = np.nan
    return out

def probabilities(outputs, context):
    spec = context.params
    p = np.full((2, 4, 4), 0.5, np.float32)
    if spec.get("nan"):
        p[0, 1, 1] = np.nan
    if spec.get("scale"):
        p *= float(spec["scale"])
    if spec.get("negative"):
        p[0, 0, 0], p[1, 0, 0] = -0.5, 1.5
    return ClassProbabilities(p)

def labels(outputs, context):
    lab = np.zeros((4, 4), np.float32)
    lab[0, 0] = np.nan
    return ClassLabels(lab)
"""


@pytest.fixture
def package(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    root = tmp_path / "site" / "faulty"
    root.mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "heads.py").write_text(textwrap.dedent(HEADS))
    for name, body in BROKEN.items():
        (root / f"{name}.py").write_text(body)
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    yield root
    for name in [m for m in sys.modules if m.startswith("faulty")]:
        del sys.modules[name]


def _detector(folder: Path, decoder: str, **params: Any) -> Path:
    constant_graph(folder / "model.onnx", {"x": np.zeros(1, np.float32)}, (1, 3, 16, 16))
    return write_manifest(
        folder / "manifest.yaml",
        f"""\
        role: detection
        input: {{width: 16, height: 16}}
        decoder: {{name: "{decoder}", params: {params!r}}}
        label_map: {{0: person, 1: car}}
        """,
    )


def _segmenter(folder: Path, decoder: str, **params: Any) -> Path:
    constant_graph(folder / "model.onnx", {"x": np.zeros(1, np.float32)}, (1, 3, 16, 16))
    return write_manifest(
        folder / "manifest.yaml",
        f"""\
        role: image_segmentation
        input: {{width: 16, height: 16}}
        decoder: {{name: "{decoder}", params: {params!r}}}
        label_map: {{0: road, 1: sky}}
        """,
    )


def _frame() -> ImageFrame:
    return ImageFrame(1, "cam", np.zeros((16, 16, 3), np.uint8), "rgb8", "rgb8")


@pytest.mark.parametrize(
    ("module", "message"),
    [
        ("raises", "RuntimeError: no GPU here"),
        ("syntax", r"SyntaxError: expected ':' \(.*syntax\.py, line 1\)"),
        ("exits", r"it called sys\.exit\(7\)"),
        ("quits", r"it called sys\.exit\(None\)"),
    ],
)
def test_a_decoder_module_that_fails_at_import_is_one_error_line(
    tmp_path: Path, package: Path, capsys: pytest.CaptureFixture[str], module: str, message: str
) -> None:
    manifest = _detector(tmp_path, f"faulty.{module}:decode")
    with pytest.raises(
        DecoderError, match=rf"manifest\.yaml: key 'decoder': importing module 'faulty\.{module}'"
    ) as err:
        load_model(manifest)
    assert f"decoder 'faulty.{module}:decode' failed: " in str(err.value)
    with pytest.raises(SystemExit) as done:
        main(["models", "check", str(manifest)])
    lines = capsys.readouterr().err.splitlines()
    assert done.value.code == 2 and len(lines) == 1
    assert lines[0].startswith(f"semfuse: error: {manifest}: key 'decoder': importing module")
    assert re.search(message, lines[0])


def test_a_decoder_that_exits_when_called_is_a_decoder_error(tmp_path: Path, package: Path) -> None:
    model = load_detection_model(_detector(tmp_path, "faulty.heads:exits"))
    with pytest.raises(
        DecoderError, match=r"decoder 'faulty\.heads:exits' failed .*it called sys\.exit\(7\)"
    ):
        model.predict(_frame())


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"nan_box": True}, r"box coordinates that are not finite \(1 of 8\)"),
        ({"scores": [0.5, float("nan")]}, r"scores that are not finite \(1 of 2\)"),
        ({"scores": [0.5, 7.0]}, r"scores from 0\.5 to 7; a detection score is a probability"),
        (
            {"scores": [[0.5, 0.5], [0.5, 0.5]]},
            r"class ids of shape \(2,\) and scores of shape \(2, 2\)",
        ),
        ({"ids": [0, -1]}, "class id -1; model class ids start at 0"),
        ({"ids": [0.0, 1.5]}, "class ids that are not whole numbers"),
    ],
)
def test_wrong_detections_are_rejected(
    tmp_path: Path, package: Path, params: dict[str, Any], message: str
) -> None:
    model = load_detection_model(_detector(tmp_path, "faulty.heads:boxes", **params))
    with pytest.raises(DecoderError, match=rf"decoder 'faulty\.heads:boxes' returned {message}"):
        model.predict(_frame())


def test_good_detections_pass(tmp_path: Path, package: Path) -> None:
    model = load_detection_model(_detector(tmp_path, "faulty.heads:boxes", ids=[0.0, 1.0]))
    dets = model.predict(_frame())  # two classes: NMS keeps both boxes
    assert dets.boxes.shape == (2, 4) and np.isfinite(dets.scores).all()


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"nan": True}, r"probabilities that are not finite \(1 of 32\)"),
        ({"scale": 1.5}, "sums over the 2 classes differ from 1 by up to 0.5"),
        ({"negative": True}, r"negative probabilities \(down to -0\.5\)"),
    ],
)
def test_wrong_probabilities_are_rejected(
    tmp_path: Path, package: Path, params: dict[str, Any], message: str
) -> None:
    model = load_segmenter(_segmenter(tmp_path, "faulty.heads:probabilities", **params))
    with pytest.raises(DecoderError, match=message):
        model.predict(_frame())


def test_labels_with_nan_are_rejected(tmp_path: Path, package: Path) -> None:
    model = load_segmenter(_segmenter(tmp_path, "faulty.heads:labels"))
    with pytest.raises(DecoderError, match="returned labels that are not whole numbers"):
        model.predict(_frame())


def test_nan_from_the_graph_is_caught_behind_a_builtin_decoder(tmp_path: Path) -> None:
    logits = np.zeros((1, 2, 4, 4), np.float32)
    logits[0, 1, 2, 2] = np.nan
    constant_graph(tmp_path / "model.onnx", {"logits": logits}, (1, 3, 16, 16))
    manifest = write_manifest(
        tmp_path / "manifest.yaml",
        """\
        role: image_segmentation
        input: {width: 16, height: 16}
        label_map: {0: road, 1: sky}
        """,
    )
    with pytest.raises(DecoderError, match=r"manifest\.yaml: the model's logits are NaN or inf"):
        load_segmenter(manifest).predict(_frame())


def test_the_class_mapping_rejects_scores_that_are_not_finite() -> None:
    from semfuse_cli.models.labels import ClassMapping

    mapping = ClassMapping(np.array([0, 1], np.int64), 3, 255, extendable=True, source="inline")
    probs = np.full((2, 2, 2), 0.5, np.float32)
    probs[1, 0, 1] = np.inf
    with pytest.raises(DecoderError, match="class scores are not finite at 1 of 4 pixels"):
        mapping.map_probabilities(probs)
