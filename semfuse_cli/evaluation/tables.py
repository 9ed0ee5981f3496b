"""Text renderings of a report: the terminal table and ``report.md``.

IoU values are percentages with one decimal, as in the paper's Table II; a class absent
from both ground truth and prediction (NaN) is shown as ``-``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence

import numpy as np

from semfuse_cli._arrays import F64
from semfuse_cli.evaluation.config import PAPER_CLASSES
from semfuse_cli.evaluation.confusion import mean_iou
from semfuse_cli.evaluation.report import EvaluationReport, IoUScores, SourceResult, SubsetResult
from semfuse_cli.taxonomy import Taxonomy

#: Short column headers in the style of Table II ("Build.", "Veg.", ...).
_SHORT = {
    "building": "Build.",
    "road": "Road",
    "vegetation": "Veg.",
    "person": "Pers.",
    "bicycle": "Bike",
    "car": "Car",
    "other_object": "Obj.",
    "sidewalk": "Sidew.",
    "barrier": "Barr.",
    "pole": "Pole",
    "traffic_sign": "Sign",
    "terrain": "Terr.",
    "sky": "Sky",
    "truck": "Truck",
    "water": "Water",
}


def _pct(value: float) -> str:
    return "-" if math.isnan(value) else f"{100.0 * value:.1f}"


def _short(name: str) -> str:
    return _SHORT.get(name, name)


def _grid(
    header: Sequence[str], rows: Sequence[Sequence[str]], markdown: bool, text_columns: int = 1
) -> list[str]:
    """Columns padded to equal width; the first ``text_columns`` left-aligned, numbers right."""
    widths = [max(len(r[i]) for r in (header, *rows)) for i in range(len(header))]
    left = [i < text_columns for i in range(len(header))]

    def line(cells: Sequence[str]) -> str:
        parts = [
            c.ljust(w) if is_text else c.rjust(w)
            for c, w, is_text in zip(cells, widths, left, strict=True)
        ]
        return ("| " + " | ".join(parts) + " |") if markdown else "  ".join(parts)

    if markdown:
        marks = [
            "-" * (w + 2) if is_text else "-" * (w + 1) + ":"
            for w, is_text in zip(widths, left, strict=True)
        ]
        rule = "|" + "|".join(marks) + "|"
    else:
        rule = "  ".join("-" * w for w in widths)
    return [line(header), rule, *(line(r) for r in rows)]


def _subsets(
    sources: Iterable[SourceResult], fov: bool
) -> Iterator[tuple[SourceResult, SubsetResult]]:
    """Each source with its points in the FoV (or all of them); sources without them skipped."""
    for source in sources:
        subset = source.in_fov if fov else source.all_points
        if subset is not None:
            yield source, subset


def _iou_table(
    report: EvaluationReport,
    fov: bool,
    class_ids: Sequence[int],
    markdown: bool,
) -> list[str]:
    """Rows = sources, columns = classes + paper mIoU + mIoU over all classes."""
    names = [report.class_names[i] for i in class_ids]
    header = ["source", *(_short(n) for n in names), "Mean", "mIoU(all)", "points"]
    rows = []
    # In the FoV, a rig's cameras follow, each scored in its own FoV.
    for source, subset in _subsets((*report.sources, *(report.cameras if fov else ())), fov):
        s = subset.scores
        ious = (_pct(float(s.iou[i])) for i in class_ids)
        rows.append([source.name, *ious, _pct(s.paper_miou), _pct(s.miou), str(s.counts.evaluated)])
    return _grid(header, rows, markdown)


def table_ii(
    rows: Sequence[tuple[str, F64]],
    taxonomy: Taxonomy,
    classes: Sequence[str] = PAPER_CLASSES,
) -> str:
    """A Markdown table in the layout of the paper's Table II (IoU in percent, one decimal).

    ``rows`` are ``(method, iou (C,))``; Mean is over the shown ``classes``, skipping NaN
    (a class absent from the data); absent classes show ``–``.
    """
    ids = [taxonomy.id_of(name) for name in classes]
    head = "| Segmentation Method | " + " | ".join(_short(n) for n in classes) + " | Mean |"
    lines = [head, "|---|" + "---:|" * (len(classes) + 1)]
    for name, iou in rows:
        values = [*(float(iou[i]) for i in ids), mean_iou(iou, ids)]
        cells = ["–" if math.isnan(v) else f"{100.0 * v:.1f}" for v in values]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _paper_ids(report: EvaluationReport) -> list[int]:
    return [report.class_names.index(n) for n in report.paper_classes]


def format_table(report: EvaluationReport) -> str:
    """The paper's Table II for the terminal: per-class IoU (%) of the paper classes, their
    mean, the mean over all classes and the evaluated points, for all points and, when the
    clouds record it, inside the camera's field of view."""
    ids = _paper_ids(report)
    lines = [
        f"IoU (%) of {report.num_clouds} clouds ({report.num_points} points) against "
        f"{report.ground_truth or 'the annotated map'} "
        f"({report.num_voxels} voxels of {report.voxel_size:g} m)",
        "",
        "all points",
        *_iou_table(report, False, ids, markdown=False),
    ]
    if report.clouds_with_fov:
        lines += ["", "in camera FoV", *_iou_table(report, True, ids, markdown=False)]
    else:
        lines += ["", "in camera FoV: not recorded (the clouds have no in_fov property)"]
    return "\n".join(lines)


