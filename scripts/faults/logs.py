"""Damaged and wrong log files: MCAP, ROS 1 bags (lz4, bz2, uncompressed), ROS 2 folders,
and paths that are not logs at all. Each damage is tried with ``info`` and ``process``."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from faults import commands, mutate
from faults.assets import Assets, copy_into
from faults.case import EITHER, ERROR, OK, Case, Plan

#: Changes a copied log in place (what it returns is ignored).
Damage = Callable[[Path], object]


# --------------------------------------------------------------------------- byte damage
#: Where a damage lands: ``(offset, length)`` in a file, from its layout.
Span = Callable[[Any, Path], tuple[int, int]]


def _apply(operation: str, where: Span, layout: Callable[[Path], Any]) -> Damage:
    """``truncate`` at the span's offset, ``zero`` the span, or ``flipN``: flip one bit in
    each of N bytes of it."""

    def damage(path: Path) -> None:
        offset, length = where(layout(path), path)
        if operation == "truncate":
            mutate.truncate(path, offset)
        elif operation == "zero":
            mutate.zero(path, offset, length)
        else:
            count = int(operation.removeprefix("flip"))
            mutate.flip_bits(path, offset, offset + length, count, seed=offset)

    return damage


def _size(path: Path) -> int:
    return path.stat().st_size


# --------------------------------------------------------------------------- MCAP
_L = mutate.McapLayout
#: name -> (operation, span, right exits); chunk 5 is in the middle of the base flight.
_MCAP: dict[str, tuple[str, Callable[[_L, Path], tuple[int, int]], frozenset[int]]] = {
    **{
        f"truncated-{pct}pct": ("truncate", lambda lay, p, f=pct: (lay.size * f // 100, 0), EITHER)
        for pct in (5, 25, 50, 75, 95)
    },
    "truncated-to-magic": ("truncate", lambda lay, p: (8, 0), ERROR),
    "truncated-in-summary": ("truncate", lambda lay, p: (lay.summary_start + 40, 0), EITHER),
    "truncated-no-footer": ("truncate", lambda lay, p: (lay.footer_start, 0), EITHER),
    "truncated-last-byte": ("truncate", lambda lay, p: (lay.size - 1, 0), EITHER),
    "zeroed-start-magic": ("zero", lambda lay, p: (0, 8), ERROR),
    "zeroed-end-magic": ("zero", lambda lay, p: (lay.size - 8, 8), EITHER),
    "zeroed-footer": ("zero", lambda lay, p: (lay.footer_start, 29), EITHER),
    "zeroed-summary": (
        "zero",
        lambda lay, p: (lay.summary_start, lay.footer_start - lay.summary_start),
        EITHER,
    ),
    "zeroed-first-chunk-4k": ("zero", lambda lay, p: (lay.chunks[0].records, 4096), EITHER),
    "zeroed-middle-chunk-4k": ("zero", lambda lay, p: (lay.chunks[5].records + 1000, 4096), EITHER),
    "zeroed-last-chunk-4k": ("zero", lambda lay, p: (lay.chunks[-1].records + 100, 4096), EITHER),
    "zeroed-whole-middle-chunk": ("zero", lambda lay, p: lay.chunks[5][:2], EITHER),
    "zeroed-chunk-header": (
        "zero",
        lambda lay, p: (lay.chunks[3].start, lay.chunks[3].records - lay.chunks[3].start),
        EITHER,
    ),
    "flipped-chunk-1bit": (
        "flip1",
        lambda lay, p: (lay.chunks[4].records, lay.chunks[4].end - lay.chunks[4].records),
        EITHER,
    ),
    "flipped-chunk-50bits": (
        "flip50",
        lambda lay, p: (lay.chunks[2].records, lay.chunks[2].end - lay.chunks[2].records),
        EITHER,
    ),
    "flipped-chunk-length": ("flip1", lambda lay, p: (lay.chunks[3].start + 6, 3), EITHER),
    "flipped-summary": (
        "flip20",
        lambda lay, p: (lay.summary_start, lay.footer_start - lay.summary_start),
        EITHER,
    ),
    "flipped-footer": ("flip4", lambda lay, p: (lay.footer_start, 29), EITHER),
}


def _mcap_damages() -> dict[str, tuple[Damage, frozenset[int]]]:
    out = {
        name: (_apply(op, where, mutate.mcap_layout), expect)
        for name, (op, where, expect) in _MCAP.items()
    }
    out["unknown-compression"] = (_rename_compression, EITHER)
    out["random-bytes"] = (lambda p: p.write_bytes(_random(1 << 20, 6)), ERROR)
    return out


def _rename_compression(path: Path) -> None:
    """The first chunk names a compression no reader knows."""
    first = mutate.mcap_layout(path).chunks[0]
    data = bytearray(path.read_bytes())
    at = data.find(b"zstd", first.start, first.records)
    data[at : at + 4] = b"zsdx"
    path.write_bytes(bytes(data))


def _random(size: int, seed: int) -> bytes:
    return np.random.default_rng(seed).integers(0, 256, size, dtype=np.uint8).tobytes()


def _fraction(fraction: float) -> Damage:
    return lambda path: mutate.truncate_fraction(path, fraction)


# --------------------------------------------------------------------------- ROS 1 bags
#: name -> (operation, span from the index position, right exits).
_BAG: dict[str, tuple[str, Callable[[int, Path], tuple[int, int]], frozenset[int]]] = {
    **{
        f"truncated-{pct}pct": ("truncate", lambda i, p, f=pct: (_size(p) * f // 100, 0), EITHER)
        for pct in (30, 60, 90)
    },
    "truncated-at-index": ("truncate", lambda i, p: (i, 0), EITHER),
    "zeroed-middle-4k": ("zero", lambda i, p: (_size(p) // 2, 4096), EITHER),
    "zeroed-index-4k": ("zero", lambda i, p: (i, 4096), EITHER),
    "zeroed-header": ("zero", lambda i, p: (13, 4096), ERROR),
    "zeroed-magic": ("zero", lambda i, p: (0, 13), ERROR),
    "flipped-middle-20bits": ("flip20", lambda i, p: (5000, _size(p) - 10000), EITHER),
}


def _bag_damages() -> dict[str, tuple[Damage, frozenset[int]]]:
    return {
        name: (_apply(op, where, mutate.bag_index_position), expect)
        for name, (op, where, expect) in _BAG.items()
    }


# --------------------------------------------------------------------------- ROS 2 folders
def _db3(folder: Path) -> Path:
    return next(folder.glob("*.db3"))


def _ros2_damages() -> dict[str, tuple[Damage, frozenset[int]]]:
    return {
        "no-metadata": (lambda f: (f / "metadata.yaml").unlink(), EITHER),
        "metadata-not-yaml": (
            lambda f: (f / "metadata.yaml").write_text("rosbag2: [unclosed\n"),
            ERROR,
        ),
        "metadata-empty": (lambda f: (f / "metadata.yaml").write_text(""), ERROR),
        "metadata-truncated": (lambda f: _fraction(0.5)(f / "metadata.yaml"), ERROR),
        "no-db3": (lambda f: _db3(f).unlink(), ERROR),
        "db3-truncated-half": (lambda f: _fraction(0.5)(_db3(f)), EITHER),
        "db3-truncated-100b": (lambda f: mutate.truncate(_db3(f), 100), ERROR),
        "db3-header-zeroed": (lambda f: mutate.zero(_db3(f), 0, 100), ERROR),
        "db3-page-zeroed": (lambda f: mutate.zero(_db3(f), 8192, 4096), EITHER),
        "db3-random-bytes": (lambda f: _db3(f).write_bytes(_random(1 << 16, 8)), ERROR),
        "db3-flipped-bits": (
            lambda f: mutate.flip_bits(_db3(f), 4096, _db3(f).stat().st_size, 30, 9),
            EITHER,
        ),
        "empty-folder": (_empty_folder, ERROR),
    }


def _empty_folder(folder: Path) -> None:
    for child in folder.iterdir():
        child.unlink()


# --------------------------------------------------------------------------- not logs
def _not_logs() -> dict[str, tuple[Callable[[Assets, Path], Path], frozenset[int]]]:
    """Paths that are no log: each builder returns the path to pass."""

    def write(name: str, data: bytes) -> Callable[[Assets, Path], Path]:
        def build(assets: Assets, folder: Path) -> Path:
            path = folder / name
            path.write_bytes(data)
            return path

        return build

    def renamed(fmt: str, name: str) -> Callable[[Assets, Path], Path]:
        return lambda assets, folder: copy_into(assets.flight(fmt), folder, name)

    lfs = (
        b"version https://git-lfs.github.com/spec/v1\n"
        b"oid sha256:4d7a214614ab2935c943f9e0ff69d22eadbb8f32b1258daaa5e2ca24d17e2393\n"
        b"size 31415926\n"
    )
    return {
        "empty-mcap": (write("flight.mcap", b""), ERROR),
        "empty-bag": (write("flight.bag", b""), ERROR),
        "lfs-pointer-mcap": (write("flight.mcap", lfs), ERROR),
        "lfs-pointer-bag": (write("flight.bag", lfs), ERROR),
        "text-file": (write("flight.txt", b"not a log\n"), ERROR),
        "mcap-named-bag": (renamed("mcap", "flight.bag"), EITHER),
        "bag-named-mcap": (renamed("bag", "flight.mcap"), EITHER),
        "mcap-without-suffix": (renamed("mcap", "flight"), EITHER),
        "directory-named-mcap": (_directory, ERROR),
        "folder-of-user-files": (lambda assets, folder: folder / "user_files", ERROR),
        "nonexistent": (lambda assets, folder: folder / "no_such_flight.mcap", ERROR),
        "nonexistent-folder": (lambda assets, folder: folder / "no_such_dir" / "f.mcap", ERROR),
        "symlink-loop": (_symlink_loop, ERROR),
        "dangling-symlink": (_dangling, ERROR),
        "dev-null": (lambda assets, folder: Path("/dev/null"), ERROR),
    }


def _directory(assets: Assets, folder: Path) -> Path:
    (folder / "flight.mcap").mkdir()
    return folder / "flight.mcap"


def _symlink_loop(assets: Assets, folder: Path) -> Path:
    (folder / "a.mcap").symlink_to(folder / "b.mcap")
    (folder / "b.mcap").symlink_to(folder / "a.mcap")
    return folder / "a.mcap"


def _dangling(assets: Assets, folder: Path) -> Path:
    (folder / "flight.mcap").symlink_to(folder / "gone" / "flight.mcap")
    return folder / "flight.mcap"


# --------------------------------------------------------------------------- cases
def _commands(
    name: str,
    what: str,
    source: Callable[[Assets, Path], Path],
    expect: frozenset[int],
    *,
    unprivileged: bool = False,
    notes: tuple[str, ...] = (),
) -> list[Case]:
    """The same input tried with ``info`` and with ``process``."""

    def with_info(assets: Assets, folder: Path) -> Plan:
        log = source(assets, folder)
        return Plan(
            [commands.info(log, expect=expect)], unprivileged=unprivileged, notes=list(notes)
        )

    def with_process(assets: Assets, folder: Path) -> Plan:
        log = source(assets, folder)
        step = commands.process(log, folder / "run", expect=expect)
        return Plan([step], unprivileged=unprivileged, notes=list(notes))

    return [
        Case(f"{name}-info", "logs", what, with_info),
        Case(f"{name}-process", "logs", what, with_process),
    ]


def _damaged(fmt: str, damage: Damage, bag: str = "lz4") -> Callable[[Assets, Path], Path]:
    def source(assets: Assets, folder: Path) -> Path:
        base = assets.bag(bag) if fmt == "bag" else assets.flight(fmt)
        log = copy_into(base, folder)
        damage(log)
        return log

    return source


def _unreadable(assets: Assets, folder: Path) -> Path:
    log = copy_into(assets.flight("mcap"), folder)
    log.chmod(0)
    return log


def cases() -> list[Case]:
    out: list[Case] = []
    for name, (damage, expect) in _mcap_damages().items():
        out += _commands(f"mcap-{name}", f"MCAP {name}", _damaged("mcap", damage), expect)
    for compression in ("lz4", "bz2", "none"):
        for name, (damage, expect) in _bag_damages().items():
            source = _damaged("bag", damage, compression)
            what = f"ROS 1 bag ({compression}) {name}"
            out += _commands(f"bag-{compression}-{name}", what, source, expect)
    for name, (damage, expect) in _ros2_damages().items():
        out += _commands(f"ros2-{name}", f"ROS 2 folder {name}", _damaged("ros2", damage), expect)
    for name, (build, expect) in _not_logs().items():
        out += _commands(name, name.replace("-", " "), build, expect)
    out += _commands(
        "mode-000",
        "a log with mode 000 (read without root's file-permission override)",
        _unreadable,
        ERROR,
        unprivileged=True,
    )
    if os.geteuid() == 0:
        out += _commands(
            "mode-000-as-root",
            "a log with mode 000, read by root, which may read it",
            _unreadable,
            OK,
            notes=("root reads mode-000 files (CAP_DAC_OVERRIDE): success is right",),
        )
    return out
