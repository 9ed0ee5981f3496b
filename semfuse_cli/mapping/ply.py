"""PLY export of a voxel snapshot: binary little-endian, written with numpy, atomically."""

from __future__ import annotations

import math
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, Literal

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, U8
from semfuse_cli.io.errors import FileInputError
from semfuse_cli.io.ply import PlyElement, ply_properties, write_ply
from semfuse_cli.mapping.errors import MapFileError, MapInputError, map_write_errors
from semfuse_cli.mapping.snapshot import VoxelSnapshot

Position = Literal["center", "mean"]


def score_names(num_classes: int, class_names: Sequence[str] | None = None) -> list[str]:
    """The probability properties: ``score_<class>`` as the labeled clouds name them
    (``score_<id>`` without class names).

    Raises:
        MapInputError: ``class_names`` does not name ``num_classes`` classes.
    """
    if class_names is None:
        return [f"score_{i}" for i in range(num_classes)]
    if len(class_names) != num_classes:
        raise MapInputError(
            f"class_names names {len(class_names)} classes, the map has {num_classes}; pass "
            "the taxonomy the map was built with."
        )
    return [f"score_{name}" for name in class_names]


def normalized_entropy(entropy_nats: F32, num_classes: int) -> F32:
    """Entropy in nats divided by ``ln C``: 0 certain .. 1 uniform, the clouds' unit."""
    out: F32 = (entropy_nats / np.float32(math.log(max(num_classes, 2)))).astype(np.float32)
    return out


def ply_vertex_dtype(
    num_classes: int, class_names: Sequence[str] | None = None
) -> np.dtype[np.void]:
    """The vertex record written by :func:`write_map_ply` (also what a reader expects)."""
    fields: list[tuple[str, str]] = [
        ("x", "<f4"),
        ("y", "<f4"),
        ("z", "<f4"),
        ("label", "u1"),
        ("red", "u1"),
        ("green", "u1"),
        ("blue", "u1"),
        ("count", "<i4"),
        ("entropy", "<f4"),
    ]
    fields += [(name, "<f4") for name in score_names(num_classes, class_names)]
    return np.dtype(fields)


#: Vertices per block written at a time.
PLY_CHUNK = 1 << 18


def default_palette(num_classes: int) -> U8:
    """``(C, 3) uint8`` distinct colours (golden-angle hues) for maps without a taxonomy."""
    hue = (np.arange(num_classes) * 0.618033988749895) % 1.0
    sector = np.floor(hue * 6.0).astype(np.int64)
    frac = hue * 6.0 - sector
    value, low = 0.95, 0.95 * 0.35
    rise, fall = low + (value - low) * frac, value - (value - low) * frac
    table = np.stack(
        [
            np.choose(sector, [value, fall, low, low, rise, value]),
            np.choose(sector, [rise, value, value, fall, low, low]),
            np.choose(sector, [low, low, rise, value, value, fall]),
        ],
        axis=1,
    )
    colours: U8 = np.round(table * 255.0).astype(np.uint8)
    return colours


def write_map_ply(
    snapshot: VoxelSnapshot,
    path: str | Path,
    *,
    colors: U8 | None = None,
    position: Position = "center",
    class_names: Sequence[str] | None = None,
) -> None:
    """Write a snapshot as a PLY point cloud, one vertex per voxel.

    Vertex properties: ``x y z`` (float, voxel centre or mean position), ``label`` (uchar),
    ``red green blue`` (uchar, the label's colour), ``count`` (int, points fused),
    ``entropy`` (float, normalized: 0 certain .. 1 uniform, as in the labeled clouds) and
    ``score_<class>`` (float class probabilities, named as in the clouds).

    Args:
        snapshot: the voxels to write.
        path: output file; written through a temporary file in the same folder.
        colors: ``(C, 3) uint8`` colour per class (the taxonomy's colour table);
            :func:`default_palette` when omitted.
        position: ``"center"`` (voxel centres, the annotated-map convention) or ``"mean"``.
        class_names: the ``C`` class names (``score_<id>`` properties when omitted).

    Raises:
        MapInputError: bad ``position``, colour table or class names.
        MapFileError: the file cannot be written.
    """

    def chunks() -> Iterator[VoxelSnapshot]:
        # Chunks of vertices keep the buffer small next to a map of millions of voxels.
        for begin in range(0, snapshot.num_voxels, PLY_CHUNK):
            yield _slice(snapshot, slice(begin, begin + PLY_CHUNK))

    write_map_ply_chunks(
        chunks(),
        snapshot.num_voxels,
        path,
        num_classes=snapshot.num_classes,
        voxel_size=snapshot.voxel_size,
        horizon=snapshot.horizon,
        colors=colors,
        position=position,
        class_names=class_names,
    )


