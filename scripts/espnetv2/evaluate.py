"""The Cityscapes-sample agreement of a segmentation model (no torch needed): the protocol
of the segmentation tests (``tests/models/test_models_litert.py``, ``test_models_espnetv2.py``)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import SegmentationModel
from semfuse_cli.models.decoding import ClassProbabilities
from semfuse_cli.models.preprocess import prepare_image
from semfuse_cli.taxonomy import load_taxonomy


def cityscapes_frame(shared: Path) -> tuple[ImageFrame, np.ndarray]:
    """``shared/cityscapes_segmentation.bmp`` as an RGB frame, and its reference mask's
    trainIds ``(H, W)``."""
    pixels = np.asarray(cv2.imread(str(shared / "cityscapes_segmentation.bmp")))[..., ::-1]
    mask = np.asarray(cv2.imread(str(shared / "cityscapes_segmentation_mask.bmp")))[:, :, 0]
    return ImageFrame(0, "camera", np.ascontiguousarray(pixels), "rgb8", "rgb8"), mask


def cityscapes_agreement(model: SegmentationModel, shared: Path) -> tuple[float, float]:
    """Shares of ``shared/cityscapes_segmentation.bmp``'s pixels whose argmax equals the
    reference mask's trainId: over the model's own classes, and over the fused classes
    (both mapped by the ``cityscapes`` label map)."""
    frame, mask = cityscapes_frame(shared)
    prepared = prepare_image(frame, model.spec)
    decoded = model.decode(model.run(prepared.tensor))
    assert isinstance(decoded, ClassProbabilities)
    own = prepared.geometry.scores_to_image(np.moveaxis(decoded.probabilities, 0, -1))
    lut = np.asarray(load_taxonomy().label_map("cityscapes").lut)
    fused = model.predict(frame).argmax(-1)
    return float(np.mean(own.argmax(-1) == mask)), float(np.mean(fused == lut[mask]))
