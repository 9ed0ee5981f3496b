"""A small PLY reader for point clouds: the vertex element as a numpy structured array.

Open3D's reader keeps only positions, colours and normals and drops custom properties such as
``label`` or ``in_fov``, so the evaluation reads PLY itself. Supported: ``ascii``,
``binary_little_endian`` and ``binary_big_endian`` files whose vertex element has scalar
properties (no lists). Elements before the vertex element are skipped when their size is
known (scalar properties); elements after it are never read.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from semfuse_cli.evaluation.errors import EvaluationError, PlyFormatError

PlyFormat = Literal["ascii", "binary_little_endian", "binary_big_endian"]

#: PLY scalar type names (both spellings of the spec) -> numpy type code without byte order.
_TYPES: dict[str, str] = {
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
_FORMATS: tuple[PlyFormat, ...] = ("ascii", "binary_little_endian", "binary_big_endian")
#: A header longer than this is not a point cloud header (it guards against binary junk).
_MAX_HEADER_BYTES = 1 << 20


@dataclass(frozen=True, slots=True)
class _Element:
    name: str
    count: int
    properties: tuple[tuple[str, str], ...]  # (name, numpy code); code "list" for lists


@dataclass(frozen=True, slots=True, eq=False)
class PlyVertices:
    """The vertex element of a PLY file.

    Attributes:
        path: the file read.
        format: its storage format.
        vertices: ``(N,)`` structured array, one field per vertex property in header order,
            with the property's dtype in native byte order (``float`` -> float32,
            ``uchar`` -> uint8, ...).
        comments: the header's ``comment`` lines, without the keyword, in order.
    """

    path: Path
    format: PlyFormat
    vertices: NDArray[np.void]
    comments: tuple[str, ...]

    @property
    def num_vertices(self) -> int:
        """Number of vertices ``N``."""
        return int(self.vertices.shape[0])

    @property
    def property_names(self) -> tuple[str, ...]:
        """The vertex property names, in header order."""
        return tuple(self.vertices.dtype.names or ())


def read_ply_vertices(path: str | Path) -> PlyVertices:
    """Read the vertex element of a PLY file.

    Args:
        path: a ``.ply`` file.

    Returns:
        The vertices as a structured array, with the format and the header comments.

    Raises:
        EvaluationError: the file does not exist or cannot be read.
        PlyFormatError: the header is malformed, the vertex element is missing or has list
            properties, or the data is shorter than the header says.
    """
    path = Path(path)
    if not path.is_file():
        raise EvaluationError(f"PLY file {path} does not exist (or is not a file).")
    try:
        with path.open("rb") as fh:
            header_lines, data_offset = _read_header(fh, path)
            fmt, elements, comments = _parse_header(header_lines, path)
            vertex_pos = _vertex_position(elements, path)
            if fmt == "ascii":
                fh.seek(data_offset)
                vertices = _read_ascii(fh, elements, vertex_pos, path)
            else:
                vertices = _read_binary(path, fmt, elements, vertex_pos, data_offset)
    except OSError as err:
        raise EvaluationError(f"cannot read PLY file {path}: {err}.") from err
    return PlyVertices(path=path, format=fmt, vertices=vertices, comments=comments)


def _read_header(fh: io.BufferedReader, path: Path) -> tuple[list[str], int]:
    lines: list[str] = []
    size = 0
    while True:
        raw = fh.readline()
        size += len(raw)
        if not raw:
            raise PlyFormatError(
                f"{path} is not a complete PLY file: the header has no 'end_header' line."
            )
        if size > _MAX_HEADER_BYTES:
            raise PlyFormatError(
                f"{path}: no 'end_header' within the first {_MAX_HEADER_BYTES} bytes; "
                "this is not a PLY point cloud."
            )
        try:
            line = raw.decode("ascii").rstrip("\r\n")
        except UnicodeDecodeError:
            raise PlyFormatError(
                f"{path}: the PLY header (line {len(lines) + 1}) is not ASCII text; "
                "is this a PLY file?"
            ) from None
        if not lines and line.strip() != "ply":
            raise PlyFormatError(
                f"{path} is not a PLY file: it starts with {line[:40]!r}, expected 'ply'."
            )
        lines.append(line)
        if line.strip() == "end_header":
            return lines, size


def _parse_header(
    lines: list[str], path: Path
) -> tuple[PlyFormat, list[_Element], tuple[str, ...]]:
    fmt: PlyFormat | None = None
    elements: list[_Element] = []
    comments: list[str] = []
    for number, line in enumerate(lines[1:-1], start=2):
        words = line.split()
        if not words:
            continue
        keyword = words[0]
        if keyword in ("comment", "obj_info"):
            comments.append(line.strip()[len(keyword) :].strip())
        elif keyword == "format":
            fmt = _parse_format(words, number, path)
        elif keyword == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise PlyFormatError(
                    f"{path}, header line {number}: expected 'element <name> <count>', "
                    f"got {line!r}."
                )
            elements.append(_Element(words[1], int(words[2]), ()))
        elif keyword == "property":
            if not elements:
                raise PlyFormatError(
                    f"{path}, header line {number}: 'property' before any 'element'."
                )
            last = elements[-1]
            prop = _parse_property(words, number, path)
            elements[-1] = _Element(last.name, last.count, (*last.properties, prop))
        else:
            raise PlyFormatError(
                f"{path}, header line {number}: unknown keyword {keyword!r} in {line!r}."
            )
    if fmt is None:
        raise PlyFormatError(f"{path}: the PLY header has no 'format' line.")
    return fmt, elements, tuple(comments)


def _parse_format(words: list[str], number: int, path: Path) -> PlyFormat:
    for fmt in _FORMATS:
        if len(words) >= 2 and words[1] == fmt:
            return fmt
    got = words[1] if len(words) >= 2 else "(nothing)"
    raise PlyFormatError(
        f"{path}, header line {number}: unknown PLY format {got!r}; expected one of "
        f"{', '.join(_FORMATS)}."
    )


def _parse_property(words: list[str], number: int, path: Path) -> tuple[str, str]:
    if len(words) == 5 and words[1] == "list":
        return words[4], "list"
    if len(words) != 3 or words[1] not in _TYPES:
        raise PlyFormatError(
            f"{path}, header line {number}: expected 'property <type> <name>' with a type "
            f"of {', '.join(sorted(set(_TYPES)))}, got {' '.join(words)!r}."
        )
    return words[2], _TYPES[words[1]]


def _vertex_position(elements: list[_Element], path: Path) -> int:
    names = [e.name for e in elements]
    if "vertex" not in names:
        raise PlyFormatError(
            f"{path} has no 'vertex' element (elements: {', '.join(names) or 'none'}); "
            "a point cloud stores its points as vertices."
        )
    pos = names.index("vertex")
    vertex = elements[pos]
    lists = [n for n, code in vertex.properties if code == "list"]
    if lists:
        raise PlyFormatError(
            f"{path}: vertex properties {', '.join(lists)} are lists; point clouds with list "
            "properties are not supported."
        )
    names_seen = [n for n, _ in vertex.properties]
    if len(set(names_seen)) != len(names_seen):
        raise PlyFormatError(f"{path}: vertex property names repeat: {', '.join(names_seen)}.")
    return pos


def _dtype(element: _Element, byte_order: str) -> np.dtype[np.void]:
    return np.dtype([(name, byte_order + code) for name, code in element.properties])


def _read_binary(
    path: Path, fmt: PlyFormat, elements: list[_Element], vertex_pos: int, data_offset: int
) -> NDArray[np.void]:
    order = "<" if fmt == "binary_little_endian" else ">"
    offset = data_offset
    for element in elements[:vertex_pos]:
        if any(code == "list" for _, code in element.properties):
            raise PlyFormatError(
                f"{path}: element {element.name!r} before the vertex element has list "
                "properties, so the vertex data cannot be located; write the vertex "
                "element first."
            )
        offset += element.count * _dtype(element, order).itemsize
    vertex = elements[vertex_pos]
    dtype = _dtype(vertex, order)
    needed = vertex.count * dtype.itemsize
    available = path.stat().st_size - offset
    if available < needed:
        raise PlyFormatError(
            f"{path} is truncated: the header declares {vertex.count} vertices "
            f"({needed} bytes), but only {max(available, 0)} bytes follow."
        )
    data = np.fromfile(path, dtype=dtype, count=vertex.count, offset=offset)
    if order == ">":
        data = data.astype(dtype.newbyteorder("="))
    return data


def _read_ascii(
    fh: io.BufferedReader, elements: list[_Element], vertex_pos: int, path: Path
) -> NDArray[np.void]:
    # One line per element item, as every ASCII writer does: skip the elements before.
    for element in elements[:vertex_pos]:
        for _ in range(element.count):
            if not fh.readline():
                raise PlyFormatError(f"{path} is truncated inside element {element.name!r}.")
    vertex = elements[vertex_pos]
    dtype = _dtype(vertex, "=")
    if vertex.count == 0:
        return np.empty(0, dtype=dtype)
    lines = [fh.readline() for _ in range(vertex.count)]
    if not lines[-1]:
        got = sum(1 for line in lines if line)
        raise PlyFormatError(
            f"{path} is truncated: the header declares {vertex.count} vertices, "
            f"the file has {got} vertex lines."
        )
    width = len(vertex.properties)
    try:
        table = np.loadtxt(io.BytesIO(b"".join(lines)), dtype=np.float64, ndmin=2)
    except ValueError as err:
        raise PlyFormatError(f"{path}: malformed ASCII vertex data: {err}.") from err
    if table.shape != (vertex.count, width):
        raise PlyFormatError(
            f"{path}: ASCII vertex lines must hold {width} values each "
            f"({', '.join(n for n, _ in vertex.properties)}), got a {table.shape} table."
        )
    data = np.empty(vertex.count, dtype=dtype)
    for column, (name, _) in enumerate(vertex.properties):
        data[name] = table[:, column]
    return data
