"""The output folder of ``semfuse batch`` and the names of the run folders in it.

Layout::

    <out>/
      .semfuse-batch          marker: this folder holds a semfuse batch
      <log stem>/             one run folder per flight (as `semfuse process` writes it)
      map/                    the flights' maps merged in log order
      batch.json              written last: per-flight status, counts, timing

A run folder is named after its log (``flight.mcap``, ``flight.bag`` and the ROS 2 bag
folder ``flight/`` give ``flight``). Logs whose names collide (``a/flight.mcap`` and
``b/flight.mcap``), or a log named ``map``, get ``-2``, ``-3``, ... in log order:
``flight``, ``flight-2``. ``--overwrite`` replaces only a batch semfuse made: a non-empty
folder without the marker is refused (unless all it holds is empty folders), and so is a
batch folder that holds files semfuse did not write.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from pathlib import Path

from semfuse_cli import __version__
from semfuse_cli.batch.errors import BatchError
from semfuse_cli.export import (
    check_inputs_outside,
    check_output_folder,
    is_run_folder,
    write_json_atomic,
)

BATCH_MARKER = ".semfuse-batch"
BATCH_REPORT = "batch.json"
MAP_DIR = "map"
_RESERVED = {MAP_DIR}
_SUFFIXES = (".mcap", ".bag", ".db3")


def log_stem(path: Path) -> str:
    """A log's name without its suffix: ``flight.mcap`` -> ``flight``."""
    name = path.name.rstrip("/") or "run"
    for suffix in _SUFFIXES:
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)]
    return name


def run_names(logs: Sequence[Path]) -> list[str]:
    """One run folder name per log, in log order (see the module doc)."""
    taken = set(_RESERVED)
    names = []
    for log in logs:
        stem = log_stem(log)
        name, k = stem, 1
        while name.lower() in taken:
            k += 1
            name = f"{stem}-{k}"
        taken.add(name.lower())
        names.append(name)
    return names


class BatchFolder:
    """Prepares ``out_dir`` for a batch (see the module doc).

    Raises:
        BatchError: ``out_dir`` is a file or lies in a run folder; an input lies inside it;
            it holds an earlier batch and ``overwrite`` is False; it holds files semfuse
            did not write.
    """

    def __init__(
        self, out_dir: str | Path, *, names: Sequence[str], overwrite: bool, inputs: Sequence[Path]
    ) -> None:
        root = Path(os.path.abspath(out_dir))
        self.root = root
        check_inputs_outside(root, inputs)
        check_output_folder(root, BatchError)
        if root.is_dir() and _holds_files(root):
            self._clear_earlier(names, overwrite)
        try:
            root.mkdir(parents=True, exist_ok=True)
            write_json_atomic(root / BATCH_MARKER, {"tool": "semfuse", "version": __version__})
        except OSError as err:
            raise BatchError(f"cannot create the batch folder {root}: {err}.") from err

    def _clear_earlier(self, names: Sequence[str], overwrite: bool) -> None:
        root = self.root
        if not (root / BATCH_MARKER).is_file():
            raise BatchError(
                f"output folder {root} is not empty and holds no semfuse batch, so semfuse "
                "will not write into it (nor delete its files, even with --overwrite); choose "
                "a new or empty folder with -o."
            )
        if not overwrite:
            raise BatchError(
                f"output folder {root} already holds a semfuse batch; pass --overwrite to "
                "replace it, or choose a new folder with -o."
            )
        entries = [e for e in root.iterdir() if e.name != BATCH_MARKER]
        foreign = [e.name for e in entries if not _ours(e)]
        if foreign:
            raise BatchError(
                f"the batch folder {root} holds {', '.join(sorted(foreign))}, which semfuse did "
                "not write; move it out of the folder, then rerun with --overwrite."
            )
        try:
            (root / BATCH_REPORT).unlink(missing_ok=True)
            for entry in entries:
                if entry.name == MAP_DIR:
                    shutil.rmtree(entry)
                elif entry.is_dir() and entry.name not in names and is_run_folder(entry):
                    shutil.rmtree(entry)  # a flight of the earlier batch, not of this one
        except OSError as err:
            raise BatchError(f"cannot clear the earlier batch in {root}: {err}.") from err

    def report_path(self) -> Path:
        return self.root / BATCH_REPORT

    def map_dir(self) -> Path:
        return self.root / MAP_DIR


def _ours(entry: Path) -> bool:
    if entry.is_symlink():
        return False
    if entry.name == BATCH_REPORT:
        return entry.is_file()
    if entry.name == MAP_DIR:
        return entry.is_dir()
    return entry.is_dir() and (is_run_folder(entry) or not _holds_files(entry))


def _holds_files(folder: Path) -> bool:
    """Whether ``folder`` holds anything but empty folders."""
    try:
        return any(not p.is_dir() or p.is_symlink() for p in folder.rglob("*"))
    except OSError:
        return True
