"""Score labelled clouds against an annotated map (paper Sec. IV-B, Table II).

Recipe, per cloud (one cloud in memory at a time):

1. look each point up in the map: its voxel's fused label, or "outside";
2. give each point a ground-truth code (class ``0..C-1``, ``C`` unlabeled voxel, ``C+1``
   outside the map), an FoV flag and a distance bin (the last bin: no valid range);
3. per source, add one ``np.bincount`` over the flat cell index
   ``(fov, bin, gt code, predicted column)`` to that source's tally.

The tally is ``(2, B+2, C+2, C+1) int64`` per source, so memory does not depend on the
number of clouds or points. At the end the subsets (all points, in FoV, each distance bin)
are sums over its axes, and IoU comes from the ``(C, C+1)`` confusion block of each sum.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TypeVar

import numpy as np

from semfuse_cli import __version__
from semfuse_cli._arrays import I64, U8
from semfuse_cli.evaluation import report
from semfuse_cli.evaluation.annotated_map import AnnotatedMap, load_annotated_map
from semfuse_cli.evaluation.clouds import (
    FUSED_SOURCE,
    LabeledCloud,
    property_of_source,
    read_labeled_cloud,
    run_cloud_paths,
)
from semfuse_cli.evaluation.config import EvaluationConfig
from semfuse_cli.evaluation.confusion import iou_from_counts, mean_iou
from semfuse_cli.evaluation.errors import EvaluationError
from semfuse_cli.taxonomy import Taxonomy, TaxonomyError, load_taxonomy

#: Progress callback of :func:`evaluate_run`: (clouds done, clouds in the run).
Progress = Callable[[int, int], None]
_K = TypeVar("_K", str, tuple[str, str])


#: The sources scored per camera (in each camera's own FoV).
_CAMERA_SOURCES = ("image", "fused")


class _Tally:
    """Counts of one source over the cells (fov, distance bin, gt code, predicted column)."""

    def __init__(self, num_bins: int, num_classes: int) -> None:
        self.shape = (2, num_bins, num_classes + 2, num_classes + 1)
        self.counts = np.zeros(self.shape, dtype=np.int64)
        self.clouds = 0

    def add(self, cells: I64) -> None:
        size = self.counts.size
        self.counts += np.bincount(cells, minlength=size).reshape(self.shape)
        self.clouds += 1


class _Accumulator:
    """Streams clouds into one :class:`_Tally` per source."""

    def __init__(self, gt: AnnotatedMap, config: EvaluationConfig) -> None:
        self.gt = gt
        self.c = gt.num_classes
        self.edges = np.asarray(config.distance_edges_m, dtype=np.float64)
        self.num_bins = self.edges.size + 2  # B+1 distance bins, then "no valid range"
        self.tallies: dict[str, _Tally] = {}
        # Per (camera, source): the fused and image-only labels in each camera's FoV.
        self.camera_tallies: dict[tuple[str, str], _Tally] = {}
        self.clouds = 0
        self.points = 0
        self.with_fov = 0
        self.with_range = 0

    def add(self, cloud: LabeledCloud) -> None:
        c = self.c
        lookup = self.gt.lookup(cloud.xyz)
        gt_code = np.where(lookup.labels < c, lookup.labels, c).astype(np.int64)
        gt_code[~lookup.inside] = c + 1
        fov = np.zeros(cloud.num_points, np.int64)
        if cloud.in_fov is not None:
            fov[cloud.in_fov] = 1
            self.with_fov += 1
        bins = np.full(cloud.num_points, self.num_bins - 1, np.int64)
        if cloud.range_m is not None:
            r = cloud.range_m
            ok = np.isfinite(r) & (r >= 0)
            bins[ok] = np.searchsorted(self.edges, r[ok], side="right")
            self.with_range += 1
        columns = {}
        for source, pred in cloud.labels.items():
            self._check_labels(cloud, source, pred)
            columns[source] = np.where(pred < c, pred, c)
        # Everything but the predicted column is shared by the sources of this cloud.
        base = self._cells(fov, bins, gt_code)
        for source, column in columns.items():
            self._tally(self.tallies, source).add(base + column)
        for camera, mask in cloud.camera_fov.items():
            inside = self._cells(mask.astype(np.int64), bins, gt_code)
            for source in _CAMERA_SOURCES:
                if source in columns:
                    self._tally(self.camera_tallies, (camera, source)).add(inside + columns[source])
        self.clouds += 1
        self.points += cloud.num_points

    def _cells(self, fov: I64, bins: I64, gt_code: I64) -> I64:
        """The flat cell index of each point but for its predicted column."""
        c = self.c
        out: I64 = ((fov * self.num_bins + bins) * (c + 2) + gt_code) * (c + 1)
        return out

    def _tally(self, tallies: dict[_K, _Tally], key: _K) -> _Tally:
        """The tally of ``key``, created on its first cloud."""
        tally = tallies.get(key)
        if tally is None:
            tally = tallies[key] = _Tally(self.num_bins, self.c)
        return tally

    def _check_labels(self, cloud: LabeledCloud, source: str, pred: U8) -> None:
        bad = (pred >= self.c) & (pred != self.gt.unlabeled_id)
        if np.any(bad):
            values = np.unique(pred[bad])[:5].tolist()
            raise EvaluationError(
                f"cloud {cloud.name}: property {property_of_source(source)!r} holds ids "
                f"{values} that are no fused class (0..{self.c - 1}) and not unlabeled "
                f"({self.gt.unlabeled_id}); was it written with another taxonomy?"
            )


def evaluate_clouds(
    clouds: Iterable[LabeledCloud],
    ground_truth: AnnotatedMap,
    *,
    config: EvaluationConfig | None = None,
    taxonomy: Taxonomy | None = None,
) -> report.EvaluationReport:
    """Score a stream of labelled clouds against an annotated map.

    Each point's label (already the argmax, a fused id) is compared with the label of the
    annotated voxel it falls in; IoU per class is accumulated over all clouds.

    Args:
        clouds: the clouds, consumed one at a time.
        ground_truth: the annotated map (fused ids).
        config: distance bins and paper classes (defaults when omitted).
        taxonomy: the fused class set (the bundled one when omitted).

    Returns:
        The report, with ``run_dir`` None.

    Raises:
        EvaluationError: no clouds, a map without a labelled voxel, a label that is no
            fused id, a map with another number of classes, a paper class name that the
            taxonomy lacks.
    """
    cfg = config or EvaluationConfig()
    tax = taxonomy or load_taxonomy()
    _check_ground_truth(ground_truth, tax)
    paper_ids = _paper_ids(cfg, tax)
    acc = _Accumulator(ground_truth, cfg)
    for cloud in clouds:
        acc.add(cloud)
    if acc.clouds == 0:
        raise EvaluationError("no clouds to evaluate.")
    sources, cameras = _results(acc, cfg, paper_ids)
    gt_voxels = ground_truth.class_voxel_counts()
    gt_voxels.flags.writeable = False
    return report.EvaluationReport(
        run_dir=None,
        ground_truth=ground_truth.path,
        label_set=ground_truth.label_set,
        voxel_size=ground_truth.voxel_size,
        voxel_size_source=ground_truth.voxel_size_source,
        num_voxels=ground_truth.num_voxels,
        gt_voxels=gt_voxels,
        num_clouds=acc.clouds,
        num_points=acc.points,
        clouds_with_fov=acc.with_fov,
        clouds_with_range=acc.with_range,
        class_names=tax.names,
        paper_classes=cfg.paper_classes,
        distance_edges_m=cfg.distance_edges_m,
        sources=tuple(sources),
        semfuse_version=__version__,
        cameras=tuple(cameras),
    )


def _check_ground_truth(ground_truth: AnnotatedMap, tax: Taxonomy) -> None:
    """The map must have the taxonomy's classes and a labelled voxel."""
    if ground_truth.num_classes != tax.num_classes:
        raise EvaluationError(
            f"the annotated map has {ground_truth.num_classes} classes, the taxonomy "
            f"{tax.name!r} has {tax.num_classes}; load the map with the same taxonomy."
        )
    if not np.any(ground_truth.labels != ground_truth.unlabeled_id):
        raise EvaluationError(
            f"the annotated map{f' {ground_truth.path}' if ground_truth.path else ''} has no "
            f"labelled voxel ({ground_truth.num_voxels} voxels, all unlabeled); nothing can "
            "be scored against it."
        )


