"""Helpers shared by the batch tests."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from semfuse_cli.cli import main


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``semfuse ARGS`` in this process: exit code, stdout, stderr."""
    with pytest.raises(SystemExit) as done:
        main(args)
    out = capsys.readouterr()
    return int(done.value.code or 0), out.out, out.err


# Files whose content holds times or the folder's own path (compared apart, or not at all).
TIMED = {"run.json", "report.html", ".semfuse-run", "batch.json", ".semfuse-batch"}


def files_of(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` but the timed ones, by relative path."""
    return {
        str(p.relative_to(root)): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name not in TIMED
    }


def untimed(data: Any, root: Path) -> Any:
    """A report without its timing fields, its folder's path made relative."""
    if isinstance(data, dict):
        skip = {"timing", "timing_ms", "load", "started", "finished", "engine", "wall_s", "cpu_s"}
        return {k: untimed(v, root) for k, v in data.items() if k not in skip}
    if isinstance(data, list):
        return [untimed(v, root) for v in data]
    if isinstance(data, str):
        return data.replace(str(root), "ROOT")
    return data
