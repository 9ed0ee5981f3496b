"""Worker processes started before the parent loads the pipeline (``process --workers``).

Loading the pipeline (numpy, OpenCV, Open3D, the model runtimes) takes a process its first
seconds. A parent that loads it before it starts its workers makes them wait that long; a
worker started first loads it at the same time as the parent, on the other core, then waits
for its job. This module imports nothing of the pipeline: the parent starts the workers
from here, resolves its config and plans the windows meanwhile, and the local engine
(:class:`~semfuse_cli.batch.local.LocalEngine`) hands each a job.
"""

from __future__ import annotations

import contextlib
import multiprocessing
from collections.abc import Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess


@dataclass(slots=True, eq=False)
class ReadyWorker:
    """A started worker waiting for its job: ``jobs`` sends it one, ``results`` carries its
    progress and result (what :func:`semfuse_cli.batch.local.work` sends)."""

    process: BaseProcess
    jobs: Connection
    results: Connection


def start_workers(count: int) -> list[ReadyWorker]:
    """``count`` spawned workers, loading the pipeline until their jobs come."""
    context = multiprocessing.get_context("spawn")
    ready = []
    for _ in range(count):
        their_jobs, jobs = context.Pipe(duplex=False)
        results, their_results = context.Pipe(duplex=False)
        process = context.Process(target=serve, args=(their_jobs, their_results), daemon=True)
        process.start()
        their_jobs.close()  # the worker's ends: EOF here once the worker is gone
        their_results.close()
        ready.append(ReadyWorker(process, jobs, results))
    return ready


@contextlib.contextmanager
def started_workers(count: int) -> Iterator[list[ReadyWorker]]:
    """:func:`start_workers` for a block; the workers no job was given to are stopped at
    its end (the engine takes the others out of the list)."""
    ready = start_workers(count)
    try:
        yield ready
    finally:
        for worker in ready:
            worker.jobs.close()
            worker.results.close()
            worker.process.terminate()
        for worker in ready:
            worker.process.join()


def serve(jobs: Connection, results: Connection) -> None:
    """The worker: load the pipeline, take one job, run it (see the module doc)."""
    try:
        from semfuse_cli.batch.local import work

        job = jobs.recv()
    except (EOFError, OSError, KeyboardInterrupt):
        return  # no job came (the parent failed first, or was interrupted)
    finally:
        jobs.close()
    work(job, results)
