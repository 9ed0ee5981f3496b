"""``open_log``: one entry point for every log format, chosen from an explicit table."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from semfuse_cli.logs._bag1_linear import Bag1LinearLog
from semfuse_cli.logs._log import Log
from semfuse_cli.logs._mcap_backend import McapLog
from semfuse_cli.logs._rosbags_backend import RosbagsLog
from semfuse_cli.logs.errors import CorruptLogError, LogNotFoundError, UnsupportedLogError

MCAP_MAGIC = b"\x89MCAP0\r\n"
ROSBAG1_MAGIC = b"#ROSBAG V2.0\n"
LFS_POINTER = b"version https://git-lfs.github.com/spec/"


def _open_mcap(paths: Sequence[Path], skip_corrupt: bool) -> Log:
    (path,) = paths
    profile = _mcap_profile(path)
    # A damaged file is read linearly by the mcap library, up to the damage.
    if profile == "ros2" and not skip_corrupt:
        return RosbagsLog(paths, skip_corrupt=skip_corrupt)
    return McapLog(path, skip_corrupt=skip_corrupt)


def _open_bag(paths: Sequence[Path], skip_corrupt: bool) -> Log:
    for path in paths:
        with path.open("rb") as f:
            if f.read(len(ROSBAG1_MAGIC)) != ROSBAG1_MAGIC:
                raise UnsupportedLogError(f"{path}: not a ROS 1 bag (no '#ROSBAG V2.0' header)")
    if skip_corrupt:
        # rosbags needs the bag's index; without one, walk the records up to the damage.
        try:
            with RosbagsLog(paths):
                pass
        except CorruptLogError:
            return Bag1LinearLog(paths)
    return RosbagsLog(paths, skip_corrupt=skip_corrupt)


def _open_ros2_folder(paths: Sequence[Path], skip_corrupt: bool) -> Log:
    (path,) = paths
    if not (path / "metadata.yaml").is_file():
        found = sorted(p.name for p in path.iterdir())[:8]
        raise UnsupportedLogError(
            f"{path}: a folder is read as a ROS 2 bag, but it has no metadata.yaml "
            f"(it holds: {', '.join(found) or 'nothing'}); pass a bag folder, a .bag or .mcap file"
        )
    return RosbagsLog(paths, skip_corrupt=skip_corrupt)


# Log kind -> opener. The kind comes from the path: a suffix, or 'folder'.
BACKENDS: dict[str, Callable[[Sequence[Path], bool], Log]] = {
    ".mcap": _open_mcap,
    ".bag": _open_bag,
    "folder": _open_ros2_folder,
}


def _mcap_profile(path: Path) -> str:
    """The profile in an MCAP file's header record."""
    with path.open("rb") as f:
        head = f.read(len(MCAP_MAGIC) + 9 + 4 + 256)
    if not head.startswith(MCAP_MAGIC):
        raise CorruptLogError(f"{path}: not an MCAP file (the MCAP magic bytes are missing)")
    body = head[len(MCAP_MAGIC) + 9 :]  # opcode (1) + record length (8)
    if len(body) < 4:
        raise CorruptLogError(f"{path}: the MCAP file ends inside its header")
    size = int.from_bytes(body[:4], "little")
    return body[4 : 4 + size].decode(errors="replace")


def _refuse_lfs_pointers(path: Path) -> None:
    """A Git LFS pointer (a clone without ``git lfs``) is not the log: say so, not that
    the file is damaged. A bag folder's data files are looked at too."""
    files = sorted(p for p in path.iterdir() if p.is_file()) if path.is_dir() else [path]
    for file in files:
        if file.name == "metadata.yaml" or file.stat().st_size > 1024:
            continue  # a pointer is about 130 bytes
        with file.open("rb") as f:
            if f.read(len(LFS_POINTER)) == LFS_POINTER:
                raise UnsupportedLogError(
                    f"{file}: a Git LFS pointer, not the file: fetch it with git lfs "
                    f"(`git lfs pull --include {file.name}` in its repository)"
                )


def log_kind(path: Path) -> str:
    """The :data:`BACKENDS` key of a path."""
    return "folder" if path.is_dir() else path.suffix.lower()


def open_log(
    paths: Path | str | Sequence[Path | str],
    *,
    skip_corrupt: bool = False,
    mcap_library: bool = False,
    check_crcs: bool = True,
    partial_chunks: bool = False,
) -> Log:
    """Open a flight log for streaming.

    ``paths`` is an ``.mcap`` file, a ROS 2 bag folder, or one or several ROS 1 ``.bag`` files
    (split bags are read as one log). With ``skip_corrupt`` a damaged log is read up to the
    damage and ``log.damage`` says what happened; otherwise damage raises
    :class:`CorruptLogError`. ``mcap_library`` reads every MCAP file, ROS 2 profile included,
    through the ``mcap`` library's summary and semfuse's own chunk walk
    (:mod:`._mcap_chunks`) instead of rosbags (``semfuse process`` uses it).
    ``check_crcs=False`` skips the MCAP chunk checksums there, for a second pass over chunks
    a first pass has checked already. ``partial_chunks`` (with ``mcap_library``) decompresses
    each chunk only up to its last wanted message when reading some topics: for a first pass
    over small topics; a chunk read so is not CRC-checked (:mod:`._mcap_chunks`).
    """
    items = [paths] if isinstance(paths, str | Path) else list(paths)
    if not items:
        raise LogNotFoundError("no log given; pass an .mcap file, a .bag file or a bag folder")
    resolved = [Path(p) for p in items]
    for path in resolved:
        if not path.exists():
            raise LogNotFoundError(f"{path}: no such file or folder")
    for path in resolved:
        _refuse_lfs_pointers(path)
    kinds = {log_kind(p) for p in resolved}
    if len(kinds) > 1 or (len(resolved) > 1 and kinds != {".bag"}):
        raise UnsupportedLogError(
            "several paths can only be split ROS 1 bags (.bag); got "
            + ", ".join(str(p) for p in resolved)
        )
    kind = kinds.pop()
    if kind == ".mcap" and mcap_library:
        _mcap_profile(resolved[0])  # a clear error for a file that is no MCAP
        return McapLog(
            resolved[0],
            skip_corrupt=skip_corrupt,
            check_crcs=check_crcs,
            partial_chunks=partial_chunks,
        )
    opener = BACKENDS.get(kind)
    if opener is None:
        raise UnsupportedLogError(
            f"{resolved[0]}: unknown log format {kind!r}; semfuse reads "
            ".mcap files, ROS 1 .bag files and ROS 2 bag folders"
        )
    return opener(resolved, skip_corrupt)
