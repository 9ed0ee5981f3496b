"""The local engine: one spawned process per job, at most ``workers`` at a time.

Each worker is a fresh interpreter (``spawn``: no state, locks or threads inherited) that
runs :func:`~semfuse_cli.batch.jobs.run_flight` with the pipeline on one thread
(``parallel=False``; two one-thread processes outrun one three-thread process on two cores)
and talks to this process over a pipe of its own: progress, then the result. A worker that
dies (killed, out of memory) closes its pipe without a result: that job fails, the others
go on. Workers started before the pipeline was loaded (:mod:`.prestart`) take the first
jobs.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import signal
from collections import deque
from collections.abc import Sequence
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess

from semfuse_cli.batch.engines import Listener, died, not_started
from semfuse_cli.batch.jobs import FlightJob, FlightResult, run_flight
from semfuse_cli.batch.prestart import ReadyWorker

# How long stopped workers may take to finish their run folders before they are killed.
_STOP_S = 60.0


@dataclasses.dataclass(slots=True, eq=False)
class _Worker:
    job: FlightJob
    process: BaseProcess
    conn: Connection
    earlier_ns: int | None = None  # an earlier run's run.json, not this one's
    result: FlightResult | None = None


class LocalEngine:
    """Jobs in local processes (see the module doc)."""

    name = "local"

    def __init__(self, workers: int, ready: list[ReadyWorker] | None = None) -> None:
        self.workers = workers
        self.interrupted = False
        self.ready = ready if ready is not None else []  # taken out as they get jobs

    def run(self, jobs: Sequence[FlightJob], listener: Listener) -> list[FlightResult]:
        context = multiprocessing.get_context("spawn")
        waiting = deque(jobs)
        running: list[_Worker] = []
        results: dict[int, FlightResult] = {}
        try:
            while waiting or running:
                while waiting and len(running) < self.workers:
                    running.append(self._start(context, waiting.popleft(), listener))
                wait([w.conn for w in running] + [w.process.sentinel for w in running], 1.0)
                for worker in _finished(running, listener):
                    results[worker.job.index] = _result_of(worker)
                    listener.finished(results[worker.job.index])
        except KeyboardInterrupt:
            self.interrupted = True
            for worker in self._stop(running, listener):
                results[worker.job.index] = _result_of(worker)
            for job in waiting:
                results[job.index] = not_started(job)
        return [results[job.index] for job in jobs]

    def _stop(self, running: list[_Worker], listener: Listener) -> list[_Worker]:
        """SIGTERM to the running workers (they end their runs interrupted); the ones
        that do not finish in time are killed."""
        for worker in running:
            if worker.process.is_alive():
                worker.process.terminate()
        done: list[_Worker] = []
        for worker in running:
            worker.process.join(_STOP_S)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
            _drain(worker, listener)
            done.append(worker)
        return done

    def _start(
        self, context: multiprocessing.context.SpawnContext, job: FlightJob, listener: Listener
    ) -> _Worker:
        earlier = job.earlier_run_ns()
        options = dataclasses.replace(job.options, parallel=False)
        one_thread = dataclasses.replace(job, options=options)
        while self.ready:
            ready = self.ready.pop(0)
            try:
                ready.jobs.send(one_thread)
            except OSError:  # it died waiting (killed): a fresh one below
                ready.results.close()
                continue
            finally:
                ready.jobs.close()
            listener.started(job)
            return _Worker(job, ready.process, ready.results, earlier)
        ours, theirs = context.Pipe(duplex=False)
        process = context.Process(target=work, args=(one_thread, theirs), daemon=True)
        process.start()
        theirs.close()  # the worker's end: EOF here once the worker is gone
        listener.started(job)
        return _Worker(job, process, ours, earlier)


def _finished(running: list[_Worker], listener: Listener) -> list[_Worker]:
    """Read every worker's messages; take the workers that ended out of ``running``."""
    done = []
    for worker in list(running):
        _drain(worker, listener)
        if not worker.process.is_alive():
            worker.process.join()
            _drain(worker, listener)
            running.remove(worker)
            done.append(worker)
    return done


def _drain(worker: _Worker, listener: Listener) -> None:
    try:
        while worker.conn.poll():
            message = worker.conn.recv()
            if message[0] == "scans":
                listener.scans(worker.job.index, message[1], message[2])
            else:
                worker.result = message[1]
    except (EOFError, OSError):
        pass  # the worker is gone; what it sent was read


def _result_of(worker: _Worker) -> FlightResult:
    worker.conn.close()
    if worker.result is not None:
        return worker.result
    code = worker.process.exitcode
    how = f"exit code {code}"
    if code is not None and code < 0:
        how = f"killed by {signal.Signals(-code).name}"
    return died(worker.job, how, worker.earlier_ns)


def work(job: FlightJob, conn: Connection) -> None:
    """The worker process: one job, its progress and result sent over ``conn``."""
    try:
        result = run_flight(job, lambda done, expected: conn.send(("scans", done, expected)))
        conn.send(("result", result))
    finally:
        conn.close()
