"""The annotated ground-truth map: labelled voxels of everything the LiDAR hit.

Like the paper's manually annotated map (Fig. 8a), it aggregates the (noise-free) LiDAR
hits of the whole flight in the ``map`` frame — moving objects leave their swept tracks —
into voxels of ``voxel_size`` (index ``floor(xyz / voxel_size)``). Each voxel stores the
centroid of its hits and the majority label (ties go to the smaller id). The file format is
DESIGN.md's: a binary little-endian PLY with ``x y z`` float32 and ``label`` uint8 vertex
properties, and a YAML sidecar with ``voxel_size``, ``label_set: fused`` and the classes.

Accumulation is streaming: per-(voxel, label) counts and coordinate sums are merged every
few million points, so memory follows the mapped area, not the flight length.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from semfuse_cli._arrays import F32, F64, I64, U8, U64
from semfuse_cli.io.atomic import Partial
from semfuse_cli.io.errors import FileWriteError
from semfuse_cli.mapping import _keys
from semfuse_cli.sim.errors import SimError
from semfuse_cli.taxonomy import load_taxonomy

_FLUSH = 4_000_000
# The first comment of every annotated map PLY; it also tells a map this simulator wrote.
_COMMENT = "semfuse simulator annotated map"


@dataclass(frozen=True, slots=True, eq=False)
class AnnotatedMap:
    """Voxels of the map: ``centroids (M, 3) float32``, ``labels (M,) uint8``,
    ``points (M,) int64`` hits per voxel, sorted by voxel key."""

    voxel_size: float
    centroids: F32
    labels: U8
    points: I64

    @property
    def num_voxels(self) -> int:
        return int(self.labels.shape[0])


def voxel_keys(points: F32, voxel_size: float) -> U64:
    """The packed key of every point's voxel, in the voxel map's layout (``mapping._keys``)."""
    idx, inside = _keys.voxel_indices_within(points, voxel_size)
    if not np.all(inside):
        raise SimError(
            f"a point lies outside voxels {_keys.INDEX_MIN.tolist()}..{_keys.INDEX_MAX.tolist()} "
            f"of {voxel_size} m around the map origin"
        )
    return _keys.pack(idx)


class VoxelAccumulator:
    """Adds labelled points; :meth:`result` votes each voxel's label."""

    def __init__(self, voxel_size: float) -> None:
        self.voxel_size = voxel_size
        self._pending: list[tuple[U64, U8, F64]] = []
        self._pending_n = 0
        # merged state: per (voxel, label), in (voxel, label) order: count and coordinate sums
        self._keys = np.zeros(0, np.uint64)
        self._labels = np.zeros(0, np.uint8)
        self._counts = np.zeros(0, np.int64)
        self._sums = np.zeros((0, 3), np.float64)
        self.num_points = 0

    def add(self, points: F32, labels: U8) -> None:
        """Add ``points (N, 3)`` in ``map`` with their ``labels (N,) uint8``."""
        if points.shape[0] == 0:
            return
        keys = voxel_keys(points, self.voxel_size)
        self._pending.append((keys, labels.astype(np.uint8), points.astype(np.float64)))
        self._pending_n += points.shape[0]
        self.num_points += points.shape[0]
        if self._pending_n >= _FLUSH:
            self._merge()

    def _merge(self) -> None:
        if not self._pending:
            return
        keys = np.concatenate([self._keys, *[k for k, _, _ in self._pending]])
        labels = np.concatenate([self._labels, *[c for _, c, _ in self._pending]])
        counts = np.concatenate([self._counts, np.ones(self._pending_n, np.int64)])
        sums = np.concatenate([self._sums, *[p for _, _, p in self._pending]])
        # The distinct (voxel, label) pairs in order, and each entry's pair: the sums below
        # add the entries in their arrival order.
        order = np.lexsort((labels, keys))
        k, c = keys[order], labels[order]
        start = np.r_[True, (k[1:] != k[:-1]) | (c[1:] != c[:-1])]
        inverse = np.empty(order.size, np.int64)
        inverse[order] = np.cumsum(start) - 1
        n = int(np.count_nonzero(start))
        self._counts = np.bincount(inverse, weights=counts, minlength=n).astype(np.int64)
        self._sums = np.stack(
            [np.bincount(inverse, weights=sums[:, i], minlength=n) for i in range(3)], 1
        )
        self._keys, self._labels = k[start], c[start]
        self._pending = []
        self._pending_n = 0

    def result(self) -> AnnotatedMap:
        """Majority label (ties: smaller id) and centroid of every voxel."""
        self._merge()
        voxel, label = self._keys, self._labels
        # keys are sorted by (voxel, label): the first maximum per voxel is the smallest id
        order = np.lexsort((label, -self._counts, voxel))
        v_sorted = voxel[order]
        first = np.r_[True, v_sorted[1:] != v_sorted[:-1]]
        # ...and by voxel: each voxel's entries are one run
        runs = np.r_[True, voxel[1:] != voxel[:-1]]
        uniq_voxel, inverse = voxel[runs], np.cumsum(runs) - 1
        total = np.bincount(inverse, weights=self._counts, minlength=uniq_voxel.size)
        sums = np.stack(
            [
                np.bincount(inverse, weights=self._sums[:, i], minlength=uniq_voxel.size)
                for i in range(3)
            ],
            1,
        )
        centroids = _inside(sums / total[:, None], uniq_voxel, self.voxel_size)
        return AnnotatedMap(
            voxel_size=self.voxel_size,
            centroids=centroids,
            labels=label[order][first],
            points=total.astype(np.int64),
        )


