"""Which low-level exceptions mean 'this file is damaged', and how to say so briefly.

The readers semfuse uses raise whatever their decompressors and parsers raise on damaged
bytes, and they do not share a zstd module: the ``mcap`` library and semfuse's chunk walk
use ``zstandard``, rosbags' MCAP storage uses ``compression.zstd`` (Python 3.14) or its
backport ``backports.zstd``. Each has its own ``ZstdError``; all that are installed are
caught. lz4's frame decoder raises a bare ``RuntimeError`` (``LZ4F_decompress failed``).
rosbags reads ROS 2 ``.db3`` files with apsw, whose errors are not sqlite3's. A damaged
length field makes a reader ask for more bytes than exist: ``MemoryError`` or
``OverflowError`` from the allocation, before anything is read.
"""

from __future__ import annotations

import importlib
import sqlite3
import struct
import zlib

import zstandard
from mcap.exceptions import McapError
from rosbags.highlevel import AnyReaderError
from rosbags.rosbag1 import ReaderError as Rosbag1Error
from rosbags.rosbag2 import ReaderError as Rosbag2Error
from rosbags.serde import SerdeError
from rosbags.typesys.base import TypesysError


def _installed_errors(*names: tuple[str, str]) -> tuple[type[BaseException], ...]:
    """The exception classes ``(module, attribute)`` of the modules that are installed."""
    found: list[type[BaseException]] = []
    for module_name, attr in names:
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            continue
        error = getattr(module, attr, None)
        if isinstance(error, type) and issubclass(error, BaseException) and error not in found:
            found.append(error)
    return tuple(found)


ZSTD_ERRORS: tuple[type[BaseException], ...] = (
    zstandard.ZstdError,
    *_installed_errors(("compression.zstd", "ZstdError"), ("backports.zstd", "ZstdError")),
)
SQLITE_ERRORS: tuple[type[BaseException], ...] = (
    sqlite3.DatabaseError,
    *_installed_errors(("apsw", "Error")),
)

READ_ERRORS: tuple[type[BaseException], ...] = (
    AnyReaderError,
    Rosbag1Error,
    Rosbag2Error,
    SerdeError,
    TypesysError,
    McapError,
    *ZSTD_ERRORS,
    RuntimeError,  # lz4.frame: LZ4F_decompress failed
    struct.error,
    zlib.error,
    *SQLITE_ERRORS,
    EOFError,
    OSError,
    ValueError,
    KeyError,
    IndexError,
    AssertionError,
    OverflowError,
    MemoryError,
)


def describe(err: BaseException) -> str:
    """One line for an exception: its text, or its type when it has none."""
    if isinstance(err, MemoryError | OverflowError):
        return "a record declares a length larger than the file can hold"
    text = " ".join(str(err).split())
    return text if text else type(err).__name__
