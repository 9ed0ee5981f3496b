"""The training set of ``semfuse adapt``: range images of the runs' scans with pseudo-labels.

Per run, two passes over its clouds:

1. every cloud's pseudo-labels in the camera's view (:mod:`.pseudo_labels`) vote for their
   voxels (:mod:`.propagation`);
2. every cloud again, paired with its scan from the log (:mod:`.runs`): the pseudo-labels,
   plus the propagated labels of the points out of the cameras' view, go to the scan's
   points; the scan becomes the base model's range image (its size and projection), and each
   pixel that shows a point gets that point's label (255: none, ignored by the loss).

The raw channels (range, x, y, z, intensity) of every image are kept unnormalized, with
each run's own channel statistics over all its range images: training normalizes ``z`` and
``intensity`` of a run with that run's statistics, as ``process`` adapts them to each log
(paper Sec. III-B), and the other channels with the statistics of all training runs.

The images live in a memory-mapped file in a temporary folder, so memory does not grow with
the number of scans. Where a run has an annotated map (``<log stem>.ply`` beside its log,
as ``simulate`` writes it, or the one given), each pseudo-label is checked against it: the
card's precision per class.

Example::

    with build_training_set(runs, RangeSpec(64, 512), rule, PropagationConfig()) as data:
        data.x.shape  # (n, 5, 64, 512)
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType

import numpy as np

from semfuse_cli._arrays import F32, F64, I64, U8, Bool, Index
from semfuse_cli.adaptation.errors import AdaptationError
from semfuse_cli.adaptation.propagation import PropagationConfig, VoxelVotes
from semfuse_cli.adaptation.pseudo_labels import IGNORE, SelectionRule, select_pseudo_labels
from semfuse_cli.adaptation.runs import (
    AdaptRun,
    CloudRecord,
    check_pairing,
    first_scan,
    paired_scans,
    read_cloud,
)
from semfuse_cli.evaluation import AnnotatedMap
from semfuse_cli.frames import LidarScan
from semfuse_cli.geometry.range_image import RangeImage, build_range_image
from semfuse_cli.models.lidar_input import (
    ChannelStatistics,
    ChannelStatisticsAccumulator,
    channel_stack,
)
from semfuse_cli.models.manifest import LIDAR_CHANNELS

#: Called as (what, done, total): "votes" and "images" per run.
Progress = Callable[[str, int, int], None]
#: Kinds of pseudo-labels, in the card's order.
KINDS = ("agreed", "image_only", "propagated")


@dataclass(frozen=True, slots=True)
class RangeSpec:
    """The base model's range image: size and the projection of unorganized scans; up to
    ``max_phases`` subsampling phases of an organized scan become training images."""

    height: int
    width: int
    fov_up_deg: float | None = None
    fov_down_deg: float | None = None
    max_phases: int = 4

    def image(self, scan: LidarScan) -> RangeImage:
        """The range image ``process`` gives the model."""
        return build_range_image(scan, self.height, self.width, self.fov_up_deg, self.fov_down_deg)

    def phases(self, scan: LidarScan) -> list[tuple[LidarScan, Index]]:
        """The scan's subsampling phases, each as a scan of its own and the indices of its
        points in ``scan``: an organized ``H x W`` scan subsampled to ``h x w`` by taking
        every ``H/h``-th row and ``W/w``-th column (as ``process`` does, from row and column
        0) shows a quarter of its points at 2 x 2; starting at the other rows and columns
        shows the rest. The first phase is what ``process`` sees; other scans have one."""
        every = np.arange(scan.num_points, dtype=np.intp)
        shape = scan.shape
        if shape is None or shape[0] % self.height or shape[1] % self.width:
            return [(scan, every)]
        step_r, step_c = shape[0] // self.height, shape[1] // self.width
        starts = [(r, c) for r in range(step_r) for c in range(step_c)]
        pick = np.unique(np.linspace(0, len(starts) - 1, min(self.max_phases, len(starts))).round())
        grid = every.reshape(shape)
        out = []
        for k in pick.astype(int):
            r0, c0 = starts[k]
            index = grid[r0::step_r, c0::step_c].reshape(-1)
            out.append((_organized_subset(scan, index, (self.height, self.width)), index))
        return out


def _organized_subset(scan: LidarScan, index: Index, shape: tuple[int, int]) -> LidarScan:
    """The points ``index`` of a scan, in order, as an organized scan of ``shape``."""
    sub = scan.subset(index, fields=False)
    return LidarScan(
        sub.stamp_ns, sub.frame_id, sub.xyz, sub.intensity, sub.valid, sub.time_offset_ns,
        shape, sub.ring,
    )  # fmt: skip


@dataclass(slots=True)
class LabelTally:
    """Pseudo-labeled points per kind (:data:`KINDS`) and class, and those of them the
    annotated map confirms (``checked``: points in a labeled voxel; ``correct``)."""

    num_classes: int
    points: I64 = field(init=False)
    checked: I64 = field(init=False)
    correct: I64 = field(init=False)
    has_truth: bool = False

    def __post_init__(self) -> None:
        shape = (len(KINDS), self.num_classes)
        self.points = np.zeros(shape, np.int64)
        self.checked = np.zeros(shape, np.int64)
        self.correct = np.zeros(shape, np.int64)

    def add(self, kind: str, labels: U8, truth: U8 | None) -> None:
        c, k = self.num_classes, KINDS.index(kind)
        lab = labels[labels < c]
        self.points[k] += np.bincount(lab, minlength=c)[:c]
        if truth is None:
            return
        t = truth[labels < c]
        known = t < c
        self.checked[k] += np.bincount(lab[known], minlength=c)[:c]
        self.correct[k] += np.bincount(lab[known & (lab == t)], minlength=c)[:c]

    def merge(self, other: LabelTally) -> None:
        self.points += other.points
        self.checked += other.checked
        self.correct += other.correct
        self.has_truth |= other.has_truth


@dataclass(slots=True)
class RunData:
    """What one run contributed: scans used, its statistics and its pseudo-label tally."""

    run: AdaptRun
    scans: int
    statistics: ChannelStatistics
    tally: LabelTally
    propagated: bool
    votes_voxels: int


class TrainingSet:
    """Range images with pseudo-labels (module doc); a context manager that deletes its
    temporary files.

    Attributes:
        x: ``(n, 5, h, w) float32`` raw channels (:data:`LIDAR_CHANNELS`), 0 in empty pixels.
        valid: ``(n, h, w) bool`` pixels that show a point.
        y: ``(n, h, w) uint8`` pseudo-labels, 255 where none.
        run_index: ``(n,) int64`` the run of each image (index into ``runs``).
        scan_index: ``(n,) int64`` the scan of each image (the phases of a scan share it);
            ``num_scans`` scans in all.
        class_pixels: ``(n, C) int64`` labeled pixels per class of each image.
        runs: per run, :class:`RunData`.
    """

    def __init__(self, folder: Path, capacity: int, spec: RangeSpec, num_classes: int) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self.folder = folder
        self.spec = spec
        self.num_classes = num_classes
        h, w = spec.height, spec.width
        k = len(LIDAR_CHANNELS)
        mm = np.lib.format.open_memmap
        self._x = mm(folder / "x.npy", mode="w+", dtype=np.float32, shape=(capacity, k, h, w))
        self._valid = mm(folder / "valid.npy", mode="w+", dtype=np.bool_, shape=(capacity, h, w))
        self._y = mm(folder / "y.npy", mode="w+", dtype=np.uint8, shape=(capacity, h, w))
        self._run = np.zeros(capacity, np.int64)
        self._scan = np.zeros(capacity, np.int64)
        self.num_scans = 0
        self._pixels = np.zeros((capacity, num_classes), np.int64)
        self.size = 0
        self.runs: list[RunData] = []

    def __enter__(self) -> TrainingSet:
        return self

    def __exit__(
        self, et: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Delete the temporary files (a mapping still open elsewhere keeps its pages
        until it is dropped; the names are gone at once)."""
        shutil.rmtree(self.folder, ignore_errors=True)

    @property
    def x(self) -> F32:
        return self._x[: self.size]

    @property
    def valid(self) -> Bool:
        return self._valid[: self.size]

    @property
    def y(self) -> U8:
        return self._y[: self.size]

    @property
    def run_index(self) -> I64:
        return self._run[: self.size]

    @property
    def scan_index(self) -> I64:
        return self._scan[: self.size]

    @property
    def class_pixels(self) -> I64:
        return self._pixels[: self.size]

    def append(self, image: RangeImage, point_labels: U8, run: int, scan: int) -> None:
        """One training image: ``point_labels`` per point of the scan it shows, the run's
        index and the scan's (images of one scan's phases share it)."""
        i = self.size
        self._scan[i] = scan
        self.num_scans = max(self.num_scans, scan + 1)
        self._x[i] = channel_stack(image, LIDAR_CHANNELS)
        self._valid[i] = image.valid
        labels = np.full(image.valid.shape, IGNORE, np.uint8)
        shown = image.point_index[image.valid]
        labels[image.valid] = point_labels[shown]
        self._y[i] = labels
        self._run[i] = run
        lab = labels[labels < self.num_classes]
        self._pixels[i] = np.bincount(lab, minlength=self.num_classes)[: self.num_classes]
        self.size += 1

    def tally(self) -> LabelTally:
        """The pseudo-label tally over every run."""
        total = LabelTally(self.num_classes)
        for r in self.runs:
            total.merge(r.tally)
        return total

    def normalization_arrays(
        self, adapt_channels: Sequence[str]
    ) -> tuple[F32, F32, ChannelStatistics]:
        """Per image ``(n, 5)`` mean and std, and the pooled statistics: ``adapt_channels``
        from the image's own run, the others pooled over all runs (module doc)."""
        pooled = pool_statistics([r.statistics for r in self.runs])
        mean = np.tile(pooled.mean.astype(np.float32), (len(self.runs), 1))
        std = np.tile(_safe_std(pooled.std), (len(self.runs), 1))
        for j, r in enumerate(self.runs):
            for ch in adapt_channels:
                i = LIDAR_CHANNELS.index(ch)
                mean[j, i] = r.statistics.mean[i]
                std[j, i] = _safe_std(r.statistics.std)[i]
        return mean[self.run_index], std[self.run_index], pooled


