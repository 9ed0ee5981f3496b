"""PLY files: one general reader and the writing core (header + packed records).

**Reading** handles the three encodings (ascii, binary little- and big-endian) and returns
one element's scalar properties as native-endian arrays. Open3D's reader keeps positions,
colours and normals only and drops custom properties such as ``label`` or ``in_fov``, so
semfuse reads PLY itself. Elements before the one read are skipped (binary: by their record
size, so they must not hold list properties; ascii: one line per record); elements after it
are never read.

**Writing** packs an element's records into numpy structured arrays and writes each with a
single ``tofile`` after the header: binary little-endian, the layout Open3D, CloudCompare,
MeshLab and numpy read without conversion, through :func:`~semfuse_cli.io.atomic.atomic_write`.
The labeled clouds of :mod:`semfuse_cli.export` and the voxel maps of
:mod:`semfuse_cli.mapping` are written this way.
"""

from __future__ import annotations

import itertools
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Literal

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import Array
from semfuse_cli.io.atomic import atomic_write
from semfuse_cli.io.errors import FileInputError, PlyFormatError

PlyFormat = Literal["ascii", "binary_little_endian", "binary_big_endian"]

# PLY type names (both the classic and the sized spellings) -> numpy kind and size.
_READ_TYPES: Mapping[str, str] = {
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
#: numpy kind and size (``"f4"``) -> the classic PLY type name the writer uses.
WRITE_TYPES: Mapping[str, str] = {
    "i1": "char",
    "u1": "uchar",
    "i2": "short",
    "u2": "ushort",
    "i4": "int",
    "u4": "uint",
    "f4": "float",
    "f8": "double",
}
_FORMATS: tuple[PlyFormat, ...] = ("ascii", "binary_little_endian", "binary_big_endian")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# A header longer than this is not a point cloud header (it guards against binary junk).
_MAX_HEADER_BYTES = 1 << 20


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
        comments: the ``comment`` lines' text, without the keyword, in order.
        data_offset: byte offset of the first data byte (just after ``end_header``).
        path: the file the header was read from, for messages (None when unknown).
    """

    format: PlyFormat
    elements: tuple[PlyElement, ...]
    comments: tuple[str, ...]
    data_offset: int
    path: Path | None = None

    def element(self, name: str) -> PlyElement:
        """The element called ``name``; raises :class:`PlyFormatError` listing the others."""
        for el in self.elements:
            if el.name == name:
                return el
        names = ", ".join(e.name for e in self.elements) or "(none)"
        where = self.path if self.path is not None else "the PLY file"
        raise PlyFormatError(f"{where} has no element {name!r}; its elements are {names}.")


def is_property_name(name: str) -> bool:
    """Whether ``name`` can be a PLY property name (letters, digits and ``_``, not first a
    digit), so that every PLY reader splits the header line as meant."""
    return bool(_NAME_RE.match(name))


# --------------------------------------------------------------------------------- writing


def ply_properties(dtype: np.dtype[np.void]) -> tuple[PlyProperty, ...]:
    """One scalar PLY property per field of a structured record ``dtype``, in field order.

    Raises:
        FileInputError: a field is a sub-array or not a structured dtype at all.
    """
    if dtype.names is None:
        raise FileInputError(f"PLY records need a structured dtype, got {dtype}.")
    props = []
    for name in dtype.names:
        field = dtype[name]
        if field.shape:
            raise FileInputError(
                f"field {name!r} of {dtype} is a sub-array; list its PLY properties one by one."
            )
        props.append(PlyProperty(name, field.newbyteorder("=")))
    return tuple(props)


def ply_header(element: PlyElement, comments: Sequence[str] = ()) -> bytes:
    """The header of a binary little-endian PLY file that holds ``element`` only.

    Raises:
        FileInputError: a comment of several lines, a property name that is no PLY
            identifier, a list property, or a property type PLY cannot store.
    """
    lines = ["ply", "format binary_little_endian 1.0"]
    for text in comments:
        if "\n" in text or "\r" in text:
            raise FileInputError(f"a PLY comment must be one line, got {text!r}.")
        lines.append(f"comment {text}")
    lines.append(f"element {element.name} {element.count}")
    for prop in element.properties:
        if not is_property_name(prop.name):
            raise FileInputError(
                f"{prop.name!r} cannot be a PLY property name; use letters, digits and _ "
                "(starting with a letter or _)."
            )
        code = f"{prop.dtype.kind}{prop.dtype.itemsize}"
        if prop.count_dtype is not None or code not in WRITE_TYPES:
            raise FileInputError(
                f"PLY property {prop.name!r} of dtype {prop.dtype} cannot be written; the "
                f"writer stores scalar {', '.join(WRITE_TYPES.values())} properties."
            )
        lines.append(f"property {WRITE_TYPES[code]} {prop.name}")
    lines.append("end_header")
    return ("\n".join(lines) + "\n").encode("utf-8")


def write_ply(
    path: str | Path,
    element: PlyElement,
    records: Iterable[NDArray[np.void]],
    *,
    comments: Sequence[str] = (),
) -> Path:
    """Write one element as a binary little-endian PLY file, atomically.

    Args:
        path: the ``.ply`` file; written through ``.<name>.partial`` in its folder.
        element: the header: element name, record count and properties.
        records: the records in one or more blocks (chunks keep the memory of a large
            element small), each a structured array packed exactly like the properties
            (sub-array fields are fine: ``(3,) float32`` is three ``float`` properties);
            big-endian fields are converted.
        comments: header comment lines.

    Returns:
        ``Path(path)``.

    Raises:
        FileInputError: a bad header (see :func:`ply_header`), a block whose record size is
            not the properties' total, or not ``element.count`` records in all.
        FileWriteError: the file cannot be written.
    """
    header = ply_header(element, comments)
    itemsize = sum(prop.dtype.itemsize for prop in element.properties)
    written = 0
    with atomic_write(path) as tmp, open(tmp, "wb") as fh:
        fh.write(header)
        for block in records:
            if block.dtype.itemsize != itemsize:
                raise FileInputError(
                    f"PLY records of {block.dtype.itemsize} bytes do not match the "
                    f"{itemsize} bytes of the {element.name} properties "
                    f"({', '.join(p.name for p in element.properties)})."
                )
            little = block.dtype.newbyteorder("<")
            (block if block.dtype == little else block.astype(little)).tofile(fh)
            written += int(block.shape[0])
        if written != element.count:
            raise FileInputError(
                f"the PLY header announces {element.count} {element.name} records, but "
                f"{written} were given."
            )
    return Path(path)


# --------------------------------------------------------------------------------- reading


def read_ply_header(path: str | Path) -> PlyHeader:
    """Parse the header of a PLY file.

    Raises:
        PlyFormatError: the file cannot be opened or read, is not a PLY file or its header
            is malformed.
    """
    p = Path(path)
    with _open(p) as fh:
        try:
            return _parse_header(fh, p)
        except OSError as err:
            raise PlyFormatError(f"cannot read PLY file {p}: {err}.") from err


def read_ply(path: str | Path, element: str = "vertex") -> dict[str, Array]:
    """Read one element's scalar properties from an ascii or binary PLY file.

    Args:
        path: the ``.ply`` file.
        element: which element to read (``vertex`` for point clouds).

    Returns:
        property name -> ``(count,)`` array in the property's dtype (``float`` ->
        float32, ``uchar`` -> uint8, ...), native byte order, in header order.

    Raises:
        PlyFormatError: the file cannot be opened or read, is not a PLY file, has a
            malformed header, no such element, list properties or repeated property names
            in the element (meshes' faces are not point data), a list element before it in
            a binary file, or fewer data than the header announces.
    """
    p = Path(path)
    with _open(p) as fh:
        try:
            header = _parse_header(fh, p)
            target = header.element(element)
            _check_readable(target, p)
            if header.format == "ascii":
                return _read_ascii(fh, p, header, target)
            return _read_binary(fh, p, header, target)
        except OSError as err:
            raise PlyFormatError(f"cannot read PLY file {p}: {err}.") from err


def require_xyz(props: Mapping[str, Array], path: str | Path) -> None:
    """Raise unless a point cloud's vertex properties ``props`` hold ``x``, ``y`` and ``z``.

    Raises:
        PlyFormatError: one or more of them is missing (the message names the file's).
    """
    missing = [a for a in "xyz" if a not in props]
    if missing:
        noun = "property" if len(missing) == 1 else "properties"
        raise PlyFormatError(
            f"cloud {path} has no {', '.join(missing)} vertex {noun} (it has: "
            f"{', '.join(props) or 'none'}); a cloud holds its points' x, y, z."
        )


def _open(path: Path) -> BinaryIO:
    try:
        return open(path, "rb")
    except OSError as err:
        raise PlyFormatError(f"cannot open PLY file {path}: {err.strerror}.") from err


def _parse_header(fh: BinaryIO, path: Path) -> PlyHeader:
    fmt: PlyFormat | None = None
    comments: list[str] = []
    elements: list[tuple[str, int, list[PlyProperty]]] = []
    size = number = 0
    while True:
        number += 1
        raw = fh.readline(_MAX_HEADER_BYTES + 1 - size)
        size += len(raw)
        if not raw:
            raise PlyFormatError(
                f"{path} is not a complete PLY file: the header ends before its 'end_header' line."
            )
        # latin-1 never fails, so comments of any encoding pass; keywords must be ASCII.
        line = raw.decode("latin-1").rstrip("\r\n")
        words = line.split()
        if number == 1:
            if line.strip() != "ply":
                raise PlyFormatError(
                    f"{path} is not a PLY file: it starts with {line[:40]!r}, expected 'ply'."
                )
            continue
        if size > _MAX_HEADER_BYTES:
            raise PlyFormatError(
                f"{path}: no 'end_header' within the first {_MAX_HEADER_BYTES} bytes; "
                "this is not a PLY point cloud."
            )
        if not words:
            continue
        key = words[0]
        if key not in ("comment", "obj_info") and not line.isascii():
            raise PlyFormatError(
                f"{path}: the PLY header (line {number}) is not ASCII text; is this a PLY file?"
            )
        where = f"{path}, header line {number}"
        if key == "end_header":
            if fmt is None:
                raise PlyFormatError(f"{path}: the PLY header has no 'format' line.")
            done = tuple(PlyElement(n, c, tuple(ps)) for n, c, ps in elements)
            return PlyHeader(fmt, done, tuple(comments), size, path)
        if key == "comment":
            comments.append(line.strip()[len("comment") :].strip())
        elif key == "obj_info":
            continue
        elif key == "format":
            fmt = _parse_format(words, where)
        elif key == "element":
            elements.append(_parse_element(words, line, where))
        elif key == "property":
            if not elements:
                raise PlyFormatError(f"{where}: 'property' before any 'element'.")
            elements[-1][2].append(_parse_property(words, where))
        else:
            raise PlyFormatError(
                f"{where}: unknown PLY header line {line!r} (unknown keyword {key!r}); a "
                "header holds format, element, property, comment and obj_info lines."
            )


def _parse_element(words: list[str], line: str, where: str) -> tuple[str, int, list[PlyProperty]]:
    if len(words) != 3 or not words[2].isdigit():
        raise PlyFormatError(
            f"{where}: malformed element line {line!r}; expected 'element <name> <count>'."
        )
    return words[1], int(words[2]), []


def _parse_format(words: list[str], where: str) -> PlyFormat:
    for fmt in _FORMATS:
        if len(words) >= 2 and words[1] == fmt:
            return fmt
    got = words[1] if len(words) >= 2 else "(nothing)"
    raise PlyFormatError(
        f"{where}: unknown PLY format {got!r}; expected one of {', '.join(_FORMATS)}."
    )


def _parse_property(words: list[str], where: str) -> PlyProperty:
    line = " ".join(words)

    def dtype(name: str) -> np.dtype[np.generic]:
        if name not in _READ_TYPES:
            raise PlyFormatError(
                f"{where}: unknown PLY type {name!r} in {line!r}; expected 'property <type> "
                f"<name>' with a type of {', '.join(_READ_TYPES)}."
            )
        return np.dtype(_READ_TYPES[name])

    if len(words) == 3:
        return PlyProperty(words[2], dtype(words[1]))
    if len(words) == 5 and words[1] == "list":
        return PlyProperty(words[4], dtype(words[3]), dtype(words[2]))
    raise PlyFormatError(
        f"{where}: malformed property line {line!r}; expected 'property <type> <name>' or "
        "'property list <count type> <type> <name>'."
    )


def _check_readable(target: PlyElement, path: Path) -> None:
    lists = [prop.name for prop in target.properties if prop.count_dtype is not None]
    if lists:
        raise PlyFormatError(
            f"{path}: element {target.name!r} has list properties ({', '.join(lists)}); "
            "only scalar properties can be read as point data."
        )
    names = [prop.name for prop in target.properties]
    if len(set(names)) != len(names):
        raise PlyFormatError(
            f"{path}: {target.name} property names repeat: {', '.join(names)}; each "
            "property needs a name of its own."
        )


def _read_binary(
    fh: BinaryIO, path: Path, header: PlyHeader, target: PlyElement
) -> dict[str, Array]:
    order: Literal["<", ">"] = "<" if header.format == "binary_little_endian" else ">"
    offset = header.data_offset
    for el in header.elements:
        if el is target:
            break
        if any(prop.count_dtype is not None for prop in el.properties):
            raise PlyFormatError(
                f"{path}: element {el.name!r} before the {target.name} element has list "
                "properties, so in a binary file it cannot be skipped without parsing it; "
                f"write the {target.name} element first."
            )
        offset += el.count * sum(prop.dtype.itemsize for prop in el.properties)
    if not target.properties:
        return {}
    record = np.dtype([(prop.name, prop.dtype.newbyteorder(order)) for prop in target.properties])
    needed = target.count * record.itemsize
    available = max(os.fstat(fh.fileno()).st_size - offset, 0)
    if available < needed:
        raise PlyFormatError(
            f"{path} is truncated: the header declares {target.count} {target.name} records "
            f"({needed} bytes), but only {available} bytes follow: the file holds "
            f"{available // record.itemsize} whole records."
        )
    fh.seek(offset)
    data = np.fromfile(fh, dtype=record, count=target.count)
    return {prop.name: data[prop.name].astype(prop.dtype) for prop in target.properties}


def _read_ascii(
    fh: BinaryIO, path: Path, header: PlyHeader, target: PlyElement
) -> dict[str, Array]:
    # ascii elements are one record per line, so earlier elements are skipped by line count;
    # blank lines hold no record. Lines after the element are never read.
    start = 0
    for el in header.elements:
        if el is target:
            break
        start += el.count
    records = (line for line in fh if line.strip())
    rows = [r.decode("latin-1") for r in itertools.islice(records, start, start + target.count)]
    if len(rows) != target.count:
        raise PlyFormatError(
            f"{path} is truncated: the header declares {target.count} {target.name} records, "
            f"but the file has {len(rows)} {target.name} lines."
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
        names = ", ".join(prop.name for prop in target.properties)
        raise PlyFormatError(
            f"{path}: ascii {target.name} rows have {table.shape[1]} values, the header "
            f"declares {width} properties ({names}); rows must hold {width} values each."
        )
    return {prop.name: table[:, i].astype(prop.dtype) for i, prop in enumerate(target.properties)}
