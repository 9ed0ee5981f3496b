"""Atomic file writes: write ``.name.partial`` beside the target, then ``os.replace`` it.

The one implementation semfuse writes its files with: the run folder and its clouds,
videos and map, the evaluation report, ``export``, and the logs and annotated maps of
``simulate``. :class:`Partial` is the primitive (streaming writers hold one while they
write); :func:`atomic_write` and the ``write_*_atomic`` helpers wrap it for files written
in one go. The stage packages re-raise :class:`~semfuse_cli.io.errors.FileWriteError` as
their own error type.

A reader (or a user looking at the run folder after Ctrl-C) sees either no file or the
complete one, never a half-written file: ``os.replace`` is atomic within one file system,
which is why the temporary file lives in the target's own folder. This protects against an
interrupted *process*; pass ``durable=True`` to also ``fsync`` the data before the rename
when surviving a power loss matters.

Example::

    with atomic_write(folder / "map.npz") as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)          # the caller writes tmp any way it likes
    write_json_atomic(folder / "report.json", report)

    video = Partial(folder / "fused.mp4")   # a streaming writer
    encode_into(video.tmp)
    video.commit()                      # or video.discard() when it fails
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import shutil
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from semfuse_cli.io.closing import Closing
from semfuse_cli.io.errors import FileInputError, FileWriteError

PARTIAL_SUFFIX = ".partial"


def partial_path(path: str | Path) -> Path:
    """The temporary path used while ``path`` is written: ``<folder>/.<name>.partial``."""
    target = Path(path)
    return target.with_name(f".{target.name}{PARTIAL_SUFFIX}")


class FinishOnExit(Closing):
    """A writer used as a context manager: on leaving the block it finishes the file
    (``close``) when the block ended normally or by Ctrl-C (what was written so far is
    kept, as a run that is stopped keeps its outputs), and discards it (``abort``) on any
    other exception."""

    close_on_interrupt = True

    def abort(self) -> None:
        raise NotImplementedError


class Partial:
    """One file (or folder) written under its partial name and renamed onto its target.

    The primitive every semfuse writer uses: :func:`atomic_write` for files written in one
    block, and the streaming writers (videos, logs) that write for a long time between
    opening and closing. Create it, write :attr:`tmp`, then :meth:`commit` or
    :meth:`discard`. A stale partial of a killed run is removed on creation.

    Attributes:
        target: the final path.
        tmp: ``.<name>.partial`` beside it (:func:`partial_path`).
    """

    def __init__(self, path: str | Path, *, folder: bool = False, durable: bool = False) -> None:
        """
        Args:
            path: the final file or folder; its parent folder must exist.
            folder: the partial is a folder (a ROS 2 bag): :meth:`commit` may then replace
                a folder at ``path``, which the caller must have checked is its own.
            durable: ``fsync`` the file before the rename and the folder after it.

        Raises:
            FileWriteError: the parent folder does not exist, or a stale partial cannot
                be removed.
        """
        self.target = Path(path)
        self.tmp = partial_path(self.target)
        self.folder = folder
        self.durable = durable
        parent = self.target.parent
        if not parent.is_dir():
            raise FileWriteError(
                f"cannot write {self.target}: folder {parent} does not exist; create it first."
            )
        try:
            _remove(self.tmp)
        except OSError as err:
            raise write_error(self.target, err) from err

    def commit(self) -> Path:
        """Rename the partial onto the target (an earlier target is replaced whole).

        Raises:
            FileWriteError: nothing was written, or the rename failed; the partial is then
                removed and the target left as it was.
        """
        try:
            if not self.tmp.exists():
                raise FileWriteError(
                    f"nothing was written for {self.target}: {self.tmp.name} was not created."
                )
            if self.durable and not self.folder:
                _fsync(self.tmp, directory=False)
            if self.folder and self.target.is_dir():
                self._replace_folder()
            else:
                os.replace(self.tmp, self.target)
            if self.durable:
                _fsync(self.target.parent, directory=True)
        except OSError as err:
            self.discard()
            raise write_error(self.target, err) from err
        except BaseException:
            self.discard()
            raise
        return self.target

    def _replace_folder(self) -> None:
        # os.replace cannot rename onto a non-empty folder: move the old one aside first,
        # so a failed rename leaves it in place, and remove it once the new one is there.
        aside = self.target.with_name(f".{self.target.name}.replaced")
        _remove(aside)
        os.replace(self.target, aside)
        try:
            os.replace(self.tmp, self.target)
        except OSError:
            os.replace(aside, self.target)
            raise
        shutil.rmtree(aside, ignore_errors=True)

    def discard(self) -> None:
        """Remove the partial (file or folder); the target is left as it was. Never raises."""
        with contextlib.suppress(OSError):
            _remove(self.tmp)


def _remove(path: Path) -> None:
    """Remove a file or folder of semfuse's own partial names; nothing when missing."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)