def _safe_std(std: F64) -> F32:
    """A constant channel keeps std 1 (as :meth:`Normalization.adapted`)."""
    return np.where(std > 1e-6, std, 1.0).astype(np.float32)


def pool_statistics(parts: Sequence[ChannelStatistics]) -> ChannelStatistics:
    """The statistics of the union of the pixels of ``parts`` (exact, from their moments)."""
    counts = np.array([p.count for p in parts], np.float64)
    total = counts.sum()
    means = np.stack([p.mean for p in parts])
    mean = (counts[:, None] * means).sum(0) / total
    m2 = (counts[:, None] * (np.stack([p.std for p in parts]) ** 2 + (means - mean) ** 2)).sum(0)
    return ChannelStatistics(parts[0].channels, mean, np.sqrt(m2 / total), int(total))


def build_training_set(
    runs: Sequence[AdaptRun],
    spec: RangeSpec,
    rule_for: Callable[[AdaptRun], SelectionRule],
    propagation: PropagationConfig,
    *,
    truth: Sequence[AnnotatedMap | None] | None = None,
    num_classes: int,
    progress: Progress | None = None,
    workdir: Path | None = None,
) -> TrainingSet:
    """The training set of ``runs`` (module doc); ``truth`` per run checks its
    pseudo-labels. The caller closes it (``with``).

    Raises:
        AdaptationError: no pseudo-label in any run, or a cloud that does not match its scan.
    """
    folder = Path(tempfile.mkdtemp(prefix="semfuse-adapt-", dir=workdir))
    capacity = sum(len(r.clouds) for r in runs) * spec.max_phases
    data = TrainingSet(folder, capacity, spec, num_classes)
    try:
        for j, run in enumerate(runs):
            gt = truth[j] if truth is not None else None
            data.runs.append(
                _add_run(
                    data,
                    j,
                    run,
                    spec=spec,
                    rule=rule_for(run),
                    propagation=propagation,
                    gt=gt,
                    progress=progress,
                )
            )
        if data.size == 0 or not data.class_pixels.any():
            raise AdaptationError(
                "no scan of the runs has a pseudo-label: no point the cameras saw was labeled "
                "confidently enough; lower --min-confidence (now "
                f"{rule_for(runs[0]).min_confidence})."
            )
    except BaseException:
        data.close()
        raise
    return data


