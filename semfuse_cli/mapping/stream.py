"""Exports of a :class:`~semfuse_cli.mapping.stored.StoredMap` that hold one piece at a time.

The in-memory map orders its read-out by voxel key (x, then y, then z). Tiles split the
x-axis into slabs of ``T`` voxels: all voxels of slab ``ix`` come before those of ``ix + 1``,
and within a slab each x-plane is a contiguous row range of every tile (the tile files keep
x-plane offsets), so the slab is read one x-range at a time (at most :data:`BLOCK_ROWS`
voxels, or one plane) across its tiles and sorted. The voxels with evidence are then cut into
the same chunks as :meth:`SemanticVoxelMap.snapshot` cuts them, so every number, and the PLY
bytes, equal the in-memory map's.

The ``.npz`` export writes each column into a temporary file at the voxels' rows (their
row ids, or their key order for a merged map) and copies those into the zip members as
``np.savez`` writes them: the same bytes as the map's own ``save_npz``.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import zipfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from semfuse_cli._arrays import I32, I64, U8, U64, Bool, Columns
from semfuse_cli.io.atomic import atomic_write
from semfuse_cli.mapping import _readout, _tiles
from semfuse_cli.mapping._readout import estimate, has_evidence, require_horizon, snapshot_part
from semfuse_cli.mapping._store import columns
from semfuse_cli.mapping._window import WindowEvidence
from semfuse_cli.mapping.config import Horizon
from semfuse_cli.mapping.errors import MapFileError, map_write_errors
from semfuse_cli.mapping.ply import Position, write_map_ply_chunks
from semfuse_cli.mapping.snapshot import VoxelSnapshot
from semfuse_cli.mapping.stored import StoredMap

#: Most voxels read into one block of a slab (unless one x-plane alone holds more).
BLOCK_ROWS = 1 << 16
_STATS = ("keys", "mean", "num_points", "num_scans", "first_scan", "last_scan")
_COPY_BYTES = 1 << 20


# ----------------------------------------------------------------------------- key order


def key_blocks(
    source: StoredMap, names: Sequence[str], budget: int | None = None
) -> Iterator[Columns]:
    """The voxels of ``source`` in key order, in blocks of at most ``budget`` voxels
    (:data:`BLOCK_ROWS`) or one x-plane: columns ``names`` (and ``keys``)."""
    budget = BLOCK_ROWS if budget is None else budget
    wanted = list(dict.fromkeys(["keys", *names]))
    if not source.codes.size:
        return
    slab_of = _tiles.tile_indices(source.codes)[:, 0]
    starts = np.flatnonzero(np.concatenate([[True], slab_of[1:] != slab_of[:-1]]))
    ends = np.append(starts[1:], slab_of.shape[0]).astype(np.int64)
    for first, last in zip(starts.tolist(), ends.tolist(), strict=True):  # slabs
        tiles = range(first, last)
        offsets = np.stack([source.x_offsets(t) for t in tiles])  # (k, T + 1)
        per_plane = np.diff(offsets, axis=1).sum(axis=0)
        for xa, xb in _plane_ranges(per_plane, budget):
            parts = [
                source.read(t, int(off[xa]), int(off[xb]), wanted)
                for t, off in zip(tiles, offsets, strict=True)
                if off[xb] > off[xa]
            ]
            if len(parts) == 1:  # one tile's range is sorted already
                yield parts.pop()
                continue
            block = {name: np.concatenate([p[name] for p in parts]) for name in wanted}
            del parts  # one copy of the block at a time, also while it is out
            order = np.argsort(block["keys"])
            for name in wanted:
                block[name] = block[name][order]
            yield block
            del block


def _plane_ranges(per_plane: I64, budget: int) -> list[tuple[int, int]]:
    """Consecutive x-plane ranges of at most ``budget`` voxels (or one plane), non-empty."""
    ranges, begin, held = [], 0, 0
    for x, count in enumerate(per_plane.tolist()):  # a loop over the T planes of a slab
        if held and held + count > budget:
            ranges.append((begin, x))
            begin, held = x, 0
        held += count
    if held:
        ranges.append((begin, per_plane.shape[0]))
    return ranges


class _Chunker:
    """Re-cuts a stream of column blocks into chunks of exactly ``size`` rows."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._held: list[Columns] = []
        self._rows = 0

    def add(self, block: Columns) -> Iterator[Columns]:
        rows = next(iter(block.values())).shape[0]
        if rows:
            self._held.append(block)
            self._rows += rows
        while self._rows >= self.size:
            whole = self._joined()
            self._rows -= self.size
            # Copies, so that neither the chunk nor the rest keeps the joined block alive.
            self._held = [{name: v[self.size :].copy() for name, v in whole.items()}]
            chunk = {name: v[: self.size].copy() for name, v in whole.items()}
            del whole
            yield chunk
        if not self._rows:
            self._held = []

    def flush(self) -> Iterator[Columns]:
        if self._rows:
            yield self._joined()
        self._held, self._rows = [], 0

    def _joined(self) -> Columns:
        if len(self._held) == 1:
            return self._held[0]
        names = self._held[0].keys()
        return {name: np.concatenate([b[name] for b in self._held]) for name in names}


