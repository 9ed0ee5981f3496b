"""Manifest parsing and validation: every error names the file and the key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from models_testdata import constant_graph, conv1x1_graph, write_manifest

from semfuse_cli.models import (
    DecoderError,
    ManifestError,
    ModelError,
    find_manifest,
    load_detection_model,
    load_lidar_segmentation_model,
    load_manifest,
    load_model,
    load_segmentation_model,
)
from semfuse_cli.models.manifest import SEMANTICKITTI_MEAN, ImageInputSpec, LidarInputSpec

SEGMENTATION = """\
role: image_segmentation
input:
  width: 8
  height: 4
label_map: {0: road, 1: building}
"""


@pytest.fixture
def seg_dir(tmp_path: Path) -> Path:
    conv1x1_graph(
        tmp_path / "model.onnx", np.zeros((2, 3), np.float32), np.zeros(2, np.float32), 4, 8
    )
    return tmp_path


def test_minimal_manifest_gets_documented_defaults(seg_dir: Path) -> None:
    manifest = load_manifest(write_manifest(seg_dir / "manifest.yaml", SEGMENTATION))
    assert manifest.name == seg_dir.name
    assert manifest.role == "image_segmentation"
    assert manifest.onnx_path == (seg_dir / "model.onnx").resolve()
    spec = manifest.input
    assert isinstance(spec, ImageInputSpec)
    assert (spec.width, spec.height, spec.channels, spec.layout) == (8, 4, 3, "nchw")
    assert (spec.color_order, spec.dtype, spec.resize) == ("rgb", "float32", "resize")
    assert spec.pixel_scale == pytest.approx(1 / 255)
    assert spec.mean == (0.0, 0.0, 0.0) and spec.std == (1.0, 1.0, 1.0)
    # The spec's own defaults are the manifest's.
    assert spec == ImageInputSpec(name=None, width=8, height=4)
    assert manifest.decoder.name == "segmentation_logits"
    assert manifest.labels.table == {0: "road", 1: "building"}


def test_full_detection_manifest(tmp_path: Path) -> None:
    constant_graph(tmp_path / "det.onnx", {"out": np.zeros((1, 84, 10), np.float32)})
    path = write_manifest(
        tmp_path / "det.manifest.yaml",
        """\
        name: my_yolo
        role: detection
        description: a detector
        input:
          name: images
          width: 32
          height: 32
          color_order: bgr
          resize: letterbox
          pad_value: 114
          agc: {method: linear, tail_rejection: 0.01}
        decoder: {name: yolov8, params: {output: out}}
        label_map: coco_contiguous
        postprocess:
          score_threshold: 0.3
          class_score_thresholds: {person: 0.2}
          nms_iou_threshold: 0.6
          max_detections: 7
          class_agnostic_nms: true
        """,
    )
    manifest = load_manifest(path)
    assert manifest.name == "my_yolo" and manifest.onnx_path.name == "det.onnx"
    assert manifest.image_input.resize == "letterbox" and manifest.image_input.pad_value == 114
    assert manifest.image_input.agc.method == "linear"
    assert manifest.decoder.params == {"output": "out"}
    assert manifest.labels.source == "coco_contiguous"
    post = manifest.postprocess
    assert (post.score_threshold, post.nms_iou_threshold, post.max_detections) == (0.3, 0.6, 7)
    assert post.class_score_thresholds == {"person": 0.2} and post.class_agnostic_nms
    # the manifest is found from the .onnx path too
    assert find_manifest(tmp_path / "det.onnx") == path
    assert load_manifest(tmp_path / "det.onnx").name == "my_yolo"


def test_lidar_manifest_defaults_to_semantickitti_statistics(tmp_path: Path) -> None:
    conv1x1_graph(
        tmp_path / "model.onnx", np.zeros((2, 5), np.float32), np.zeros(2, np.float32), 8, 16
    )
    manifest = load_manifest(
        write_manifest(
            tmp_path / "manifest.yaml",
            """\
            role: lidar_segmentation
            input: {width: 16, height: 8, adapt_normalization: true}
            label_map: semantickitti_train
            """,
        )
    )
    spec = manifest.input
    assert isinstance(spec, LidarInputSpec)
    assert spec.channels == ("range", "x", "y", "z", "intensity")
    assert spec.mean == SEMANTICKITTI_MEAN
    assert spec.adapt_normalization and spec.adapt_channels == ("z", "intensity")


@pytest.mark.parametrize(
    ("text", "key", "message"),
    [
        (SEGMENTATION + "colour: red\n", "colour", "not a known key"),
        (
            SEGMENTATION.replace("height: 4", "height: 4\n  heigth: 5"),
            "input.heigth",
            "not a known key",
        ),
        (SEGMENTATION.replace("width: 8", "width: eight"), "input.width", "must be an integer"),
        (SEGMENTATION.replace("width: 8", "width: 0"), "input.width", "at least 1"),
        (SEGMENTATION.replace("image_segmentation", "panoptic"), "role", "must be one of"),
        (SEGMENTATION + "onnx: missing.onnx\n", "onnx", "does not exist"),
        (SEGMENTATION.replace("building", "skyscraper"), "label_map.1", "not a fused class"),
        (
            SEGMENTATION.replace("{0: road, 1: building}", "kitti360"),
            "label_map",
            "no label map 'kitti360'",
        ),
        (
            SEGMENTATION.replace("label_map: {0: road, 1: building}\n", ""),
            "label_map",
            "is required",
        ),
        (SEGMENTATION + "postprocess: {score_threshold: 0.5}\n", "postprocess", "not a known key"),
        (SEGMENTATION + "num_classes: 1\n", "num_classes", "uses index 1"),
        (
            SEGMENTATION.replace("height: 4", "height: 4\n  channels: 4"),
            "input.channels",
            r"1 \(grey/thermal\)",
        ),
        (
            SEGMENTATION.replace("height: 4", "height: 4\n  mean: [1, 2]"),
            "input.mean",
            "has 2 values",
        ),
        (SEGMENTATION.replace("height: 4", "height: 4\n  std: [1, 0, 1]"), "input.std", "positive"),
        (
            SEGMENTATION.replace("height: 4", "height: 4\n  dtype: uint8\n  mean: [1, 1, 1]"),
            "input.dtype",
            "fed raw",
        ),
        (
            SEGMENTATION.replace("height: 4", "height: 4\n  agc: {plateau: 2}"),
            "input.agc.plateau",
            "must lie in",
        ),
        (
            SEGMENTATION.replace("height: 4", "height: 4\n  resize: crop"),
            "input.resize",
            "must be one of",
        ),
        (
            SEGMENTATION + "decoder: {name: x, parameters: {}}\n",
            "decoder.parameters",
            "not a known key",
        ),
        (SEGMENTATION + "name: 3\n", "name", "must be a string"),
        (
            SEGMENTATION + "role: detection\n",
            "",
            r"line 6, column 1: found duplicate key .role. \(first on line 1\)",
        ),
        ("- just\n- a list\n", "", "must be a YAML mapping"),
    ],
)
def test_manifest_errors_name_file_and_key(
    seg_dir: Path, text: str, key: str, message: str
) -> None:
    path = write_manifest(seg_dir / "manifest.yaml", text)
    with pytest.raises(ManifestError, match=message) as info:
        load_manifest(path)
    assert info.value.path == path
    assert info.value.key == key
    assert str(path) in str(info.value)


def test_detection_postprocess_errors(tmp_path: Path) -> None:
    constant_graph(tmp_path / "model.onnx", {"out": np.zeros((1, 7, 3), np.float32)})
    base = "role: detection\ninput: {width: 32, height: 32}\nlabel_map: detection3\n"
    path = write_manifest(
        tmp_path / "manifest.yaml", base + "postprocess: {class_score_thresholds: {people: 0.3}}\n"
    )
    with pytest.raises(ManifestError, match=r"people.*not a fused class"):
        load_manifest(path)
    path = write_manifest(
        tmp_path / "manifest.yaml", base + "postprocess: {score_threshold: 1.5}\n"
    )
    with pytest.raises(ManifestError, match=r"postprocess.score_threshold.*\[0.0, 1.0\]"):
        load_manifest(path)


def test_lidar_manifest_errors(tmp_path: Path) -> None:
    conv1x1_graph(
        tmp_path / "model.onnx", np.zeros((2, 5), np.float32), np.zeros(2, np.float32), 8, 16
    )
    base = (
        "role: lidar_segmentation\nlabel_map: semantickitti_train\n"
        "input:\n  width: 16\n  height: 8\n"
    )
    for extra, message in [
        ("  channels: [range, remission]\n", r"channels\[1\].*'remission'"),
        (
            "  channels: [range, x]\n  adapt_channels: [z]\n",
            r"adapt_channels\[0\].*not an input channel",
        ),
        ("  fov_up_deg: 3\n", "given together"),
        ("  fov_up_deg: -25\n  fov_down_deg: 3\n", "must be above"),
    ]:
        path = write_manifest(tmp_path / "manifest.yaml", base + extra)
        with pytest.raises(ManifestError, match=message):
            load_manifest(path)


def test_manifest_paths(tmp_path: Path) -> None:
    with pytest.raises(ManifestError, match="no manifest beside it"):
        find_manifest(tmp_path / "lonely.onnx")
    with pytest.raises(
        ManifestError, match=r"neither a model \(\.onnx, \.tflite\) nor a \.yaml manifest"
    ):
        load_manifest(tmp_path / "model.pt")
    with pytest.raises(ManifestError, match="does not exist"):
        load_manifest(tmp_path / "nothing.yaml")


@pytest.mark.parametrize(
    ("old", "new", "key", "message"),
    [
        (
            "width: 8",
            "width: 9",
            "input.width",
            r"is 9, but graph input 'input' has shape \(1, 3, 4, 8\)",
        ),
        ("height: 4", "height: 5", "input.height", "height = 4"),
        ("height: 4", "height: 4\n  channels: 1", "input.channels", "channels = 3"),
        (
            "height: 4",
            "height: 4\n  dtype: uint8",
            "input.dtype",
            r"is uint8, but .* is tensor\(float\)",
        ),
        ("height: 4", "height: 4\n  name: image", "input.name", "has inputs input"),
        ("height: 4", "height: 4\n  layout: nhwc", "input.channels", "nhwc, so channels = 8"),
    ],
)
def test_manifest_must_fit_the_graph(
    seg_dir: Path, old: str, new: str, key: str, message: str
) -> None:
    path = write_manifest(seg_dir / "manifest.yaml", SEGMENTATION.replace(old, new))
    with pytest.raises(ManifestError, match=message) as info:
        load_model(path)
    assert info.value.key == key


def test_dynamic_graph_dimensions_accept_any_size(tmp_path: Path) -> None:
    conv1x1_graph(
        tmp_path / "model.onnx",
        np.zeros((2, 3), np.float32),
        np.zeros(2, np.float32),
        4,
        8,
        dynamic_size=True,
    )
    path = write_manifest(
        tmp_path / "manifest.yaml", SEGMENTATION.replace("width: 8", "width: 100")
    )
    assert load_model(path).manifest.input.width == 100


def test_decoder_errors(seg_dir: Path) -> None:
    path = write_manifest(seg_dir / "manifest.yaml", SEGMENTATION + "decoder: yolo9000\n")
    with pytest.raises(
        DecoderError, match="'yolo9000' is not a built-in decoder; the built-ins are"
    ):
        load_model(path)
    path = write_manifest(seg_dir / "manifest.yaml", SEGMENTATION + "decoder: yolov8\n")
    with pytest.raises(
        DecoderError, match=r"'yolov8' decodes detection outputs.*segmentation_logits"
    ):
        load_model(path)


def test_typed_loaders_check_the_role(seg_dir: Path) -> None:
    path = write_manifest(seg_dir / "manifest.yaml", SEGMENTATION)
    assert load_segmentation_model(path).name == seg_dir.name
    with pytest.raises(ModelError, match="role is image_segmentation, but a DetectionModel"):
        load_detection_model(path)
    with pytest.raises(ModelError, match="but a LidarSegmentationModel was asked for"):
        load_lidar_segmentation_model(path)
