"""Errors of ``semfuse batch`` and ``process --workers``."""

from __future__ import annotations

from semfuse_cli.errors import SemfuseError


class BatchError(SemfuseError):
    """A batch (or a flight's time windows) cannot run as asked, or some flight failed."""


class EngineUnavailableError(BatchError):
    """The engine asked for is not installed or cannot be reached."""
