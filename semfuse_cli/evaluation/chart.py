"""The PNG bar chart of ``report.png``: per-class IoU per source, drawn with OpenCV.

OpenCV is already a dependency and a grouped horizontal bar chart needs only rectangles,
lines and upright text, so no plotting library is added. One panel per subset (all points,
and in camera FoV when recorded); one row per class with a defined IoU, then the paper-class
mean and the all-class mIoU; one bar per source.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from semfuse_cli._arrays import U8
from semfuse_cli.evaluation.errors import EvaluationError
from semfuse_cli.evaluation.report import EvaluationReport, IoUScores
from semfuse_cli.evaluation.tables import class_ids_present

#: Bar colours per source (BGR, the "tab10" palette), cycled when there are more sources.
_PALETTE: tuple[tuple[int, int, int], ...] = (
    (180, 119, 31),
    (14, 127, 255),
    (44, 160, 44),
    (40, 39, 214),
    (189, 103, 148),
    (75, 86, 140),
    (194, 119, 227),
    (127, 127, 127),
    (34, 189, 188),
    (207, 190, 23),
)
_BAR = 12  # bar height, px
_GAP = 10  # space between class groups, px
_LEFT = 150  # room for the class names, px
_PANEL = 420  # width of 100 % IoU, px
_RIGHT = 60  # room for the value labels, px
_TOP = 80  # title and legend, px
_BOTTOM = 40  # axis labels, px
_FONT_SCALE = 0.42


def render_iou_chart(report: EvaluationReport) -> bytes:
    """The chart as PNG bytes (white background, one panel per subset).

    Raises:
        EvaluationError: OpenCV cannot encode the image.
    """
    import cv2

    rows = _rows(report)
    panels = [("all points", False)]
    if report.clouds_with_fov:
        panels.append(("in camera FoV", True))
    group = _BAR * len(report.sources) + _GAP
    height = _TOP + group * len(rows) + _BOTTOM
    panel_width = _LEFT + _PANEL + _RIGHT
    image = np.full((height, panel_width * len(panels), 3), 255, dtype=np.uint8)
    _text(image, "IoU per class (%)", (10, 22), scale=0.6, thickness=1)
    _legend(image, report, y=48)
    for p, (title, fov) in enumerate(panels):
        x0 = p * panel_width + _LEFT
        _text(image, title, (x0, _TOP - 8), scale=0.5)
        _axis(image, x0, height)
        # A rule between the classes and the two means below them.
        rule_y = _TOP + (len(rows) - 2) * group - _GAP // 2
        cv2.line(image, (p * panel_width + 8, rule_y), (x0 + _PANEL, rule_y), (160, 160, 160), 1)
        for r, (label, value_of) in enumerate(rows):
            y = _TOP + r * group
            _text(image, label, (p * panel_width + 8, y + group // 2 + 2))
            for s, source in enumerate(report.sources):
                subset = source.in_fov if fov else source.all_points
                value = math.nan if subset is None else value_of(subset.scores)
                if math.isnan(value):
                    continue
                top = y + s * _BAR
                right = x0 + round(_PANEL * value)
                color = _PALETTE[s % len(_PALETTE)]
                cv2.rectangle(image, (x0, top), (max(right, x0 + 1), top + _BAR - 2), color, -1)
                _text(image, f"{100 * value:.1f}", (right + 4, top + _BAR - 3), scale=0.34)
    ok, png = cv2.imencode(".png", image)
    if not ok:
        raise EvaluationError("OpenCV could not encode the IoU chart as PNG.")
    return bytes(png.tobytes())


#: A chart row: its label and how to read its value from a subset's scores.
_Row = tuple[str, Callable[[IoUScores], float]]


def _class_iou(class_id: int) -> Callable[[IoUScores], float]:
    return lambda scores: float(scores.iou[class_id])


def _rows(report: EvaluationReport) -> list[_Row]:
    rows: list[_Row] = [(report.class_names[i], _class_iou(i)) for i in class_ids_present(report)]
    rows.append(("Mean (paper)", lambda scores: scores.paper_miou))
    rows.append(("mIoU (all)", lambda scores: scores.miou))
    return rows


def _legend(image: U8, report: EvaluationReport, y: int) -> None:
    import cv2

    x = 10
    for s, source in enumerate(report.sources):
        color = _PALETTE[s % len(_PALETTE)]
        cv2.rectangle(image, (x, y - 10), (x + 14, y + 2), color, -1)
        _text(image, source.name, (x + 20, y))
        x += 40 + 8 * len(source.name)


def _axis(image: U8, x0: int, height: int) -> None:
    import cv2

    bottom = height - _BOTTOM + 4
    for tick in range(0, 101, 20):
        x = x0 + round(_PANEL * tick / 100)
        cv2.line(image, (x, _TOP - 2), (x, bottom), (225, 225, 225), 1)
        _text(image, str(tick), (x - 8, bottom + 16), scale=0.38)
    cv2.line(image, (x0, _TOP - 2), (x0, bottom), (0, 0, 0), 1)


def _text(
    image: U8,
    text: str,
    origin: tuple[int, int],
    scale: float = _FONT_SCALE,
    thickness: int = 1,
) -> None:
    import cv2

    cv2.putText(
        image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), thickness, cv2.LINE_AA
    )