class RunLabeler:
    """The pseudo-labels of one run's clouds, propagated ones included: pass 1 (the votes)
    happens on creation, :meth:`labels` is pass 2, one cloud at a time."""

    def __init__(
        self,
        run: AdaptRun,
        rule: SelectionRule,
        propagation: PropagationConfig,
        num_classes: int,
        progress: Progress | None = None,
    ) -> None:
        self.run = run
        self.rule = rule
        sensor_frame = first_scan(run).frame_id
        votes = VoxelVotes(propagation, num_classes)
        in_map = True
        for done, cloud in enumerate(run.clouds, 1):
            record = read_cloud(cloud.path)
            # Without odometry the clouds stay in the sensor frame: no map to vote in.
            in_map = in_map and record.frame_id not in (None, sensor_frame)
            votes.add(record.xyz, select_pseudo_labels(record, rule).labels, cloud.stamp_ns)
            if progress is not None:
                progress(f"votes {run.name}", done, len(run.clouds))
        votes.freeze()
        self.votes: VoxelVotes | None = votes if in_map else None

    @property
    def propagates(self) -> bool:
        return self.votes is not None

    def labels(
        self,
        record: CloudRecord,
        stamp_ns: int,
        tally: LabelTally | None = None,
        truth: U8 | None = None,
    ) -> U8:
        """``(N,) uint8`` pseudo-labels of a cloud's points (255 none), tallied by kind."""
        selection = select_pseudo_labels(record, self.rule)
        labels = selection.labels
        agreed, image_only = selection.agreed, selection.image_only
        if self.votes is not None:
            # Dynamic labels on what the map knows as static ground (propagation.py).
            vetoed = self.votes.vetoed(record.xyz, labels)
            labels = np.where(vetoed, np.uint8(IGNORE), labels).astype(np.uint8)
            agreed, image_only = agreed & ~vetoed, image_only & ~vetoed
        if tally is not None:
            for kind, chosen in (("agreed", agreed), ("image_only", image_only)):
                tally.add(kind, np.where(chosen, labels, IGNORE).astype(np.uint8), truth)
        if self.votes is None:
            return labels
        out_of_view = ~record.in_fov & (labels == IGNORE)
        propagated = self.votes.propagate(record.xyz, stamp_ns, out_of_view)
        if tally is not None:
            tally.add("propagated", propagated, truth)
        return np.where(labels != IGNORE, labels, propagated).astype(np.uint8)


