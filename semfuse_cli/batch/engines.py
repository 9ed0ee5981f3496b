"""The engines that run :class:`~semfuse_cli.batch.jobs.FlightJob`\\ s: an explicit table
keyed by name (``--engine``).

Every engine runs each job in a one-thread worker of its own (one process per flight: the
GIL bounds one process, not the cores), reports progress and results to a
:class:`Listener`, and returns one :class:`~semfuse_cli.batch.jobs.FlightResult` per job in
job order, whatever became of the worker. On Ctrl-C (or SIGTERM) it stops the running
workers, which end their runs ``interrupted``, marks the jobs not started yet, and sets
``interrupted``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

from semfuse_cli.batch.errors import BatchError
from semfuse_cli.batch.jobs import FlightJob, FlightResult


class Listener:
    """What an engine reports while it runs (the progress bar); does nothing by default."""

    def started(self, job: FlightJob) -> None:
        """``job`` went to a worker."""

    def scans(self, index: int, done: int, expected: int | None) -> None:
        """Job ``index`` has stored ``done`` scans of about ``expected``."""

    def finished(self, result: FlightResult) -> None:
        """A job is over (``result.status`` says how)."""


class Engine(Protocol):
    name: str
    workers: int
    interrupted: bool

    def run(self, jobs: Sequence[FlightJob], listener: Listener) -> list[FlightResult]:
        """Run every job (see the module doc)."""
        ...


def _local(workers: int, address: str | None) -> Engine:
    from semfuse_cli.batch.local import LocalEngine

    if address is not None:
        raise BatchError("--address names a Ray cluster; it needs --engine ray.")
    return LocalEngine(workers)


def _ray(workers: int, address: str | None) -> Engine:
    from semfuse_cli.batch.ray_engine import RayEngine

    return RayEngine(workers, address)


#: ``--engine`` name -> factory(workers, address).
ENGINES: dict[str, Callable[[int, str | None], Engine]] = {"local": _local, "ray": _ray}


def make_engine(name: str, workers: int, address: str | None = None) -> Engine:
    """The engine ``name`` with ``workers`` workers.

    Raises:
        BatchError: an unknown engine, fewer than one worker, or ``address`` without Ray.
        EngineUnavailableError: Ray asked for and not installed.
    """
    if workers < 1:
        raise BatchError(f"--workers must be >= 1, got {workers}.")
    factory = ENGINES.get(name)
    if factory is None:
        raise BatchError(f"--engine must be one of {', '.join(ENGINES)}, got {name!r}.")
    return factory(workers, address)


def not_started(job: FlightJob) -> FlightResult:
    """The result of a job an interrupt kept from starting."""
    result = FlightResult.of(job)
    result.status = "interrupted"
    result.error = "not started: the batch was interrupted"
    return result


def died(job: FlightJob, how: str, earlier_ns: int | None = None) -> FlightResult:
    """The result of a job whose worker ended without a result (``how``: killed by
    SIGKILL, exit code 1, ...); what its run folder's ``run.json`` says, if it has one
    newer than the earlier run's (``earlier_ns``: its modification time)."""
    result = FlightResult.of(job)
    result.fill_from_run(earlier_ns)
    result.status = "failed"
    result.error = (
        f"its worker process died ({how}) before the flight was finished; its run folder "
        "holds what was written until then"
    )
    return result
