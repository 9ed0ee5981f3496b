"""Errors of the evaluation package. Each message says what was wrong and what to do."""

from __future__ import annotations

from semfuse_cli.errors import ConfigError, SemfuseError


class EvaluationError(SemfuseError):
    """Base class of every error the evaluation raises: a missing or malformed annotated map,
    run folder or cloud, an unknown label set, a missing voxel size."""


class PlyFormatError(EvaluationError):
    """A PLY file cannot be parsed (bad header, unsupported layout, truncated data)."""


class EvaluationConfigError(EvaluationError, ConfigError):
    """An :class:`~semfuse_cli.evaluation.config.EvaluationConfig` value is out of range."""
