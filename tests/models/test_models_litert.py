"""LiteRT models: the bundled real-set segmenter (a uint8 DeepLab .tflite) through its
manifest, intermediate outputs, dequantization and the error paths."""

from __future__ import annotations

import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from semfuse_cli.cli import main
from semfuse_cli.models import BUNDLED_DIR, InferenceError, SegmentationModel, load_model
from semfuse_cli.models._litert import LiteRtMissingError, LiteRtSession, tensor_names

REAL_SEG = BUNDLED_DIR / "real" / "rgb_segmentation_deeplab"
LOGITS = "logits/semantic/BiasAdd;logits/semantic/Conv2D;logits/semantic/biases1"
SHARED_MODELS = Path(__file__).resolve().parents[3] / "shared" / "models"


@pytest.fixture(scope="module")
def segmenter() -> SegmentationModel:
    model = load_model(REAL_SEG / "manifest.yaml")
    assert isinstance(model, SegmentationModel)
    return model


def test_the_logits_before_the_argmax_become_the_only_output() -> None:
    full = LiteRtSession(REAL_SEG / "model.tflite")
    assert [o.name for o in full.outputs] == ["ArgMax"]
    cut = LiteRtSession(REAL_SEG / "model.tflite", outputs=[LOGITS])
    assert [(o.name, o.shape, o.dtype) for o in cut.outputs] == [
        (LOGITS, (1, 33, 33, 19), "tensor(float)")
    ]
    image = np.full((1, 513, 513, 3), 128, np.uint8)
    logits = cut.run({cut.inputs[0].name: image})[LOGITS]
    assert logits.dtype == np.float32 and logits.shape == (1, 33, 33, 19)
    # dequantized: multiples of the output scale around the zero point, not raw uint8 codes
    assert logits.min() < 0 < logits.max()
    assert LOGITS in tensor_names((REAL_SEG / "model.tflite").read_bytes())


def test_a_missing_tensor_is_named_with_the_closest(tmp_path: Path) -> None:
    with pytest.raises(InferenceError, match=r"has no tensor 'logits/semantic'.*Closest: logits"):
        LiteRtSession(REAL_SEG / "model.tflite", outputs=["logits/semantic"])


def test_tflite_without_litert_is_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "ai_edge_litert.interpreter", None)
    with pytest.raises(LiteRtMissingError, match=r"pip install ai-edge-litert"):
        LiteRtSession(REAL_SEG / "model.tflite")
    with pytest.raises(SystemExit) as done:
        main(["models", "check", str(REAL_SEG / "manifest.yaml")])
    assert done.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("semfuse: error: LiteRT is not installed")


def test_outputs_need_the_litert_runtime(tmp_path: Path) -> None:
    from semfuse_cli.models import ManifestError, load_manifest

    text = (
        (REAL_SEG / "manifest.yaml").read_text().replace("runtime: litert", "runtime: onnxruntime")
    )
    (tmp_path / "model.tflite").symlink_to(REAL_SEG / "model.tflite")
    (tmp_path / "manifest.yaml").write_text(text)
    with pytest.raises(ManifestError, match=r"key 'outputs'.*only the litert runtime"):
        load_manifest(tmp_path / "manifest.yaml")


@pytest.mark.skipif(not SHARED_MODELS.is_dir(), reason=f"{SHARED_MODELS} is absent")
def test_real_segmentation_agrees_with_the_cityscapes_reference(
    segmenter: SegmentationModel,
) -> None:
    from espnetv2.evaluate import cityscapes_agreement

    own, fused = cityscapes_agreement(segmenter, SHARED_MODELS)
    # the model's own 19 classes (trainIds) before the fused label map, and the fused labels
    # against the reference mapped into the fused classes
    assert own >= 0.90 and fused >= 0.90


def test_copies_of_the_interpreter_run_at_once_with_the_same_results() -> None:
    one = LiteRtSession(REAL_SEG / "model.tflite", outputs=[LOGITS])
    two = LiteRtSession(REAL_SEG / "model.tflite", outputs=[LOGITS], copies=2)
    rng = np.random.default_rng(0)
    images = [rng.integers(0, 256, (1, 513, 513, 3), dtype=np.uint8) for _ in range(4)]
    name = one.inputs[0].name
    expected = [one.run({name: x})[LOGITS] for x in images]
    # Two invocations must be under way at once to pass the barrier: with one interpreter
    # (or calls taking turns) it breaks after its timeout.
    meet = threading.Barrier(2, timeout=30)
    wrapped = [_Meeting(two._free.get(), meet) for _ in range(2)]
    for interpreter in wrapped:
        two._free.put(interpreter)
    # Four threads on two interpreters: each call waits for a free one, none shares one.
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda x: two.run({name: x})[LOGITS], images))
    for a, b in zip(got, expected, strict=True):
        np.testing.assert_array_equal(a, b)
    assert [w.calls for w in wrapped] == [2, 2]


class _Meeting:
    """An interpreter whose ``invoke`` first waits at a barrier for another one's."""

    def __init__(self, interpreter: Any, barrier: threading.Barrier) -> None:
        self._interpreter, self._barrier, self.calls = interpreter, barrier, 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self._interpreter, name)

    def invoke(self) -> None:
        self.calls += 1
        self._barrier.wait()
        self._interpreter.invoke()


def test_a_tiled_litert_model_keeps_two_interpreters_for_its_tiles(
    segmenter: SegmentationModel,
) -> None:
    assert segmenter.spec.resize == "tile"
    assert isinstance(segmenter.session, LiteRtSession)
    assert segmenter.session._free.qsize() == 2
