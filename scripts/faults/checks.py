"""What a case's outcome is judged by: files lost, half-written run folders, the stderr.

* **lost**: every file in the case folder before the command (the user's files, the input
  log, configs, models) is hashed; one missing or changed afterwards is lost, unless the case
  declared it replaceable (an earlier run or a log semfuse wrote, with ``--overwrite``).
* **half-written**: a folder with the run marker (``.semfuse-run``) but no ``run.json``, or a
  ``run.json`` without a ``status``, that the command made or changed.
* **stderr**: a Python traceback anywhere; for exit code 2, the last line must be the one
  ``semfuse: error: ...`` line.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

MARKER = ".semfuse-run"
TRACEBACK = "Traceback (most recent call last)"
ERROR_PREFIX = "semfuse: error: "


@dataclass(frozen=True)
class Snapshot:
    """Content hashes of the files under a folder (symlinks by their target text)."""

    files: dict[str, str]

    @classmethod
    def of(cls, root: Path, exclude: tuple[Path, ...] = ()) -> Snapshot:
        files: dict[str, str] = {}
        for path in _walk(root):
            if any(path == e or e in path.parents for e in exclude):
                continue
            files[str(path.relative_to(root))] = _digest(path)
        return cls(files)

    def lost(self, root: Path) -> list[str]:
        """The files of this snapshot that are missing or changed under ``root`` now."""
        out = []
        for rel, digest in self.files.items():
            path = root / rel
            if not (path.exists() or path.is_symlink()):
                out.append(f"{rel} (missing)")
            elif _digest(path) != digest:
                out.append(f"{rel} (changed)")
        return sorted(out)


def _walk(root: Path) -> list[Path]:
    out = []
    for folder, dirs, names in os.walk(root):
        base = Path(folder)
        for name in names + [d for d in dirs if (base / d).is_symlink()]:
            out.append(base / name)
    return out


def _digest(path: Path) -> str:
    if path.is_symlink():
        return "link:" + os.readlink(path)
    if not path.is_file():
        return "special"
    h = hashlib.blake2b(digest_size=16)
    try:
        with path.open("rb") as f:
            while block := f.read(1 << 20):
                h.update(block)
    except OSError as err:
        return f"unreadable:{err.errno}"
    return h.hexdigest()


def run_folders(root: Path) -> dict[str, str]:
    """Each run folder under ``root`` (by its marker) -> a digest of its marker and
    ``run.json``, to tell which ones a command made or changed."""
    out = {}
    for marker in root.rglob(MARKER):
        folder = marker.parent
        report = folder / "run.json"
        out[str(folder.relative_to(root))] = _digest(marker) + (
            _digest(report) if report.exists() else "-"
        )
    return out


def half_written(root: Path, before: dict[str, str]) -> list[str]:
    """Run folders under ``root``, made or changed since ``before``, that do not say what
    they are: no ``run.json``, or one without a ``status``."""
    out = []
    for rel, digest in sorted(run_folders(root).items()):
        if before.get(rel) == digest:
            continue
        why = _incomplete(root / rel / "run.json")
        if why:
            out.append(f"{rel or '.'}: {why}")
    return out


def _incomplete(report: Path) -> str | None:
    if not report.is_file():
        return "marker without run.json"
    try:
        data = json.loads(report.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return "run.json is not JSON"
    if not isinstance(data, dict) or "status" not in data:
        return "run.json has no status"
    return None


def has_traceback(stderr: str) -> bool:
    return TRACEBACK in stderr


def error_line_ok(stderr: str) -> bool:
    """The stderr ends in exactly one ``semfuse: error: ...`` line."""
    lines = [line for line in stderr.replace("\r", "\n").splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith(ERROR_PREFIX)]
    return bool(lines) and lines[-1].startswith(ERROR_PREFIX) and len(errors) == 1