def write_map_ply_chunks(
    chunks: Iterable[VoxelSnapshot],
    count: int | None,
    path: str | Path,
    *,
    num_classes: int,
    voxel_size: float,
    horizon: str,
    colors: U8 | None = None,
    position: Position = "center",
    class_names: Sequence[str] | None = None,
) -> int:
    """:func:`write_map_ply` of a snapshot given as consecutive chunks of any sizes (a vertex
    depends on its voxel alone), e.g. streamed from tiles; returns the number of voxels
    written.

    Args:
        count: the voxels the chunks hold in all; ``None`` when not known beforehand: the
            vertices then go through a temporary file beside ``path`` until they are counted
            (the header, which states the count, comes first).

    Raises:
        MapInputError: bad ``position`` or colour table.
        MapFileError: the file cannot be written, or the chunks do not hold ``count`` voxels.
    """
    if position not in ("center", "mean"):
        raise MapInputError(f"position must be 'center' or 'mean', got {position!r}.")
    c = num_classes
    table = default_palette(c) if colors is None else np.asarray(colors)
    if table.shape != (c, 3) or table.dtype != np.uint8:
        raise MapInputError(
            f"colors must be a ({c}, 3) uint8 table (one RGB colour per class), got "
            f"{table.shape} {table.dtype}."
        )
    dtype = ply_vertex_dtype(c, class_names)
    comments = _comments(voxel_size, horizon, position)
    records = (_vertices(chunk, slice(None), table, position, dtype) for chunk in chunks)
    with map_write_errors("map PLY"):
        try:
            if count is not None:
                element = PlyElement("vertex", count, ply_properties(dtype))
                write_ply(path, element, records, comments=comments)
                return count
            with tempfile.TemporaryFile(dir=Path(path).parent, prefix=".semfuse-ply-") as body:
                count = 0
                for block in records:
                    block.tofile(body)
                    count += int(block.shape[0])
                body.seek(0)
                element = PlyElement("vertex", count, ply_properties(dtype))
                write_ply(path, element, _read_back(body, dtype, count), comments=comments)
                return count
        except FileInputError as err:
            raise MapFileError(f"the map PLY {path} was not written: {err}") from err
        except OSError as err:
            raise MapFileError(f"the map PLY {path} was not written: {err}.") from err


def _comments(voxel_size: float, horizon: str, position: Position) -> list[str]:
    return [
        "semfuse semantic voxel map",
        f"voxel_size {voxel_size!r}",
        f"horizon {horizon}",
        f"position {position}",
        "entropy normalized 0..1 (nats / ln C)",
    ]


def _read_back(body: IO[bytes], dtype: np.dtype[np.void], count: int) -> Iterator[NDArray[np.void]]:
    for begin in range(0, count, PLY_CHUNK):
        yield np.fromfile(body, dtype=dtype, count=min(PLY_CHUNK, count - begin))


def _slice(snapshot: VoxelSnapshot, part: slice) -> VoxelSnapshot:
    """The voxels ``part`` of a snapshot (views)."""
    names = ("keys", "centers", "means", "log_probs", "labels", "counts", "scan_counts")
    views = {name: getattr(snapshot, name)[part] for name in names}
    return VoxelSnapshot(
        voxel_size=snapshot.voxel_size,
        horizon=snapshot.horizon,
        first_ns=snapshot.first_ns[part],
        last_ns=snapshot.last_ns[part],
        entropy=snapshot.entropy[part],
        **views,
    )


def _vertices(
    snapshot: VoxelSnapshot,
    part: slice,
    table: U8,
    position: Position,
    dtype: np.dtype[np.void],
) -> NDArray[np.void]:
    labels = snapshot.labels[part]
    vertices = np.empty(labels.shape[0], dtype=dtype)
    xyz = (snapshot.centers if position == "center" else snapshot.means)[part]
    for axis, name in enumerate("xyz"):
        vertices[name] = xyz[:, axis]
    vertices["label"] = labels
    rgb = table[labels]
    for axis, name in enumerate(("red", "green", "blue")):
        vertices[name] = rgb[:, axis]
    vertices["count"] = np.minimum(snapshot.counts[part], np.iinfo(np.int32).max)
    vertices["entropy"] = normalized_entropy(snapshot.entropy[part], snapshot.num_classes)
    probs = np.exp(snapshot.log_probs[part])
    names = dtype.names[-probs.shape[1] :] if dtype.names else ()
    for i, name in enumerate(names):  # a loop over classes, not voxels
        vertices[name] = probs[:, i]
    return vertices
