"""ONNX models: runtime, manifests, pre- and post-processing (paper Sec. III-B).

A model is an ``.onnx`` file plus a YAML manifest beside it (role, input layout and
normalization, output decoder, label map to the fused taxonomy, thresholds); see
``docs/models.md``. Typical use::

    model = load_model("models/yolo/manifest.yaml", RuntimeConfig(intra_op_num_threads=2))
    detections = model.predict(image_frame)        # DetectionModel -> Detections

    lidar = load_lidar_segmentation_model("salsanext.onnx")
    lidar = lidar.adapted(lidar.statistics(scans))  # z / intensity statistics of this log
    scores = lidar.predict(scan)                    # (N, C) float32
"""

from __future__ import annotations

from pathlib import Path

from semfuse_cli.geometry.range_image import RangeImage, build_range_image
from semfuse_cli.models.catalog import (
    BUNDLED_DIR,
    LatencyStats,
    ModelCheckReport,
    ModelSummary,
    check_model,
    list_models,
)
from semfuse_cli.models.decoding import (
    BoxDetections,
    ClassLabels,
    ClassProbabilities,
    DecodeContext,
    Decoded,
    Decoder,
)
from semfuse_cli.models.errors import (
    DecoderError,
    InferenceError,
    ManifestError,
    ModelError,
    ProviderError,
)
from semfuse_cli.models.lidar_input import (
    ChannelStatistics,
    ChannelStatisticsAccumulator,
    Normalization,
    backproject_scores,
    channel_statistics,
    range_image_tensor,
)
from semfuse_cli.models.manifest import ModelManifest, find_manifest, load_manifest
from semfuse_cli.models.model import (
    DetectionModel,
    LidarSegmentationModel,
    Model,
    SegmentationModel,
    load_model,
)
from semfuse_cli.models.registry import BUILTIN_DECODERS
from semfuse_cli.models.runtime import RuntimeConfig, TensorInfo
from semfuse_cli.models.thermal import AgcParams, agc_to_uint8
from semfuse_cli.taxonomy import Taxonomy


def _load_as(
    cls: type[Model], path: Path | str, runtime: RuntimeConfig | None, taxonomy: Taxonomy | None
) -> Model:
    model = load_model(path, runtime, taxonomy)
    if not isinstance(model, cls):
        raise ModelError(
            f"{model.manifest.path}: the model's role is {model.manifest.role}, but a "
            f"{cls.__name__} was asked for; use a model of the right role."
        )
    return model


def load_segmentation_model(
    path: Path | str, runtime: RuntimeConfig | None = None, taxonomy: Taxonomy | None = None
) -> SegmentationModel:
    """:func:`load_model` for an ``image_segmentation`` model (ModelError otherwise)."""
    model = _load_as(SegmentationModel, path, runtime, taxonomy)
    assert isinstance(model, SegmentationModel)
    return model


def load_detection_model(
    path: Path | str, runtime: RuntimeConfig | None = None, taxonomy: Taxonomy | None = None
) -> DetectionModel:
    """:func:`load_model` for a ``detection`` model (ModelError otherwise)."""
    model = _load_as(DetectionModel, path, runtime, taxonomy)
    assert isinstance(model, DetectionModel)
    return model


def load_lidar_segmentation_model(
    path: Path | str, runtime: RuntimeConfig | None = None, taxonomy: Taxonomy | None = None
) -> LidarSegmentationModel:
    """:func:`load_model` for a ``lidar_segmentation`` model (ModelError otherwise)."""
    model = _load_as(LidarSegmentationModel, path, runtime, taxonomy)
    assert isinstance(model, LidarSegmentationModel)
    return model


__all__ = [
    "BUILTIN_DECODERS",
    "BUNDLED_DIR",
    "AgcParams",
    "BoxDetections",
    "ChannelStatistics",
    "ChannelStatisticsAccumulator",
    "ClassLabels",
    "ClassProbabilities",
    "DecodeContext",
    "Decoded",
    "Decoder",
    "DecoderError",
    "DetectionModel",
    "InferenceError",
    "LatencyStats",
    "LidarSegmentationModel",
    "ManifestError",
    "Model",
    "ModelCheckReport",
    "ModelError",
    "ModelManifest",
    "ModelSummary",
    "Normalization",
    "ProviderError",
    "RangeImage",
    "RuntimeConfig",
    "SegmentationModel",
    "TensorInfo",
    "agc_to_uint8",
    "backproject_scores",
    "build_range_image",
    "channel_statistics",
    "check_model",
    "find_manifest",
    "list_models",
    "load_detection_model",
    "load_lidar_segmentation_model",
    "load_manifest",
    "load_model",
    "load_segmentation_model",
    "range_image_tensor",
]
