"""The decoder contract: raw ONNX outputs in, model-space results out.

A decoder is any function

    def decode(outputs: Mapping[str, np.ndarray], context: DecodeContext) -> Decoded

where ``outputs`` holds every graph output by name (in graph order) and ``Decoded`` is one
of the three records below. Decoders only read tensor layouts: they work in the model's own
class indices and in *network-input* pixels. semfuse then maps classes to the fused
taxonomy (``labels.py``), applies the score thresholds and undoes the resize/letterbox.
Built-in decoders live in ``registry.py``; a manifest names a user decoder as
``package.module:function`` (see docs/models.md, "User decoders").
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, I64
from semfuse_cli.models.errors import DecoderError


@dataclass(frozen=True, slots=True)
class DecodeContext:
    """What a decoder may need besides the outputs.

    Attributes:
        role: the model's role (``image_segmentation``, ``detection``, ``lidar_segmentation``).
        input_width: network input width in pixels (range-image columns for LiDAR).
        input_height: network input height in pixels (range-image rows for LiDAR).
        num_classes: ``K``, the model classes the label map covers.
        params: the manifest's ``decoder.params``.
        score_threshold: the lowest score any class keeps (detection; 0 otherwise); a
            decoder may drop lower-scoring candidates before NMS.
        nms_iou_threshold: IoU above which NMS suppresses a box.
        max_detections: at most this many boxes are kept.
        class_agnostic_nms: NMS across classes instead of per class.
        manifest_path: the manifest, for error messages.
    """

    role: str
    input_width: int
    input_height: int
    num_classes: int
    params: Mapping[str, Any] = field(default_factory=dict)
    score_threshold: float = 0.0
    nms_iou_threshold: float = 0.45
    max_detections: int = 100
    class_agnostic_nms: bool = False
    manifest_path: Path = Path("manifest.yaml")


@dataclass(frozen=True, slots=True, eq=False)
class ClassProbabilities:
    """``probabilities (K, h, w) float32``: per-pixel probabilities over the model's classes
    (sum 1 over K), on an ``h x w`` grid covering the whole network input."""

    probabilities: F32


@dataclass(frozen=True, slots=True, eq=False)
class ClassLabels:
    """``labels (h, w) int64``: one model class index per pixel (an arg-max label map), on
    an ``h x w`` grid covering the whole network input. ``confidence`` is the probability
    given to that class when it is turned into scores (the rest is shared evenly)."""

    labels: I64
    confidence: float = 1.0


@dataclass(frozen=True, slots=True, eq=False)
class BoxDetections:
    """Detections after NMS, in the model's classes and network-input pixels.

    ``boxes (M, 4) float32`` as ``x_min, y_min, x_max, y_max``; ``class_ids (M,) int64``
    model class indices; ``scores (M,) float32`` in ``[0, 1]``.
    """

    boxes: F32
    class_ids: I64
    scores: F32


Decoded = ClassProbabilities | ClassLabels | BoxDetections
Decoder = Callable[[Mapping[str, NDArray[Any]], DecodeContext], Decoded]


def pick_output(
    outputs: Mapping[str, NDArray[Any]],
    context: DecodeContext,
    param: str,
    names: Sequence[str] = (),
    position: int = 0,
) -> NDArray[Any]:
    """The output named by ``context.params[param]``, else the first of ``names`` present,
    else the output at ``position`` in graph order.

    Raises:
        DecoderError: the named output does not exist, or there are too few outputs.
    """
    available = ", ".join(f"{k} {tuple(v.shape)}" for k, v in outputs.items())
    chosen = context.params.get(param)
    if chosen is not None:
        if chosen not in outputs:
            raise DecoderError(
                f"{context.manifest_path}: decoder.params.{param} names output '{chosen}', "
                f"but the model's outputs are {available}."
            )
        return outputs[chosen]
    for name in names:
        if name in outputs:
            return outputs[name]
    values = list(outputs.values())
    if position >= len(values):
        raise DecoderError(
            f"{context.manifest_path}: the decoder needs output #{position} ({param}) but the "
            f"model has only {available}; name it in decoder.params.{param}."
        )
    return values[position]


def drop_batch(array: NDArray[Any], rank: int, what: str, context: DecodeContext) -> NDArray[Any]:
    """``array`` without leading batch axes of size 1, which must leave ``rank`` axes."""
    while array.ndim > rank and array.shape[0] == 1:
        array = array[0]
    if array.ndim != rank:
        raise DecoderError(
            f"{context.manifest_path}: {what} has shape {tuple(array.shape)}; expected "
            f"{rank} axes after a batch axis of 1. Check decoder.name and the output names."
        )
    return array


def empty_detections() -> BoxDetections:
    """No detections."""
    return BoxDetections(
        boxes=np.zeros((0, 4), np.float32),
        class_ids=np.zeros(0, np.int64),
        scores=np.zeros(0, np.float32),
    )
