"""The options of one ``semfuse process`` run (the command line's, beside the config)."""

from __future__ import annotations

from dataclasses import dataclass

from semfuse_cli.pipeline.errors import PipelineError

# --start / --end beyond this (about 30 years) cannot be a time in a log; it also keeps
# the window's nanoseconds inside int64.
_MAX_WINDOW_S = 1e9


@dataclass(frozen=True, slots=True)
class ProcessOptions:
    """Command-line options of one run.

    Attributes:
        max_scans: stop after this many scans (None: all).
        start_s, end_s: the time window, seconds from the log's first message.
        overwrite: replace an earlier run in the output folder.
        skip_corrupt: read a damaged log up to the damage instead of failing.
        parallel: run the cloud path, the image path and the video encoder on threads of
            their own (False: all in one thread, e.g. to profile).
        keep_s: the part of the window that is kept, seconds from the log's first message
            (None: open): scans and RGB frames stamped before it only warm up (frames are
            fused, nothing is stored, mapped, written or counted), those from its end on are
            skipped; one time window of ``process --workers`` (semfuse_cli/batch/windows.py).
        adaptation_s: the part of the log whose scans the LiDAR adaptation samples, seconds
            from its first message (None: the run's window); a flight's time windows all
            sample the flight's, as one process does.
        window_part: the run is one window of ``process --workers``: the map's PLY files,
            ``report.html`` and the check of the run's drops are left to the stitch, which
            does them for the flight.
    """

    max_scans: int | None = None
    start_s: float | None = None
    end_s: float | None = None
    overwrite: bool = False
    skip_corrupt: bool = False
    parallel: bool = True
    keep_s: tuple[float | None, float | None] = (None, None)
    adaptation_s: tuple[float | None, float | None] | None = None
    window_part: bool = False

    def __post_init__(self) -> None:
        if self.max_scans is not None and self.max_scans < 1:
            raise PipelineError(f"--max-scans must be >= 1, got {self.max_scans}.")
        for name in ("start_s", "end_s"):
            value = getattr(self, name)
            if value is not None and not 0 <= value <= _MAX_WINDOW_S:
                raise PipelineError(
                    f"--{name[:-2]} must be a number of seconds from 0 to {_MAX_WINDOW_S:.0e} "
                    f"(from the log's start), got {value}."
                )
        if self.start_s is not None and self.end_s is not None and self.end_s <= self.start_s:
            raise PipelineError(f"--end ({self.end_s} s) must be after --start ({self.start_s} s).")
