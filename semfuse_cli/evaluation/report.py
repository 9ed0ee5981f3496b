"""The evaluation's results as frozen records, and their JSON-ready form."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from semfuse_cli._arrays import F64, I64
from semfuse_cli.evaluation.errors import EvaluationError

#: ``format`` key of ``report.json``; bump when its layout changes incompatibly.
REPORT_FORMAT = "semfuse-evaluation/1"


@dataclass(frozen=True, slots=True)
class PointCounts:
    """How the points of one subset were counted.

    Attributes:
        total: points in the subset.
        evaluated: points whose voxel has a scored class (the confusion matrix's total).
        outside_map: points outside every voxel of the map (or non-finite).
        unlabeled_gt: points in an unlabeled (ignored) voxel.
        unpredicted: evaluated points the source left unlabeled (false negatives).
    """

    total: int
    evaluated: int
    outside_map: int
    unlabeled_gt: int
    unpredicted: int

    def to_dict(self) -> dict[str, int]:
        """The counts by name."""
        return {
            "total": self.total,
            "evaluated": self.evaluated,
            "outside_map": self.outside_map,
            "unlabeled_gt": self.unlabeled_gt,
            "unpredicted": self.unpredicted,
        }


@dataclass(frozen=True, slots=True, eq=False)
class IoUScores:
    """IoU of one subset of points of one source.

    Attributes:
        counts: the point counts.
        confusion: ``(C, C+1) int64`` read-only; rows ground truth, columns prediction, the
            last column "no prediction".
        iou: ``(C,) float64`` per-class IoU in [0, 1], NaN for classes absent from both
            ground truth and prediction.
        miou: mean over the defined classes (NaN if none).
        paper_miou: mean over the defined classes of the paper's Table II subset.
        accuracy: correctly labelled evaluated points / evaluated points (NaN if none).
    """

    counts: PointCounts
    confusion: I64
    iou: F64
    miou: float
    paper_miou: float
    accuracy: float

    def to_dict(self, class_names: tuple[str, ...]) -> dict[str, Any]:
        """JSON-ready: IoU by class name, NaN as None."""
        return {
            "counts": self.counts.to_dict(),
            "iou": {n: _num(v) for n, v in zip(class_names, self.iou.tolist(), strict=True)},
            "miou": _num(self.miou),
            "paper_miou": _num(self.paper_miou),
            "accuracy": _num(self.accuracy),
            "confusion": self.confusion.tolist(),
        }


@dataclass(frozen=True, slots=True, eq=False)
class DistanceBin:
    """IoU of the points with ``lower_m <= range < upper_m`` (``upper_m`` inf: open)."""

    lower_m: float
    upper_m: float
    scores: IoUScores

    @property
    def label(self) -> str:
        """``"10-20 m"``, or ``"40+ m"`` for the open last bin."""
        if math.isinf(self.upper_m):
            return f"{self.lower_m:g}+ m"
        return f"{self.lower_m:g}-{self.upper_m:g} m"


@dataclass(frozen=True, slots=True, eq=False)
class SubsetResult:
    """All points, or those inside the camera's field of view, of one source.

    Attributes:
        scores: IoU over the whole subset.
        distance_bins: IoU per distance bin (points with a valid ``range``).
        no_range: counts of the points without a valid range (no ``range`` property,
            NaN or negative); they are in ``scores`` but in no bin.
    """

    scores: IoUScores
    distance_bins: tuple[DistanceBin, ...]
    no_range: PointCounts

    def to_dict(self, class_names: tuple[str, ...]) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            **self.scores.to_dict(class_names),
            "distance_bins": [
                {
                    "lower_m": b.lower_m,
                    "upper_m": None if math.isinf(b.upper_m) else b.upper_m,
                    **b.scores.to_dict(class_names),
                }
                for b in self.distance_bins
            ],
            "no_range": self.no_range.to_dict(),
        }


@dataclass(frozen=True, slots=True, eq=False)
class SourceResult:
    """The scores of one label source (a row of Table II).

    Attributes:
        name: source name (``"fused"``, ``"lidar"``, ``"image"``, ...).
        property: the cloud vertex property it was read from (``label``, ``label_lidar``).
        num_clouds: clouds that had this source.
        all_points: every point of those clouds.
        in_fov: the points inside a camera's field of view; None when no cloud had
            ``in_fov``.
    """

    name: str
    property: str
    num_clouds: int
    all_points: SubsetResult
    in_fov: SubsetResult | None

    def to_dict(self, class_names: tuple[str, ...]) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "name": self.name,
            "property": self.property,
            "num_clouds": self.num_clouds,
            "all_points": self.all_points.to_dict(class_names),
            "in_fov": None if self.in_fov is None else self.in_fov.to_dict(class_names),
        }


@dataclass(frozen=True, slots=True, eq=False)
class EvaluationReport:
    """The evaluation of a run against an annotated map (the paper's Table II and more).

    Attributes:
        run_dir: the run folder (None for clouds evaluated from memory).
        ground_truth: the annotated map's PLY (None for a map built in memory).
        label_set: the map's label set.
        voxel_size: the map's voxel edge in metres.
        voxel_size_source: where the voxel size came from.
        num_voxels: voxels in the map.
        gt_voxels: ``(C,) int64`` read-only, the map's voxels per fused class.
        num_clouds: clouds evaluated.
        num_points: points in them.
        clouds_with_fov: clouds that had an ``in_fov`` property.
        clouds_with_range: clouds that had a ``range`` property.
        class_names: the fused class names, index = id.
        paper_classes: the class names of the paper subset.
        distance_edges_m: inner edges of the distance bins.
        sources: one result per source, in table order (fused last).
        semfuse_version: the version that made the report.
        cameras: per camera of a rig, the image-only and fused labels in that camera's
            FoV (``fused@CAM_FRONT``; ``in_fov`` and ``all_points`` both that subset).
    """

    run_dir: Path | None
    ground_truth: Path | None
    label_set: str
    voxel_size: float
    voxel_size_source: str
    num_voxels: int
    gt_voxels: I64
    num_clouds: int
    num_points: int
    clouds_with_fov: int
    clouds_with_range: int
    class_names: tuple[str, ...]
    paper_classes: tuple[str, ...]
    distance_edges_m: tuple[float, ...]
    sources: tuple[SourceResult, ...]
    semfuse_version: str
    cameras: tuple[SourceResult, ...] = ()

    @property
    def source_names(self) -> tuple[str, ...]:
        """The sources, in table order."""
        return tuple(s.name for s in self.sources)

    def source(self, name: str) -> SourceResult:
        """The result of one source by name."""
        for result in self.sources:
            if result.name == name:
                return result
        raise EvaluationError(
            f"the report has no source {name!r}; it has: {', '.join(self.source_names)}."
        )

    @property
    def primary(self) -> SourceResult:
        """The fused source when present, else the last one (its confusion matrix is shown)."""
        for result in self.sources:
            if result.name == "fused":
                return result
        return self.sources[-1]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (NaN and infinity become None; paths strings)."""
        return {
            "format": REPORT_FORMAT,
            "semfuse_version": self.semfuse_version,
            "run_dir": None if self.run_dir is None else str(self.run_dir),
            "ground_truth": {
                "path": None if self.ground_truth is None else str(self.ground_truth),
                "label_set": self.label_set,
                "voxel_size": self.voxel_size,
                "voxel_size_source": self.voxel_size_source,
                "num_voxels": self.num_voxels,
                "voxels_per_class": dict(
                    zip(self.class_names, self.gt_voxels.tolist(), strict=True)
                ),
            },
            "num_clouds": self.num_clouds,
            "num_points": self.num_points,
            "clouds_with_fov": self.clouds_with_fov,
            "clouds_with_range": self.clouds_with_range,
            "class_names": list(self.class_names),
            "confusion_columns": [*self.class_names, "(none)"],
            "paper_classes": list(self.paper_classes),
            "distance_edges_m": list(self.distance_edges_m),
            "sources": [s.to_dict(self.class_names) for s in self.sources],
            "cameras": [s.to_dict(self.class_names) for s in self.cameras],
        }


def _num(value: float) -> float | None:
    return None if math.isnan(value) or math.isinf(value) else value
