"""Merging two maps, so that flights (or robots) can be combined.

``merge_maps(a, b)`` equals one map that integrated the scans of both in time order: its
window holds the ``n`` newest scans of either map, and every other observation (each map's
folded estimate and the window scans that no longer fit) is folded into the
infinite-horizon estimate. The result does not depend on how a set of maps is grouped,
``merge(merge(a, b), c) == merge(a, merge(b, c))`` (up to float rounding). Equal stamps order
the scans of ``a`` before those of ``b``.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, I64, U32, U64, Columns
from semfuse_cli.mapping._window import ScanRecord
from semfuse_cli.mapping.config import STORAGE_FIELDS, MapConfig
from semfuse_cli.mapping.errors import MapMergeError
from semfuse_cli.mapping.voxel_map import SemanticVoxelMap

_NONE_YET = np.iinfo(np.uint32).max


def merge_maps(a: SemanticVoxelMap, b: SemanticVoxelMap) -> SemanticVoxelMap:
    """A new map equal to integrating the scans of ``a`` and ``b`` in time order.

    Raises:
        MapMergeError: the maps differ in class count or configuration.
    """
    check_compatible((a.num_classes, a.config), (b.num_classes, b.config))
    cols_a, stamps_a, window_a = a._state()
    cols_b, stamps_b, window_b = b._state()

    # 1. One scan table in time order; each map's scan ids are renumbered into it.
    remap_a, remap_b, stamps = merge_scan_tables(stamps_a, stamps_b)

    # 2. The union of both maps' voxels in key order, and where each map's rows went.
    keys, row_a, row_b, to_merged_a, to_merged_b = union_rows(cols_a["keys"], cols_b["keys"])

    # 3. Statistics that simply add up (counts, weighted means, first/last seen).
    merged = merge_stats(cols_a, cols_b, row_a, row_b, remap_a=remap_a, remap_b=remap_b)
    merged["keys"] = keys

    # 4. The n newest scans of both windows stay; the older ones join the folded estimates.
    records = [_renumber(r, remap_a, to_merged_a) for r in window_a]
    records += [_renumber(r, remap_b, to_merged_b) for r in window_b]
    records.sort(key=lambda r: r.scan_id)
    first_kept = max(len(records) - a.config.horizon_scans, 0)
    kept, leaving = records[first_kept:], records[:first_kept]
    folds = [(r.rows[~r.dynamic].astype(np.int64), r.obs[~r.dynamic]) for r in leaving]
    merged.update(
        merge_folded(a.config.keeps_long, cols_a, cols_b, row_a=row_a, row_b=row_b, folds=folds)
    )
    return SemanticVoxelMap._from_state(a.num_classes, a.config, merged, stamps, kept)


def check_compatible(a: tuple[int, MapConfig], b: tuple[int, MapConfig]) -> None:
    """Raise :class:`MapMergeError` unless maps of (classes, config) ``a`` and ``b`` merge."""
    (classes_a, config_a), (classes_b, config_b) = a, b
    if classes_a != classes_b:
        raise MapMergeError(
            f"cannot merge a {classes_a}-class map with a {classes_b}-class map; "
            "both must use the same taxonomy."
        )
    diffs = [
        f"{f.name}: {getattr(config_a, f.name)!r} vs {getattr(config_b, f.name)!r}"
        for f in fields(MapConfig)
        if f.name not in STORAGE_FIELDS and getattr(config_a, f.name) != getattr(config_b, f.name)
    ]
    if diffs:
        raise MapMergeError(
            "cannot merge maps built with different settings (" + "; ".join(diffs) + "); "
            "rebuild one of them with the other's mapping config."
        )


def merge_scan_tables(stamps_a: I64, stamps_b: I64) -> tuple[U32, U32, I64]:
    stamps = np.concatenate([stamps_a, stamps_b])
    source = np.repeat([0, 1], [stamps_a.shape[0], stamps_b.shape[0]])
    local = np.concatenate([np.arange(stamps_a.shape[0]), np.arange(stamps_b.shape[0])])
    order = np.lexsort((local, source, stamps))
    new_id = np.empty(stamps.shape[0], dtype=np.uint32)
    new_id[order] = np.arange(stamps.shape[0], dtype=np.uint32)
    return new_id[: stamps_a.shape[0]], new_id[stamps_a.shape[0] :], stamps[order]


def union_rows(keys_a: U64, keys_b: U64) -> tuple[U64, I64, I64, I64, I64]:
    """Sorted union of the keys; per merged row its row in a and b (-1: absent); per row of
    a and of b its merged row."""
    size_a = keys_a.shape[0]
    keys = np.concatenate([keys_a, keys_b])
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    is_start = np.ones(sorted_keys.shape[0], dtype=np.bool_)
    is_start[1:] = sorted_keys[1:] != sorted_keys[:-1]
    group = np.cumsum(is_start) - 1
    count = int(is_start.sum())
    row_a = np.full(count, -1, dtype=np.int64)
    row_b = np.full(count, -1, dtype=np.int64)
    from_a = order < size_a
    row_a[group[from_a]] = order[from_a]
    row_b[group[~from_a]] = order[~from_a] - size_a
    to_merged = np.empty(keys.shape[0], dtype=np.int64)
    to_merged[order] = group
    return sorted_keys[is_start], row_a, row_b, to_merged[:size_a], to_merged[size_a:]


def _gather(column: NDArray[Any], rows: I64, fill: Any) -> NDArray[Any]:
    """``column[rows]`` with ``fill`` where ``rows < 0`` (voxel absent from that map)."""
    out = np.empty((rows.shape[0], *column.shape[1:]), dtype=column.dtype)
    present = rows >= 0
    out[present] = column[rows[present]]
    out[~present] = fill
    return out


def merge_stats(
    cols_a: Columns,
    cols_b: Columns,
    row_a: I64,
    row_b: I64,
    *,
    remap_a: U32,
    remap_b: U32,
) -> Columns:
    pa = _gather(cols_a["num_points"], row_a, 0).astype(np.int64)
    pb = _gather(cols_b["num_points"], row_b, 0).astype(np.int64)
    total = pa + pb
    ma = _gather(cols_a["mean"], row_a, 0.0).astype(np.float64)
    mb = _gather(cols_b["mean"], row_b, 0.0).astype(np.float64)
    mean = (ma * pa[:, None] + mb * pb[:, None]) / np.maximum(total, 1)[:, None]
    # Merged scan ids are in time order, so the earliest scan has the smallest id.
    first_a = _gather(remap_a[cols_a["first_scan"]], row_a, _NONE_YET)
    first_b = _gather(remap_b[cols_b["first_scan"]], row_b, _NONE_YET)
    last_a = _gather(remap_a[cols_a["last_scan"]], row_a, 0)
    last_b = _gather(remap_b[cols_b["last_scan"]], row_b, 0)
    return {
        "mean": mean.astype(np.float32),
        "num_points": np.minimum(total, np.iinfo(np.uint32).max).astype(np.uint32),
        "num_scans": _gather(cols_a["num_scans"], row_a, 0)
        + _gather(cols_b["num_scans"], row_b, 0),
        "first_scan": np.minimum(first_a, first_b),
        "last_scan": np.maximum(last_a, last_b),
    }


def _renumber(record: ScanRecord, scan_ids: U32, rows: I64) -> ScanRecord:
    return ScanRecord(
        scan_id=int(scan_ids[record.scan_id]),
        rows=rows[record.rows].astype(np.int32),
        obs=record.obs,
        dynamic=record.dynamic,
    )


def merge_folded(
    keeps_long: bool,
    cols_a: Columns,
    cols_b: Columns,
    *,
    row_a: I64,
    row_b: I64,
    folds: list[tuple[I64, NDArray[Any]]],
) -> Columns:
    """Infinite-horizon columns: both folded estimates plus the observations of the scans
    leaving the window, ``folds`` (merged rows, their non-dynamic observations), oldest
    scan first."""
    if not keeps_long:
        return {
            "folded": np.zeros((row_a.shape[0], 0), np.float32),
            "num_folded": np.zeros((row_a.shape[0], 0), np.uint32),
        }
    acc = _gather(cols_a["folded"], row_a, 0.0) + _gather(cols_b["folded"], row_b, 0.0)
    count = _gather(cols_a["num_folded"], row_a, 0).astype(np.int64)
    count += _gather(cols_b["num_folded"], row_b, 0)
    for rows, obs in folds:  # at most 2n scans; each is one vectorised update
        acc[rows] += obs.astype(np.float32)
        count[rows] += 1
    has = count > 0
    out = np.zeros_like(acc)
    out[has] = _normalize_each(acc[has])
    return {
        "folded": out,
        "num_folded": np.minimum(count, np.iinfo(np.uint32).max).astype(np.uint32),
    }


def _normalize_each(acc: F32) -> F32:
    """Eq. 10-12 of ``(R, C)`` rows, each row's result independent of the others and of
    ``R``: a merge done tile by tile then equals the whole merge bit for bit.

    These are the operations, in the same order, of numpy's class-major reductions in
    ``log_normalize`` (max and sum over the ``C`` class rows in turn), which numpy replaces
    by pairwise summation when the rows happen to be contiguous (``R = 1``).
    """
    planes = acc.T.copy()  # (R, C) -> (C, R); ascontiguousarray would alias a (1, C) input
    top = planes[0].copy()
    for row in planes[1:]:  # a loop over the C classes
        np.maximum(top, row, out=top)
    planes -= top
    terms = np.exp(planes)
    total = terms[0].copy()
    for row in terms[1:]:
        total += row
    planes -= np.log(total)
    out: F32 = np.ascontiguousarray(planes.T)
    return out
