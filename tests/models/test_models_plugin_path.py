"""The plug-in path as a new user meets it: a decoder file beside the manifest, raw
candidates from a user decoder (the manifest's NMS applies), and a label map that does not
cover the model's classes (an error, not a silent mix-up)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest
from models_testdata import constant_graph, write_manifest

from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import DecoderError, ManifestError, load_detection_model, load_model
from semfuse_cli.taxonomy import load_taxonomy

TAX = load_taxonomy()
PERSON, CAR = TAX.id_of("person"), TAX.id_of("car")

DECODER = """
import numpy as np
from semfuse_cli.models import BoxDetections

def raw_candidates(outputs, context):
    rows = outputs["dets"][0]  # x0, y0, x1, y1, score, class: every candidate, no NMS
    return BoxDetections(rows[:, :4], rows[:, 5].astype(np.int64), rows[:, 4])
"""

# three overlapping person candidates, one car, one weak person
ROWS = np.array(
    [
        [
            [2, 2, 12, 12, 0.9, 0],
            [3, 2, 13, 12, 0.8, 0],
            [2, 3, 12, 13, 0.7, 0],
            [2, 2, 12, 12, 0.6, 1],
            [20, 20, 30, 30, 0.2, 0],
        ]
    ],
    np.float32,
)


def _detector(folder: Path, decoder: str, label_map: str = "{0: person, 1: car}") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "heads.py").write_text(textwrap.dedent(DECODER))
    constant_graph(folder / "model.onnx", {"dets": ROWS}, input_shape=(1, 3, 32, 32))
    return write_manifest(
        folder / "manifest.yaml",
        f"""\
        role: detection
        input: {{width: 32, height: 32}}
        decoder: "{decoder}"
        label_map: {label_map}
        postprocess: {{score_threshold: 0.5, nms_iou_threshold: 0.45}}
        """,
    )


def _frame() -> ImageFrame:
    return ImageFrame(0, "camera", np.zeros((32, 32, 3), np.uint8), "rgb8", "rgb8")


def test_a_decoder_file_beside_the_manifest_and_the_manifest_nms(tmp_path: Path) -> None:
    model = load_detection_model(_detector(tmp_path / "mine", "./heads.py:raw_candidates"))
    dets = model.predict(_frame())
    # NMS keeps the best person of the three and the car (class-aware); 0.2 is below 0.5
    assert dets.class_ids.tolist() == [PERSON, CAR]
    np.testing.assert_allclose(dets.scores, [0.9, 0.6])
    np.testing.assert_allclose(dets.boxes[0], [2, 2, 12, 12])


def test_two_manifests_with_a_decoder_file_of_the_same_name_stay_apart(tmp_path: Path) -> None:
    first = load_detection_model(_detector(tmp_path / "a", "./heads.py:raw_candidates"))
    other = tmp_path / "b"
    _detector(other, "./heads.py:raw_candidates")
    (other / "heads.py").write_text(
        textwrap.dedent(DECODER).replace("rows[:, 4])", "rows[:, 4] * 0.6)")
    )
    second = load_detection_model(other / "manifest.yaml")
    assert first.predict(_frame()).scores.max() == pytest.approx(0.9)
    assert second.predict(_frame()).scores.tolist() == pytest.approx([0.54])


def test_a_decoder_path_that_does_not_resolve(tmp_path: Path) -> None:
    with pytest.raises(DecoderError, match=r"names .*nope\.py, which does not exist; the path is"):
        load_model(_detector(tmp_path, "./nope.py:raw_candidates"))
    (tmp_path / "broken.py").write_text("import numpy as np\nraise RuntimeError('no GPU')\n")
    with pytest.raises(DecoderError, match=r"importing .*broken\.py .* RuntimeError: no GPU"):
        load_model(_detector(tmp_path, "./broken.py:decode"))


def test_a_class_missing_from_the_label_map_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ManifestError, match=r"no entry for model class\(es\) 1; map every"):
        load_model(_detector(tmp_path, "./heads.py:raw_candidates", "{0: person, 2: car}"))


def test_a_label_map_shorter_than_the_yolo_output_is_an_error(tmp_path: Path) -> None:
    rows = np.zeros((1, 168, 5 + 80), np.float32)  # an 80-class YOLOX output at 128 x 64
    constant_graph(tmp_path / "model.onnx", {"output": rows}, input_shape=(1, 3, 64, 128))
    write_manifest(
        tmp_path / "manifest.yaml",
        """\
        role: detection
        input: {width: 128, height: 64}
        decoder: yolox
        label_map: detection3
        """,
    )
    model = load_detection_model(tmp_path / "manifest.yaml")
    frame = ImageFrame(0, "camera", np.zeros((64, 128, 3), np.uint8), "rgb8", "rgb8")
    with pytest.raises(DecoderError, match=r"scores 80 classes .* label map covers 3"):
        model.predict(frame)
