"""Errors of the evaluation package. Each message says what was wrong and what to do."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from semfuse_cli.errors import ConfigError, SemfuseError
from semfuse_cli.io import errors as io_errors


class EvaluationError(SemfuseError):
    """Base class of every error the evaluation raises: a missing or malformed annotated map,
    run folder or cloud, an unknown label set, a missing voxel size."""


class PlyFormatError(EvaluationError):
    """A PLY file cannot be parsed (bad header, unsupported layout, truncated data)."""


class EvaluationConfigError(EvaluationError, ConfigError):
    """An :class:`~semfuse_cli.evaluation.config.EvaluationConfig` value is out of range."""


@contextmanager
def ply_errors() -> Iterator[None]:
    """Re-raise the PLY reader's :class:`semfuse_cli.io.PlyFormatError` as the evaluation's
    :class:`PlyFormatError` (the message stays)."""
    try:
        yield
    except io_errors.PlyFormatError as err:
        raise PlyFormatError(str(err)) from err
