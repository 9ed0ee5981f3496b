"""Row ranges of the arrays in an ``.npz`` file, read without loading whole arrays.

``np.savez`` stores each array as an uncompressed ``.npy`` member, so the rows of an array
lie contiguously in the file: the member's data starts after the zip local header and the
``.npy`` header, and a row range is one ``seek`` and one ``readinto``. Streaming a map tile by
tile reads one x-range of many tiles at a time through this; compressed members (a file
re-packed by another tool) are read whole and sliced.
"""

from __future__ import annotations

import io
import struct
import zipfile
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

_LOCAL_HEADER = struct.Struct("<4s2B4HL2L2H")
_LOCAL_SIGNATURE = b"PK\x03\x04"


@dataclass(frozen=True, slots=True)
class _Member:
    name: str
    shape: tuple[int, ...]
    dtype: np.dtype[Any]
    offset: int  # of the array data in the file; -1: compressed, read through zipfile


class NpzMembers:
    """Random access to the arrays of an ``.npz`` file (a context manager).

    Raises:
        OSError, ValueError, zipfile.BadZipFile: the file is missing or no valid ``.npz``
            (callers turn these into their own error).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fh: io.BufferedReader = open(path, "rb")  # noqa: SIM115 - closed by close()
        try:
            self._zip = zipfile.ZipFile(self._fh)
            self._members = {
                info.filename.removesuffix(".npy"): self._member(info)
                for info in self._zip.infolist()
            }
        except BaseException:
            self._fh.close()
            raise

    def __enter__(self) -> NpzMembers:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        self._zip.close()
        self._fh.close()

    @property
    def names(self) -> list[str]:
        return list(self._members)

    def shape(self, name: str) -> tuple[int, ...]:
        return self._get(name).shape

    def read(self, name: str, start: int = 0, stop: int | None = None) -> NDArray[Any]:
        """Rows ``start:stop`` (along axis 0) of array ``name``; the whole of a 0-d array."""
        member = self._get(name)
        if not member.shape or member.offset < 0:
            with self._zip.open(name + ".npy") as fh:
                whole: NDArray[Any] = np.lib.format.read_array(fh, allow_pickle=False)
            return whole if not member.shape else whole[start:stop].copy()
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

    def _member(self, info: zipfile.ZipInfo) -> _Member:
        name = info.filename.removesuffix(".npy")
        if info.compress_type != zipfile.ZIP_STORED:
            with self._zip.open(info) as fh:
                shape, dtype = _read_header(fh)
            return _Member(name, shape, dtype, -1)
        self._fh.seek(info.header_offset)
        fields = _LOCAL_HEADER.unpack(self._fh.read(_LOCAL_HEADER.size))
        if fields[0] != _LOCAL_SIGNATURE:
            raise ValueError(f"{self.path}: damaged zip entry {info.filename!r}")
        self._fh.seek(info.header_offset + _LOCAL_HEADER.size + fields[-2] + fields[-1])
        shape, dtype = _read_header(self._fh)
        return _Member(name, shape, dtype, self._fh.tell())


def _read_header(fh: Any) -> tuple[tuple[int, ...], np.dtype[Any]]:
    version = np.lib.format.read_magic(fh)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
    else:
        raise ValueError(f".npy format version {version} is not map data")
    if fortran or dtype.hasobject:
        raise ValueError("Fortran-ordered or object arrays are not map data")
    return tuple(int(n) for n in shape), dtype