def _inside(centroids: F64, keys: U64, size: float) -> F32:
    """Centroids as float32 strictly inside their voxels.

    A centroid of points in a voxel lies in it, but rounding to float32 can push one onto
    the neighbour's side of a face; readers key voxels by ``floor(xyz / size)``, so such a
    point is pulled back inside (or replaced by the voxel centre).
    """
    idx = _keys.unpack(keys).astype(np.int64)
    lo = idx.astype(np.float64) * size
    margin = 1e-3 * size
    out = np.clip(centroids, lo + margin, lo + size - margin).astype(np.float32)
    wrong = np.any(np.floor(out.astype(np.float64) / size).astype(np.int64) != idx, axis=1)
    out[wrong] = (lo[wrong] + size / 2).astype(np.float32)
    return out


def map_paths(out: Path) -> tuple[Path, Path]:
    """``OUT`` stem + ``.ply`` and ``.yaml``, beside the log (a folder log too)."""
    stem = out.name[: -len(out.suffix)] if out.suffix in (".mcap", ".bag") else out.name
    return out.with_name(stem + ".ply"), out.with_name(stem + ".yaml")


def check_map_replaceable(out: Path, *, overwrite: bool) -> None:
    """Raise unless the annotated map beside the log ``out`` may be written: files that
    are missing or empty are; existing ones only with ``overwrite`` and only when this
    simulator wrote them (the PLY's header comment, the sidecar's ``map_file`` and
    ``map_vote`` keys).

    Raises:
        SimError: a map file exists and may not be replaced.
    """
    ply, side = map_paths(out)
    for path, ours in ((ply, _is_our_ply), (side, lambda p: _is_our_sidecar(p, ply.name))):
        if path.is_symlink() or (path.exists() and not path.is_file()):
            raise SimError(
                f"{path} (the annotated map beside {out.name}) exists and is not a file; "
                "semfuse will not replace it. Choose another log name."
            )
        if not path.exists() or path.stat().st_size == 0:
            continue
        if not overwrite:
            raise SimError(
                f"{path} (the annotated map beside {out.name}) already exists; pass "
                "--overwrite to replace it, or choose another log name."
            )
        if not ours(path):
            raise SimError(
                f"{path} exists and is not an annotated map semfuse simulate wrote, so "
                "semfuse will not replace it, even with --overwrite; choose another log "
                "name or move it away first."
            )


def _head(path: Path, size: int) -> bytes:
    try:
        with path.open("rb") as fh:
            return fh.read(size)
    except OSError:
        return b""


def _is_our_ply(path: Path) -> bool:
    header = _head(path, 4096).partition(b"end_header")[0]
    return header.startswith(b"ply\n") and f"\ncomment {_COMMENT}".encode() in header


