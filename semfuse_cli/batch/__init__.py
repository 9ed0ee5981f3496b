"""Many flights, or the time windows of one long flight, over processes or a Ray cluster.

``semfuse batch`` (:func:`run_batch`) processes each flight into a run folder of its own
and merges their maps in log order; ``semfuse process --workers N``
(:func:`process_windows`) splits one flight into time windows and stitches their outputs
into one run folder. Both hand :class:`FlightJob`\\ s to an engine (:mod:`.engines`): local
processes, or Ray tasks.

The names below load their modules (and with them the pipeline) when first used: the
parent of ``process --workers`` starts its workers (:mod:`.prestart`) before it loads the
pipeline, which they load meanwhile.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from semfuse_cli.batch.batch import BatchSummary, run_batch
    from semfuse_cli.batch.engines import ENGINES, make_engine
    from semfuse_cli.batch.errors import BatchError, EngineUnavailableError
    from semfuse_cli.batch.jobs import FlightJob, FlightResult
    from semfuse_cli.batch.windows import process_windows

#: Each public name -> the module that defines it.
_HOMES = {
    "BatchSummary": "batch",
    "run_batch": "batch",
    "ENGINES": "engines",
    "make_engine": "engines",
    "BatchError": "errors",
    "EngineUnavailableError": "errors",
    "FlightJob": "jobs",
    "FlightResult": "jobs",
    "process_windows": "windows",
}

__all__ = [
    "ENGINES",
    "BatchError",
    "BatchSummary",
    "EngineUnavailableError",
    "FlightJob",
    "FlightResult",
    "make_engine",
    "process_windows",
    "run_batch",
]


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{home}"), name)