def write_error(target: Path, err: OSError) -> FileWriteError:
    """The error of a failed write of ``target``: what failed, and a hint for a full disk."""
    hint = " Free some disk space and rerun." if err.errno in (errno.ENOSPC, errno.EDQUOT) else ""
    reason = _reason(err, target.parent)
    return FileWriteError(f"writing {target} failed: {reason}. Nothing was written.{hint}")


@contextmanager
def atomic_write(path: str | Path, *, durable: bool = False) -> Iterator[Path]:
    """Yield a temporary path to write; rename it onto ``path`` when the block succeeds.

    The temporary file is ``.<name>.partial`` in the same folder (a stale one from a killed
    run is replaced). On an exception in the block (``KeyboardInterrupt`` included) the
    temporary file is removed and ``path`` is left as it was.

    Args:
        path: the final file; its folder must exist.
        durable: ``fsync`` the written file before the rename and the folder after it.

    Raises:
        FileWriteError: the folder does not exist, the block wrote nothing, or an
            ``OSError`` happened while writing or renaming.
    """
    partial = Partial(path, durable=durable)
    try:
        yield partial.tmp
    except OSError as err:
        error = write_error(partial.target, err)  # before the partial file is gone
        partial.discard()
        raise error from err
    except BaseException:
        partial.discard()
        raise
    partial.commit()


def _reason(err: OSError, folder: Path) -> str:
    """The error's text; a short write without an errno (numpy's ``tofile``: "7524
    requested and 450 written") also says how much room its file system has left, which
    is what tells a full disk."""
    if err.errno is not None:
        return str(err)
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return str(err)
    return f"{err} (a short write; {free / 2**20:.1f} MiB free on its file system)"


def _fsync(path: Path, *, directory: bool) -> None:
    fd = os.open(path, os.O_RDONLY | (os.O_DIRECTORY if directory else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def copy_file_atomic(source: str | Path, path: str | Path, *, durable: bool = False) -> Path:
    """Copy ``source`` to ``path`` atomically, streaming (no whole copy in memory)."""
    with atomic_write(path, durable=durable) as tmp:
        shutil.copyfile(source, tmp)
    return Path(path)


def write_bytes_atomic(path: str | Path, data: bytes, *, durable: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``Path(path)``."""
    with atomic_write(path, durable=durable) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(
    path: str | Path, text: str, *, encoding: str = "utf-8", durable: bool = False
) -> Path:
    """Write ``text`` to ``path`` atomically; returns ``Path(path)``."""
    return write_bytes_atomic(path, text.encode(encoding), durable=durable)


def write_json_atomic(
    path: str | Path, obj: object, *, indent: int = 2, durable: bool = False
) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically; returns ``Path(path)``.

    numpy scalars and arrays, paths, tuples, sets and dataclasses are converted to plain
    JSON; NaN and infinities become ``null`` so that every JSON parser (browsers included)
    reads the file.

    Raises:
        FileInputError: ``obj`` holds a value JSON cannot represent.
    """
    text = json.dumps(to_plain(obj, finite_floats=True), indent=indent, allow_nan=False)
    return write_text_atomic(path, text + "\n", durable=durable)


def write_yaml_atomic(path: str | Path, obj: object, *, durable: bool = False) -> Path:
    """Write ``obj`` as block-style YAML (keys in insertion order) to ``path`` atomically.

    Converts values like :func:`write_json_atomic` (NaN stays ``.nan`` in YAML).
    """
    text = yaml.safe_dump(
        to_plain(obj, finite_floats=False),
        sort_keys=False,
        default_flow_style=False,
        allow_unicode=True,
    )
    return write_text_atomic(path, text, durable=durable)


def to_plain(obj: object, *, finite_floats: bool) -> Any:
    """``obj`` as dicts, lists, str, int, float, bool and None only (for JSON and YAML).

    Args:
        obj: nested mappings, sequences, dataclasses, numpy values, paths.
        finite_floats: replace NaN and infinities by None (JSON has no such numbers).

    Raises:
        FileInputError: a value of a type with no plain form.
    """
    # numpy first: np.float64 subclasses float, but YAML's safe dumper rejects it.
    if isinstance(obj, np.generic | np.ndarray):
        return to_plain(obj.tolist(), finite_floats=finite_floats)
    if obj is None or isinstance(obj, bool | str | int):
        return obj
    if isinstance(obj, float):
        return None if finite_floats and not math.isfinite(obj) else obj
    if isinstance(obj, Path):
        return str(obj)
    if is_dataclass(obj) and not isinstance(obj, type):
        return to_plain(asdict(obj), finite_floats=finite_floats)
    if isinstance(obj, Mapping):
        return {str(k): to_plain(v, finite_floats=finite_floats) for k, v in obj.items()}
    if isinstance(obj, list | tuple | set | frozenset):
        items = sorted(obj, key=str) if isinstance(obj, set | frozenset) else obj
        return [to_plain(v, finite_floats=finite_floats) for v in items]
    raise FileInputError(
        f"cannot write a {type(obj).__name__} to JSON/YAML; convert it to a number, "
        "string, list or dict first."
    )
