"""Atomic file writes: a temporary file in the target folder, then ``os.replace``."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from semfuse_cli.evaluation.errors import EvaluationError


def write_atomically(path: Path, data: bytes, what: str) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the new one, never half.

    Raises:
        EvaluationError: the folder is missing or not writable, or writing failed.
    """
    folder = path.parent
    if not folder.is_dir():
        raise EvaluationError(
            f"cannot write the {what} to {path}: folder {folder} does not exist; create it first."
        )
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as err:
        raise EvaluationError(f"cannot write the {what} into {folder}: {err.strerror}.") from err
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "wb") as fh:
            # mkstemp creates 0600 files; a report is meant to be read by others too.
            os.fchmod(fh.fileno(), 0o644)
            fh.write(data)
        os.replace(tmp, path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise EvaluationError(f"writing the {what} to {path} failed: {err}.") from err
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
