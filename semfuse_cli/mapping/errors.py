"""Errors of the mapping stage. Each message says what was wrong and what to do."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from semfuse_cli.errors import ConfigError, SemfuseError
from semfuse_cli.io.errors import FileWriteError


class MappingError(SemfuseError):
    """Base class of every error the semantic voxel map raises."""


class MapConfigError(MappingError, ConfigError):
    """A :class:`~semfuse_cli.mapping.config.MapConfig` value is out of range."""


class MapInputError(MappingError):
    """Points, scores or a stamp handed to the map have the wrong shape, dtype or value."""


class MapHorizonError(MappingError):
    """The requested time horizon is not kept by this map's configuration."""


class MapMergeError(MappingError):
    """Two maps cannot be merged (different voxel size, classes or horizon settings)."""


class MapFileError(MappingError):
    """A map file could not be read or written."""


@contextmanager
def map_write_errors(what: str) -> Iterator[None]:
    """Re-raise :class:`semfuse_cli.io.FileWriteError` (a failed atomic write) as
    :class:`MapFileError` naming ``what`` was being written."""
    try:
        yield
    except FileWriteError as err:
        raise MapFileError(f"the {what} was not written: {err}") from err
