"""Errors of the pipeline (composition of the stages)."""

from __future__ import annotations

from semfuse_cli.errors import SemfuseError


class PipelineError(SemfuseError):
    """A run cannot go ahead as configured."""


class TopicSelectionError(PipelineError):
    """No topic, or several equally good ones, for a sensor role."""
