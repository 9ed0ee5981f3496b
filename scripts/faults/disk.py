"""Full, inode-less and read-only file systems under ``process``, ``simulate``, ``export`` and
``evaluate``: a small tmpfs mounted in the case folder (root only; otherwise the cases are
skipped, with the reason)."""

from __future__ import annotations

import os
import subprocess
from collections.abc import Callable
from pathlib import Path

from faults import commands
from faults.assets import Assets, copy_into
from faults.case import EITHER, OK, Case, Plan, Step
from faults.signals import no_partials


class Mount:
    """A tmpfs of ``size`` at ``folder / name``; ``error`` says why there is none."""

    def __init__(
        self, folder: Path, size: str, *, inodes: int | None = None, name: str = "small"
    ) -> None:
        self.path = folder / name
        self.path.mkdir()
        self.error: str | None = None
        options = f"size={size}" + (f",nr_inodes={inodes}" if inodes else "")
        try:
            done = subprocess.run(
                ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(self.path)],
                capture_output=True,
                text=True,
                timeout=30,
                check=False,
            )
        except (OSError, subprocess.TimeoutExpired) as err:
            self.error = f"cannot run mount: {err}"
            return
        if done.returncode:
            self.error = (
                f"mount -t tmpfs is not permitted here: {done.stderr.strip() or done.returncode}"
            )

    def fill(self, leave: int) -> None:
        """Fill the file system to ``leave`` free bytes."""
        stats = os.statvfs(self.path)
        free = stats.f_bavail * stats.f_frsize
        with (self.path / "filler.bin").open("wb") as f:
            f.write(b"\x00" * max(0, free - leave))

    def read_only(self) -> None:
        subprocess.run(["mount", "-o", "remount,ro", str(self.path)], check=True, timeout=30)

    def unmount(self) -> None:
        subprocess.run(["umount", "-l", str(self.path)], check=False, timeout=30)


def mount_reason() -> str | None:
    """Why no file system can be mounted here (None: it can be tried)."""
    if os.geteuid() != 0:
        return "mounting a tmpfs needs root"
    return None


def _on_mount(
    size: str,
    make: Callable[[Assets, Path, Mount], list[Step]],
    *,
    inodes: int | None = None,
    replaceable: str | None = None,
) -> Callable[[Assets, Path], Plan]:
    def build(assets: Assets, folder: Path) -> Plan:
        if (why := mount_reason()) is not None:
            return Plan([], skip=why)
        mount = Mount(folder, size, inodes=inodes)
        if mount.error is not None:
            return Plan([], skip=mount.error)
        try:
            steps = make(assets, folder, mount)
        except BaseException:
            mount.unmount()
            raise
        check = no_partials(folder)
        replaced = (mount.path / replaceable,) if replaceable else ()
        return Plan(steps, replaced, check=check, cleanup=mount.unmount, process=True)

    return build


def _process_onto(*extra: str, videos: bool = True) -> Callable[[Assets, Path, Mount], list[Step]]:
    def make(assets: Assets, folder: Path, mount: Mount) -> list[Step]:
        log = copy_into(assets.flight("mcap"), folder)
        return [commands.process(log, mount.path / "run", *extra, videos=videos)]

    return make


def _read_only(assets: Assets, folder: Path, mount: Mount) -> list[Step]:
    mount.read_only()
    return _process_onto()(assets, folder, mount)


def _simulate_onto(name: str) -> Callable[[Assets, Path, Mount], list[Step]]:
    # A short flight may fit: then success is right; no traceback, no partial files either way.
    return lambda assets, folder, mount: [commands.simulate(mount.path / name, expect=EITHER)]


def _export_onto(fmt: str, leave: int) -> Callable[[Assets, Path, Mount], list[Step]]:
    def make(assets: Assets, folder: Path, mount: Mount) -> list[Step]:
        run = copy_into(assets.run(), folder)
        mount.fill(leave)
        return [commands.export_map(run, mount.path / f"map.{fmt}", "--format", fmt)]

    return make


def _evaluate_on_full(assets: Assets, folder: Path, mount: Mount) -> list[Step]:
    run = copy_into(assets.run(), mount.path)
    mount.fill(4096)
    return [commands.evaluate(run, "-g", assets.ground_truth())]


def _overwrite_on_full(assets: Assets, folder: Path, mount: Mount) -> list[Step]:
    run = copy_into(assets.run(), mount.path)
    mount.fill(1 << 20)
    log = copy_into(assets.flight("mcap"), folder)
    return [commands.process(log, run, "--overwrite", expect=EITHER)]


def _info_on_full(assets: Assets, folder: Path, mount: Mount) -> list[Step]:
    log = copy_into(assets.flight("mcap"), mount.path)
    mount.fill(0)
    return [commands.info(log, expect=OK)]


def _process_from_full(assets: Assets, folder: Path, mount: Mount) -> list[Step]:
    log = copy_into(assets.flight("mcap"), mount.path)
    mount.fill(0)
    return [commands.process(log, folder / "run", expect=OK)]


def cases() -> list[Case]:
    return [Case(name, "disk", what, build) for name, what, build in _CASES]


#: (name, what it does, how to build it), in the order the campaign runs them.
_CASES: tuple[tuple[str, str, Callable[[Assets, Path], Plan]], ...] = (
    (
        "process-4m",
        "process onto a 4 MB file system (clouds, videos, map)",
        _on_mount("4m", _process_onto()),
    ),
    (
        "process-1m-no-clouds",
        "process --no-clouds onto 1 MB (the map fails)",
        _on_mount("1m", _process_onto("--no-clouds")),
    ),
    (
        "process-64k",
        "process onto 64 KB (config.yaml fits, little else)",
        _on_mount("64k", _process_onto()),
    ),
    (
        "process-no-inodes",
        "process onto a file system with 12 inodes",
        _on_mount("64m", _process_onto(), inodes=12),
    ),
    (
        "process-read-only",
        "process onto a read-only file system",
        _on_mount("16m", _read_only),
    ),
    (
        "process-overwrite-full",
        "process --overwrite of a run on a full file system",
        _on_mount("32m", _overwrite_on_full, replaceable="run"),
    ),
    (
        "simulate-mcap-4m",
        "simulate an MCAP onto 4 MB",
        _on_mount("4m", _simulate_onto("flight.mcap")),
    ),
    (
        "simulate-bag-4m",
        "simulate a ROS 1 bag onto 4 MB",
        _on_mount("4m", _simulate_onto("flight.bag")),
    ),
    (
        "simulate-ros2-4m",
        "simulate a ROS 2 folder onto 4 MB",
        _on_mount("4m", _simulate_onto("flight_ros2")),
    ),
    (
        "export-ply-full",
        "export map PLY onto a full file system",
        _on_mount("1m", _export_onto("ply", 65536)),
    ),
    (
        "export-npz-full",
        "export map npz onto a full file system",
        _on_mount("2m", _export_onto("npz", 65536)),
    ),
    (
        "evaluate-full",
        "evaluate a run on a full file system (report.* fail)",
        _on_mount("32m", _evaluate_on_full),
    ),
    ("info-from-full", "info on a log on a full file system", _on_mount("8m", _info_on_full)),
    (
        "process-from-full",
        "process a log on a full file system into a run elsewhere",
        _on_mount("8m", _process_from_full),
    ),
)
