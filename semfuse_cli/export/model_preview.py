"""One model on one image, drawn: what ``semfuse models predict`` writes.

A segmentation model's fused labels are blended over the image with a legend of the classes
it painted; a detection model's boxes are drawn with their fused class and score. The image
is read as a camera would give it: colour files as RGB, grey 8- or 16-bit files as mono
(a 16-bit thermal PNG goes through the manifest's AGC like a raw thermal frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from semfuse_cli.export import overlay
from semfuse_cli.export.errors import ExportInputError
from semfuse_cli.frames import ImageFrame
from semfuse_cli.io.atomic import write_bytes_atomic
from semfuse_cli.models import DetectionModel, SegmentationModel, load_model
from semfuse_cli.taxonomy import Taxonomy, load_taxonomy


@dataclass(frozen=True, slots=True)
class Preview:
    """What the model found: one ``class: share or count`` line per fused class, best first."""

    model: str
    role: str
    lines: tuple[str, ...]
    out: Path


def read_image(path: Path) -> ImageFrame:
    """An image file as the frame a camera driver would give (RGB or mono, 8 or 16 bit).

    Raises:
        ExportInputError: the file does not exist or is no image OpenCV reads.
    """
    if not path.is_file():
        raise ExportInputError(f"{path} does not exist; give an image file (PNG, JPEG, BMP).")
    pixels = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if pixels is None:
        raise ExportInputError(f"{path} is not an image OpenCV can read (PNG, JPEG, BMP, TIFF).")
    if pixels.ndim == 3 and pixels.shape[2] == 4:
        pixels = cv2.cvtColor(pixels, cv2.COLOR_BGRA2BGR)
    if pixels.ndim == 3:
        rgb = np.ascontiguousarray(pixels[:, :, ::-1])
        if rgb.dtype != np.uint8:
            rgb = np.asarray(cv2.convertScaleAbs(rgb, alpha=255.0 / max(float(rgb.max()), 1.0)))
        return ImageFrame(0, path.stem, rgb, "rgb8", "rgb8")
    encoding = "mono16" if pixels.dtype == np.uint16 else "mono8"
    return ImageFrame(0, path.stem, np.ascontiguousarray(pixels), encoding, encoding)


def predict_image(
    manifest: Path, image: Path, out: Path, taxonomy: Taxonomy | None = None
) -> Preview:
    """Run the model of ``manifest`` on ``image`` and write the drawing to ``out`` (PNG).

    Raises:
        ExportInputError: the image cannot be read, or the model is a LiDAR model.
        ModelError: the model cannot be loaded or run.
    """
    taxonomy = taxonomy or load_taxonomy()
    model = load_model(manifest, taxonomy=taxonomy)
    frame = read_image(image)
    base = overlay.to_display_rgb(np.asarray(frame.pixels))
    names = list(taxonomy.names)
    colours = taxonomy.color_lut()
    if isinstance(model, SegmentationModel):
        labels = overlay.scores_to_labels(model.predict(frame))
        drawn = overlay.blend(base, overlay.colorize_labels(labels, colours), 0.5)
        counts = np.bincount(labels.ravel(), minlength=256)[: len(names)]
        order = [int(c) for c in np.argsort(-counts) if counts[c] > 0]
        drawn = overlay.append_legend(
            drawn, overlay.legend([names[c] for c in order], colours[order], drawn.shape[1])
        )
        lines = tuple(
            f"{names[c]}: {100.0 * counts[c] / labels.size:.1f} % of pixels" for c in order
        )
    elif isinstance(model, DetectionModel):
        dets = model.predict(frame)
        drawn = overlay.draw_detections(base, dets, names, colours)
        found = np.bincount(dets.class_ids, minlength=len(names))
        best = [float(dets.scores[dets.class_ids == c].max(initial=0.0)) for c in range(len(names))]
        lines = tuple(
            f"{names[c]}: {found[c]} box(es), best score {best[c]:.2f}"
            for c in np.argsort(-found)
            if found[c] > 0
        ) or ("no detection above the manifest's score thresholds",)
    else:
        raise ExportInputError(
            f"{manifest} is a {model.manifest.role} model; models predict runs image models "
            "(image_segmentation, detection). Check a LiDAR model with: semfuse models check."
        )
    ok, png = cv2.imencode(".png", np.ascontiguousarray(drawn[:, :, ::-1]))
    if not ok:
        raise ExportInputError(f"OpenCV could not encode the drawing of {image} as PNG.")
    write_bytes_atomic(out, png.tobytes())
    return Preview(model.manifest.name, model.manifest.role, lines, out)