def _counts_table(report: EvaluationReport) -> list[str]:
    header = [
        "source",
        "subset",
        "clouds",
        "points",
        "evaluated",
        "outside map",
        "unlabeled GT",
        "no prediction",
        "accuracy %",
    ]
    rows = []
    for source in report.sources:
        for label, subset in (("all", source.all_points), ("FoV", source.in_fov)):
            if subset is None:
                continue
            c = subset.scores.counts
            rows.append(
                [
                    source.name,
                    label,
                    str(source.num_clouds),
                    str(c.total),
                    str(c.evaluated),
                    str(c.outside_map),
                    str(c.unlabeled_gt),
                    str(c.unpredicted),
                    _pct(subset.scores.accuracy),
                ]
            )
    return _grid(header, rows, markdown=True, text_columns=2)


def _distance_table(report: EvaluationReport, fov: bool) -> list[str]:
    _, first = next(_subsets(report.sources, fov))
    labels = [b.label for b in first.distance_bins]
    header = [
        "source",
        *(f"{label} mIoU" for label in labels),
        *(f"{label} pts" for label in labels),
    ]
    rows = []
    for source, subset in _subsets(report.sources, fov):
        bins = subset.distance_bins
        mious = [_pct(b.scores.paper_miou) for b in bins]
        points = [str(b.scores.counts.evaluated) for b in bins]
        rows.append([source.name, *mious, *points])
    return _grid(header, rows, markdown=True)


def _per_bin_classes(report: EvaluationReport, source: SourceResult) -> list[str]:
    header = ["distance", *(_short(n) for n in report.class_names), "Mean", "mIoU(all)"]
    ids = range(len(report.class_names))
    rows = [
        [
            b.label,
            *(_pct(float(b.scores.iou[i])) for i in ids),
            _pct(b.scores.paper_miou),
            _pct(b.scores.miou),
        ]
        for b in source.all_points.distance_bins
    ]
    return _grid(header, rows, markdown=True)


def _confusion_table(report: EvaluationReport, scores: IoUScores) -> list[str]:
    names = [_short(n) for n in report.class_names]
    header = ["GT \\ pred", *names, "(none)", "IoU %"]
    rows = []
    for i, name in enumerate(names):
        row = scores.confusion[i]
        if not row.any() and not scores.confusion[:, i].any():
            continue  # a class absent from both sides adds an all-zero line
        rows.append([name, *(str(int(v)) for v in row), _pct(float(scores.iou[i]))])
    return _grid(header, rows, markdown=True)


def _bullets(report: EvaluationReport) -> list[str]:
    gt = report.ground_truth or "(in memory)"
    where_size = report.voxel_size_source.replace("_", " ")
    run = report.run_dir or "(in memory)"
    present = ", ".join(
        f"{n} {int(v)}" for n, v in zip(report.class_names, report.gt_voxels, strict=True) if v
    )
    return [
        f"- run: `{run}`, {report.num_clouds} clouds, {report.num_points} points",
        f"- ground truth: `{gt}`, label set `{report.label_set}`, {report.num_voxels} voxels "
        f"of {report.voxel_size:g} m (voxel size from {where_size})",
        f"- ground-truth voxels per class: {present or 'none labelled'}",
        f"- clouds with `in_fov`: {report.clouds_with_fov}, with `range`: "
        f"{report.clouds_with_range}",
        f"- semfuse {report.semfuse_version}",
    ]


def format_markdown(report: EvaluationReport) -> str:
    """``report.md``: Table II for all points and in the camera FoV (paper classes, then all
    classes), point counts, IoU by distance, and the confusion matrix of the fused source."""
    paper = _paper_ids(report)
    every = list(range(len(report.class_names)))
    fov = report.clouds_with_fov > 0
    primary = report.primary
    out = [
        "# Semantic evaluation",
        "",
        *_bullets(report),
        "",
        "IoU = TP / (TP + FP + FN) per class, in %, accumulated over all clouds; each point's "
        "label is compared with the annotated voxel it falls in. `-`: class absent from both "
        "ground truth and prediction (not averaged). Mean: over the paper's classes "
        f"({', '.join(report.paper_classes)}); mIoU(all): over every class.",
    ]

    def section(title: str, body: list[str]) -> None:
        out.extend(["", f"## {title}", "", *body])

    section("Table II: all points", _iou_table(report, False, paper, True))
    if fov:
        section("Table II: in camera FoV", _iou_table(report, True, paper, True))
    section("All classes: all points", _iou_table(report, False, every, True))
    if fov:
        section("All classes: in camera FoV", _iou_table(report, True, every, True))
    section("Points", _counts_table(report))
    if report.clouds_with_range:
        section("Paper-class mIoU by distance: all points", _distance_table(report, False))
        if fov:
            section("Paper-class mIoU by distance: in camera FoV", _distance_table(report, True))
        section(f"IoU by distance: {primary.name}, all points", _per_bin_classes(report, primary))
    else:
        out.extend(["", "IoU by distance: not available (the clouds have no `range` property)."])
    section(
        f"Confusion matrix: {primary.name}, all points (rows ground truth, columns prediction)",
        _confusion_table(report, primary.all_points.scores),
    )
    if primary.in_fov is not None:
        section(
            f"Confusion matrix: {primary.name}, in camera FoV",
            _confusion_table(report, primary.in_fov.scores),
        )
    return "\n".join(out) + "\n"


def class_ids_present(report: EvaluationReport) -> list[int]:
    """Classes with a defined IoU in some source's all-points subset (the chart's rows)."""
    defined = np.zeros(len(report.class_names), dtype=bool)
    for source in report.sources:
        defined |= ~np.isnan(source.all_points.scores.iou)
        if source.in_fov is not None:
            defined |= ~np.isnan(source.in_fov.scores.iou)
    return [int(i) for i in np.flatnonzero(defined)]
