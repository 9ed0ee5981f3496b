"""A single background thread that runs submitted jobs in order, with a bounded backlog.

The pipeline's stages spend most of their time in numpy, OpenCV, onnxruntime and FFmpeg,
which release the GIL, so a stage on its own thread overlaps with the others on a
multi-core machine. One thread per stage keeps each stage's order (the image fusion's
temporal state, the map's scan order); the bounded backlog keeps memory bounded: a
submitter blocks when the stage is ``max_pending`` jobs behind.

Example::

    worker = Worker("cloud-path", max_pending=4)
    worker.submit(lambda: stage.process(i, synced))
    worker.drain()        # wait for everything; re-raises the first error of a job
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable

_STOP = object()


class Worker:
    """Runs jobs on one daemon thread, first in, first out."""

    def __init__(self, name: str, max_pending: int = 4, *, inline: bool = False) -> None:
        """``inline`` runs each job at once in the submitting thread (for profiling)."""
        self.name = name
        self.inline = inline
        self._jobs: queue.Queue[object] = queue.Queue(maxsize=max(1, max_pending))
        self._error: BaseException | None = None
        # After a job failed, the later ones are skipped, even once its error was re-raised:
        # a stage does not go on from a half-done step (a video missing a frame).
        self.failed = False
        self._thread: threading.Thread | None = None

    def _run(self) -> None:
        while True:
            job = self._jobs.get()
            try:
                if job is _STOP:
                    return
                if not self.failed:
                    job()  # type: ignore[operator]
            except BaseException as err:  # re-raised in the submitting thread
                self._error, self.failed = err, True
            finally:
                self._jobs.task_done()

    def submit(self, job: Callable[[], object]) -> None:
        """Queue ``job``; blocks while the backlog is full. Re-raises an earlier job's error."""
        self.raise_error()
        if self.inline:
            if self.failed:
                return
            try:
                job()
            except BaseException as err:
                self._error, self.failed = err, True
                self.raise_error()
            return
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
            self._thread.start()
        self._jobs.put(job)

    def raise_error(self) -> None:
        """Re-raise the first error a job raised (once)."""
        err, self._error = self._error, None
        if err is not None:
            raise err

    @property
    def error(self) -> BaseException | None:
        """The first error a job raised and nobody re-raised yet."""
        return self._error

    def drain(self, raise_errors: bool = True) -> None:
        """Wait until every submitted job has run and stop the thread; re-raise the first
        error of a job unless ``raise_errors`` is False (then it stays in :attr:`error`)."""
        if self._thread is not None:
            self._jobs.put(_STOP)
            self._thread.join()
            self._thread = None
        if raise_errors:
            self.raise_error()
