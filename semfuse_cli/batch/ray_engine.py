"""The Ray engine: one Ray task per job, on a local Ray instance or a cluster (``--address``).

Ray is the optional extra ``semfuse[ray]``. Without ``--address`` a local instance with
``workers`` CPUs is started for the batch and stopped after it; with one, the batch joins
that cluster, whose nodes must see the logs and the output folder at the same paths (a
shared file system). Each task (named ``semfuse:<flight or window>``) takes one CPU and a
fresh worker process (``max_calls=1``, as the local engine's processes), runs the pipeline
on one thread and sends its progress through a Ray queue. A task whose worker dies fails
that flight alone (``max_retries=0``: a flight is not run twice into the same folder).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

from semfuse_cli.batch.engines import Listener, died, not_started
from semfuse_cli.batch.errors import EngineUnavailableError
from semfuse_cli.batch.jobs import FlightJob, FlightResult, run_flight

_WAIT_S = 0.5
_STOP_S = 60.0
_ENV = {"OPENBLAS_NUM_THREADS": "1"}


def import_ray() -> Any:
    """The ``ray`` module.

    Raises:
        EngineUnavailableError: Ray is not installed.
    """
    try:
        import ray
    except ImportError as err:
        raise EngineUnavailableError(
            "--engine ray needs Ray, which is not installed: pip install 'semfuse[ray]' "
            "(or run with --engine local)."
        ) from err
    return ray


class RayEngine:
    """Jobs as Ray tasks (see the module doc)."""

    name = "ray"

    def __init__(self, workers: int, address: str | None = None) -> None:
        self.ray = import_ray()  # before anything runs: a missing Ray is one clear error
        self.workers = workers
        self.address = address
        self.interrupted = False
        self._earlier: dict[int, int | None] = {}

    def _init(self) -> bool:
        """Start or join Ray; True when this engine started it (and stops it)."""
        ray = self.ray
        if ray.is_initialized():
            return False
        # Ray's own lines ("Started a local Ray instance") only when something is wrong.
        quiet: dict[str, Any] = {"runtime_env": {"env_vars": _ENV}, "logging_level": "WARNING"}
        try:
            if self.address is not None:
                ray.init(address=self.address, **quiet)
            else:
                ray.init(num_cpus=self.workers, include_dashboard=False, **quiet)
        except (ConnectionError, RuntimeError, ValueError) as err:
            where = f"join the Ray cluster at {self.address}" if self.address else "start Ray"
            raise EngineUnavailableError(
                f"cannot {where} ({err}); check the address (`ray status` on the cluster)."
            ) from err
        return True

    def run(self, jobs: Sequence[FlightJob], listener: Listener) -> list[FlightResult]:
        ray = self.ray
        from ray.util.queue import Queue

        started = self._init()
        try:
            queue = Queue()
            task = ray.remote(num_cpus=1, max_retries=0, max_calls=1)(_ray_work)
            refs: dict[Any, FlightJob] = {}
            self._earlier = {job.index: job.earlier_run_ns() for job in jobs}
            for job in jobs:
                options = dataclasses.replace(job.options, parallel=False)
                named = task.options(name=task_name(job))  # `ray list tasks`, the dashboard
                refs[named.remote(dataclasses.replace(job, options=options), queue)] = job
                listener.started(job)
            return self._collect(refs, queue, listener, jobs)
        finally:
            if started:
                ray.shutdown()

    def _collect(
        self, refs: dict[Any, FlightJob], queue: Any, listener: Listener, jobs: Sequence[FlightJob]
    ) -> list[FlightResult]:
        ray = self.ray
        results: dict[int, FlightResult] = {}
        pending = list(refs)
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1, timeout=_WAIT_S)
                _drain(queue, listener)
                for ref in ready:
                    result = self._result(ref, refs[ref])
                    results[result.index] = result
                    listener.finished(result)
            _drain(queue, listener)
        except KeyboardInterrupt:
            self.interrupted = True
            for ref in pending:
                ray.cancel(ref)  # a KeyboardInterrupt in the task: its run ends interrupted
            for ref in pending:
                results[refs[ref].index] = self._result(ref, refs[ref], _STOP_S)
        return [results.get(job.index) or not_started(job) for job in jobs]

    def _result(self, ref: Any, job: FlightJob, timeout: float | None = None) -> FlightResult:
        ray = self.ray
        try:
            result: FlightResult = ray.get(ref, timeout=timeout)
            return result
        except ray.exceptions.TaskCancelledError:
            result = died(job, "cancelled", self._earlier.get(job.index))
            result.status = "interrupted"
            return result
        except ray.exceptions.RayError as err:
            return died(job, f"Ray: {type(err).__name__}", self._earlier.get(job.index))


def task_name(job: FlightJob) -> str:
    """The Ray task's name, and its worker process's title (``ray::semfuse:NAME``)."""
    return f"semfuse:{job.name}"


def _drain(queue: Any, listener: Listener) -> None:
    size = queue.qsize()
    if size:
        for index, done, expected in queue.get_nowait_batch(size):
            listener.scans(index, done, expected)


def _ray_work(job: FlightJob, queue: Any) -> FlightResult:
    """The Ray task: one job, its progress put into ``queue``."""
    return run_flight(job, lambda done, expected: queue.put_nowait((job.index, done, expected)))
