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

The reader handles the three PLY encodings (ascii, binary little- and big-endian) and
returns one element's scalar properties as native-endian arrays.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, Literal

import numpy as np
from numpy.typing import NDArray

from semfuse_cli.export.atomic import atomic_write
from semfuse_cli.export.errors import ExportInputError, PlyFormatError

SCORE_PREFIX = "score_"
CORE_PROPERTIES = ("x", "y", "z", "red", "green", "blue", "label", "in_fov")

# PLY type names (both the classic and the sized spellings) -> numpy kind and size.
_PLY_TYPES: Mapping[str, str] = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
# numpy kind and size -> the classic PLY name the writer uses.
_WRITE_NAMES: Mapping[str, str] = {
    "i1": "char",
    "u1": "uchar",
    "i2": "short",
    "u2": "ushort",
    "i4": "int",
    "u4": "uint",
    "f4": "float",
    "f8": "double",
}
_FORMATS = ("ascii", "binary_little_endian", "binary_big_endian")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_MAX_HEADER_LINES = 100_000
_MAX_LINE_BYTES = 65_536


@dataclass(frozen=True, slots=True)
class PlyProperty:
    """One property of a PLY element: ``dtype`` of its values; ``count_dtype`` is the
    length prefix's dtype for a list property, None for a scalar."""

    name: str
    dtype: np.dtype[np.generic]
    count_dtype: np.dtype[np.generic] | None = None


@dataclass(frozen=True, slots=True)
class PlyElement:
    """One element of a PLY file (``vertex``, ``face``, ...) with ``count`` records."""

    name: str
    count: int
    properties: tuple[PlyProperty, ...]


@dataclass(frozen=True, slots=True)
class PlyHeader:
    """A parsed PLY header.

    Attributes:
        format: ``ascii``, ``binary_little_endian`` or ``binary_big_endian``.
        elements: the elements in file order.
        comments: the ``comment`` lines' text, without the keyword.
        data_offset: byte offset of the first data byte (just after ``end_header``).
    """

    format: str
    elements: tuple[PlyElement, ...]
    comments: tuple[str, ...]
    data_offset: int

    def element(self, name: str) -> PlyElement:
        """The element called ``name``; raises :class:`PlyFormatError` listing the others."""
        for el in self.elements:
            if el.name == name:
                return el
        names = ", ".join(e.name for e in self.elements) or "(none)"
        raise PlyFormatError(f"the PLY file has no element {name!r}; its elements are {names}.")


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

    xyz: NDArray[np.float32]
    colors: NDArray[np.uint8] | None
    labels: NDArray[np.uint8] | None
    scores: NDArray[np.float32] | None
    class_names: tuple[str, ...]
    in_fov: NDArray[np.bool_] | None
    extra: Mapping[str, NDArray[np.generic]] = field(default_factory=dict)
    comments: tuple[str, ...] = ()

    @property
    def num_points(self) -> int:
        return int(self.xyz.shape[0])


# --------------------------------------------------------------------------------- writing


def write_labeled_cloud(
    path: str | Path,
    xyz: NDArray[np.floating],
    labels: NDArray[np.uint8],
    colors: NDArray[np.uint8] | None,
    *,
    scores: NDArray[np.float32] | None = None,
    in_fov: NDArray[np.bool_] | None = None,
    extra: Mapping[str, NDArray[np.generic]] | None = None,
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

    fields: list[tuple[str, str, tuple[int, ...]]] = [("xyz", "<f4", (3,)), ("rgb", "u1", (3,))]
    names: list[tuple[str, str]] = [("x", "f4"), ("y", "f4"), ("z", "f4")]
    names += [("red", "u1"), ("green", "u1"), ("blue", "u1"), ("label", "u1")]
    fields.append(("label", "u1", ()))
    columns: dict[str, NDArray[np.generic]] = {"xyz": pts, "rgb": rgb, "label": lab}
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

    # Sub-array fields keep xyz, rgb and scores as single strided copies; the packed layout
    # is byte-identical to one scalar property per header line.
    vertices = np.empty(n, dtype=np.dtype([(f, t, s) if s else (f, t) for f, t, s in fields]))
    for f, _, _ in fields:
        vertices[f] = columns[f]
    header = _cloud_header(n, names, comments)
    with atomic_write(path) as tmp, open(tmp, "wb") as fh:
        fh.write(header)
        vertices.tofile(fh)
    return Path(path)


def _check_column(name: str, values: NDArray[np.generic], n: int, kind: str) -> NDArray[np.generic]:
    arr = np.asarray(values)
    expected = "bool" if kind == "b" else "uint8"
    if arr.shape != (n,) or arr.dtype != np.dtype(expected):
        raise ExportInputError(
            f"{name} must be ({n},) {expected} (one per point), got {arr.shape} {arr.dtype}."
        )
    return arr


def _check_scores(
    scores: NDArray[np.float32], n: int, class_names: Sequence[str] | None
) -> tuple[NDArray[np.float32], tuple[str, ...]]:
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
        if not _NAME_RE.match(name):
            raise ExportInputError(
                f"class name {name!r} cannot be a PLY property name; use letters, digits and _."
            )
    if len(set(names)) != len(names):
        raise ExportInputError(f"class names repeat: {', '.join(names)}.")
    return sc, names


def _check_extra_name(name: str, has_scores: bool) -> None:
    if not _NAME_RE.match(name):
        raise ExportInputError(
            f"extra property name {name!r} is not valid in a PLY header; use letters, digits "
            "and _ (starting with a letter or _)."
        )
    if name in CORE_PROPERTIES or (has_scores and name.startswith(SCORE_PREFIX)):
        raise ExportInputError(
            f"extra property {name!r} clashes with a built-in property "
            f"({', '.join(CORE_PROPERTIES)}, {SCORE_PREFIX}<class>); rename it."
        )


def _extra_column(name: str, values: NDArray[np.generic], n: int) -> NDArray[np.generic]:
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
                f"that do not fit PLY's 32-bit {_WRITE_NAMES[narrow.str[1:]]}; store them "
                "as float64 or split them."
            )
        return arr.astype(narrow)
    if f"{arr.dtype.kind}{arr.dtype.itemsize}" not in _WRITE_NAMES:
        raise ExportInputError(
            f"extra property {name!r} has dtype {arr.dtype}, which PLY cannot store; use an "
            "integer (up to 32 bit), float32/float64 or bool array."
        )
    return arr


