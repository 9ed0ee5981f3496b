"""The command lines the cases run, as a new user would type them."""

from __future__ import annotations

from pathlib import Path

from faults.case import ERROR, Step, step


def info(log: Path | str, *extra: str, expect: frozenset[int] = ERROR) -> Step:
    """``semfuse info LOG``."""
    return step("info", log, *extra, expect=expect)


def process(
    log: Path | str,
    out: Path | str,
    *extra: str,
    expect: frozenset[int] = ERROR,
    videos: bool = False,
) -> Step:
    """``semfuse process LOG -o OUT --no-videos`` (videos only where a case is about them)."""
    flags = () if videos else ("--no-videos",)
    return step("process", log, "-o", out, *flags, *extra, expect=expect)


def evaluate(run: Path | str, *extra: str | Path, expect: frozenset[int] = ERROR) -> Step:
    """``semfuse evaluate RUN ...``."""
    return step("evaluate", run, *extra, expect=expect)


def export_map(
    run: Path | str, out: Path | str, *extra: str, expect: frozenset[int] = ERROR
) -> Step:
    """``semfuse export map RUN -o OUT ...``."""
    return step("export", "map", run, "-o", out, *extra, expect=expect)


def simulate(
    out: Path | str, *extra: str, expect: frozenset[int] = ERROR, duration: float = 0.2
) -> Step:
    """``semfuse simulate OUT --duration 0.2 --columns 512 --no-camera --no-thermal``: a
    short LiDAR flight (what the cases about where simulate writes need)."""
    return step(
        "simulate",
        out,
        "--duration",
        f"{duration:g}",
        "--columns",
        "512",
        "--no-camera",
        "--no-thermal",
        *extra,
        expect=expect,
    )