def _results(
    acc: _Accumulator, cfg: EvaluationConfig, paper_ids: tuple[int, ...]
) -> tuple[list[report.SourceResult], list[report.SourceResult]]:
    """One result per source (all points and in the FoV) and per camera and source (in
    that camera's FoV).

    Raises:
        EvaluationError: no point of the fused source lies in a labelled voxel.
    """
    lowers = (0.0, *cfg.distance_edges_m)
    uppers = (*cfg.distance_edges_m, float("inf"))
    sources = []
    for name in _table_order(acc.tallies):
        tally = acc.tallies[name]
        by_fov = tally.counts
        all_points = _subset(by_fov.sum(axis=0), paper_ids, lowers, uppers)
        in_fov = _subset(by_fov[1], paper_ids, lowers, uppers) if acc.with_fov else None
        sources.append(
            report.SourceResult(name, property_of_source(name), tally.clouds, all_points, in_fov)
        )
    cameras = []
    for (camera, source), tally in acc.camera_tallies.items():
        whole = acc.tallies.get(source)
        if whole is not None and np.array_equal(whole.counts[1], tally.counts[1]):
            continue  # the camera's FoV is the whole FoV (one RGB camera): its rows repeat it
        seen = _subset(tally.counts[1], paper_ids, lowers, uppers)
        prop = property_of_source(source)
        cameras.append(report.SourceResult(f"{source}@{camera}", prop, tally.clouds, seen, seen))
    fused = next((r for r in sources if r.name == "fused"), sources[0] if sources else None)
    if fused is not None and fused.all_points.scores.counts.evaluated == 0:
        counts = fused.all_points.scores.counts
        raise EvaluationError(
            f"no point of the {acc.clouds} clouds lies in a labelled voxel of the annotated "
            f"map ({counts.outside_map} of {counts.total} points are outside it); the map "
            "and the run do not overlap: check that the map is of this flight and in the "
            "run's map frame, and its voxel size."
        )
    return sources, cameras


