"""The rule every ``semfuse export`` follows for its output file.

An export never replaces an existing file unless asked (``--overwrite``), never writes onto
a folder, and needs its folder to exist; the file itself is then written atomically.
"""

from __future__ import annotations

from pathlib import Path

from semfuse_cli.export.errors import ExportFileError


def check_target(path: str | Path, *, overwrite: bool) -> Path:
    """``path`` as a :class:`Path` when an export may write it.

    Raises:
        ExportFileError: ``path`` is a folder, its folder does not exist, or it exists and
            ``overwrite`` is False.
    """
    target = Path(path)
    if target.is_dir():
        raise ExportFileError(f"{target} is a folder; give the file to write with -o.")
    if not target.parent.is_dir():
        raise ExportFileError(
            f"the folder {target.parent} of {target.name} does not exist; create it first."
        )
    if target.exists() and not overwrite:
        raise ExportFileError(
            f"{target} already exists; pass --overwrite to replace it, or choose another -o."
        )
    return target
