"""One flight (or one time window of a flight) as a job for an engine, and what it did.

:func:`run_flight` is what a worker runs: ``process_log`` into the job's run folder, with
every outcome turned into a :class:`FlightResult` (an error is a status, never an
exception), so one failing flight leaves the others running.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from semfuse_cli.errors import SemfuseError
from semfuse_cli.pipeline.config import ProcessConfig, dump_config
from semfuse_cli.pipeline.run import ProcessOptions

#: Called in the worker after each stored scan with (scans done, scans expected or None).
ScanProgress = Callable[[int, int | None], None]
#: The statuses of a flight: run.json's, and ``failed`` for a flight that made no run.json.
STATUSES = ("complete", "interrupted", "failed")


@dataclass(frozen=True, slots=True)
class FlightJob:
    """What one worker processes: ``logs`` (one flight: a file, split bags or a ROS 2 bag
    folder) into the run folder ``out_dir``.

    Attributes:
        index: the job's place in the batch (log order).
        name: the run folder's name, e.g. the log's stem.
        config_yaml: the resolved config as ``config.yaml`` holds it: a job crosses into
            other processes (and Ray nodes) pickled, and the config travels as its text.
    """

    index: int
    name: str
    logs: tuple[Path, ...]
    out_dir: Path
    config_yaml: str
    options: ProcessOptions

    @classmethod
    def make(
        cls,
        index: int,
        name: str,
        *,
        logs: tuple[Path, ...],
        out_dir: Path,
        config: ProcessConfig,
        options: ProcessOptions,
    ) -> FlightJob:
        return cls(index, name, logs, out_dir, dump_config(config), options)

    def config(self) -> ProcessConfig:
        return ProcessConfig.from_dict(yaml.safe_load(self.config_yaml))

    def earlier_run_ns(self) -> int | None:
        """The modification time of an earlier run's ``run.json`` in the folder, if any."""
        try:
            return (self.out_dir / "run.json").stat().st_mtime_ns
        except OSError:
            return None


@dataclass(slots=True)
class FlightResult:
    """What a job did. ``status``: ``complete``, ``interrupted`` or ``failed`` (``error``
    says why); the counts come from the run's ``run.json`` (zero when it has none);
    ``wall_s`` and ``cpu_s`` are the worker's wall-clock and CPU seconds."""

    index: int
    name: str
    logs: list[str]
    run_folder: str
    status: str = "failed"
    error: str | None = None
    scans: int = 0
    clouds: int = 0
    image_frames: int = 0
    map_voxels: int = 0
    map_written: bool = False
    wall_s: float = 0.0
    cpu_s: float = 0.0
    notes: list[str] = field(default_factory=list)

    @classmethod
    def of(cls, job: FlightJob) -> FlightResult:
        """A result of ``job`` that says it failed, until it says more."""
        return cls(job.index, job.name, [str(p) for p in job.logs], str(job.out_dir))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def fill_from_run(self, earlier_ns: int | None = None) -> None:
        """The status and counts of the run folder's ``run.json``, if it has one that is
        not the earlier run's (``earlier_ns``: that one's modification time)."""
        path = Path(self.run_folder) / "run.json"
        try:
            if path.stat().st_mtime_ns == earlier_ns:
                return
            report = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return
        counts, outputs = report.get("counts", {}), report.get("outputs", {})
        self.status = report.get("status", self.status)
        self.scans = int(counts.get("scans", 0))
        self.image_frames = int(counts.get("image_frames_processed", 0))
        self.clouds = int(outputs.get("clouds", 0))
        self.map_written = "map" in outputs
        self.map_voxels = int(outputs["map"].get("voxels", 0)) if self.map_written else 0


def run_flight(job: FlightJob, progress: ScanProgress | None = None) -> FlightResult:
    """Process one job; whatever happens, a :class:`FlightResult` (see the module doc)."""
    from semfuse_cli.pipeline.run import process_log

    result = FlightResult.of(job)
    wall, cpu = time.perf_counter(), time.process_time()

    def tick(kind: str, scans: int, expected: int | None) -> None:
        if progress is not None and kind == "scan":
            progress(scans, expected)

    target: Path | list[Path] = job.logs[0] if len(job.logs) == 1 else list(job.logs)
    earlier = job.earlier_run_ns()
    try:
        summary = process_log(target, job.out_dir, job.config(), job.options, progress=tick)
        result.notes = list(summary.notes)
    except SemfuseError as err:
        result.error = str(err)
    except KeyboardInterrupt:
        result.error = "interrupted before its run folder was made"
    except Exception as err:  # a bug in semfuse: this flight fails, the others go on
        result.error = f"unexpected {type(err).__name__}: {err}"
    result.fill_from_run(earlier)
    if result.error is not None and result.status == "complete":
        result.status = "failed"  # run.json of an earlier run, or a quality check
    result.wall_s = round(time.perf_counter() - wall, 3)
    result.cpu_s = round(time.process_time() - cpu, 3)
    return result
