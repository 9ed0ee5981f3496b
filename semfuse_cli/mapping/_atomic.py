"""Atomic file writes: a temporary file in the target folder, then ``os.replace``."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from semfuse_cli.mapping.errors import MapFileError


def write_atomically(path: Path, write: Callable[[BinaryIO], None], what: str) -> None:
    """Write ``path`` through ``write(file)`` so that readers see the old file or the new one.

    Raises:
        MapFileError: the folder is missing or not writable, or writing failed.
    """
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise MapFileError(
            f"cannot write the {what} to {path}: folder {folder} does not exist; create it first."
        )
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as err:
        raise MapFileError(f"cannot write the {what} into {folder}: {err.strerror}.") from err
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.replace(tmp, path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise MapFileError(f"writing the {what} to {path} failed: {err}.") from err
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
