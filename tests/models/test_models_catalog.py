"""``semfuse models list`` / ``check`` as library calls: discovery, summaries, dummy runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from models_testdata import constant_graph, conv1x1_graph, write_manifest

from semfuse_cli.models import BUNDLED_DIR, ManifestError, check_model, list_models


def _segmenter(folder: Path) -> Path:
    conv1x1_graph(
        folder / "model.onnx", np.eye(3, dtype=np.float32), np.zeros(3, np.float32), 8, 16
    )
    return write_manifest(
        folder / "manifest.yaml",
        """\
        role: image_segmentation
        input: {width: 16, height: 8}
        label_map: {0: road, 1: building, 2: road}
        """,
    )


def _detector(folder: Path) -> Path:
    constant_graph(
        folder / "det.onnx", {"out": np.zeros((1, 7, 4), np.float32)}, input_shape=(1, 1, 32, 40)
    )
    return write_manifest(
        folder / "det.manifest.yaml",
        """\
        role: detection
        input: {width: 40, height: 32, channels: 1}
        label_map: detection3
        """,
    )


def _lidar(folder: Path) -> Path:
    conv1x1_graph(
        folder / "lidar.onnx", np.ones((3, 5), np.float32), np.zeros(3, np.float32), 4, 16
    )
    return write_manifest(
        folder / "lidar.yaml",
        """\
        role: lidar_segmentation
        input: {width: 16, height: 4}
        label_map: semantickitti_train
        num_classes: 3
        """,
    )


def test_bundled_folder_is_discovered_even_when_empty(tmp_path: Path) -> None:
    assert list_models(bundled_dir=tmp_path / "absent") == []
    assert list_models(bundled_dir=tmp_path) == []
    # the package's own folder (no trained models bundled yet) lists without error
    assert all(m.source == "bundled" for m in list_models(bundled_dir=BUNDLED_DIR))


def test_list_bundled_and_configured_models(tmp_path: Path) -> None:
    bundled = tmp_path / "bundled"
    _segmenter(bundled / "sim" / "rgb_segmentation")
    (bundled / "sim" / "rgb_segmentation" / "MODEL_CARD.md").write_text("# card\n")
    _segmenter(bundled / "elsewhere")  # not a set/role folder: not a bundled model
    configured = tmp_path / "mine"
    det = _detector(configured)
    _lidar(configured / "lidar_dir")
    broken = write_manifest(tmp_path / "broken" / "manifest.yaml", "role: detection\n")
    rows = list_models(
        [configured / "det.onnx", configured / "lidar_dir" / "lidar.yaml", broken.parent], bundled
    )
    assert [(r.name, r.source, r.model_set, r.role) for r in rows] == [
        ("rgb_segmentation", "bundled", "sim", "image_segmentation"),
        ("det", "configured", "", "detection"),
        ("lidar", "configured", "", "lidar_segmentation"),
        ("broken", "configured", "", "?"),
    ]
    seg, detector, lidar, bad = rows
    assert seg.classes == ("road", "building")  # fused ids ascending
    assert (seg.input_width, seg.input_height, seg.input_channels) == (16, 8, "rgb")
    assert detector.manifest_path == det and detector.input_channels == "grey"
    assert detector.classes == ("person", "bicycle", "car") and detector.decoder == "yolov8"
    assert lidar.input_channels == "range,x,y,z,intensity"
    assert lidar.classes == ("bicycle", "car")  # training ids 1 car, 2 bicycle (0 ignored)
    assert bad.problem is not None and "key 'model'" in bad.problem and bad.onnx_path is None


def test_check_model_reports_shapes_and_latency(tmp_path: Path) -> None:
    report = check_model(_segmenter(tmp_path / "seg"), runs=3, warmup=1)
    assert report.role == "image_segmentation" and report.providers == ("CPUExecutionProvider",)
    assert report.inputs[0].shape == (1, 3, 8, 16)
    assert report.outputs[0].name == "logits" and report.outputs[0].shape == (1, 3, 8, 16)
    assert report.result == "scores [8, 16, 15] float32"
    assert report.inference.runs == 3 and report.end_to_end.runs == 3
    assert 0 < report.inference.min_ms <= report.inference.median_ms <= report.inference.max_ms
    text = "\n".join(report.lines())
    assert "outputs:\n  logits: [1, 3, 8, 16] tensor(float32)" in text and "ms median" in text


def test_check_detector_and_lidar_models(tmp_path: Path) -> None:
    _detector(tmp_path)
    assert check_model(tmp_path / "det.onnx", runs=1, warmup=0).result == "0 detections"
    lidar = check_model(_lidar(tmp_path / "l"), runs=1, warmup=0)
    assert lidar.result == "scores [64, 15] float32"
    assert lidar.inputs[0].shape == (1, 5, 4, 16)


def test_check_model_errors(tmp_path: Path) -> None:
    with pytest.raises(ManifestError, match="no manifest beside it"):
        check_model(tmp_path / "model.onnx")
