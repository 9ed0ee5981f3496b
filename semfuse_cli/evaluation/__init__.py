"""Evaluation against an annotated map: IoU and confusion matrices (paper Sec. IV-B,
Table II).

Each point's label (the argmax, a fused id) is compared with the label of the annotated
voxel it falls in; ``IoU_c = TP_c / (TP_c + FP_c + FN_c)`` is accumulated over all clouds of
a run, per label source (the ``label`` and ``label_<source>`` properties of the clouds), over
all points and inside the camera's field of view, and by distance from the sensor.

Example::

    report = evaluate_run("runs/flight", "annotated_map.ply")   # sidecar annotated_map.yaml
    write_report(report)                   # report.md, report.json, report.png in the run
    print(format_table(report))
"""

from semfuse_cli.evaluation.annotated_map import (
    FUSED_LABEL_SET,
    AnnotatedMap,
    VoxelLookup,
    build_annotated_map,
    load_annotated_map,
)
from semfuse_cli.evaluation.chart import render_iou_chart
from semfuse_cli.evaluation.clouds import (
    FUSED_SOURCE,
    LabeledCloud,
    iter_run_clouds,
    read_labeled_cloud,
    run_cloud_paths,
)
from semfuse_cli.evaluation.config import PAPER_CLASSES, EvaluationConfig
from semfuse_cli.evaluation.confusion import ConfusionMatrix, iou_from_counts, mean_iou
from semfuse_cli.evaluation.errors import EvaluationConfigError, EvaluationError, PlyFormatError
from semfuse_cli.evaluation.evaluate import evaluate_clouds, evaluate_run
from semfuse_cli.evaluation.report import (
    DistanceBin,
    EvaluationReport,
    IoUScores,
    PointCounts,
    SourceResult,
    SubsetResult,
)
from semfuse_cli.evaluation.tables import format_markdown, format_table
from semfuse_cli.evaluation.write import ReportFiles, write_report

__all__ = [
    "FUSED_LABEL_SET",
    "FUSED_SOURCE",
    "PAPER_CLASSES",
    "AnnotatedMap",
    "ConfusionMatrix",
    "DistanceBin",
    "EvaluationConfig",
    "EvaluationConfigError",
    "EvaluationError",
    "EvaluationReport",
    "IoUScores",
    "LabeledCloud",
    "PlyFormatError",
    "PointCounts",
    "ReportFiles",
    "SourceResult",
    "SubsetResult",
    "VoxelLookup",
    "build_annotated_map",
    "evaluate_clouds",
    "evaluate_run",
    "format_markdown",
    "format_table",
    "iou_from_counts",
    "iter_run_clouds",
    "load_annotated_map",
    "mean_iou",
    "read_labeled_cloud",
    "render_iou_chart",
    "run_cloud_paths",
    "write_report",
]
