"""Errors of the fusion stage. Each message says what was wrong and what to do."""

from __future__ import annotations

from semfuse_cli.errors import ConfigError, SemfuseError


class FusionError(SemfuseError):
    """Base class of every error the fusion stage raises."""


class FusionConfigError(FusionError, ConfigError):
    """A ``fusion.cloud`` / ``fusion.image`` setting is missing, mistyped or out of range."""


class FusionInputError(FusionError):
    """Scores, detections, depth or poses handed to a fuser have the wrong shape or value."""
