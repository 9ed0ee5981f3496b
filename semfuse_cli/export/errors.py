"""Errors raised by :mod:`semfuse_cli.export`.

Every message says what was wrong, what was available and what to do.
"""

from __future__ import annotations

from semfuse_cli.errors import SemfuseError


class ExportError(SemfuseError):
    """Base class of the export package's errors."""


class ExportInputError(ExportError):
    """Arrays handed to a writer have the wrong shape, dtype or size."""


class ExportFileError(ExportError):
    """A file cannot be written (missing folder, permissions, disk full)."""


class PlyFormatError(ExportError):
    """A PLY file cannot be read: not a PLY, a malformed header, truncated data."""


class VideoError(ExportError):
    """A video cannot be encoded (PyAV missing, no H.264 encoder, encoder failure)."""


class RunFolderError(ExportError):
    """The output folder cannot be used for a run (not empty, not a folder)."""
