"""The output folder of ``semfuse adapt``: what it holds and when it may be replaced.

Layout::

    DIR/
      .semfuse-adapt     marker: this folder holds an adapt output (JSON: version, created)
      model.onnx         the adapted network
      manifest.yaml      models.lidar_segmentation: DIR/manifest.yaml
      MODEL_CARD.md      pseudo-labels, training curve, before/after, the command
      adapt.json         everything of the card, machine-readable

Rules (those of ``process`` and ``export``): never inside a run folder (its files are the
run's); a new or empty folder is written; a non-empty one only with ``--overwrite`` and
only when it carries the marker, and then only the files above are replaced, so a mistyped
``-o ~`` deletes nothing. The marker is written first: a folder an interrupted ``adapt``
left behind is still recognized as its own.
"""

from __future__ import annotations

import datetime as dt
import json
import os
from pathlib import Path

from semfuse_cli.adaptation.errors import AdaptationError
from semfuse_cli.export import check_output_folder, write_json_atomic

MARKER = ".semfuse-adapt"
FILES = ("model.onnx", "manifest.yaml", "MODEL_CARD.md", "adapt.json")


def is_adapt_output(path: Path) -> bool:
    """True when ``path`` carries an adapt marker semfuse wrote."""
    marker = path / MARKER
    if marker.is_symlink() or not marker.is_file():
        return False
    try:
        data = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and data.get("tool") == "semfuse adapt"


def check_output_dir(path: Path, *, overwrite: bool) -> None:
    """Raise unless ``adapt`` may write its files into ``path`` (module doc).

    Raises:
        AdaptationError: ``path`` lies in a run folder, is a file, or is a non-empty folder
            that is no adapt output or, without ``overwrite``, is one.
    """
    check_output_folder(path, AdaptationError)
    if not path.is_dir() or not any(path.iterdir()):
        return
    if not is_adapt_output(path):
        raise AdaptationError(
            f"-o {path} is not empty and holds no semfuse adapt output, so semfuse will not "
            "write into it (nor replace its files, even with --overwrite); choose a new or "
            "empty folder."
        )
    if not overwrite:
        raise AdaptationError(
            f"-o {path} already holds a semfuse adapt output; pass --overwrite to replace it, "
            "or choose another folder."
        )


def start_output_dir(path: Path) -> None:
    """Create the folder, write the marker and remove an earlier output's files."""
    from semfuse_cli import __version__

    try:
        path.mkdir(parents=True, exist_ok=True)
        write_json_atomic(
            path / MARKER,
            {
                "tool": "semfuse adapt",
                "version": __version__,
                "created": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
                "pid": os.getpid(),
            },
        )
        for name in FILES:
            (path / name).unlink(missing_ok=True)
    except OSError as err:
        raise AdaptationError(f"cannot prepare the output folder {path}: {err}.") from err
