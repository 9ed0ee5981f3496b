"""``semfuse batch``: many flights, one run folder each, their maps merged in log order.

Every flight is a :class:`~semfuse_cli.batch.jobs.FlightJob` for the engine (local
processes or Ray tasks); a flight that fails (a damaged log, a killed worker, a full disk)
is a status in ``batch.json`` and the others go on. Once all are done the maps of the
complete flights are merged in log order (:mod:`.merged_map`) into ``map/``, and
``batch.json`` is written last. Example::

    summary = run_batch([Path("a.mcap"), Path("b.mcap")], "runs/day1", ProcessConfig(),
                        ProcessOptions(), engine=make_engine("local", 2))
    [r.status for r in summary.results]
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from semfuse_cli import __version__
from semfuse_cli.batch.engines import Engine, Listener
from semfuse_cli.batch.folder import BatchFolder, run_names
from semfuse_cli.batch.jobs import FlightJob, FlightResult
from semfuse_cli.batch.merged_map import merge_map_folders
from semfuse_cli.errors import SemfuseError
from semfuse_cli.export import write_json_atomic
from semfuse_cli.pipeline.config import ProcessConfig
from semfuse_cli.pipeline.run import ProcessOptions
from semfuse_cli.taxonomy import load_taxonomy


@dataclass(slots=True)
class BatchSummary:
    """What a batch did: its folder, one result per flight (log order), ``batch.json``."""

    root: Path
    results: list[FlightResult]
    report: dict[str, Any]
    interrupted: bool = False

    @property
    def failed(self) -> list[FlightResult]:
        return [r for r in self.results if r.status == "failed"]


def run_batch(
    logs: Sequence[Path],
    out_dir: str | Path,
    config: ProcessConfig,
    options: ProcessOptions,
    *,
    engine: Engine,
    listener: Listener | None = None,
) -> BatchSummary:
    """Process every log into ``out_dir/<name>/`` and merge their maps (see the module doc).

    Raises:
        BatchError: no log, or ``out_dir`` refused (see :class:`BatchFolder`).
    """
    from semfuse_cli.batch.errors import BatchError

    if not logs:
        raise BatchError("give the logs to process: semfuse batch A.mcap B.mcap -o OUT.")
    names = run_names(logs)
    folder = BatchFolder(out_dir, names=names, overwrite=options.overwrite, inputs=logs)
    jobs = [
        FlightJob.make(
            i, name, logs=(Path(log),), out_dir=folder.root / name, config=config, options=options
        )
        for i, (log, name) in enumerate(zip(logs, names, strict=True))
    ]
    wall = time.perf_counter()
    results = engine.run(jobs, listener or Listener())
    wall_s = time.perf_counter() - wall
    merged, map_error = _merge(folder, results)
    report = batch_report(results, engine, wall_s, merged, map_error)
    write_json_atomic(folder.report_path(), report)
    return BatchSummary(folder.root, results, report, engine.interrupted)


def _merge(
    folder: BatchFolder, results: list[FlightResult]
) -> tuple[dict[str, Any] | None, str | None]:
    """The merged map of the complete flights that have one, in log order."""
    taken = [r for r in results if r.status == "complete" and r.map_written]
    if not taken:
        return None, None
    try:
        tax = load_taxonomy()
        files = merge_map_folders(
            [Path(r.run_folder) / "map" for r in taken], folder.map_dir(), tax.colors, tax.names
        )
    except SemfuseError as err:
        return None, str(err)
    files["flights"] = [r.name for r in taken]
    return files, None


def batch_report(
    results: list[FlightResult],
    engine: Engine,
    wall_s: float,
    merged: dict[str, Any] | None,
    map_error: str | None,
) -> dict[str, Any]:
    """``batch.json``. Timing fields (the only ones that differ between two runs of the same
    batch, or its runs on either engine, besides ``engine``) are under ``timing`` keys."""
    flights = []
    for r in results:
        entry = r.to_dict()
        timing = {"wall_s": entry.pop("wall_s"), "cpu_s": entry.pop("cpu_s")}
        timing["scans_per_s"] = round(r.scans / r.wall_s, 3) if r.wall_s else 0.0
        entry["timing"] = timing
        flights.append(entry)
    statuses = [r.status for r in results]
    scans = sum(r.scans for r in results)
    cpu_s = sum(r.cpu_s for r in results)
    if engine.interrupted:
        status = "interrupted"
    elif all(s == "complete" for s in statuses) and map_error is None:
        status = "complete"
    else:
        status = "failed" if "complete" not in statuses else "partial"
    return {
        "semfuse": __version__,
        "status": status,
        "engine": engine.name,
        "workers": engine.workers,
        "counts": {
            "flights": len(results),
            **{s: statuses.count(s) for s in ("complete", "interrupted", "failed")},
            "scans": scans,
            "clouds": sum(r.clouds for r in results),
        },
        "flights": flights,
        "map": merged,
        "map_error": map_error,
        "timing": {
            "wall_s": round(wall_s, 3),
            "cpu_s": round(cpu_s, 3),
            "scans_per_s": round(scans / wall_s, 3) if wall_s else 0.0,
            # One one-thread worker would spend about the flights' CPU time, one after the
            # other: the speedup over it.
            "speedup_over_one_worker": round(cpu_s / wall_s, 3) if wall_s else 0.0,
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        },
    }
