"""Errors raised by :mod:`semfuse_cli.export`.

Every message says what was wrong, what was available and what to do.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from semfuse_cli.errors import SemfuseError
from semfuse_cli.io import errors as io_errors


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


@contextmanager
def export_errors() -> Iterator[None]:
    """Re-raise the errors of :mod:`semfuse_cli.io` (atomic writes, PLY) as export's own:
    ``FileWriteError`` -> :class:`ExportFileError`, ``FileInputError`` ->
    :class:`ExportInputError`, ``PlyFormatError`` -> :class:`PlyFormatError`; the message
    stays."""
    try:
        yield
    except io_errors.FileWriteError as err:
        raise ExportFileError(str(err)) from err
    except io_errors.FileInputError as err:
        raise ExportInputError(str(err)) from err
    except io_errors.PlyFormatError as err:
        raise PlyFormatError(str(err)) from err
