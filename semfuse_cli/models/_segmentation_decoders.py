"""Built-in decoders for dense outputs (image and range-image segmentation).

Accepted output shapes: ``(1, K, h, w)`` / ``(K, h, w)`` (``layout: nchw``, the default) or
``(1, h, w, K)`` / ``(h, w, K)`` (``layout: nhwc``) for logits and probabilities; label maps
``(1, 1, h, w)``, ``(1, h, w)`` or ``(h, w)`` of integer (or integral float) class indices.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32
from semfuse_cli._opencv import maximum
from semfuse_cli.models.decoding import (
    ClassLabels,
    ClassProbabilities,
    DecodeContext,
    drop_batch,
    pick_output,
)
from semfuse_cli.models.errors import DecoderError

#: Floor of the max-shifted logits before the soft-max. Below about -87, ``exp`` in float32
#: is subnormal (or 0), and every later operation on a subnormal costs an x86 core 10-100x
#: its normal time: on the bundled LiDAR model's range images 2 % of the probabilities
#: were subnormal, enough to make the decode several times slower. Probabilities at
#: the floor are at least ``e^-60 / K`` (about 1e-27): no label, entropy or map update
#: changes with them.
LOGIT_FLOOR = -60.0


def class_first_scores(outputs: Mapping[str, NDArray[Any]], context: DecodeContext) -> F32:
    scores = drop_batch(pick_output(outputs, context, "output"), 3, "the score output", context)
    layout = context.params.get("layout", "nchw")
    if layout == "nhwc":
        scores = np.moveaxis(scores, -1, 0)
    elif layout != "nchw":
        raise DecoderError(
            f"{context.manifest_path}: decoder.params.layout is '{layout}'; use nchw or nhwc."
        )
    return np.asarray(scores, dtype=np.float32)


def segmentation_logits(
    outputs: Mapping[str, NDArray[Any]], context: DecodeContext
) -> ClassProbabilities:
    """Soft-max over the class axis of ``(1, K, h, w)`` logits (each logit at least
    :data:`LOGIT_FLOOR` below the pixel's largest).

    Params: ``temperature`` (default 1) divides the logits first: above 1 for a model whose
    soft-max is over-confident, as quantized models with a coarse output scale are.
    ``align_corners`` (default false) says the logit grid's corner cells sit on the input's
    corner pixels (TensorFlow's ``align_corners=True`` resizing, DeepLab's convention); the
    logits are then resampled onto the half-pixel grid the rest of semfuse assumes.
    """
    logits = class_first_scores(outputs, context)
    temperature = float(context.params.get("temperature", 1.0))
    if not temperature > 0:
        raise DecoderError(
            f"{context.manifest_path}: decoder.params.temperature is {temperature}; use > 0."
        )
    if temperature != 1.0:
        logits = logits / np.float32(temperature)
    if context.params.get("align_corners", False):
        logits = align_corners_to_half_pixel(logits, context.input_width, context.input_height)
    # Subtracting the per-pixel maximum keeps exp() finite for large logits. OpenCV's exp
    # is ~3x faster than numpy's in float32, within 2.4e-7 of it on the probabilities.
    top = logits.max(axis=0, keepdims=True)
    _check_finite(top, "logits", context)  # the maximum is NaN or inf where any logit is
    shifted = np.ascontiguousarray(logits - top, dtype=np.float32)
    flat = shifted.reshape(shifted.shape[0], -1)
    maximum(flat, LOGIT_FLOOR, out=flat)  # no subnormal probabilities (see LOGIT_FLOOR)
    cv2.exp(flat, dst=flat)
    shifted /= shifted.sum(axis=0, keepdims=True)
    return ClassProbabilities(shifted)


def align_corners_to_half_pixel(scores: F32, input_width: int, input_height: int) -> F32:
    """``(K, h, w)`` scores whose corner cells sit on the input's corner pixels, resampled
    onto the same-sized grid whose cells tile the input (cell ``j`` centred on input pixel
    coordinate ``(j + 0.5) * W / w - 0.5``)."""
    _, h, w = scores.shape

    def axis(cells: int, size: int) -> tuple[float, float]:
        if cells < 2 or size < 2:
            return 1.0, 0.0
        ratio = (cells - 1) / (size - 1)
        return size / cells * ratio, (0.5 * size / cells - 0.5) * ratio

    ax, bx = axis(w, input_width)
    ay, by = axis(h, input_height)
    warp = np.array([[ax, 0.0, bx], [0.0, ay, by]], dtype=np.float64)
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    planes = [
        cv2.warpAffine(plane, warp, (w, h), flags=flags, borderMode=cv2.BORDER_REPLICATE)
        for plane in np.ascontiguousarray(scores, dtype=np.float32)
    ]
    return np.stack(planes).astype(np.float32, copy=False)


def segmentation_probabilities(
    outputs: Mapping[str, NDArray[Any]], context: DecodeContext
) -> ClassProbabilities:
    """``(1, K, h, w)`` probabilities, renormalized over K (guards against rounding and
    sigmoid outputs); negative values are clipped to 0."""
    probs = np.clip(class_first_scores(outputs, context), 0.0, None)
    total = probs.sum(axis=0, keepdims=True)
    _check_finite(total, "probabilities", context)  # the sum is not finite where one is not
    k = probs.shape[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        probs = np.where(total > 0, probs / total, np.float32(1.0 / k))
    return ClassProbabilities(probs.astype(np.float32, copy=False))


def segmentation_labels(outputs: Mapping[str, NDArray[Any]], context: DecodeContext) -> ClassLabels:
    """A ``(1, h, w)`` label map of model class indices (arg-max already taken)."""
    labels = drop_batch(pick_output(outputs, context, "output"), 2, "the label output", context)
    confidence = float(context.params.get("confidence", 1.0))
    if not 0.0 < confidence <= 1.0:
        raise DecoderError(
            f"{context.manifest_path}: decoder.params.confidence is {confidence}; use (0, 1]."
        )
    if labels.dtype.kind == "f":
        labels = np.rint(labels)
    return ClassLabels(labels.astype(np.int64), confidence=confidence)


def _check_finite(summary: F32, what: str, context: DecodeContext) -> None:
    """Raise when a per-pixel maximum or sum is not finite: a NaN or inf in the model's
    output (the soft-max and the clipping would hide it as a uniform pixel)."""
    if not np.isfinite(summary).all():
        bad = int(np.count_nonzero(~np.isfinite(summary)))
        raise DecoderError(
            f"{context.manifest_path}: the model's {what} are NaN or infinite at {bad} of "
            f"{summary.size} pixels; check the model (its weights, its input) and its output."
        )