def evaluate_run(
    run_dir: str | Path,
    ground_truth: str | Path | AnnotatedMap,
    *,
    voxel_size: float | None = None,
    label_set: str | None = None,
    config: EvaluationConfig | None = None,
    taxonomy: Taxonomy | None = None,
    progress: Progress | None = None,
) -> report.EvaluationReport:
    """Score every cloud of a run (``RUN/clouds/*.ply``) against an annotated map.

    Args:
        run_dir: the output folder of ``semfuse process``.
        ground_truth: the annotated map's PLY (read with :func:`load_annotated_map`) or an
            already loaded map.
        voxel_size, label_set: override the map's sidecar (PLY path only).
        config: distance bins and paper classes.
        taxonomy: the fused class set (the bundled one when omitted).
        progress: called after each cloud with (clouds done, clouds in total).

    Returns:
        The report; write it with :func:`~semfuse_cli.evaluation.write.write_report`.

    Raises:
        EvaluationError: see :func:`load_annotated_map`, :func:`evaluate_clouds`, and a
            missing or empty run folder.
    """
    tax = taxonomy or load_taxonomy()
    paths = run_cloud_paths(run_dir)
    if isinstance(ground_truth, AnnotatedMap):
        if voxel_size is not None or label_set is not None:
            raise EvaluationError(
                "voxel_size and label_set apply when the ground truth is a PLY path; this "
                "map is already loaded (pass them to load_annotated_map instead)."
            )
        gt = ground_truth
    else:
        gt = load_annotated_map(ground_truth, voxel_size, label_set, taxonomy=tax)

    def clouds() -> Iterable[LabeledCloud]:
        for done, path in enumerate(paths, start=1):
            yield read_labeled_cloud(path)
            if progress is not None:
                progress(done, len(paths))

    result = evaluate_clouds(clouds(), gt, config=config, taxonomy=tax)
    return dataclasses.replace(result, run_dir=Path(run_dir))


def _paper_ids(cfg: EvaluationConfig, tax: Taxonomy) -> tuple[int, ...]:
    try:
        return tuple(tax.id_of(name) for name in cfg.paper_classes)
    except TaxonomyError as err:
        raise EvaluationError(f"evaluation.paper_classes: {err}") from err


def _table_order(sources: Iterable[str]) -> list[str]:
    """Sources in order of first appearance, the fused result last (as in Table II)."""
    order = [s for s in sources if s != FUSED_SOURCE]
    return [*order, FUSED_SOURCE] if FUSED_SOURCE in sources else order


def _subset(
    cells: I64,
    paper_ids: tuple[int, ...],
    lowers: tuple[float, ...],
    uppers: tuple[float, ...],
) -> report.SubsetResult:
    """Scores of one ``(bins, C+2, C+1)`` block: overall, per bin, and the no-range bin."""
    bins = tuple(
        report.DistanceBin(lo, hi, _scores(cells[i], paper_ids))
        for i, (lo, hi) in enumerate(zip(lowers, uppers, strict=True))
    )
    return report.SubsetResult(
        scores=_scores(cells.sum(axis=0), paper_ids),
        distance_bins=bins,
        no_range=_counts(cells[-1]),
    )


def _counts(cells: I64) -> report.PointCounts:
    c = cells.shape[1] - 1
    return report.PointCounts(
        total=int(cells.sum()),
        evaluated=int(cells[:c].sum()),
        outside_map=int(cells[c + 1].sum()),
        unlabeled_gt=int(cells[c].sum()),
        unpredicted=int(cells[:c, c].sum()),
    )


def _scores(cells: I64, paper_ids: tuple[int, ...]) -> report.IoUScores:
    c = cells.shape[1] - 1
    confusion = np.ascontiguousarray(cells[:c])
    confusion.flags.writeable = False
    iou = iou_from_counts(confusion)
    iou.flags.writeable = False
    counts = _counts(cells)
    correct = int(np.trace(confusion[:, :c]))
    return report.IoUScores(
        counts=counts,
        confusion=confusion,
        iou=iou,
        miou=mean_iou(iou),
        paper_miou=mean_iou(iou, paper_ids),
        accuracy=correct / counts.evaluated if counts.evaluated else float("nan"),
    )
