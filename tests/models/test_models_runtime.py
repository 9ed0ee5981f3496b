"""onnxruntime sessions: providers, threads, errors."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
from models_testdata import conv1x1_graph

from semfuse_cli.models import InferenceError, ProviderError, RuntimeConfig
from semfuse_cli.models.runtime import OnnxSession, resolve_providers

AVAILABLE = ["CPUExecutionProvider"]


def test_cpu_is_the_default_and_always_last() -> None:
    assert resolve_providers(RuntimeConfig(), AVAILABLE) == ["CPUExecutionProvider"]
    gpu = ["CUDAExecutionProvider", "CPUExecutionProvider"]
    assert resolve_providers(RuntimeConfig(providers=("cuda",)), gpu) == gpu
    assert resolve_providers(RuntimeConfig(providers=("CUDAExecutionProvider", "cpu")), gpu) == gpu


def test_missing_provider_is_an_error_that_says_what_to_install() -> None:
    with pytest.raises(
        ProviderError,
        match=r"'tensorrt' \(TensorrtExecutionProvider\) is not available.*onnxruntime-gpu",
    ):
        resolve_providers(RuntimeConfig(providers=("tensorrt",)), AVAILABLE)
    with pytest.raises(
        ProviderError, match="Unknown execution provider 'tpu'; short names are cpu, cuda"
    ):
        resolve_providers(RuntimeConfig(providers=("tpu",)), AVAILABLE)


def test_missing_provider_can_fall_back_with_a_warning(caplog: pytest.LogCaptureFixture) -> None:
    config = RuntimeConfig(providers=("openvino", "cpu"), missing_provider="fallback")
    with caplog.at_level(logging.WARNING, logger="semfuse_cli.models.runtime"):
        assert resolve_providers(config, AVAILABLE) == ["CPUExecutionProvider"]
    assert "OpenVINOExecutionProvider is not available" in caplog.text


def test_session_reports_io_and_runs(tmp_path: Path) -> None:
    path = conv1x1_graph(
        tmp_path / "m.onnx",
        np.array([[1.0, 2.0, 3.0]], np.float32),
        np.array([0.5], np.float32),
        2,
        2,
    )
    session = OnnxSession(
        path,
        RuntimeConfig(
            intra_op_num_threads=1, inter_op_num_threads=1, graph_optimization_level="basic"
        ),
    )
    assert session.providers == ("CPUExecutionProvider",)
    assert session.input(None).shape == (1, 3, 2, 2)
    assert session.outputs[0].name == "logits"
    out = session.run({"input": np.ones((1, 3, 2, 2), np.float32)})
    np.testing.assert_allclose(out["logits"], np.full((1, 1, 2, 2), 6.5))


def test_session_errors(tmp_path: Path) -> None:
    bad = tmp_path / "broken.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(InferenceError, match=r"onnxruntime cannot load .*broken\.onnx"):
        OnnxSession(bad)
    with pytest.raises(InferenceError, match="graph_optimization_level 'max'"):
        OnnxSession(bad, RuntimeConfig(graph_optimization_level="max"))
    path = conv1x1_graph(
        tmp_path / "m.onnx", np.ones((1, 3), np.float32), np.zeros(1, np.float32), 2, 2
    )
    session = OnnxSession(path)
    with pytest.raises(InferenceError, match="has no input 'image'; its inputs are input"):
        session.input("image")
    with pytest.raises(InferenceError, match=r"failed to run .* input \(1, 1, 2, 2\) float32"):
        session.run({"input": np.ones((1, 1, 2, 2), np.float32)})
