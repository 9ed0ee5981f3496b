"""Row ranges of the arrays in an ``.npz`` file, read without loading whole arrays.

``np.savez`` stores each array as an uncompressed ``.npy`` member, so the rows of an array
lie contiguously in the file: the member's data starts after the zip local header and the
``.npy`` header, and a row range is one ``seek`` and one ``readinto``. Streaming a map tile by
tile reads one x-range of many tiles at a time through this; compressed members (a file
re-packed by another tool) are read whole and sliced.

Opening parses the zip directory and each ``.npy`` header once; :meth:`NpzMembers.close`
keeps that index, and a later read reopens the file (a map export passes over thousands of
tiles several times). numpy parses a header with ``ast.literal_eval``, slowly; headers
that differ only in their shape are parsed once per process.
"""

from __future__ import annotations

import ast
import io
import re
import struct
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli.io.closing import Closing

_LOCAL_HEADER = struct.Struct("<4s2B4HL2L2H")
_LOCAL_SIGNATURE = b"PK\x03\x04"
_MAGIC = b"\x93NUMPY"
_SHAPE = re.compile(rb"'shape': \(([0-9, ]*)\)")
#: dtype of each ``.npy`` header seen, keyed by the header without its shape.
_DTYPES: dict[bytes, np.dtype[Any]] = {}


@dataclass(frozen=True, slots=True)
class _Member:
    name: str
    shape: tuple[int, ...]
    dtype: np.dtype[Any]
    offset: int  # of the array data in the file; -1: compressed, read through zipfile


class NpzMembers(Closing):
    """Random access to the arrays of an ``.npz`` file (a context manager).

    Raises:
        OSError, ValueError, zipfile.BadZipFile: the file is missing or no valid ``.npz``
            (callers turn these into their own error).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fh: io.BufferedReader | None = open(path, "rb")  # noqa: SIM115 - see close()
        try:
            with zipfile.ZipFile(self._fh) as archive:
                self._members = {
                    info.filename.removesuffix(".npy"): self._member(archive, info)
                    for info in archive.infolist()
                }
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Close the file; the index stays, and a later :meth:`read` reopens it."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    @property
    def names(self) -> list[str]:
        return list(self._members)

    def shape(self, name: str) -> tuple[int, ...]:
        return self._get(name).shape

    def dtype(self, name: str) -> np.dtype[Any]:
        return self._get(name).dtype

    def read(self, name: str, start: int = 0, stop: int | None = None) -> NDArray[Any]:
        """Rows ``start:stop`` (along axis 0) of array ``name``; the whole of a 0-d array."""
        member = self._get(name)
        if self._fh is None:
            self._fh = open(self.path, "rb")  # noqa: SIM115 - closed by close()
        if member.offset < 0:
            with zipfile.ZipFile(self._fh) as archive, archive.open(name + ".npy") as fh:
                whole: NDArray[Any] = np.lib.format.read_array(fh, allow_pickle=False)
            return whole if not member.shape else whole[start:stop].copy()
        if not member.shape:
            out = np.empty((), dtype=member.dtype)
            start, row_bytes = 0, 0
        else:
            rows = member.shape[0]
            stop = rows if stop is None else min(stop, rows)
            start = min(max(start, 0), stop)
            out = np.empty((stop - start, *member.shape[1:]), dtype=member.dtype)
            row_bytes = out[0:1].nbytes if out.shape[0] else 0
        if out.nbytes:
            self._fh.seek(member.offset + start * row_bytes)
            if self._fh.readinto(out.data.cast("B")) != out.nbytes:
                raise ValueError(f"{self.path}: array {name!r} is cut short")
        return out

    def _get(self, name: str) -> _Member:
        try:
            return self._members[name]
        except KeyError:
            raise KeyError(name) from None

    def _member(self, archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> _Member:
        name = info.filename.removesuffix(".npy")
        if info.compress_type != zipfile.ZIP_STORED:
            with archive.open(info) as fh:
                shape, dtype = _read_header(fh)
            return _Member(name, shape, dtype, -1)
        assert self._fh is not None
        self._fh.seek(info.header_offset)
        fields = _LOCAL_HEADER.unpack(self._fh.read(_LOCAL_HEADER.size))
        if fields[0] != _LOCAL_SIGNATURE:
            raise ValueError(f"{self.path}: damaged zip entry {info.filename!r}")
        self._fh.seek(info.header_offset + _LOCAL_HEADER.size + fields[-2] + fields[-1])
        shape, dtype = _read_header(self._fh)
        return _Member(name, shape, dtype, self._fh.tell())


def _read_header(fh: Any) -> tuple[tuple[int, ...], np.dtype[Any]]:
    """Shape and dtype from the ``.npy`` header at ``fh`` (left at the array data)."""
    magic = fh.read(8)
    if len(magic) != 8 or magic[:6] != _MAGIC or magic[6:] not in (b"\x01\x00", b"\x02\x00"):
        raise ValueError("no .npy array of format version 1 or 2")
    size_bytes = 2 if magic[6] == 1 else 4
    length = int.from_bytes(fh.read(size_bytes), "little")
    header = fh.read(length)
    if len(header) != length:
        raise ValueError("the .npy header is cut short")
    found = _SHAPE.search(header)
    if found is None:
        raise ValueError("the .npy header has no shape")
    key = header[: found.start()] + header[found.end() :]
    dtype = _DTYPES.get(key)
    if dtype is None:
        fields = ast.literal_eval(header.decode("latin1"))
        if not isinstance(fields, dict) or fields.get("fortran_order") is not False:
            raise ValueError("Fortran-ordered or malformed arrays are not map data")
        dtype = np.lib.format.descr_to_dtype(fields["descr"])
        if dtype.hasobject:
            raise ValueError("object arrays are not map data")
        _DTYPES[key] = dtype
    shape = tuple(int(n) for n in found.group(1).split(b",") if n.strip())
    return shape, dtype
