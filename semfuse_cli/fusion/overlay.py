"""Colour overlays of label images (the fused segmentation video of the paper's Fig. 6)."""

from __future__ import annotations

import cv2
import numpy as np

from semfuse_cli._arrays import U8
from semfuse_cli.fusion.errors import FusionInputError
from semfuse_cli.taxonomy import Taxonomy


def overlay_labels(image: U8, labels: U8, taxonomy: Taxonomy, opacity: float = 0.5) -> U8:
    """``(H, W, 3) uint8``: ``(1 - opacity) * image + opacity * colour(labels)``.

    Unlabeled pixels (the taxonomy's ``unlabeled_id``) keep the image.
    """
    if not 0.0 <= opacity <= 1.0:
        raise FusionInputError(f"opacity must lie in [0, 1], got {opacity}.")
    base = np.asarray(image, dtype=np.uint8)
    if base.ndim == 2:
        base = np.repeat(base[:, :, None], 3, axis=2)
    if base.shape[:2] != labels.shape:
        raise FusionInputError(
            f"the image is {base.shape[1]}x{base.shape[0]} but the labels are "
            f"{labels.shape[1]}x{labels.shape[0]}; overlay the labels on their own frame."
        )
    colours = taxonomy.colorize(labels)
    blended = np.asarray(cv2.addWeighted(base, 1.0 - opacity, colours, opacity, 0.0))
    keep = labels == taxonomy.unlabeled_id
    blended[keep] = base[keep]
    return blended.astype(np.uint8)
