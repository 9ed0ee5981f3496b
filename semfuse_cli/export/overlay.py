"""Images for people to look at: label colours, blended masks, detection boxes, a legend.

All functions are pure array work on ``(H, W, 3) uint8`` RGB images and return new arrays
(inputs are never modified). Per-pixel work is vectorized (lookup tables, OpenCV); only
the K boxes and C legend entries are drawn one by one.

Example::

    tax = load_taxonomy()
    labels = scores_to_labels(fused_scores)                      # (H, W) uint8
    frame = blend(rgb, colorize_labels(labels, tax.color_lut()), 0.5,
                  mask=labels != tax.unlabeled_id)
    frame = draw_detections(frame, detections, tax.names, tax.colors)
    frame = append_legend(frame, legend(tax.names, tax.colors, frame.shape[1]))
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from semfuse_cli._arrays import U8, Array, Bool, Floats
from semfuse_cli.export.errors import ExportInputError
from semfuse_cli.frames import Detections

RgbImage = U8

UNLABELED_ID = 255
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_LEGEND_BACKGROUND = (32, 32, 32)
_LEGEND_TEXT = (255, 255, 255)


def colorize_labels(labels: U8, lut: U8) -> RgbImage:
    """``(..., 3) uint8`` RGB of a ``(...) uint8`` label array through a ``(256, 3)`` table
    (:meth:`Taxonomy.color_lut`, where unlabeled and unknown ids are black)."""
    lab = np.asarray(labels)
    table = np.asarray(lut)
    if lab.dtype != np.uint8:
        raise ExportInputError(f"labels must be uint8 class ids, got dtype {lab.dtype}.")
    if table.shape != (256, 3) or table.dtype != np.uint8:
        raise ExportInputError(
            f"lut must be (256, 3) uint8 (Taxonomy.color_lut()), got {table.shape} {table.dtype}."
        )
    return np.take(table, lab, axis=0)


def blend(
    rgb: RgbImage,
    overlay: RgbImage,
    alpha: float,
    mask: Bool | None = None,
) -> RgbImage:
    """``(1 - alpha) * rgb + alpha * overlay``, rounded, where ``mask`` is True (everywhere
    when None); ``rgb`` unchanged elsewhere.

    Args:
        rgb: ``(H, W, 3) uint8`` base image.
        overlay: ``(H, W, 3) uint8`` image laid over it.
        alpha: overlay weight in ``[0, 1]``.
        mask: ``(H, W) bool`` where to blend, or None.
    """
    base = _check_rgb("rgb", rgb)
    top = _check_rgb("overlay", overlay)
    if top.shape != base.shape:
        raise ExportInputError(
            f"overlay {top.shape} and image {base.shape} must have the same size; resize the "
            "overlay to the image first (cv2.resize with INTER_NEAREST for label images)."
        )
    if not 0.0 <= alpha <= 1.0:
        raise ExportInputError(f"alpha must lie in [0, 1], got {alpha}.")
    mixed = cv2.addWeighted(base, 1.0 - alpha, top, alpha, 0.0)
    if mask is None:
        return np.asarray(mixed, dtype=np.uint8)
    m = np.asarray(mask)
    if m.shape != base.shape[:2] or m.dtype != np.bool_:
        raise ExportInputError(f"mask must be {base.shape[:2]} bool, got {m.shape} {m.dtype}.")
    out = base.copy()
    np.copyto(out, mixed, where=m[:, :, None])
    return out


def scores_to_labels(
    scores: Floats, *, min_score: float = 0.0, unlabeled_id: int = UNLABELED_ID
) -> U8:
    """Labels (argmax) of ``(..., C)`` class scores, as ``(...) uint8``.

    A pixel or point is ``unlabeled_id`` when its best score is below ``min_score``, when
    all its scores are 0 (no information, e.g. outside every camera) or when a score is NaN.
    """
    sc = np.asarray(scores)
    if sc.ndim < 1 or sc.shape[-1] == 0 or sc.dtype.kind != "f":
        raise ExportInputError(f"scores must be a (..., C) float array, got {sc.shape} {sc.dtype}.")
    if sc.shape[-1] > unlabeled_id:
        raise ExportInputError(
            f"{sc.shape[-1]} classes do not fit uint8 labels below unlabeled_id {unlabeled_id}."
        )
    labels = np.argmax(sc, axis=-1).astype(np.uint8)
    # argmax picks the first NaN of a row holding one, so best is NaN there, and NaN
    # compares False: such rows become unlabeled without a separate isnan pass.
    best = np.take_along_axis(sc, labels[..., None].astype(np.intp), axis=-1)[..., 0]
    labeled = (best >= min_score) & (best > 0)
    labels[~labeled] = unlabeled_id
    return np.asarray(labels, dtype=np.uint8)


def draw_detections(
    rgb: RgbImage,
    detections: Detections,
    names: Sequence[str],
    colors: U8,
    thickness: int = 2,
    *,
    font_scale: float = 0.5,
    show_scores: bool = True,
) -> RgbImage:
    """A copy of ``rgb`` with each detection's box and a ``name score`` tag above it.

    Box corners are rounded to the nearest pixel (and clipped to the image) and drawn
    inclusively, lines growing inward: a box ``(10.2, 20.0, 30.0, 40.4)`` with thickness 1
    paints rows 20 and 40 and columns 10 and 30 (thickness 3: rows 20-22 and 38-40, ...).
    The tag sits on a filled strip of the class colour above the box (inside the box when
    there is no room above), in black or white, whichever contrasts more.

    Args:
        rgb: ``(H, W, 3) uint8`` image (grey images: see :func:`to_display_rgb`).
        detections: boxes ``x_min, y_min, x_max, y_max`` in this image's pixels.
        names: class name per fused id.
        colors: ``(C, 3) uint8`` colour per fused id (or a ``(256, 3)`` lut); ids without a
            colour are drawn white.
        thickness: line width in pixels, >= 1.
        font_scale: OpenCV font scale of the tags.
        show_scores: append the score (two decimals) to the class name.
    """
    out = _check_rgb("rgb", rgb).copy()
    table = np.asarray(colors)
    if table.ndim != 2 or table.shape[1] != 3 or table.dtype != np.uint8:
        raise ExportInputError(f"colors must be (C, 3) uint8, got {table.shape} {table.dtype}.")
    if thickness < 1:
        raise ExportInputError(f"thickness must be at least 1 pixel, got {thickness}.")
    raw = np.asarray(detections.boxes, dtype=np.float64).reshape(-1, 4)
    finite = np.asarray(np.isfinite(raw).all(axis=1), dtype=np.bool_)
    boxes = np.rint(np.where(finite[:, None], raw, 0.0)).astype(np.int64)
    h, w = out.shape[:2]
    boxes[:, 0::2] = np.clip(boxes[:, 0::2], 0, w - 1)
    boxes[:, 1::2] = np.clip(boxes[:, 1::2], 0, h - 1)
    for (x0, y0, x1, y1), cid, score, ok in zip(
        boxes.tolist(),
        detections.class_ids.tolist(),
        detections.scores.tolist(),
        finite.tolist(),
        strict=True,
    ):
        if not ok:  # a NaN box from a broken decoder is skipped, not drawn at (0, 0)
            continue
        color = tuple(int(v) for v in table[cid]) if 0 <= cid < len(table) else (255, 255, 255)
        _draw_box(out, (x0, y0, x1, y1), color, thickness)
        name = names[cid] if 0 <= cid < len(names) else f"class {cid}"
        text = f"{name} {score:.2f}" if show_scores else name
        _draw_tag(out, text, (x0, y0), color, font_scale)
    return out


def _draw_box(image: RgbImage, box: Sequence[int], color: tuple[int, ...], t: int) -> None:
    x0, y0, x1, y1 = box
    # Slices rather than cv2.rectangle: OpenCV widens thick lines to odd widths centred on
    # the edge; here a line of exactly t pixels grows inward from the box's outer edge.
    x0, x1 = min(x0, x1), max(x0, x1)
    y0, y1 = min(y0, y1), max(y0, y1)
    image[y0 : min(y0 + t, y1 + 1), x0 : x1 + 1] = color
    image[max(y1 - t + 1, y0) : y1 + 1, x0 : x1 + 1] = color
    image[y0 : y1 + 1, x0 : min(x0 + t, x1 + 1)] = color
    image[y0 : y1 + 1, max(x1 - t + 1, x0) : x1 + 1] = color


def _draw_tag(
    image: RgbImage, text: str, corner: tuple[int, int], color: tuple[int, ...], scale: float
) -> None:
    (tw, th), base = cv2.getTextSize(text, _FONT, scale, 1)
    x0, y0 = corner
    top = y0 - th - base - 2
    if top < 0:  # no room above the box: put the tag inside it
        top = y0
    bottom = top + th + base + 2
    cv2.rectangle(image, (x0, top), (x0 + tw + 2, bottom), color, cv2.FILLED)
    ink = (0, 0, 0) if _luma(color) > 128 else (255, 255, 255)
    cv2.putText(image, text, (x0 + 1, bottom - base - 1), _FONT, scale, ink, 1, cv2.LINE_AA)


def _luma(color: tuple[int, ...]) -> float:
    return 0.299 * color[0] + 0.587 * color[1] + 0.114 * color[2]


def legend(
    names: Sequence[str],
    colors: U8,
    width: int,
    *,
    row_height: int = 20,
    font_scale: float = 0.45,
    min_column_width: int = 120,
) -> RgbImage:
    """A ``(rows * row_height, width, 3) uint8`` strip: one colour swatch and name per class,
    laid out in as many columns as fit ``width``.

    Args:
        names: the class names to show, in order.
        colors: ``(len(names), 3) uint8`` (or longer: a lut) colours.
        width: strip width, normally the frame width.
        row_height: pixels per row.
        font_scale: OpenCV font scale of the names.
        min_column_width: narrowest column (swatch + name) in pixels.
    """
    table = np.asarray(colors)
    if table.ndim != 2 or table.shape[0] < len(names) or table.shape[1] != 3:
        raise ExportInputError(
            f"colors must be (C, 3) uint8 with at least {len(names)} rows, got {table.shape}."
        )
    if width < 1 or row_height < 4:
        raise ExportInputError(
            f"legend needs width >= 1 and row_height >= 4, got {width}, {row_height}."
        )
    columns = max(1, min(len(names), width // min_column_width))
    rows = max(1, -(-len(names) // columns))
    strip = np.empty((rows * row_height, width, 3), dtype=np.uint8)
    strip[:] = _LEGEND_BACKGROUND
    col_w = width // columns
    pad = max(2, row_height // 5)
    for i, name in enumerate(names):
        r, c = divmod(i, columns)
        x, y = c * col_w + pad, r * row_height + pad
        side = row_height - 2 * pad
        color = tuple(int(v) for v in table[i])
        strip[y : y + side, x : x + side] = color
        baseline = (
            r * row_height + (row_height + cv2.getTextSize(name, _FONT, font_scale, 1)[0][1]) // 2
        )
        cv2.putText(
            strip,
            name,
            (x + side + pad, baseline),
            _FONT,
            font_scale,
            _LEGEND_TEXT,
            1,
            cv2.LINE_AA,
        )
    return strip


def append_legend(frame: RgbImage, strip: RgbImage) -> RgbImage:
    """``frame`` with ``strip`` (from :func:`legend`) appended below it."""
    top = _check_rgb("frame", frame)
    bottom = _check_rgb("legend", strip)
    if bottom.shape[1] != top.shape[1]:
        raise ExportInputError(
            f"the legend is {bottom.shape[1]} px wide but the frame {top.shape[1]} px; build "
            "it with legend(..., width=frame.shape[1])."
        )
    return np.vstack([top, bottom])


def to_display_rgb(pixels: Array, *, percentiles: tuple[float, float] = (1, 99)) -> RgbImage:
    """An ``(H, W, 3) uint8`` RGB view of any camera image, for overlays.

    RGB uint8 is returned as is (a copy); grey uint8 is repeated into three channels;
    grey uint16 / float images (thermal, depth) are stretched linearly between the given
    percentiles of their finite values (NaN becomes black).
    """
    img = np.asarray(pixels)
    if img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8:
        return img.copy()
    if img.ndim != 2:
        raise ExportInputError(
            f"expected an (H, W, 3) uint8 RGB or (H, W) grey image, got {img.shape} {img.dtype}."
        )
    if img.dtype == np.uint8:
        grey = img
    elif img.dtype.kind in "uif":
        values = img.astype(np.float32)
        finite = np.isfinite(values)
        if finite.any():
            lo, hi = np.percentile(values[finite], percentiles)
        else:
            lo, hi = 0.0, 1.0
        span = max(float(hi - lo), 1e-6)
        scaled = np.clip((values - lo) * (255.0 / span), 0.0, 255.0)
        grey = np.where(finite, np.rint(scaled), 0.0).astype(np.uint8)
    else:
        raise ExportInputError(f"cannot display an image of dtype {img.dtype}.")
    return np.repeat(grey[:, :, None], 3, axis=2)


def _check_rgb(name: str, image: U8) -> RgbImage:
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        raise ExportInputError(
            f"{name} must be an (H, W, 3) uint8 RGB image, got {arr.shape} {arr.dtype}; "
            "convert grey or 16-bit images with to_display_rgb() first."
        )
    return arr
