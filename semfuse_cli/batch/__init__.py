"""Many flights, or the time windows of one long flight, over processes or a Ray cluster.

``semfuse batch`` (:func:`run_batch`) processes each flight into a run folder of its own
and merges their maps in log order; ``semfuse process --workers N``
(:func:`process_windows`) splits one flight into time windows and stitches their outputs
into one run folder. Both hand :class:`FlightJob`\\ s to an engine (:mod:`.engines`): local
processes, or Ray tasks.
"""

from semfuse_cli.batch.batch import BatchSummary, run_batch
from semfuse_cli.batch.engines import ENGINES, make_engine
from semfuse_cli.batch.errors import BatchError, EngineUnavailableError
from semfuse_cli.batch.jobs import FlightJob, FlightResult
from semfuse_cli.batch.windows import process_windows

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
