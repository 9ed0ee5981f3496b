"""Which logs semfuse wrote, and whether an existing path may be replaced by a new log.

A log writer leaves a mark that says semfuse wrote the log:

* MCAP: a ``Metadata`` record named ``semfuse`` right after the header, with the keys
  ``writer`` (``semfuse``) and ``version``;
* ROS 1 bag ``NAME.bag``: a marker file ``.NAME.bag.semfuse-log`` beside it (JSON: writer,
  version, the bag's name and size in bytes, so a different bag of that name is not
  taken for semfuse's);
* ROS 2 bag folder: a marker file ``.semfuse-log`` inside it (JSON: writer, version and the
  files the writer made; a folder holding anything else is not semfuse's alone).

:func:`check_replaceable` is the rule ``semfuse simulate`` follows: a missing or empty path
is written; an existing log is replaced only with ``overwrite`` and only when it carries
semfuse's mark; anything else (a folder of runs, a user's recording, a link) never is.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

from mcap.records import Header, Metadata
from mcap.stream_reader import StreamReader

from semfuse_cli import __version__
from semfuse_cli.logs._damage import READ_ERRORS
from semfuse_cli.logs.errors import LogWriteError

Kind = Literal["mcap", "bag", "ros2"]

METADATA_NAME = "semfuse"
WRITER = "semfuse"
MARKER = ".semfuse-log"
_MARKER_MAX_BYTES = 1 << 20


def mcap_metadata() -> dict[str, str]:
    """The content of the ``semfuse`` metadata record an MCAP writer adds."""
    return {"writer": WRITER, "version": __version__}


def bag_marker_path(bag: Path) -> Path:
    """``.NAME.bag.semfuse-log`` beside ``NAME.bag``."""
    return bag.with_name(f".{bag.name}{MARKER}")


def bag_marker(bag: Path, written: Path) -> dict[str, Any]:
    """The marker of the bag ``written`` that will be renamed to ``bag``."""
    return {
        "writer": WRITER,
        "version": __version__,
        "log": bag.name,
        "bytes": written.stat().st_size,
    }


def folder_marker(folder: Path) -> dict[str, Any]:
    """The marker of a ROS 2 bag folder: the files in it now."""
    files = sorted(p.name for p in folder.iterdir() if p.name != MARKER)
    return {"writer": WRITER, "version": __version__, "files": files}


def written_by_semfuse(path: Path, kind: Kind) -> bool:
    """True when the log at ``path`` carries the mark of semfuse's writer (see module doc)."""
    if kind == "mcap":
        return _mcap_marked(path)
    if kind == "bag":
        marker = _read_marker(bag_marker_path(path))
        return (
            marker is not None
            and marker.get("log") == path.name
            and marker.get("bytes") == path.stat().st_size
        )
    marker = _read_marker(path / MARKER)
    if marker is None or not isinstance(marker.get("files"), list):
        return False
    known = set(marker["files"]) | {MARKER}
    return all(p.name in known for p in path.iterdir())


def check_replaceable(path: Path, kind: Kind, *, overwrite: bool) -> None:
    """Raise unless a new log of ``kind`` may be written at ``path``.

    Raises:
        LogWriteError: ``path`` is a link, or a folder where the log is a file (or the other
            way round); it is not empty and ``overwrite`` is False; or it is not a log
            semfuse wrote.
    """
    if path.is_symlink():
        raise LogWriteError(
            f"{path} is a symbolic link; semfuse does not replace links. Choose another name."
        )
    if not path.exists():
        return
    is_folder = path.is_dir()
    if is_folder != (kind == "ros2"):
        what = "folder" if is_folder else "file"
        log = "a ROS 2 bag folder" if kind == "ros2" else f"a .{kind} file"
        raise LogWriteError(
            f"{path} exists and is a {what}, but the log is {log}; semfuse will not replace "
            "it. Choose another name."
        )
    if not (any(path.iterdir()) if is_folder else path.stat().st_size > 0):
        return
    if not overwrite:
        raise LogWriteError(
            f"{path} already exists; pass --overwrite to replace it (semfuse replaces only "
            "logs it wrote itself), or choose another name."
        )
    if not written_by_semfuse(path, kind):
        raise LogWriteError(
            f"{path} exists and was not written by semfuse ({_missing_mark(kind)}), so "
            "semfuse will not replace it, even with --overwrite; choose another name or "
            "move it away first."
        )


def _missing_mark(kind: Kind) -> str:
    if kind == "mcap":
        return f"no '{METADATA_NAME}' metadata record after its header"
    if kind == "bag":
        return f"no matching {MARKER} marker beside it"
    return f"no {MARKER} marker listing every file in it"


def _mcap_marked(path: Path) -> bool:
    # semfuse's writer puts its record right after the header, so two records decide;
    # chunks are not decompressed and a record's size is capped.
    try:
        with path.open("rb") as fh:
            for record in StreamReader(fh, emit_chunks=True, record_size_limit=1 << 20).records:
                if isinstance(record, Header):
                    continue
                return (
                    isinstance(record, Metadata)
                    and record.name == METADATA_NAME
                    and record.metadata.get("writer") == WRITER
                )
    except READ_ERRORS:
        return False
    return False


def _read_marker(path: Path) -> dict[str, Any] | None:
    try:
        if not path.is_file() or path.is_symlink() or path.stat().st_size > _MARKER_MAX_BYTES:
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("writer") != WRITER:
        return None
    return data
