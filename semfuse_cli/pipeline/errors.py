"""Errors of the pipeline (composition of the stages)."""

from __future__ import annotations

from semfuse_cli.errors import SemfuseError


class PipelineError(SemfuseError):
    """A run cannot go ahead as configured."""


class TopicSelectionError(PipelineError):
    """No topic, or several equally good ones, for a sensor role."""


class RunQualityError(PipelineError):
    """A run went to its end but produced next to nothing (most scans dropped, or no
    point labeled); its folder holds what it made, with ``status: failed``."""


class UnexpectedError(PipelineError):
    """An exception semfuse did not raise on purpose ended a run (a bug); ``run.json``
    holds its traceback."""
