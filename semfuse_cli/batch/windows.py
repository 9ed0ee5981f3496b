"""``process --workers N``: one flight split into N time windows, one process each, stitched
into one run folder.

The flight (or its ``--start``/``--end`` window) is cut into N windows of equal length.
Each window runs the whole pipeline in a process of its own into a temporary run folder
beside the target, reading from :data:`WARM_UP_S` before its window (those scans are
skipped, those RGB frames fused without being written: the image path's temporal smoothing
starts warm) to :data:`TAIL_S` after it (the synchronizers see the frames after its last
scan); it keeps the scans and frames stamped inside its window
(``ProcessOptions.keep_s``); its LiDAR adaptation samples the scans of the whole flight,
as one process does (``ProcessOptions.adaptation_s``). Every scan is kept by exactly one
window, and each window counts only the messages, camera frames and drops of what it
keeps, so that ``counts`` and ``dropped`` add up to the one-process figures; the merged map
equals the one-process map (the merge integrates the scans in time order: the map's short
horizon needs no warm-up). What the warm-up cannot make equal: the smoothing of a
window's first frames starts :data:`WARM_UP_S` back instead of at the flight's start, and a
frame budget (``models.image_rate_hz``) starts afresh at each window's first frame.
``--mcap`` and ``--max-scans`` do not combine with ``--workers``.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from semfuse_cli.batch.engines import Engine, Listener
from semfuse_cli.batch.errors import BatchError
from semfuse_cli.batch.jobs import FlightJob
from semfuse_cli.batch.local import LocalEngine
from semfuse_cli.batch.stitch import StitchedRun, stitch_windows
from semfuse_cli.export import RunFolder, check_inputs_outside, check_output_folder, is_run_folder
from semfuse_cli.logs import open_log
from semfuse_cli.pipeline.config import ProcessConfig
from semfuse_cli.pipeline.run import ProcessOptions

#: Seconds each window reads before its start: warm-up of the image path's smoothing.
WARM_UP_S = 2.0
#: Seconds each window reads past its end: the frames matched to its last scans.
TAIL_S = 1.0


@dataclass(frozen=True, slots=True)
class Window:
    """One time window, seconds from the log's first message (None: open).

    Attributes:
        read_s: what its process reads (``--start``/``--end`` of its run).
        keep_s: what it keeps (``ProcessOptions.keep_s``).
    """

    index: int
    read_s: tuple[float | None, float | None]
    keep_s: tuple[float | None, float | None]


def plan_windows(
    duration_s: float,
    count: int,
    *,
    start_s: float | None = None,
    end_s: float | None = None,
    warm_up_s: float = WARM_UP_S,
    tail_s: float = TAIL_S,
) -> list[Window]:
    """``count`` windows of equal length over ``[start_s, end_s]`` of a log
    ``duration_s`` long (see the module doc)."""
    lo = start_s or 0.0
    hi = duration_s if end_s is None else min(end_s, duration_s)
    if hi <= lo:
        raise BatchError(
            f"the window {lo:g}-{hi:g} s is empty (the log is {duration_s:.1f} s long); "
            "choose --start and --end inside the log."
        )
    edges = [lo + (hi - lo) * i / count for i in range(count + 1)]
    windows = []
    for i in range(count):
        first, last = i == 0, i == count - 1
        keep = (None if first else edges[i], None if last else edges[i + 1])
        read = (
            start_s if first else max(0.0, edges[i] - warm_up_s),
            end_s if last else edges[i + 1] + tail_s,
        )
        windows.append(Window(i, read, keep))
    return windows


def process_windows(
    logs: Sequence[Path],
    out_dir: str | Path,
    config: ProcessConfig,
    options: ProcessOptions,
    workers: int,
    *,
    listener: Listener | None = None,
    warm_up_s: float = WARM_UP_S,
    engine: Engine | None = None,
) -> StitchedRun:
    """Process one flight in ``workers`` time windows into ``out_dir`` (see the module doc),
    each window a job of ``engine`` (default: local processes; a Ray engine runs them as
    Ray tasks, on a cluster one node each, whose nodes must see the log and ``out_dir``'s
    folder at the same paths).

    Raises:
        BatchError: ``--mcap`` or ``--max-scans`` given, or an empty window.
        SemfuseError: the log cannot be read, the run folder is refused, or a window
            failed (the run folder then holds what was finished, ``status: failed``).
    """
    if config.output.mcap:
        raise BatchError(
            "--mcap (output.mcap) does not combine with --workers; write semantic.mcap with "
            "a one-process run."
        )
    if options.max_scans is not None:
        raise BatchError("--max-scans does not combine with --workers; use --end instead.")
    target = Path(out_dir)
    _check_target(target, logs, overwrite=options.overwrite)
    windows = plan_windows(
        _duration_s(logs),
        workers,
        start_s=options.start_s,
        end_s=options.end_s,
        warm_up_s=warm_up_s,
    )
    target.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=f".{target.name}.windows-", dir=target.parent))
    try:
        wall = time.perf_counter()
        jobs = [_job(w, logs, scratch, config, options) for w in windows]
        engine = engine or LocalEngine(workers)
        results = engine.run(jobs, listener or Listener())
        return stitch_windows(
            results,
            windows,
            target,
            logs=logs,
            overwrite=options.overwrite,
            wall_s=time.perf_counter() - wall,
            interrupted=engine.interrupted,
        )
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _check_target(target: Path, logs: Sequence[Path], *, overwrite: bool) -> None:
    """Refuse the run folder before the windows run, as the stitch would, writing nothing."""
    check_inputs_outside(target, logs)
    check_output_folder(target, BatchError, may_be_a_run=True)
    if target.is_dir() and any(target.iterdir()) and not (overwrite and is_run_folder(target)):
        RunFolder(target, overwrite=False, inputs=logs)  # raises, before it writes anything


def _job(
    window: Window,
    logs: Sequence[Path],
    scratch: Path,
    config: ProcessConfig,
    options: ProcessOptions,
) -> FlightJob:
    start, end = window.read_s
    opts = replace(
        options,
        start_s=start,
        end_s=end,
        keep_s=window.keep_s,
        adaptation_s=(options.start_s, options.end_s),  # the flight's, as one process
        window_part=True,
        overwrite=False,
    )
    name = f"window-{window.index}"
    return FlightJob.make(
        window.index, name, logs=tuple(logs), out_dir=scratch / name, config=config, options=opts
    )


def _duration_s(logs: Sequence[Path]) -> float:
    """The log's length in seconds (first to last message)."""
    with open_log(logs[0] if len(logs) == 1 else list(logs)) as log:
        first, last = log.start_ns, log.end_ns
    if first is None or last is None:
        raise BatchError(f"{logs[0]} holds no messages; nothing to process.")
    return (last - first) / 1e9