# ----------------------------------------------------------------------------- snapshots


def snapshot_parts(source: StoredMap, horizon: Horizon) -> Iterator[VoxelSnapshot]:
    """The snapshot of ``source`` for ``horizon`` in consecutive parts of
    ``CHUNK_ROWS`` voxels (the last one shorter), key order.

    Raises:
        MapHorizonError: the map does not keep ``horizon``.
        MapFileError: a damaged tile.
    """
    require_horizon(source.config, horizon)
    evidence = source.window_evidence()
    long = horizon == "long"
    names = list(_STATS) + (["folded", "num_folded"] if long else [])
    chunker = _Chunker(_readout.CHUNK_ROWS)
    for block in key_blocks(source, names):
        keep = has_evidence(horizon, block["num_folded"] if long else None, evidence, block["keys"])
        kept = {name: v[keep] for name, v in block.items()}
        del block
        for chunk in chunker.add(kept):
            yield _part(source, horizon, evidence, chunk)
        del kept
    for chunk in chunker.flush():
        yield _part(source, horizon, evidence, chunk)


def _part(
    source: StoredMap, horizon: Horizon, evidence: WindowEvidence | None, chunk: Columns
) -> VoxelSnapshot:
    folded = chunk["folded"] if horizon == "long" else None
    log_probs = estimate(horizon, folded, evidence, chunk["keys"], source.num_classes)
    return snapshot_part(
        horizon,
        source.config.voxel_size,
        keys=chunk["keys"],
        cols=chunk,
        log_probs=log_probs,
        stamps=source.scan_stamps_ns,
    )


def write_map_ply_streamed(
    source: StoredMap,
    path: str | Path,
    *,
    horizon: Horizon = "long",
    colors: U8 | None = None,
    position: Position = "center",
    class_names: Sequence[str] | None = None,
) -> int:
    """:func:`~semfuse_cli.mapping.write_map_ply` of ``source``'s snapshot, streamed: the
    same bytes, a few chunks in memory, one pass over the tiles (the vertices wait in a
    temporary file until they are counted). Returns the number of voxels written.

    Raises:
        MapHorizonError: the map does not keep ``horizon``.
        MapInputError: bad ``position`` or colour table.
        MapFileError: a damaged tile, or the file cannot be written.
    """
    require_horizon(source.config, horizon)
    # One PLY block per snapshot part: a vertex depends on its voxel alone (unlike the
    # read-out, whose chunks must equal the in-memory ones), so any blocks give these bytes.
    return write_map_ply_chunks(
        snapshot_parts(source, horizon),
        None,
        path,
        num_classes=source.num_classes,
        voxel_size=float(source.config.voxel_size),
        horizon=horizon,
        colors=colors,
        position=position,
        class_names=class_names,
    )


# ----------------------------------------------------------------------------- npz


def write_map_npz_streamed(source: StoredMap, path: str | Path) -> None:
    """The map's lossless ``.npz`` (as :meth:`SemanticVoxelMap.save_npz` writes it),
    written column by column from temporary files, never the whole map in memory.

    Raises:
        MapFileError: a damaged tile, or the file cannot be written.
    """
    from semfuse_cli.mapping.npz_io import PREFIX

    path = Path(path)
    cols = columns(source.num_classes, source.config)
    with (
        map_write_errors("voxel map"),
        tempfile.TemporaryDirectory(dir=path.parent, prefix=".semfuse-npz-") as scratch,
    ):
        files = {col.name: Path(scratch) / f"{col.name}.bin" for col in cols}
        window_rows = _scatter_columns(source, files)
        small = _header_arrays(source, window_rows)
        sizes = {col.name: (source.num_voxels, *col.row_shape) for col in cols}
        dtypes = {col.name: col.dtype for col in cols}
        with atomic_write(path) as tmp, open(tmp, "wb") as fh:
            write_npz_members(fh, small, files, sizes, dtypes, prefix=PREFIX)


def _header_arrays(source: StoredMap, window_rows: I32) -> Columns:
    """The non-voxel members, in ``save_map_npz``'s order."""
    from semfuse_cli.mapping.npz_io import FORMAT, VERSION

    window, c = source.window, source.num_classes
    return {
        "format": np.array(FORMAT),
        "version": np.array(VERSION),
        "num_classes": np.array(c),
        "config": np.array(json.dumps(source.config.content_fields())),
        "scan_stamps_ns": source.scan_stamps_ns,
        "window_scan_ids": np.array([r.scan_id for r in window], dtype=np.int64),
        "window_offsets": np.cumsum([0] + [r.keys.shape[0] for r in window], dtype=np.int64),
        "window_rows": window_rows,
        "window_obs": np.concatenate(
            [np.zeros((0, c), source.config.deque_dtype)] + [r.obs for r in window]
        ),
        "window_dynamic": np.concatenate([np.zeros(0, np.bool_)] + [r.dynamic for r in window]),
    }