def _is_our_sidecar(path: Path, ply_name: str) -> bool:
    text = _head(path, 1 << 20)
    try:
        data = yaml.safe_load(text.decode("utf-8"))
    except (UnicodeDecodeError, yaml.YAMLError):
        return False
    return isinstance(data, dict) and data.get("map_file") == ply_name and "map_vote" in data


def ply_bytes(amap: AnnotatedMap, comments: list[str]) -> bytes:
    """The binary little-endian PLY of ``amap``."""
    header = ["ply", "format binary_little_endian 1.0"]
    header += [f"comment {c}" for c in comments]
    header += [
        f"element vertex {amap.num_voxels}",
        "property float x",
        "property float y",
        "property float z",
        "property uchar label",
        "end_header",
    ]
    dtype = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "u1")])
    rec = np.empty(amap.num_voxels, dtype)
    rec["x"], rec["y"], rec["z"] = amap.centroids[:, 0], amap.centroids[:, 1], amap.centroids[:, 2]
    rec["label"] = amap.labels
    return ("\n".join(header) + "\n").encode("ascii") + rec.tobytes()


def write_annotated_map(out: Path, amap: AnnotatedMap, description: str) -> tuple[Path, Path]:
    """Write the PLY and its YAML sidecar next to the log ``out``; returns both paths.

    Raises:
        SimError: a file cannot be written; an earlier map is then left as it was.
    """
    with map_files(out) as staged:
        staged.extend(stage_annotated_map(out, amap, description))
        for partial in staged:
            partial.commit()
    return staged[0].target, staged[1].target


@contextmanager
def map_files(out: Path) -> Iterator[list[Partial]]:
    """A list for the annotated map's files staged beside the log ``out`` (the block
    stages and commits them): a write error raises :class:`SimError`, and a file not
    committed when the block ends is discarded, so an earlier map stays as it was."""
    staged: list[Partial] = []
    try:
        yield staged
    except FileWriteError as err:
        raise SimError(f"cannot write the annotated map next to {out}: {err}") from err
    finally:
        for partial in staged:
            partial.discard()


def stage_annotated_map(out: Path, amap: AnnotatedMap, description: str) -> list[Partial]:
    """The PLY and its sidecar written under their partial names (the caller commits or
    discards them, e.g. together with the log).

    Raises:
        SimError: a file cannot be written (nothing is left of it).
    """
    ply, side = map_paths(out)
    tax = load_taxonomy()
    comments = [
        f"{_COMMENT}: {description}",
        f"voxel_size {amap.voxel_size}",
        "voxel index = floor(xyz / voxel_size), grid origin at (0,0,0) of frame map",
        "xyz = centroid of the noise-free LiDAR hits in the voxel; label = majority fused id",
    ]
    counts = np.bincount(amap.labels, minlength=256)
    points = np.bincount(amap.labels, weights=amap.points, minlength=256)
    sidecar = {
        "label_set": "fused",
        "taxonomy": tax.name,
        "voxel_size": float(amap.voxel_size),
        "voxel_origin": [0.0, 0.0, 0.0],
        "frame_id": "map",
        "map_file": ply.name,
        "map_position": "centroid",
        "map_vote": "majority",
        "ignore_ids": [tax.unlabeled_id],
        "num_points": int(amap.points.sum()),
        "num_voxels": amap.num_voxels,
        "description": description,
        "classes": {c.id: c.name for c in tax.classes},
        "labels": [
            {
                "id": c.id,
                "name": c.name,
                "color_rgb": list(c.color),
                "voxels_in_map": int(counts[c.id]),
                "points": int(points[c.id]),
            }
            for c in tax.classes
        ],
    }
    staged: list[Partial] = []
    try:
        for path, data in (
            (ply, ply_bytes(amap, comments)),
            (side, yaml.safe_dump(sidecar, sort_keys=False).encode()),
        ):
            staged.append(Partial(path))
            staged[-1].tmp.write_bytes(data)
    except (OSError, FileWriteError) as err:
        for partial in staged:
            partial.discard()
        raise SimError(f"cannot write the annotated map next to {out}: {err}") from err
    return staged
