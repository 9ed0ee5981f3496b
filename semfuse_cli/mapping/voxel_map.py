"""The sparse semantic voxel map of paper Sec. III-D.

Every labeled scan is integrated in one vectorised pass: its points are sorted into voxels,
the points of one voxel are merged into one per-scan observation (normalised
log-probabilities), and that observation enters the voxel's deque of the last ``n`` scans
(the short horizon). When a scan leaves the window of the last ``n`` scans, its observations
are folded into the voxels' infinite-horizon estimates with the log-space Bayes update
(Eq. 9-12) or dropped, as configured. Both horizons are read out on demand:

* short: ``normalise(Σ observations of the last n scans)``;
* long:  ``normalise(folded + Σ observations of the last n scans)``, i.e. all scans ever
  (dynamic observations excluded under ``dynamic_policy = "short_only"``).

Storing normalised per-scan observations and renormalising on read is exact: Bayes' rule
with a uniform prior is ``normalise(Σ_k L_k)`` whatever constants each ``L_k`` carries.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, F64, I64, U64, Bool, Ints
from semfuse_cli.mapping import _half, _keys, _planes, _readout
from semfuse_cli.mapping._scan_input import (
    checked_num_classes,
    checked_scan,
    coordinate_sums,
    merge_points,
    voxel_runs,
)
from semfuse_cli.mapping._spill import WorkingSet
from semfuse_cli.mapping._store import VoxelStore, row_nbytes
from semfuse_cli.mapping._voxel_hash import VoxelHashIndex
from semfuse_cli.mapping._window import ScanRecord, ScanWindow, WindowEvidence
from semfuse_cli.mapping.config import Horizon, MapConfig
from semfuse_cli.mapping.errors import (
    MapConfigError,
    MapFileError,
    MapInputError,
    MapMergeError,
)
from semfuse_cli.mapping.log_bayes import entropy
from semfuse_cli.mapping.snapshot import VoxelSnapshot

#: Most negative log-probability a ``float16`` observation holds (its lowest finite value).
FLOAT16_LOWEST = float(np.finfo(np.float16).min)


class SemanticVoxelMap:
    """An allocentric semantic voxel map with short- and infinite-horizon estimates.

    Args:
        num_classes: ``C``, the number of classes of the score vectors (2..256).
        config: the map settings; defaults to :class:`MapConfig` ``()``.
        spill_dir: a folder (missing or empty) for tiles that leave memory: with one, the
            map keeps the tiles within ``config.working_radius`` of the latest scan in memory
            and writes the others there (see :mod:`semfuse_cli.mapping._spill`); without one
            (or with ``working_radius = 0``) every voxel stays in memory.

    Raises:
        MapConfigError: a bad class count or a config that does not fit it.
        MapFileError: ``spill_dir`` is a file or a folder with files in it.
    """

    def __init__(
        self,
        num_classes: int,
        config: MapConfig | None = None,
        *,
        spill_dir: str | Path | None = None,
    ) -> None:
        config = MapConfig() if config is None else config
        self._num_classes = checked_num_classes(num_classes)
        config.check_classes(self._num_classes)
        self._config = config
        self._store = VoxelStore(self._num_classes, config)
        self._index = VoxelHashIndex()
        self._window = ScanWindow(config.horizon_scans, self._num_classes)
        self._stamps: list[int] = []
        self._dynamic = np.zeros(self._num_classes, dtype=np.bool_)
        if config.dynamic_policy == "short_only":
            self._dynamic[list(config.dynamic_classes)] = True
        self._working: WorkingSet | None = None
        if spill_dir is not None:
            self.spill_to(spill_dir)

    def spill_to(self, folder: str | Path) -> None:
        """Let tiles far from the latest scans leave memory for ``folder`` (missing or
        empty), for a map made before its folder existed; nothing with
        ``working_radius: 0``.

        Raises:
            MapConfigError: the map holds scans already, or spills elsewhere.
            MapFileError: ``folder`` is a file or a folder with files in it.
        """
        if self._working is not None or self.num_scans:
            raise MapConfigError("a map chooses its spill folder before its first scan.")
        if self._config.working_radius > 0:
            self._working = WorkingSet(Path(folder), self._num_classes, self._config)

    # ------------------------------------------------------------------ properties

    @property
    def num_classes(self) -> int:
        return self._num_classes

    @property
    def config(self) -> MapConfig:
        return self._config

    @property
    def num_voxels(self) -> int:
        """Voxels observed at least once (in memory and in tile files)."""
        on_disk = self._working.voxels_on_disk if self._working is not None else 0
        return self._store.size + on_disk

    @property
    def spilled(self) -> bool:
        """Whether tiles of this map have been written to its spill folder (then its
        complete state is memory and folder together; see :meth:`save_tiles`)."""
        return self._working is not None and self._working.spilled

    @property
    def spill_stats(self) -> dict[str, int]:
        """Tile traffic while integrating (:meth:`save_tiles` not counted) of a map with a
        spill folder: ``tiles_written``, ``tiles_read``,
        ``voxels_in_memory``, ``voxels_on_disk`` (empty without a spill folder)."""
        if self._working is None:
            return {}
        return {
            "tiles_written": self._working.tiles_written,
            "tiles_read": self._working.tiles_read,
            "voxels_in_memory": self._store.size,
            "voxels_on_disk": self._working.voxels_on_disk,
        }

    @property
    def spill_dir(self) -> Path | None:
        """The folder tiles are spilled to (None: the map stays in memory)."""
        return self._working.folder if self._working is not None else None

    @property
    def num_scans(self) -> int:
        """Scans integrated so far (merged maps: of both inputs)."""
        return len(self._stamps)

    @property
    def scan_stamps_ns(self) -> I64:
        """``(S,) int64`` stamps of the integrated scans in integration order."""
        return np.asarray(self._stamps, dtype=np.int64)

    @property
    def nbytes(self) -> int:
        """Bytes held in memory by the map: voxel rows (with capacity slack), hash index,
        window of the last ``n`` scans, scan table (tiles on disk excluded)."""
        held = self._store.nbytes + self._index.nbytes + self._window.nbytes
        if self._working is not None:
            held += self._working.nbytes
        return held + 8 * len(self._stamps)

    @property
    def window_nbytes(self) -> int:
        """Bytes of the short-horizon window (the last ``n`` scans' observations)."""
        return self._window.nbytes

    @property
    def bytes_per_voxel(self) -> int:
        """Bytes of one voxel's row, without index, window and capacity slack."""
        return row_nbytes(self._num_classes, self._config)

    # ------------------------------------------------------------------ integration

    def integrate(self, points_map: F32, scores: F32, stamp_ns: int) -> None:
        """Fuse one labeled scan into the map.

        Args:
            points_map: ``(N, 3) float32`` points in the map frame, m; non-finite rows
                (missing returns) are skipped.
            scores: ``(N, C) float32`` class scores per point after soft-max.
            stamp_ns: scan stamp, ns; stamps must not decrease from scan to scan.

        Raises:
            MapInputError: wrong shapes, non-finite scores, a decreasing stamp or points
                outside the representable extent. The map is unchanged then.
        """
        last = self._stamps[-1] if self._stamps else None
        points, scores = checked_scan(points_map, scores, stamp_ns, self._num_classes, last)
        scan_id = len(self._stamps)

        # 1. Voxelise; number the scan's voxels in key order (run id per point).
        coords = _planes.transpose(points)
        voxels = voxel_runs(coords, self._config.voxel_size)

        # 2. One observation per voxel: merge its points' log-scores (Eq. 7-8), normalise
        #    (Eq. 10-12 with a uniform prior). Checked before anything is written.
        measurement = merge_points(scores, voxels, self._num_classes, self._config)
        if not np.isfinite(measurement).all():
            raise MapInputError(
                f"scan at {stamp_ns} ns has NaN or infinite class scores; pass soft-max "
                "probabilities (finite, >= 0)."
            )
        xyz_sum = coordinate_sums(coords, voxels)

        # 3. Find the voxels' rows, appending rows for voxels seen for the first time
        #    (after reading back the tiles on disk that the scan reaches).
        working = self._working if voxels.counts.shape[0] else None
        if working is not None:
            codes = working.touch(voxels.keys, voxels.low, voxels.high, scan_id)
            working.read_back(codes, self._store, self._index)
        rows = self._rows_for(voxels.keys, scan_id)

        # 4. Enter the observations into the window; fold or drop the scan leaving it.
        self._push(rows, measurement, scan_id)

        # 5. Running mean position, counts and last observing scan.
        self._update_stats(rows, xyz_sum, voxels.counts, scan_id)
        self._stamps.append(int(stamp_ns))

        # 6. Tiles far from this scan and outside the window leave memory.
        if working is not None:
            window_start = scan_id + 1 - self._config.horizon_scans
            codes = working.due(voxels.low, voxels.high, window_start)
            working.spill(codes, self._store, self._index, self._window)

    def _rows_for(self, voxel_keys: U64, scan_id: int) -> I64:
        store = self._store
        rows = self._index.find(voxel_keys, store["keys"][: store.size]).astype(np.int64)
        new = rows < 0
        count = int(new.sum())
        if count:
            first = store.append(count)
            if self._working is not None:
                self._working.row_ids.append(count, first + self._working.voxels_on_disk)
            store["keys"][first : first + count] = voxel_keys[new]
            store["first_scan"][first : first + count] = scan_id
            self._index.insert(store["keys"][: store.size], first)
            rows[new] = np.arange(first, first + count)
        return rows

    def _push(self, rows: I64, measurement_cm: F32, scan_id: int) -> None:
        """Enter the ``(C, U)`` observations into the window; fold or drop the scan leaving it."""
        if not self._config.keeps_short:
            dynamic = self._is_dynamic(measurement_cm, np.dtype(np.float32))
            self._fold(rows, _planes.transpose(measurement_cm), dynamic)
            return
        dtype = np.dtype(self._config.deque_dtype)
        stored: NDArray[Any] = measurement_cm
        if dtype == np.float16:
            _planes.clamp_below(measurement_cm, FLOAT16_LOWEST)
            stored = _half.to_float16(measurement_cm)
        record = ScanRecord(
            scan_id=scan_id,
            rows=rows.astype(np.int32),
            obs=_planes.transpose(stored),
            dynamic=self._is_dynamic(measurement_cm, dtype),
        )
        leaving = self._window.push(record)
        if leaving is not None and self._config.keeps_long:
            self._fold(leaving.rows, leaving.obs, leaving.dynamic)

    def _fold(self, rows: Ints, observation: NDArray[Any], dynamic: Bool) -> None:
        """Fuse ``(R, C)`` observations into the infinite horizon (Eq. 9-12), skipping the
        dynamic ones."""
        if not self._config.keeps_long:
            return
        if dynamic.any():
            rows, observation = rows[~dynamic], observation[~dynamic]
        store = self._store
        fused = store.take("folded", rows)
        if observation.dtype == np.float16:
            _half.add_float16(fused, observation)  # Eq. 9
        else:
            fused += observation
        # Class-major, so that the normalisation reduces contiguous rows.
        fused = _planes.transpose(_planes.log_normalize_planes(_planes.transpose(fused)))
        store.put("folded", rows, fused)
        store["num_folded"][rows] += np.uint32(1)

    def _is_dynamic(self, values_cm: F32, dtype: np.dtype[Any]) -> Bool:
        """Whether an observation's best dynamic class beats its best static class, as
        stored in ``dtype``.

        ``values_cm`` holds ``(C, U)`` float32 log-probabilities. Rounding to ``dtype`` is
        monotonic, so the rounded maxima are the maxima of the rounded values.
        """
        if not self._dynamic.any():
            return np.zeros(values_cm.shape[1], dtype=np.bool_)
        dyn = values_cm[self._dynamic].max(axis=0).astype(dtype)
        sta = values_cm[~self._dynamic].max(axis=0).astype(dtype)
        out: Bool = dyn > sta
        return out

    def _update_stats(self, rows: I64, xyz_sum: F64, counts: I64, scan_id: int) -> None:
        """Fold the scan's ``(3, U)`` coordinate sums and ``(U,)`` counts into the rows."""
        store = self._store
        total = store.take("num_points", rows).astype(np.int64) + counts
        mean = store.take("mean", rows).T.astype(np.float64)
        step = counts * mean  # mean += (xyz_sum - counts * mean) / total, in place
        np.subtract(xyz_sum, step, out=step)
        step /= total
        mean += step
        store.put("mean", rows, _planes.transpose(mean.astype(np.float32)))
        store["num_points"][rows] = np.minimum(total, np.iinfo(np.uint32).max)
        store["num_scans"][rows] += np.uint32(1)
        store["last_scan"][rows] = scan_id

    # ------------------------------------------------------------------ tiles on disk

    def save_tiles(self) -> Path:
        """Write the whole map into its spill folder as a tiled map (every tile in memory,
        then ``manifest.npz``) and return the folder; the map stays usable.

        Raises:
            MapFileError: the map has no spill folder, or a file cannot be written.
        """
        if self._working is None:
            raise MapFileError(
                "this map has no spill folder; save it with save_npz(), or build it with "
                "SemanticVoxelMap(..., spill_dir=FOLDER)."
            )
        return self._working.write_all(self._store, self._window, self.scan_stamps_ns)

    # ------------------------------------------------------------------ read-out

    def _require(self, horizon: Horizon) -> None:
        _readout.require_horizon(self._config, horizon)

    def _window_evidence(self) -> WindowEvidence | None:
        return self._window.evidence() if self._config.keeps_short else None

    def _has_evidence(self, rows: I64, horizon: Horizon) -> Bool:
        """Whether each row holds evidence for ``horizon``."""
        folded = self._store["num_folded"][rows] if horizon == "long" else None
        return _readout.has_evidence(horizon, folded, self._window_evidence(), rows)

    def _estimate(self, rows: I64, horizon: Horizon) -> F32:
        """Normalised log-probabilities ``(R, C)`` of ``rows`` (uniform where no evidence)."""
        folded = self._store["folded"][rows] if horizon == "long" else None
        return _readout.estimate(horizon, folded, self._window_evidence(), rows, self._num_classes)

    def query(self, points: F32, horizon: Horizon) -> tuple[F32, Bool]:
        """Class probabilities of the voxels that contain ``points``.

        Args:
            points: ``(M, 3)`` positions in the map frame, m.
            horizon: ``"short"`` (last ``n`` scans per voxel) or ``"long"`` (all scans).

        Returns:
            ``probs (M, C) float32`` (rows of zeros where not found) and
            ``found (M,) bool``, whether the point's voxel holds evidence for the horizon.
        """
        self._require(horizon)
        pts = np.asarray(points)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise MapInputError(f"query points must have shape (M, 3), got {pts.shape}.")
        probs = np.zeros((pts.shape[0], self._num_classes), dtype=np.float32)
        found = np.zeros(pts.shape[0], dtype=np.bool_)
        idx, inside = _keys.voxel_indices_within(pts, self._config.voxel_size)
        hit = np.flatnonzero(inside)
        keys = _keys.pack(idx[hit])
        rows = self._index.find(keys, self._store["keys"][: self._store.size])
        if self._working is not None and self.spilled and horizon == "long":
            # Tiles on disk hold no window evidence: their long horizon is the fold.
            where, log_probs = self._working.query(keys[rows < 0])
            probs[hit[rows < 0][where]] = np.exp(log_probs)
            found[hit[rows < 0][where]] = True
        hit, rows64 = hit[rows >= 0], rows[rows >= 0].astype(np.int64)
        has = self._has_evidence(rows64, horizon)
        hit, rows64 = hit[has], rows64[has]
        probs[hit] = np.exp(self._estimate(rows64, horizon))
        found[hit] = True
        return probs, found

    def snapshot(self, horizon: Horizon) -> VoxelSnapshot:
        """All voxels with evidence for ``horizon``, sorted by voxel index.

        A spilled map is read back from its tiles for this (the whole snapshot is in memory
        then); :func:`semfuse_cli.mapping.stream.write_map_ply_streamed` exports one without.
        """
        self._require(horizon)
        if self.spilled:
            from semfuse_cli.mapping import stream
            from semfuse_cli.mapping.stored import TiledMap

            source = TiledMap.open(self.save_tiles())
            return _readout.concatenate(
                list(stream.snapshot_parts(source, horizon)),
                horizon,
                self._config.voxel_size,
                self._num_classes,
            )
        store = self._store
        order = np.argsort(store["keys"][: store.size]).astype(np.int64)
        rows = order[self._has_evidence(order, horizon)]
        count = rows.shape[0]
        log_probs = np.empty((count, self._num_classes), dtype=np.float32)
        labels = np.empty(count, dtype=np.uint8)
        ent = np.empty(count, dtype=np.float32)
        for begin in range(0, count, _readout.CHUNK_ROWS):  # bounds the temporaries of big maps
            part = slice(begin, begin + _readout.CHUNK_ROWS)
            log_probs[part] = self._estimate(rows[part], horizon)
            labels[part] = np.argmax(log_probs[part], axis=1)
            ent[part] = entropy(log_probs[part])
        keys = _keys.unpack(store["keys"][rows])
        stamps = self.scan_stamps_ns
        vs = self._config.voxel_size
        return VoxelSnapshot(
            voxel_size=float(vs),
            horizon=horizon,
            keys=keys,
            centers=((keys.astype(np.float64) + 0.5) * vs).astype(np.float32),
            means=store["mean"][rows],
            log_probs=log_probs,
            labels=labels,
            counts=store["num_points"][rows],
            scan_counts=store["num_scans"][rows],
            first_ns=stamps[store["first_scan"][rows]],
            last_ns=stamps[store["last_scan"][rows]],
            entropy=ent,
        )

    # ------------------------------------------------------------------ combination, files

    def merge(self, other: SemanticVoxelMap) -> SemanticVoxelMap:
        """A new map equal to integrating both maps' scans in time order (see merge_maps)."""
        from semfuse_cli.mapping.merge import merge_maps

        return merge_maps(self, other)

    def save_npz(self, path: str | Path) -> None:
        """Write the complete map state losslessly to an ``.npz`` file (atomically).

        A spilled map is streamed from its tiles into the same file it would have written
        without spilling (:func:`semfuse_cli.mapping.stream.write_map_npz_streamed`).
        """
        if self.spilled:
            from semfuse_cli.mapping import stream
            from semfuse_cli.mapping.stored import TiledMap

            stream.write_map_npz_streamed(TiledMap.open(self.save_tiles()), Path(path))
            return
        from semfuse_cli.mapping.npz_io import save_map_npz

        save_map_npz(self, Path(path))

    @classmethod
    def load_npz(cls, path: str | Path) -> SemanticVoxelMap:
        """Read a map written by :meth:`save_npz`; it continues exactly where it stopped."""
        from semfuse_cli.mapping.npz_io import load_map_npz

        return load_map_npz(Path(path))

    # ------------------------------------------------------------------ internal state

    @classmethod
    def _from_state(
        cls,
        num_classes: int,
        config: MapConfig,
        columns: dict[str, NDArray[Any]],
        stamps: I64,
        window: list[ScanRecord],
    ) -> SemanticVoxelMap:
        """A map holding exactly the given state (for merge and file loading)."""
        new = cls(num_classes, config)
        new._store = VoxelStore.from_arrays(num_classes, config, columns)
        new._index.rebuild(new._store["keys"][: new._store.size])
        new._window.replace(window)
        new._stamps = np.asarray(stamps, dtype=np.int64).tolist()
        return new

    def _state(self) -> tuple[dict[str, NDArray[Any]], I64, list[ScanRecord]]:
        """Read-only views of the used rows of every column, the scan stamps and the window.

        The views must not outlive the caller's use: a held view makes the next growth copy.

        Raises:
            MapMergeError: the map is spilled (its state is partly on disk).
        """
        if self.spilled:
            raise MapMergeError(
                "this map has spilled tiles to disk; write it with save_tiles() and combine "
                "tiled maps with semfuse_cli.mapping.merge_tiled_maps()."
            )
        size = self._store.size
        views = {name: arr[:size] for name, arr in self._store.arrays.items()}
        for view in views.values():
            view.flags.writeable = False
        return views, self.scan_stamps_ns, list(self._window)
