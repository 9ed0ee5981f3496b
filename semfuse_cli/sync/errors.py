"""Errors raised by :mod:`semfuse_cli.sync`."""

from __future__ import annotations

from semfuse_cli.errors import SemfuseError


class SyncError(SemfuseError):
    """Sensor frames cannot be synchronized as configured (missing frames, poses, TF, ...)."""


class UnknownStreamError(SyncError):
    """A frame was pushed under an unknown stream kind, or is of the wrong type."""