def _add_run(
    data: TrainingSet,
    index: int,
    run: AdaptRun,
    *,
    spec: RangeSpec,
    rule: SelectionRule,
    propagation: PropagationConfig,
    gt: AnnotatedMap | None,
    progress: Progress | None,
) -> RunData:
    labeler = RunLabeler(run, rule, propagation, data.num_classes, progress)
    tally = LabelTally(data.num_classes, has_truth=gt is not None)
    acc = ChannelStatisticsAccumulator(LIDAR_CHANNELS)
    scans, scans_before = 0, data.num_scans
    for done, (cloud, scan) in enumerate(paired_scans(run), 1):
        record = read_cloud(cloud.path)
        valid = check_pairing(record, scan, cloud)
        truth = gt.lookup(record.xyz).labels if gt is not None else None
        labels = labeler.labels(record, cloud.stamp_ns, tally, truth)
        full = np.full(scan.num_points, IGNORE, np.uint8)
        full[valid] = labels
        acc.add(spec.image(scan))  # the statistics of what `process` will see
        if (labels != IGNORE).any():
            for phase, points in spec.phases(scan):
                data.append(spec.image(phase), full[points], index, scans_before + scans)
            scans += 1
        if progress is not None:
            progress(f"images {run.name}", done, len(run.clouds))
    votes = labeler.votes.num_voxels if labeler.votes is not None else 0
    return RunData(run, scans, acc.result(), tally, labeler.propagates, votes)
