"""Model-side LiDAR processing: input tensors, normalization statistics, back-projection.

* **Input.** The channels (range, x, y, z, intensity by default) of a :class:`RangeImage`
  are stacked and normalized, ``(value - mean) / std``; empty pixels are set to 0 after
  normalization, as in RangeNet++ and SalsaNext.
* **Adapted normalization** (paper Sec. III-B). The training set's mean/std of ``z`` and
  ``intensity`` are replaced by the statistics of the log being processed, accumulated
  over the valid pixels of its range images (:class:`ChannelStatisticsAccumulator`,
  Chan et al.'s parallel mean/variance update, so it streams and stays exact in float64).
  ``x``/``y`` keep the training values: both sensors see 360 degrees horizontally.
* **Back-projection.** Every valid scan point gets the scores of one range-image pixel: of
  the (up to) four pixels around its continuous position, the valid one whose range is
  closest to the point's own. A point the image shows gets its own pixel; one dropped by
  the 2x subsampling or hidden behind a closer point takes a neighbour on the same surface
  rather than one across a depth edge (equal ranges: the nearer pixel). Points with no
  valid neighbour, and invalid points, get the uniform distribution ``1 / C``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import F32, F64, U8, Index, Ints
from semfuse_cli.geometry.range_image import RangeImage
from semfuse_cli.models.errors import ModelError
from semfuse_cli.models.manifest import LIDAR_CHANNELS


@dataclass(frozen=True, slots=True)
class Normalization:
    """Per-channel ``mean`` and ``std`` of the named ``channels``."""

    channels: tuple[str, ...]
    mean: tuple[float, ...]
    std: tuple[float, ...]

    def adapted(
        self, stats: ChannelStatistics, channels: Iterable[str] = ("z", "intensity")
    ) -> Normalization:
        """This normalization with the mean/std of ``channels`` taken from ``stats``.

        Raises:
            ModelError: a channel is not in this normalization or not in ``stats``.
        """
        mean, std = list(self.mean), list(self.std)
        for ch in channels:
            if ch not in self.channels or ch not in stats.channels:
                raise ModelError(
                    f"cannot adapt channel '{ch}': the model's channels are "
                    f"{', '.join(self.channels)} and the statistics have "
                    f"{', '.join(stats.channels)}."
                )
            i, j = self.channels.index(ch), stats.channels.index(ch)
            mean[i] = float(stats.mean[j])
            # A constant channel (e.g. intensity 0 everywhere) would divide by zero.
            std[i] = float(stats.std[j]) if stats.std[j] > 1e-6 else 1.0
        return Normalization(self.channels, tuple(mean), tuple(std))


@dataclass(frozen=True, slots=True, eq=False)
class ChannelStatistics:
    """Mean and standard deviation of range-image channels over ``count`` valid pixels.

    ``mean`` and ``std`` are ``(len(channels),) float64``.
    """

    channels: tuple[str, ...]
    mean: F64
    std: F64
    count: int


def channel_stack(image: RangeImage, channels: Iterable[str] = LIDAR_CHANNELS) -> F32:
    """``(k, h, w) float32`` of the named channels (``range``, ``x``, ``y``, ``z``,
    ``intensity``), unnormalized."""
    planes = {
        "range": image.range,
        "x": image.xyz[:, :, 0],
        "y": image.xyz[:, :, 1],
        "z": image.xyz[:, :, 2],
        "intensity": image.intensity,
    }
    try:
        return np.stack([planes[ch] for ch in channels]).astype(np.float32, copy=False)
    except KeyError as err:
        raise ModelError(
            f"unknown LiDAR channel {err.args[0]!r}; channels are {', '.join(LIDAR_CHANNELS)}."
        ) from None


def range_image_tensor(image: RangeImage, normalization: Normalization) -> F32:
    """``(k, h, w) float32`` normalized network input; 0 in empty pixels."""
    stack = channel_stack(image, normalization.channels)
    mean = np.asarray(normalization.mean, dtype=np.float32)[:, None, None]
    std = np.asarray(normalization.std, dtype=np.float32)[:, None, None]
    out = (stack - mean) / std
    out *= image.valid[None]
    return out


class ChannelStatisticsAccumulator:
    """Streaming mean/std of range-image channels over valid pixels, scan by scan."""

    def __init__(self, channels: Iterable[str] = LIDAR_CHANNELS) -> None:
        self.channels = tuple(channels)
        self._count = 0
        self._mean = np.zeros(len(self.channels), dtype=np.float64)
        self._m2 = np.zeros(len(self.channels), dtype=np.float64)

    def add(self, image: RangeImage) -> None:
        """Include the valid pixels of one range image."""
        values = channel_stack(image, self.channels)[:, image.valid].astype(np.float64)
        n = values.shape[1]
        if n == 0:
            return
        mean = values.mean(axis=1)
        m2 = ((values - mean[:, None]) ** 2).sum(axis=1)
        total = self._count + n
        delta = mean - self._mean
        self._mean += delta * (n / total)
        self._m2 += m2 + delta**2 * (self._count * n / total)
        self._count = total

    @property
    def count(self) -> int:
        """Valid pixels added so far."""
        return self._count

    def result(self) -> ChannelStatistics:
        """The statistics so far (population std).

        Raises:
            ModelError: no valid pixel was added.
        """
        if self._count == 0:
            raise ModelError(
                "cannot compute LiDAR normalization statistics: the scans given had no valid "
                "points. Check the LiDAR topic, or turn adapt_normalization off."
            )
        return ChannelStatistics(
            channels=self.channels,
            mean=self._mean.copy(),
            std=np.sqrt(self._m2 / self._count),
            count=self._count,
        )


def channel_statistics(
    images: Iterable[RangeImage], channels: Iterable[str] = LIDAR_CHANNELS
) -> ChannelStatistics:
    """Mean/std of ``channels`` over the valid pixels of all ``images``."""
    acc = ChannelStatisticsAccumulator(channels)
    for image in images:
        acc.add(image)
    return acc.result()


@dataclass(frozen=True, slots=True)
class BackProjection:
    """Which range-image pixel gives each scan point its scores.

    Attributes:
        points: ``(M,)`` indices of the scan points that have a pixel.
        pixels: ``(M,)`` flat pixel index (``row * w + col``) of each of them.
        num_points: the scan's point count ``N``.
    """

    points: Index
    pixels: Index
    num_points: int

    def apply(self, scores: F32) -> F32:
        """``(h, w, C)`` pixel scores -> ``(N, C)`` point scores (``1 / C`` without a pixel)."""
        c = scores.shape[2]
        source, missing = self._sources()
        rows = np.take(scores.reshape(-1, c), source, axis=0)  # faster than [source]
        if missing.size:
            rows[missing] = np.float32(1.0 / c)
        return rows

    def apply_labels(self, labels: U8) -> U8:
        """``(h, w)`` pixel labels -> ``(N,)`` point labels; 0 (the argmax of the uniform
        scores :meth:`apply` gives them) for points without a pixel.

        The same as the argmax of :meth:`apply`'s scores, at the cost of one byte per point.
        """
        out = np.zeros(self.num_points, dtype=np.uint8)
        out[self.points] = labels.reshape(-1)[self.pixels]
        return out

    def _sources(self) -> tuple[Index, Index]:
        """The pixel each scan point reads (pixel 0 for points without one), and those
        points: one gather of every row, then the few rows without a pixel overwritten
        (5x faster than filling an ``(N, C)`` array and scattering the rows into it)."""
        if self.points.size == self.num_points:  # every point has a pixel (points: 0..N-1)
            return self.pixels, np.zeros(0, dtype=np.intp)
        source = np.zeros(self.num_points, dtype=np.intp)
        source[self.points] = self.pixels
        has = np.zeros(self.num_points, dtype=bool)
        has[self.points] = True
        return source, np.flatnonzero(~has)

    def subset(self, index: Ints) -> BackProjection:
        """The back-projection of the scan points ``index`` (sorted, unique) alone: point
        ``index[k]`` becomes point ``k`` (as in :meth:`LidarScan.subset`)."""
        position = np.full(self.num_points, -1, dtype=np.intp)
        position[index] = np.arange(len(index), dtype=np.intp)
        moved = position[self.points]
        keep = moved >= 0
        return BackProjection(moved[keep], self.pixels[keep], len(index))


def backprojection(image: RangeImage) -> BackProjection:
    """The pixel of every scan point (see the module doc): range-aware nearest neighbour
    among the four pixels around the point; none where no valid pixel is there."""
    h, w = image.height, image.width
    points = np.flatnonzero(np.isfinite(image.point_row))
    if points.size == 0:
        empty = np.zeros(0, dtype=np.intp)
        return BackProjection(empty, empty, image.num_points)
    row_f, col_f = image.point_row[points], image.point_col[points]
    r0, c0 = np.floor(row_f), np.floor(col_f)
    # The nearest corner goes first, so on equal ranges argmin keeps it: a shown point
    # always gets its own pixel.
    near_r = r0.astype(np.int32) + (row_f - r0 >= 0.5)
    near_c = c0.astype(np.int32) + (col_f - c0 >= 0.5)
    far_r = 2 * r0.astype(np.int32) + 1 - near_r
    far_c = 2 * c0.astype(np.int32) + 1 - near_c
    rows = np.clip(np.stack([near_r, far_r, near_r, far_r]), 0, h - 1)
    cols = np.stack([near_c, near_c, far_c, far_c])
    if image.wraps:
        cols[cols < 0] += w
        cols[cols >= w] -= w
    else:
        np.clip(cols, 0, w - 1, out=cols)
    flat = rows * w + cols
    # One gather: empty pixels read an infinite range, so they never win.
    ranges = np.where(image.valid, image.range, np.float32(np.inf)).astype(np.float32).ravel()
    cost = np.abs(ranges[flat] - image.point_range[points][None])
    # argmin over the four candidates (the first wins ties), as three pairwise steps:
    # numpy's argmin over a short leading axis is several times slower.
    least, pick = cost[0], flat[0]
    for k in range(1, 4):
        better = cost[k] < least
        least = np.where(better, cost[k], least)
        pick = np.where(better, flat[k], pick)
    found = np.isfinite(least)
    return BackProjection(
        points[found].astype(np.intp), pick[found].astype(np.intp), image.num_points
    )


def backproject_scores(scores: F32, image: RangeImage) -> F32:
    """Per-pixel ``(h, w, C)`` scores -> ``(N, C)`` scores for every scan point.

    See the module doc: range-aware nearest neighbour among the four pixels around each
    point; uniform ``1 / C`` where there is none and for invalid points.
    """
    h, w = image.height, image.width
    if scores.shape[:2] != (h, w):
        raise ModelError(f"scores of shape {scores.shape} do not fit a {h} x {w} range image.")
    return backprojection(image).apply(scores)
