"""Errors of the log layer. Each message names the file and says what to do."""

from __future__ import annotations

from semfuse_cli.errors import SemfuseError


class LogError(SemfuseError):
    """Base class of every error about reading, decoding or writing a log."""


class LogNotFoundError(LogError):
    """The log path does not exist."""


class UnsupportedLogError(LogError):
    """The path exists but is no log format semfuse reads."""


class CorruptLogError(LogError):
    """The log is truncated or damaged; ``--skip-corrupt`` reads what precedes the damage."""


class DecodeError(LogError):
    """A message could not be turned into a frame (bad sizes, unknown encoding, ...)."""


class UnknownMessageTypeError(DecodeError):
    """No decoder exists for a message type."""


class LogWriteError(LogError):
    """A log could not be written."""
