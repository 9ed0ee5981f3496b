"""Errors raised by :mod:`semfuse_cli.io`.

The stage packages that write or read files through ``semfuse_cli.io`` (export, evaluation,
mapping) re-raise these as their own error types at their boundary, so a caller of a stage
sees that stage's errors only. Every message says what was wrong and what to do.
"""

from __future__ import annotations

from semfuse_cli.errors import SemfuseError


class FileError(SemfuseError):
    """Base class of the errors of :mod:`semfuse_cli.io`."""


class FileWriteError(FileError):
    """A file cannot be written (missing folder, permissions, disk full)."""


class FileInputError(FileError):
    """A value handed to a writer cannot be written (no JSON form, bad PLY record layout)."""


class PlyFormatError(FileError):
    """A PLY file cannot be read: not a PLY, a malformed header, truncated data."""
