"""The output folder of one ``semfuse process`` run and the names of the files in it.

Layout::

    <out>/
      .semfuse-run            marker: this folder holds a semfuse run (JSON: version, start)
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
"""

from __future__ import annotations

import datetime as dt
import json
import os
import re
import shutil
from collections.abc import Sequence
from pathlib import Path

from semfuse_cli.export.atomic import PARTIAL_SUFFIX, write_json_atomic
from semfuse_cli.export.errors import RunFolderError

MARKER = ".semfuse-run"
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
        self._set_paths(Path(out_dir))
        root = self.root
        check_inputs_outside(root, inputs)
        if root.exists() and not root.is_dir():
            raise RunFolderError(f"output path {root} is a file, not a folder; choose a new -o.")
        if root.is_dir() and any(root.iterdir()):
            self._clear_earlier_run(overwrite)
        try:
            for folder in (root, self.clouds_dir, self.videos_dir, self.map_dir):
                folder.mkdir(parents=True, exist_ok=True)
            write_json_atomic(root / MARKER, _marker_content())
        except OSError as err:
            raise RunFolderError(f"cannot create the output folder {root}: {err}.") from err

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
            raise RunFolderError(
                f"output folder {root} already holds a semfuse run; pass --overwrite to "
                "replace it, or choose a new folder with -o."
            )
        try:
            for entry in root.iterdir():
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


def check_export_target(out: str | Path, *, overwrite: bool) -> None:
    """Raise unless ``semfuse export`` may write the file ``out``: never inside a run folder
    (whose files are the run's, e.g. its lossless map), never onto a folder, and onto an
    existing file only with ``overwrite``.

    Raises:
        RunFolderError: ``out`` lies inside a run folder, is a folder, or exists and
            ``overwrite`` is False.
    """
    path = Path(out)
    run = run_folder_of(path)
    if run is not None:
        raise RunFolderError(
            f"{path} lies inside the run folder {run}; export writes nothing into a run "
            "folder (its files belong to the run). Choose an -o path outside it."
        )
    if path.is_dir():
        raise RunFolderError(f"{path} is a folder; give -o a file name.")
    if (path.exists() or path.is_symlink()) and not overwrite:
        raise RunFolderError(
            f"{path} already exists; pass --overwrite to replace it, or choose another -o."
        )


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


def read_marker(run_dir: str | Path) -> dict[str, object]:
    """The marker's content of a run folder (version, creation time, process id).

    Raises:
        RunFolderError: no marker, or one that is not JSON.
    """
    path = Path(run_dir) / MARKER
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise RunFolderError(f"cannot read the run marker {path}: {err}.") from err
    if not isinstance(data, dict):
        raise RunFolderError(f"run marker {path} is not a JSON object.")
    return data