def _cloud_header(n: int, names: Sequence[tuple[str, str]], comments: Sequence[str]) -> bytes:
    lines = ["ply", "format binary_little_endian 1.0", "comment semfuse labeled scan"]
    for text in comments:
        if "\n" in text or "\r" in text:
            raise ExportInputError(f"a PLY comment must be one line, got {text!r}.")
        lines.append(f"comment {text}")
    lines.append(f"element vertex {n}")
    lines += [f"property {_WRITE_NAMES[kind]} {name}" for name, kind in names]
    lines.append("end_header")
    return ("\n".join(lines) + "\n").encode("utf-8")


# --------------------------------------------------------------------------------- reading


def read_ply_header(path: str | Path) -> PlyHeader:
    """Parse the header of a PLY file.

    Raises:
        PlyFormatError: the file cannot be opened, is not a PLY file or its header is
            malformed.
    """
    with _open(path) as fh:
        return _parse_header(fh, Path(path))


def read_ply(path: str | Path, element: str = "vertex") -> dict[str, NDArray[np.generic]]:
    """Read one element's scalar properties from an ascii or binary PLY file.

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
    p = Path(path)
    with _open(p) as fh:
        header = _parse_header(fh, p)
        target = header.element(element)
        lists = [prop.name for prop in target.properties if prop.count_dtype is not None]
        if lists:
            raise PlyFormatError(
                f"{p}: element {element!r} has list properties ({', '.join(lists)}); only "
                "scalar properties can be read as point data."
            )
        if header.format == "ascii":
            return _read_ascii(fh, p, header, target)
        return _read_binary(fh, p, header, target)


def read_labeled_cloud(path: str | Path) -> LabeledCloud:
    """Read a labeled scan written by :func:`write_labeled_cloud` (or any PLY point cloud
    with ``x y z``; missing optional properties come back as None).

    Raises:
        PlyFormatError: the file has no ``x y z`` or a ``label`` outside 0..255.
    """
    p = Path(path)
    props = read_ply(p)
    missing = [c for c in "xyz" if c not in props]
    if missing:
        raise PlyFormatError(
            f"{p} has no vertex propert{'y' if len(missing) == 1 else 'ies'} "
            f"{', '.join(missing)}; its properties are {', '.join(props)}."
        )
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


def _labels_u8(values: NDArray[np.generic], path: Path) -> NDArray[np.uint8]:
    if values.dtype.kind not in "iu" or (values.size and (values.min() < 0 or values.max() > 255)):
        raise PlyFormatError(
            f"{path}: 'label' must hold integer class ids in 0..255, got dtype {values.dtype}."
        )
    return np.asarray(values, dtype=np.uint8)


def _open(path: str | Path) -> BinaryIO:
    try:
        return open(path, "rb")
    except OSError as err:
        raise PlyFormatError(f"cannot open PLY file {path}: {err.strerror}.") from err


def _parse_header(fh: BinaryIO, path: Path) -> PlyHeader:
    first = fh.readline(_MAX_LINE_BYTES).rstrip(b"\r\n")
    if first != b"ply":
        raise PlyFormatError(f"{path} is not a PLY file (it does not start with 'ply').")
    fmt = ""
    comments: list[str] = []
    elements: list[tuple[str, int, list[PlyProperty]]] = []
    for number in range(2, _MAX_HEADER_LINES):
        raw = fh.readline(_MAX_LINE_BYTES)
        if not raw:
            raise PlyFormatError(f"{path}: the PLY header ends before 'end_header'.")
        line = raw.decode("latin-1").strip()
        words = line.split()
        if not words or words[0] in ("obj_info",):
            continue
        key = words[0]
        if key == "end_header":
            if not fmt:
                raise PlyFormatError(f"{path}: the PLY header has no 'format' line.")
            done = tuple(PlyElement(n, c, tuple(ps)) for n, c, ps in elements)
            return PlyHeader(fmt, done, tuple(comments), fh.tell())
        if key == "comment":
            comments.append(line[len("comment") :].strip())
        elif key == "format":
            if len(words) != 3 or words[1] not in _FORMATS:
                raise PlyFormatError(
                    f"{path} line {number}: unknown PLY format {line!r}; expected one of "
                    f"{', '.join(_FORMATS)}."
                )
            fmt = words[1]
        elif key == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise PlyFormatError(f"{path} line {number}: malformed element line {line!r}.")
            elements.append((words[1], int(words[2]), []))
        elif key == "property":
            if not elements:
                raise PlyFormatError(f"{path} line {number}: a property before any element.")
            elements[-1][2].append(_parse_property(words, path, number))
        else:
            raise PlyFormatError(f"{path} line {number}: unknown PLY header line {line!r}.")
    raise PlyFormatError(f"{path}: no 'end_header' in the first {_MAX_HEADER_LINES} lines.")


def _parse_property(words: list[str], path: Path, number: int) -> PlyProperty:
    def dtype(name: str) -> np.dtype[np.generic]:
        if name not in _PLY_TYPES:
            raise PlyFormatError(
                f"{path} line {number}: unknown PLY type {name!r}; known types are "
                f"{', '.join(_PLY_TYPES)}."
            )
        return np.dtype(_PLY_TYPES[name])

    if len(words) == 3:
        return PlyProperty(words[2], dtype(words[1]))
    if len(words) == 5 and words[1] == "list":
        return PlyProperty(words[4], dtype(words[3]), dtype(words[2]))
    raise PlyFormatError(f"{path} line {number}: malformed property line {' '.join(words)!r}.")


def _read_binary(
    fh: BinaryIO, path: Path, header: PlyHeader, target: PlyElement
) -> dict[str, NDArray[np.generic]]:
    order: Literal["<", ">"] = "<" if header.format == "binary_little_endian" else ">"
    offset = header.data_offset
    for el in header.elements:
        if el is target:
            break
        if any(prop.count_dtype is not None for prop in el.properties):
            raise PlyFormatError(
                f"{path}: element {el.name!r} with list properties comes before "
                f"{target.name!r} in a binary file; it cannot be skipped without parsing it."
            )
        offset += el.count * sum(prop.dtype.itemsize for prop in el.properties)
    record = np.dtype([(prop.name, prop.dtype.newbyteorder(order)) for prop in target.properties])
    fh.seek(offset)
    data = np.fromfile(fh, dtype=record, count=target.count)
    if data.shape[0] != target.count:
        raise PlyFormatError(
            f"{path} is truncated: the header announces {target.count} {target.name} records "
            f"but the file holds {data.shape[0]}."
        )
    return {prop.name: data[prop.name].astype(prop.dtype) for prop in target.properties}


def _read_ascii(
    fh: BinaryIO, path: Path, header: PlyHeader, target: PlyElement
) -> dict[str, NDArray[np.generic]]:
    # ascii elements are one record per line, so earlier elements are skipped by line count.
    lines = [ln for ln in fh.read().decode("latin-1").splitlines() if ln.strip()]
    start = 0
    for el in header.elements:
        if el is target:
            break
        start += el.count
    rows = lines[start : start + target.count]
    if len(rows) != target.count:
        raise PlyFormatError(
            f"{path} is truncated: the header announces {target.count} {target.name} records "
            f"but the file holds {len(rows)}."
        )
    width = len(target.properties)
    if target.count == 0:
        table = np.empty((0, width), dtype=np.float64)
    else:
        try:
            table = np.loadtxt(rows, dtype=np.float64, ndmin=2, comments=None)
        except ValueError as err:
            raise PlyFormatError(f"{path}: malformed ascii {target.name} data: {err}.") from err
    if table.shape[1] != width:
        raise PlyFormatError(
            f"{path}: ascii {target.name} rows have {table.shape[1]} values, the header "
            f"declares {width} properties."
        )
    return {prop.name: table[:, i].astype(prop.dtype) for i, prop in enumerate(target.properties)}
