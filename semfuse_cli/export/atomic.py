"""Atomic file writes for export: :mod:`semfuse_cli.io.atomic`, raising export's errors.

The implementation is :mod:`semfuse_cli.io.atomic` (``.<name>.partial`` beside the target,
renamed onto it when complete); these are the same functions with its
:class:`~semfuse_cli.io.errors.FileWriteError` and ``FileInputError`` re-raised as
:class:`ExportFileError` and :class:`ExportInputError`.

Example::

    with atomic_write(run.root / "report.json") as tmp:
        tmp.write_text(text)            # the caller writes tmp any way it likes
    write_json_atomic(run.root / "report.json", report)
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import ParamSpec, TypeVar

from semfuse_cli.export.errors import export_errors
from semfuse_cli.io import atomic as _atomic
from semfuse_cli.io.atomic import PARTIAL_SUFFIX, FinishOnExit, Partial, partial_path

__all__ = [
    "PARTIAL_SUFFIX",
    "FinishOnExit",
    "Partial",
    "atomic_write",
    "copy_file_atomic",
    "partial_path",
    "to_plain",
    "write_bytes_atomic",
    "write_json_atomic",
    "write_text_atomic",
    "write_yaml_atomic",
]

_P = ParamSpec("_P")
_R = TypeVar("_R")


def _export_errors(fn: Callable[_P, _R]) -> Callable[_P, _R]:
    @functools.wraps(fn)
    def wrapper(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        with export_errors():
            return fn(*args, **kwargs)

    return wrapper


@contextmanager
def atomic_write(path: str | Path, *, durable: bool = False) -> Iterator[Path]:
    """:func:`semfuse_cli.io.atomic.atomic_write`, raising :class:`ExportFileError`."""
    with export_errors(), _atomic.atomic_write(path, durable=durable) as tmp:
        yield tmp


copy_file_atomic = _export_errors(_atomic.copy_file_atomic)
write_bytes_atomic = _export_errors(_atomic.write_bytes_atomic)
write_text_atomic = _export_errors(_atomic.write_text_atomic)
write_json_atomic = _export_errors(_atomic.write_json_atomic)
write_yaml_atomic = _export_errors(_atomic.write_yaml_atomic)
to_plain = _export_errors(_atomic.to_plain)
