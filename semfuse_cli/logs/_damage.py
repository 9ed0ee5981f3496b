"""Which low-level exceptions mean 'this file is damaged', and how to say so briefly."""

from __future__ import annotations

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

READ_ERRORS: tuple[type[BaseException], ...] = (
    AnyReaderError,
    Rosbag1Error,
    Rosbag2Error,
    SerdeError,
    TypesysError,
    McapError,
    zstandard.ZstdError,
    struct.error,
    zlib.error,
    sqlite3.DatabaseError,
    EOFError,
    OSError,
    ValueError,
    KeyError,
    IndexError,
    AssertionError,
)


def describe(err: BaseException) -> str:
    """One line for an exception: its text, or its type when it has none."""
    text = " ".join(str(err).split())
    return text if text else type(err).__name__