def _scatter_columns(source: StoredMap, files: dict[str, Path]) -> I32:
    """Write every column's rows at their positions in the ``.npz``; return the window's
    rows (concatenated, as ``window_rows``)."""
    size = source.num_voxels
    placed = np.zeros(size, np.bool_)
    handles = {name: os.open(file, os.O_RDWR | os.O_CREAT, 0o600) for name, file in files.items()}
    try:
        if source.row_order == "rows":
            for tile in range(source.codes.shape[0]):  # any order: rows say where
                block = source.read(tile)
                _write_at(handles, block, block["row_ids"], placed)
            window_rows = [r.row_ids for r in source.window]
        else:  # merged maps list their voxels in key order
            keys = np.concatenate([np.zeros(0, np.uint64)] + [r.keys for r in source.window])
            ranks = np.full(keys.shape[0], -1, np.int64)
            done = 0
            for block in key_blocks(source, list(files)):
                count = block["keys"].shape[0]
                _write_at(handles, block, np.arange(done, done + count), placed)
                _rank_into(ranks, keys, block["keys"], done)
                done += count
            window_rows = [ranks]
    finally:
        for fd in handles.values():
            os.close(fd)
    if not placed.all():
        raise MapFileError(
            f"the tiled map's voxels do not fill rows 0..{size - 1} of its .npz (some row ids "
            "are missing or repeated); it is damaged."
        )
    rows = np.concatenate([np.zeros(0, np.int64), *window_rows])
    if rows.size and (rows.min() < 0 or rows.max() >= size):
        raise MapFileError("the tiled map's window names rows it does not hold; it is damaged.")
    return rows.astype(np.int32)


def _write_at(
    handles: dict[str, int],
    block: Columns,
    positions: I64,
    placed: Bool,
) -> None:
    """``os.pwrite`` each run of consecutive positions of each column."""
    if not positions.size:
        return
    if positions.min() < 0 or positions.max() >= placed.shape[0] or placed[positions].any():
        raise MapFileError("the tiled map holds repeated or out-of-range row ids; it is damaged.")
    placed[positions] = True
    order = np.argsort(positions, kind="stable")
    sorted_pos = positions[order]
    breaks = np.flatnonzero(np.diff(sorted_pos) != 1) + 1
    starts = np.concatenate([[0], breaks]).tolist()
    ends = np.append(breaks, sorted_pos.shape[0]).tolist()
    for name, fd in handles.items():
        values = np.ascontiguousarray(block[name][order])
        row_bytes = values[0:1].nbytes
        if not row_bytes:  # a column this configuration does not keep
            continue
        data = values.data.cast("B")
        for a, b in zip(starts, ends, strict=True):  # a loop over runs of rows
            os.pwrite(fd, data[a * row_bytes : b * row_bytes], int(sorted_pos[a]) * row_bytes)


def _rank_into(ranks: I64, keys: U64, block_keys: U64, done: int) -> None:
    """Set ``ranks`` of the ``keys`` found in a key-ordered block that starts at ``done``."""
    if not (keys.size and block_keys.size):
        return
    pos = np.minimum(np.searchsorted(block_keys, keys), block_keys.shape[0] - 1)
    hit = block_keys[pos] == keys
    ranks[hit] = done + pos[hit]


def write_npz_members(
    fh: Any,
    small: Columns,
    files: dict[str, Path],
    shapes: dict[str, tuple[int, ...]],
    dtypes: dict[str, np.dtype[Any]],
    *,
    prefix: str = "",
) -> None:
    """An ``.npz`` as ``np.savez`` writes it (stored, zip64, ``.npy`` version 1.0) into the
    open file ``fh``: the arrays ``small``, then each ``files[name]`` (the raw C-order bytes
    of an array of ``shapes[name]`` and ``dtypes[name]``) as member ``prefix + name``,
    copied in pieces."""
    with zipfile.ZipFile(fh, mode="w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, value in small.items():
            with zf.open(name + ".npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
        for name, file in files.items():
            with zf.open(prefix + name + ".npy", "w", force_zip64=True) as member:
                header = {
                    "shape": shapes[name],
                    "fortran_order": False,
                    "descr": np.lib.format.dtype_to_descr(dtypes[name]),
                }
                np.lib.format.write_array_header_1_0(member, header)
                with open(file, "rb") as data:
                    shutil.copyfileobj(data, member, _COPY_BYTES)
