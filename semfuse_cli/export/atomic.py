"""Atomic file writes for export: :mod:`semfuse_cli.io.atomic` with export's error types.

Every file of a run folder is written as ``.<name>.partial`` beside the target and renamed
onto it when complete, so a reader (or a user looking at the folder after Ctrl-C) sees no
file or the whole one. The implementation is :mod:`semfuse_cli.io.atomic`, shared with the
evaluation and the voxel map; these functions raise :class:`ExportFileError` and
:class:`ExportInputError` instead of its errors.

Example::

    with atomic_write(run.root / "report.json") as tmp:
        tmp.write_text(text)            # the caller writes tmp any way it likes
    write_json_atomic(run.root / "report.json", report)
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from semfuse_cli.export.errors import export_errors
from semfuse_cli.io import atomic as _atomic
from semfuse_cli.io.atomic import PARTIAL_SUFFIX, partial_path

__all__ = [
    "PARTIAL_SUFFIX",
    "atomic_write",
    "partial_path",
    "to_plain",
    "write_bytes_atomic",
    "write_json_atomic",
    "write_text_atomic",
    "write_yaml_atomic",
]


@contextmanager
def atomic_write(path: str | Path, *, durable: bool = False) -> Iterator[Path]:
    """Yield a temporary path to write; rename it onto ``path`` when the block succeeds
    (see :func:`semfuse_cli.io.atomic.atomic_write`).

    Raises:
        ExportFileError: the folder does not exist, the block wrote nothing, or an
            ``OSError`` happened while writing or renaming.
    """
    with export_errors(), _atomic.atomic_write(path, durable=durable) as tmp:
        yield tmp


def write_bytes_atomic(path: str | Path, data: bytes, *, durable: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``Path(path)``.

    Raises:
        ExportFileError: the file cannot be written.
    """
    with export_errors():
        return _atomic.write_bytes_atomic(path, data, durable=durable)


def write_text_atomic(
    path: str | Path, text: str, *, encoding: str = "utf-8", durable: bool = False
) -> Path:
    """Write ``text`` to ``path`` atomically; returns ``Path(path)``.

    Raises:
        ExportFileError: the file cannot be written.
    """
    with export_errors():
        return _atomic.write_text_atomic(path, text, encoding=encoding, durable=durable)


def write_json_atomic(
    path: str | Path, obj: object, *, indent: int = 2, durable: bool = False
) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically (see
    :func:`semfuse_cli.io.atomic.write_json_atomic`: numpy values, paths and dataclasses
    are converted, NaN and infinities become ``null``).

    Raises:
        ExportInputError: ``obj`` holds a value JSON cannot represent.
        ExportFileError: the file cannot be written.
    """
    with export_errors():
        return _atomic.write_json_atomic(path, obj, indent=indent, durable=durable)


def write_yaml_atomic(path: str | Path, obj: object, *, durable: bool = False) -> Path:
    """Write ``obj`` as block-style YAML (keys in insertion order) to ``path`` atomically.

    Raises:
        ExportInputError: ``obj`` holds a value YAML cannot represent.
        ExportFileError: the file cannot be written.
    """
    with export_errors():
        return _atomic.write_yaml_atomic(path, obj, durable=durable)


def to_plain(obj: object, *, finite_floats: bool) -> Any:
    """``obj`` as plain dicts, lists and scalars (see :func:`semfuse_cli.io.atomic.to_plain`).

    Raises:
        ExportInputError: a value of a type with no plain form.
    """
    with export_errors():
        return _atomic.to_plain(obj, finite_floats=finite_floats)
