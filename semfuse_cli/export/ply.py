"""Labeled point clouds as PLY files: one vectorized writer, a general reader.

The writer packs every vertex property into one numpy structured array and writes it with a
single call after the header (binary little-endian, the layout Open3D, CloudCompare,
MeshLab and numpy all read without conversion). Vertex properties, in this order:

==============================  ========  =====================================================
``x y z``                       float     position in metres (the pipeline: ``map`` frame)
``red green blue``              uchar     colour of the label (or any colour the caller gives)
``label``                       uchar     fused class id, 255 = unlabeled
``in_fov``                      uchar     1 where a camera saw the point (omitted when unknown)
``score_<class name>``          float     fused class probability, one per class (optional)
``<extra name>``                native    anything else: ``label_lidar``, ``range``, ...
==============================  ========  =====================================================

The PLY format itself (the header, the packed writing, the reader of the three encodings)
is :mod:`semfuse_cli.io.ply`; this module adds the labeled-cloud layout and raises
export's error types.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, U8, Array, Bool, Floats
from semfuse_cli.export.errors import ExportInputError, PlyFormatError, export_errors
from semfuse_cli.io import ply as _ply
from semfuse_cli.io.ply import (
    WRITE_TYPES,
    PlyElement,
    PlyHeader,
    PlyProperty,
    is_property_name,
)

__all__ = [
    "CORE_PROPERTIES",
    "SCORE_PREFIX",
    "LabeledCloud",
    "PlyElement",
    "PlyHeader",
    "PlyProperty",
    "read_labeled_cloud",
    "read_ply",
    "read_ply_header",
    "write_labeled_cloud",
]

SCORE_PREFIX = "score_"
CORE_PROPERTIES = ("x", "y", "z", "red", "green", "blue", "label", "in_fov")


@dataclass(frozen=True, slots=True, eq=False)
class LabeledCloud:
    """A labeled scan as read back from a PLY file written by :func:`write_labeled_cloud`.

    Attributes:
        xyz: ``(N, 3) float32`` positions.
        colors: ``(N, 3) uint8`` RGB, or None when the file has no colour.
        labels: ``(N,) uint8`` fused ids, or None when the file has no ``label``.
        scores: ``(N, C) float32`` per-class scores, or None when the file has none.
        class_names: the ``C`` class names of the ``score_*`` columns, in file order.
        in_fov: ``(N,) bool``, or None when the file has no ``in_fov``.
        extra: every other vertex property by name, ``(N,)`` arrays in their file dtype.
        comments: the header's comment lines.
    """

    xyz: F32
    colors: U8 | None
    labels: U8 | None
    scores: F32 | None
    class_names: tuple[str, ...]
    in_fov: Bool | None
    extra: Mapping[str, Array] = field(default_factory=dict)
    comments: tuple[str, ...] = ()

    @property
    def num_points(self) -> int:
        return int(self.xyz.shape[0])


# --------------------------------------------------------------------------------- writing

# Records per block when a cloud's columns are interleaved (8k x 85 B: ~0.7 MB, in L2).
_FILL_ROWS = 8192


def write_labeled_cloud(
    path: str | Path,
    xyz: Floats,
    labels: U8,
    colors: U8 | None,
    *,
    scores: F32 | None = None,
    in_fov: Bool | None = None,
    extra: Mapping[str, Array] | None = None,
    class_names: Sequence[str] | None = None,
    comments: Sequence[str] = (),
) -> Path:
    """Write one labeled scan as a binary little-endian PLY, atomically.

    Args:
        path: output ``.ply`` file; written through ``.<name>.partial`` in its folder.
        xyz: ``(N, 3)`` positions (stored as float32); ``evaluate`` expects the ``map``
            frame.
        labels: ``(N,) uint8`` fused class ids.
        colors: ``(N, 3) uint8`` RGB, or None for the fused taxonomy's label colours.
        scores: ``(N, C) float32`` class scores, or None to write no ``score_*`` columns.
        in_fov: ``(N,) bool`` camera field-of-view flag, or None to write no ``in_fov``.
        extra: more ``(N,)`` properties by name (``label_lidar``, ``label_image``,
            ``range``, ``entropy``, ``modalities``, ...); ``evaluate`` reads every uint8
            ``label_<source>`` as the labels of one source. Integer, float and bool arrays;
            bool is stored as uchar, int64/uint64 as int/uint when the values fit.
        class_names: the ``C`` names for the score columns; the fused taxonomy's names
            when None.
        comments: extra header comment lines (``stamp_ns 123``, ``frame_id os_sensor``).

    Returns:
        ``Path(path)``.

    Raises:
        ExportInputError: an array of the wrong shape or dtype, a bad property name.
        ExportFileError: the file cannot be written.
    """
    pts = np.asarray(xyz)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.dtype.kind != "f":
        raise ExportInputError(f"xyz must be an (N, 3) float array, got {pts.shape} {pts.dtype}.")
    n = int(pts.shape[0])
    lab = _check_column("labels", labels, n, "u1")
    if colors is None:
        from semfuse_cli.taxonomy import load_taxonomy

        colors = load_taxonomy().colorize(lab)
    rgb = np.asarray(colors)
    if rgb.shape != (n, 3) or rgb.dtype != np.uint8:
        raise ExportInputError(f"colors must be ({n}, 3) uint8 RGB, got {rgb.shape} {rgb.dtype}.")

    columns: dict[str, Array] = {"xyz": pts, "rgb": rgb, "label": lab}
    fields, names = _layout(
        columns, n, in_fov=in_fov, scores=scores, extra=extra, class_names=class_names
    )
    vertices = _packed(fields, columns, n)
    element = PlyElement("vertex", n, tuple(PlyProperty(name, np.dtype(k)) for name, k in names))
    with export_errors():
        return _ply.write_ply(
            path, element, [vertices], comments=["semfuse labeled scan", *comments]
        )


def _layout(
    columns: dict[str, Array],
    n: int,
    *,
    in_fov: Bool | None,
    scores: F32 | None,
    extra: Mapping[str, Array] | None,
    class_names: Sequence[str] | None,
) -> tuple[list[tuple[str, str, tuple[int, ...]]], list[tuple[str, str]]]:
    """The record fields and the header's properties of a labeled cloud; the optional
    columns checked and added to ``columns``."""
    fields: list[tuple[str, str, tuple[int, ...]]] = [("xyz", "<f4", (3,)), ("rgb", "u1", (3,))]
    names: list[tuple[str, str]] = [("x", "f4"), ("y", "f4"), ("z", "f4")]
    names += [("red", "u1"), ("green", "u1"), ("blue", "u1"), ("label", "u1")]
    fields.append(("label", "u1", ()))
    if in_fov is not None:
        columns["in_fov"] = _check_column("in_fov", in_fov, n, "b")
        fields.append(("in_fov", "u1", ()))
        names.append(("in_fov", "u1"))
    if scores is not None:
        sc, score_names = _check_scores(scores, n, class_names)
        columns["scores"] = sc
        fields.append(("scores", "<f4", (sc.shape[1],)))
        names += [(SCORE_PREFIX + name, "f4") for name in score_names]
    for name, values in (extra or {}).items():
        _check_extra_name(name, scores is not None)
        col = _extra_column(name, values, n)
        columns[f"extra_{name}"] = col
        fields.append((f"extra_{name}", col.dtype.newbyteorder("<").str, ()))
        names.append((name, f"{col.dtype.kind}{col.dtype.itemsize}"))
    return fields, names


def _packed(
    fields: list[tuple[str, str, tuple[int, ...]]],
    columns: dict[str, Array],
    n: int,
) -> NDArray[np.void]:
    """The vertex records: sub-array fields keep xyz, rgb and scores as single strided
    copies (the packed layout is byte-identical to one scalar property per header line),
    filled _FILL_ROWS records at a time so that each block of records stays in the CPU
    cache while its fields arrive (a whole-array copy per field evicts it between fields)."""
    vertices = np.empty(n, dtype=np.dtype([(f, t, s) if s else (f, t) for f, t, s in fields]))
    for start in range(0, n, _FILL_ROWS):
        block = vertices[start : start + _FILL_ROWS]
        for f, _, _ in fields:
            block[f] = columns[f][start : start + _FILL_ROWS]
    return vertices


def _check_column(name: str, values: Array, n: int, kind: str) -> Array:
    arr = np.asarray(values)
    expected = "bool" if kind == "b" else "uint8"
    if arr.shape != (n,) or arr.dtype != np.dtype(expected):
        raise ExportInputError(
            f"{name} must be ({n},) {expected} (one per point), got {arr.shape} {arr.dtype}."
        )
    return arr


def _check_scores(
    scores: F32, n: int, class_names: Sequence[str] | None
) -> tuple[F32, tuple[str, ...]]:
    sc = np.asarray(scores)
    if sc.ndim != 2 or sc.shape[0] != n or sc.dtype.kind != "f":
        raise ExportInputError(f"scores must be ({n}, C) float32, got {sc.shape} {sc.dtype}.")
    if class_names is None:
        from semfuse_cli.taxonomy import load_taxonomy

        class_names = load_taxonomy().names
    names = tuple(class_names)
    if len(names) != sc.shape[1]:
        raise ExportInputError(
            f"scores have {sc.shape[1]} columns but there are {len(names)} class names "
            f"({', '.join(names)}); pass class_names with one name per score column."
        )
    for name in names:
        if not is_property_name(name):
            raise ExportInputError(
                f"class name {name!r} cannot be a PLY property name; use letters, digits and _."
            )
    if len(set(names)) != len(names):
        raise ExportInputError(f"class names repeat: {', '.join(names)}.")
    return sc, names


def _check_extra_name(name: str, has_scores: bool) -> None:
    if not is_property_name(name):
        raise ExportInputError(
            f"extra property name {name!r} is not valid in a PLY header; use letters, digits "
            "and _ (starting with a letter or _)."
        )
    if name in CORE_PROPERTIES or (has_scores and name.startswith(SCORE_PREFIX)):
        raise ExportInputError(
            f"extra property {name!r} clashes with a built-in property "
            f"({', '.join(CORE_PROPERTIES)}, {SCORE_PREFIX}<class>); rename it."
        )


def _extra_column(name: str, values: Array, n: int) -> Array:
    arr = np.asarray(values)
    if arr.shape != (n,):
        raise ExportInputError(
            f"extra property {name!r} must have shape ({n},) (one value per point), got "
            f"{arr.shape}."
        )
    if arr.dtype == np.bool_:
        return arr.astype(np.uint8)
    if arr.dtype == np.float16:
        return arr.astype(np.float32)
    if arr.dtype.kind in "iu" and arr.dtype.itemsize == 8:
        narrow = np.dtype(f"{arr.dtype.kind}4")
        info = np.iinfo(narrow)
        if arr.size and (arr.min() < info.min or arr.max() > info.max):
            raise ExportInputError(
                f"extra property {name!r} has {arr.dtype} values {arr.min()}..{arr.max()} "
                f"that do not fit PLY's 32-bit {WRITE_TYPES[narrow.str[1:]]}; store them "
                "as float64 or split them."
            )
        return arr.astype(narrow)
    if f"{arr.dtype.kind}{arr.dtype.itemsize}" not in WRITE_TYPES:
        raise ExportInputError(
            f"extra property {name!r} has dtype {arr.dtype}, which PLY cannot store; use an "
            "integer (up to 32 bit), float32/float64 or bool array."
        )
    return arr


# --------------------------------------------------------------------------------- reading


def read_ply_header(path: str | Path) -> PlyHeader:
    """Parse the header of a PLY file (:func:`semfuse_cli.io.ply.read_ply_header`).

    Raises:
        PlyFormatError: the file cannot be opened, is not a PLY file or its header is
            malformed.
    """
    with export_errors():
        return _ply.read_ply_header(path)


def read_ply(path: str | Path, element: str = "vertex") -> dict[str, Array]:
    """Read one element's scalar properties from an ascii or binary PLY file
    (:func:`semfuse_cli.io.ply.read_ply`).

    Args:
        path: the ``.ply`` file.
        element: which element to read (``vertex`` for point clouds).

    Returns:
        property name -> ``(count,)`` array in the property's dtype, native byte order, in
        header order.

    Raises:
        PlyFormatError: not a PLY file, a malformed header, no such element, a list
            property in the element (meshes' faces are not point data), or fewer data than
            the header announces.
    """
    with export_errors():
        return _ply.read_ply(path, element)


def read_labeled_cloud(path: str | Path) -> LabeledCloud:
    """Read a labeled scan written by :func:`write_labeled_cloud` (or any PLY point cloud
    with ``x y z``; missing optional properties come back as None).

    Raises:
        PlyFormatError: the file has no ``x y z`` or a ``label`` outside 0..255.
    """
    p = Path(path)
    props = read_ply(p)
    with export_errors():
        _ply.require_xyz(props, p)
    xyz = np.stack([props.pop(c) for c in "xyz"], axis=1).astype(np.float32)
    colors = None
    if all(c in props for c in ("red", "green", "blue")):
        colors = np.stack([props.pop(c) for c in ("red", "green", "blue")], axis=1)
        colors = colors.astype(np.uint8)
    labels = _labels_u8(props.pop("label"), p) if "label" in props else None
    in_fov = props.pop("in_fov").astype(np.bool_) if "in_fov" in props else None
    score_keys = [k for k in props if k.startswith(SCORE_PREFIX)]
    scores = None
    if score_keys:
        scores = np.stack([props.pop(k) for k in score_keys], axis=1).astype(np.float32)
    return LabeledCloud(
        xyz=xyz,
        colors=colors,
        labels=labels,
        scores=scores,
        class_names=tuple(k[len(SCORE_PREFIX) :] for k in score_keys),
        in_fov=in_fov,
        extra=props,
        comments=read_ply_header(p).comments,
    )


def _labels_u8(values: Array, path: Path) -> U8:
    if values.dtype.kind not in "iu" or (values.size and (values.min() < 0 or values.max() > 255)):
        raise PlyFormatError(
            f"{path}: 'label' must hold integer class ids in 0..255, got dtype {values.dtype}."
        )
    return np.asarray(values, dtype=np.uint8)
