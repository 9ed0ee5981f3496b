"""The output folder of one ``semfuse process`` run and the names of the files in it.

Layout::

    <out>/
      .semfuse-run            marker: this folder holds a semfuse run (JSON: version, start)
      run.json                written last; its ``status``: complete, interrupted or failed
      config.yaml, report.json, ...          (written by the pipeline through file())
      clouds/scan_000123_<stamp_ns>.ply      one labeled cloud per scan
      videos/<name>.mp4                      fused mask, RGB segmentation, detections
      map/...                                the semantic voxel map

The marker is what lets ``--overwrite`` delete an earlier run safely: semfuse only ever
clears a folder it made itself (:func:`is_run_folder`: a marker file semfuse wrote). A
non-empty folder without the marker is refused even with ``overwrite=True``, so a mistyped
``-o ~`` cannot delete a user's files; so is a folder that holds (or lies inside) one of
the run's input logs (:func:`check_inputs_outside`), which clearing would delete.
:func:`run_folder_of` finds the run folder a path lies in, so ``export`` writes nothing
into one.

What a folder holds is :func:`read_run_state`: the status in ``run.json``, or
``incomplete`` for a marker without one (a killed process, or a disk too full to write
it). :func:`open_finished_run` is how ``evaluate`` and ``export`` open a run: they refuse a
failed or incomplete one and warn about an interrupted one, whose outputs are valid for the
scans it finished.
"""

from __future__ import annotations

import datetime as dt
import os
import re
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from semfuse_cli.export.atomic import PARTIAL_SUFFIX, write_json_atomic
from semfuse_cli.export.errors import RunFolderError
from semfuse_cli.io.mapping_files import FileWording, read_json_object

MARKER = ".semfuse-run"
#: Room set aside for ``run.json`` on a disk the run fills (see ``RunFolder._reserve``).
RESERVE = ".semfuse-reserve"
RESERVE_BYTES = 1 << 20
#: The run report, written last: a marker without it is a run that never finished.
RUN_REPORT = "run.json"
_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


class RunFolder:
    """Paths of one run's outputs; creating it prepares the folder.

    Attributes:
        root: the run folder.
        clouds_dir: ``root / "clouds"``, labeled scans.
        videos_dir: ``root / "videos"``, MP4 videos.
        map_dir: ``root / "map"``, the voxel map.
    """

    def __init__(
        self,
        out_dir: str | Path,
        *,
        overwrite: bool = False,
        inputs: Sequence[str | Path] = (),
    ) -> None:
        """Create (or, with ``overwrite``, clear) the run folder and its sub-folders.

        Args:
            out_dir: the folder (``-o``); created with its parents when missing.
            overwrite: delete the contents of an earlier semfuse run in ``out_dir``.
            inputs: the run's input logs (files or ROS 2 bag folders), which must lie
                outside ``out_dir``.

        Raises:
            RunFolderError: an input lies inside ``out_dir`` (or it inside an input
                folder); ``out_dir`` is a file; it holds an earlier run and ``overwrite``
                is False; it is not empty and not a semfuse run folder; or it cannot be
                created or cleared.
        """
        # Lexically normalized: `runs/../mine` is `mine`, whether or not `runs` exists, so
        # the checks below look at the folder that will be written.
        self._set_paths(Path(os.path.abspath(out_dir)))
        root = self.root
        check_inputs_outside(root, inputs)
        check_output_folder(root, RunFolderError, may_be_a_run=True)
        if root.is_dir() and any(root.iterdir()):
            self._clear_earlier_run(overwrite)
        try:
            for folder in (root, self.clouds_dir, self.videos_dir, self.map_dir):
                folder.mkdir(parents=True, exist_ok=True)
            write_json_atomic(root / MARKER, _marker_content())
        except OSError as err:
            raise RunFolderError(f"cannot create the output folder {root}: {err}.") from err
        self._reserve()

    def _reserve(self) -> None:
        """Set aside room for the run's last file: a run that fills its disk still writes
        ``run.json`` (:meth:`release_reserve` frees the room when it is refused): 1 MiB, or
        64 or 16 KiB on a small disk, none on one too full for that."""
        for size in (RESERVE_BYTES, RESERVE_BYTES // 16, RESERVE_BYTES // 64):
            try:
                with (self.root / RESERVE).open("wb") as f:
                    f.write(bytes(size))
                return
            except OSError:  # a small disk: a smaller reserve, or none
                (self.root / RESERVE).unlink(missing_ok=True)

    def release_reserve(self) -> bool:
        """Delete the room :meth:`_reserve` set aside; True when there was some."""
        path = self.root / RESERVE
        had = path.is_file()
        path.unlink(missing_ok=True)
        return had

    @classmethod
    def open(cls, run_dir: str | Path) -> RunFolder:
        """An existing run folder, for reading its outputs (``evaluate``, ``export``).

        Raises:
            RunFolderError: ``run_dir`` is not a semfuse run folder.
        """
        root = Path(run_dir)
        if not (root / MARKER).is_file():
            what = "does not exist" if not root.exists() else "is not a semfuse run folder"
            raise RunFolderError(
                f"{root} {what} (no {MARKER} marker); pass the -o folder of a "
                "`semfuse process` run."
            )
        folder = cls.__new__(cls)
        folder._set_paths(root)
        return folder

    def _set_paths(self, root: Path) -> None:
        self.root = root
        self.clouds_dir = root / "clouds"
        self.videos_dir = root / "videos"
        self.map_dir = root / "map"

    def _clear_earlier_run(self, overwrite: bool) -> None:
        root = self.root
        if not is_run_folder(root):
            raise RunFolderError(
                f"output folder {root} is not empty and does not hold a semfuse run, so "
                "semfuse will not write into it (nor delete its files, even with --overwrite); "
                "choose a new or empty folder with -o."
            )
        if not overwrite:
            what = "a semfuse run" if (root / RUN_REPORT).is_file() else "an incomplete semfuse run"
            raise RunFolderError(
                f"output folder {root} already holds {what}; pass --overwrite to "
                "replace it, or choose a new folder with -o."
            )
        try:
            # run.json first, the marker not at all (it is rewritten): a clear that is cut
            # short leaves a folder that says it holds an incomplete run.
            (root / RUN_REPORT).unlink(missing_ok=True)
            for entry in root.iterdir():
                if entry.name == MARKER:
                    continue
                if entry.is_dir() and not entry.is_symlink():
                    shutil.rmtree(entry)
                else:
                    entry.unlink()
        except OSError as err:
            raise RunFolderError(f"cannot clear the earlier run in {root}: {err}.") from err

    def cloud_path(self, index: int, stamp_ns: int) -> Path:
        """``clouds/scan_<index, 6 digits>_<stamp_ns>.ply``: sorts by scan order."""
        if index < 0 or stamp_ns < 0:
            raise RunFolderError(
                f"scan index and stamp must be >= 0, got index {index}, stamp {stamp_ns}."
            )
        return self.clouds_dir / f"scan_{index:06d}_{stamp_ns}.ply"

    def video_path(self, name: str) -> Path:
        """``videos/<name>.mp4``."""
        return self.videos_dir / f"{_check_name(name)}.mp4"

    def map_path(self, name: str) -> Path:
        """``map/<name>`` (``name`` includes its suffix, e.g. ``semantic_map.ply``)."""
        return self.map_dir / _check_name(name)

    def file(self, name: str) -> Path:
        """``<root>/<name>``: the run's top-level files (``config.yaml``, ``report.json``)."""
        return self.root / _check_name(name)

    def cloud_files(self) -> list[Path]:
        """The finished labeled clouds, in scan order (partial files excluded)."""
        return sorted(p for p in self.clouds_dir.glob("scan_*.ply") if p.is_file())

    def remove_partials(self) -> int:
        """Delete ``.partial`` files a killed process left behind; returns how many."""
        stale = [p for p in self.root.rglob(f".*{PARTIAL_SUFFIX}") if p.is_file()]
        for p in stale:
            p.unlink(missing_ok=True)
        return len(stale)

    def __repr__(self) -> str:
        return f"RunFolder({str(self.root)!r})"


def is_run_folder(path: str | Path) -> bool:
    """True when ``path`` carries a run marker semfuse wrote (a JSON file, tool semfuse):
    the only kind of folder ``--overwrite`` clears."""
    marker = Path(path) / MARKER
    if marker.is_symlink() or not marker.is_file():
        return False
    try:
        return read_marker(path).get("tool") == "semfuse"
    except RunFolderError:
        return False


def run_folder_of(path: str | Path) -> Path | None:
    """The run folder ``path`` lies in (or is): its nearest folder with a run marker, links
    resolved; None when there is none."""
    for folder in _spellings(Path(path)):
        for candidate in (folder, *folder.parents):
            if (candidate / MARKER).exists():
                return candidate
    return None


def check_output_folder(
    path: Path, error: Callable[[str], Exception], *, may_be_a_run: bool = False
) -> None:
    """Raise ``error(message)`` unless ``path`` may become an output folder: it lies in no
    run folder, whose files belong to that run (with ``may_be_a_run`` it may be one itself,
    to be replaced), and it is no file. Every command that writes a folder checks this
    before it writes."""
    _outside_runs(path, error, may_be_a_run=may_be_a_run)
    if path.exists() and not path.is_dir():
        raise error(f"output path {path} is a file, not a folder; choose a new -o.")


def _outside_runs(
    path: Path, error: Callable[[str], Exception], *, may_be_a_run: bool = False
) -> None:
    outer = run_folder_of(path.parent if may_be_a_run else path)
    if outer is not None:
        raise error(
            f"{path} lies inside the run folder {outer}, whose files belong to that run; "
            "choose an -o outside it."
        )


def check_export_target(out: str | Path, *, overwrite: bool) -> Path:
    """``out`` as a :class:`Path` when every ``semfuse export`` may write it: never inside a
    run folder (whose files are the run's, e.g. its lossless map), never onto a folder,
    into a folder that exists, and onto an existing file only with ``overwrite``.

    Raises:
        RunFolderError: ``out`` lies inside a run folder, is a folder, its folder does not
            exist, or it exists and ``overwrite`` is False.
    """
    path = Path(out)
    _outside_runs(path, RunFolderError)
    if path.is_dir():
        raise RunFolderError(f"{path} is a folder; give -o a file name.")
    if not path.parent.is_dir():
        raise RunFolderError(
            f"the folder {path.parent} of {path.name} does not exist; create it first."
        )
    if (path.exists() or path.is_symlink()) and not overwrite:
        raise RunFolderError(
            f"{path} already exists; pass --overwrite to replace it, or choose another -o."
        )
    return path


def check_inputs_outside(out_dir: str | Path, inputs: Sequence[str | Path]) -> None:
    """Raise when an input log lies inside ``out_dir`` (clearing the folder would delete
    it) or ``out_dir`` inside an input's folder (a ROS 2 bag folder).

    Both are compared as given (absolute) and with links resolved.

    Raises:
        RunFolderError: an input and the output folder overlap.
    """
    outs = _spellings(Path(out_dir))
    for given in inputs:
        log = Path(given)
        for a in _spellings(log):
            if any(a == o or a.is_relative_to(o) for o in outs):
                raise RunFolderError(
                    f"the input log {log} lies inside the output folder {out_dir}, which "
                    "semfuse clears for a run (--overwrite would delete the log); choose an "
                    "-o folder outside the log's folder."
                )
            if log.is_dir() and any(o.is_relative_to(a) for o in outs):
                raise RunFolderError(
                    f"the output folder {out_dir} lies inside the input log folder {log}; "
                    "choose an -o folder outside it."
                )


def _spellings(path: Path) -> list[Path]:
    """``path`` made absolute as given, and with its links resolved."""
    given = Path(os.path.abspath(path))
    return [given] if given == path.resolve() else [given, path.resolve()]


def _check_name(name: str) -> str:
    if not _NAME_RE.match(name):
        raise RunFolderError(
            f"output file name {name!r} must be a plain file name (letters, digits, _ . -) "
            "without folders."
        )
    return name


def _marker_content() -> dict[str, object]:
    from semfuse_cli import __version__

    return {
        "tool": "semfuse",
        "version": __version__,
        "created": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "pid": os.getpid(),
    }


_MARKER_WORDING = FileWording(
    unreadable="cannot read the run marker {path}: {err}.",
    not_mapping="run marker {path} is not a JSON object.",
)
_REPORT_WORDING = FileWording(
    unreadable="cannot read the run report {path}: {err}; rerun `semfuse process` with "
    "--overwrite.",
    not_mapping="run report {path} is not a JSON object; rerun `semfuse process`.",
)


def read_marker(run_dir: str | Path) -> dict[str, object]:
    """The marker's content of a run folder (version, creation time, process id).

    Raises:
        RunFolderError: no marker, or one that is not JSON.
    """
    return read_json_object(Path(run_dir) / MARKER, RunFolderError, _MARKER_WORDING)


@dataclass(frozen=True, slots=True)
class RunState:
    """What a run folder says about its run.

    Attributes:
        status: ``complete``, ``interrupted``, ``failed`` (from ``run.json``) or
            ``incomplete`` (a marker without ``run.json``).
        error: the error of a failed run.
        signal: the signal that stopped an interrupted run (``SIGINT``, ``SIGTERM``, ...).
        scans: the scans the run stored.
        log: the processed log's first file.
    """

    status: str
    error: str | None = None
    signal: str | None = None
    scans: int | None = None
    log: str | None = None


def read_run_state(run_dir: str | Path) -> RunState:
    """The state of the run in ``run_dir`` (a run folder: see :meth:`RunFolder.open`).

    ``run.json`` of an older semfuse has no ``status``: its ``error`` and ``interrupted``
    say it.

    Raises:
        RunFolderError: ``run.json`` exists but is not a JSON object.
    """
    path = Path(run_dir) / RUN_REPORT
    if not path.is_file():
        return RunState("incomplete")
    report = read_json_object(path, RunFolderError, _REPORT_WORDING)
    status = report.get("status")
    if status not in ("complete", "interrupted", "failed"):
        status = "complete"
        if report.get("interrupted"):
            status = "interrupted"
        if report.get("error"):
            status = "failed"
    return RunState(
        status=str(status),
        error=_str_or_none(report.get("error")),
        signal=_str_or_none(report.get("signal")),
        scans=_int_or_none(_get(report, "counts", "scans")),
        log=_str_or_none(_get(report, "input", "files", 0)),
    )


def open_finished_run(run_dir: str | Path, command: str) -> tuple[RunFolder, str | None]:
    """A run folder for ``semfuse <command>`` (``evaluate``, ``export map``), with a warning
    for an interrupted run (its outputs hold the scans it finished), else None.

    Raises:
        RunFolderError: not a run folder, or its run failed or never finished.
    """
    folder = RunFolder.open(run_dir)
    state = read_run_state(run_dir)
    root = folder.root
    again = f"`semfuse process {state.log or 'LOG'} -o {root} --overwrite`"
    if state.status == "incomplete":
        raise RunFolderError(
            f"{root} holds an incomplete run: it has the {MARKER} marker but no "
            f"{RUN_REPORT}, so the process was killed (or the disk filled up) before it "
            f"finished, and `semfuse {command}` needs a finished run; rerun {again}."
        )
    if state.status == "failed":
        raise RunFolderError(
            f"{root} holds a failed run, and `semfuse {command}` needs a finished run; fix "
            f"the cause and rerun {again}. The run's error: {state.error or 'not recorded'}"
        )
    if state.status == "interrupted":
        scans = f"the {state.scans} scans" if state.scans is not None else "the scans"
        return folder, (
            f"{root} holds an interrupted run ({state.signal or 'a signal'}); `semfuse "
            f"{command}` goes on with {scans} it finished before it was stopped."
        )
    return folder, None


def _get(data: Any, *keys: str | int) -> Any:
    """``data[k0][k1]...``, or None where a key is missing or a value of another type."""
    for key in keys:
        try:
            data = data[key]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def _str_or_none(value: Any) -> str | None:
    return value if isinstance(value, str) else None


def _int_or_none(value: Any) -> int | None:
    return value if isinstance(value, int) and not isinstance(value, bool) else None
