"""Writers for MCAP (ros2 profile), ROS 1 bags and ROS 2 bag folders.

Messages are ROS 2 Humble objects (see :mod:`semfuse_cli.logs.encode`); for ``.bag`` they
are migrated to the ROS 1 Noetic definitions first (``Header.seq`` added, ``CameraInfo``'s
``d k r p`` renamed ``D K R P``). Output is written under a temporary name and renamed when
the writer closes cleanly, so an interrupted or failed run (a full disk) leaves no half log
and an earlier log intact. Every log carries semfuse's mark (:mod:`.provenance`), and only
a marked log is ever replaced. The same messages give the same bytes, so generated logs
are reproducible.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import sqlite3
from abc import ABC, abstractmethod
from pathlib import Path
from typing import IO, Any, Literal, get_args

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.convert.converter import migrate_message
from rosbags.rosbag1 import Writer as Bag1Writer
from rosbags.rosbag1 import WriterError as Bag1WriterError
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Bag2Writer
from rosbags.rosbag2 import WriterError as Bag2WriterError
from rosbags.typesys.store import Typestore

from semfuse_cli import __version__
from semfuse_cli.io.atomic import Partial, partial_path, write_error
from semfuse_cli.io.closing import Closing
from semfuse_cli.io.errors import FileWriteError
from semfuse_cli.logs import provenance
from semfuse_cli.logs._typestores import ros1_store, ros2_store
from semfuse_cli.logs.errors import LogWriteError

LogFormat = Literal["mcap", "bag", "ros2"]
FORMATS: tuple[LogFormat, ...] = get_args(LogFormat)

# ros2 bag QoS of a latched topic (transient local), as rosbag2 records it.
_LATCHED_QOS = (
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n"
    "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n"
    "    nsec: 4294967295\n  avoid_ros_namespace_conventions: false"
)
_DEFAULT_QOS = _LATCHED_QOS.replace("durability: 1", "durability: 2")
# What a failed write of the log raises: the disk, sqlite (ROS 2) and the bag writers.
_WRITE_ERRORS: tuple[type[Exception], ...] = (
    OSError,
    sqlite3.Error,
    Bag1WriterError,
    Bag2WriterError,
)


class LogWriter(Closing, ABC):
    """``write`` messages in time order, then ``close`` (or leave the ``with`` block).

    The common part of every format: the partial path (:class:`~semfuse_cli.io.Partial`),
    semfuse's mark (:mod:`.provenance`), the rename when the log is complete, one
    connection per topic, and write failures (a full disk) as :class:`LogWriteError` with
    the partial log removed and an earlier log left as it was.
    """

    kind: LogFormat

    def __init__(self, path: Path, *, overwrite: bool = False) -> None:
        self.path = path
        self._overwrite = overwrite
        provenance.check_replaceable(path, self.kind, overwrite=overwrite)
        try:
            self._partial = Partial(path, folder=self.kind == "ros2")
        except FileWriteError as err:
            raise LogWriteError(str(err)) from err
        self.tmp = self._partial.tmp
        self._connections: dict[str, Any] = {}
        self._done = False

    def write(
        self, topic: str, msgtype: str, stamp_ns: int, msg: Any, *, latched: bool = False
    ) -> None:
        """Append ``msg`` (a ROS 2 message object of ``msgtype``) on ``topic``.

        Raises:
            LogWriteError: the log cannot be written (the disk is full); call ``abort``
                (a ``with`` block does).
        """
        try:
            self._write(topic, msgtype, stamp_ns, msg, latched=latched)
        except _WRITE_ERRORS as err:
            raise self._error(err) from err

    def close(self) -> None:
        """Finish the log and move it to its final path (idempotent).

        Raises:
            LogWriteError: finishing or renaming failed; nothing is left of the new log and
                an earlier log at the path is kept.
        """
        if self._done:
            return
        try:
            self._finish_partial()
            provenance.check_replaceable(self.path, self.kind, overwrite=self._overwrite)
            self._commit()
        except _WRITE_ERRORS as err:
            self.abort()
            raise self._error(err) from err
        except FileWriteError as err:
            self.abort()
            raise LogWriteError(str(err)) from err
        except BaseException:
            self.abort()
            raise
        self._done = True

    def abort(self) -> None:
        """Stop writing and remove the partial log; the path is left as it was."""
        self._done = True
        with contextlib.suppress(*_WRITE_ERRORS):
            self._close_handles()
        self._partial.discard()

    @abstractmethod
    def _write(self, topic: str, msgtype: str, stamp_ns: int, msg: Any, *, latched: bool) -> None:
        """Format-specific :meth:`write`."""

    @abstractmethod
    def _finish_partial(self) -> None:
        """Complete the log under its partial name."""

    @abstractmethod
    def _close_handles(self) -> None:
        """Release the open file of an unfinished log (before it is removed)."""

    def _commit(self) -> None:
        self._partial.commit()

    def _error(self, err: BaseException) -> LogWriteError:
        if isinstance(err, OSError):
            return LogWriteError(str(write_error(self.path, err)))
        return LogWriteError(f"writing {self.path} failed: {err}. Nothing was written.")


class McapRos2Stream:
    """ROS 2 messages into an open binary file as an MCAP of the ``ros2`` profile: one
    ``ros2msg`` schema per message type (the definition with its dependencies, as rosbag2
    writes it), one ``cdr`` channel per topic, zstd chunks.

    The record part of the ``.mcap`` log writer, for callers that own the file (the
    semantic MCAP export writes it through the atomic writer). ``store`` is the type
    store the messages belong to: ROS 2 Humble by default, or one with more packages
    registered (Foxglove's ``foxglove_msgs``).
    """

    def __init__(self, stream: IO[bytes], *, store: Typestore | None = None) -> None:
        self._store = store or ros2_store()
        self._mcap = McapWriter(stream, compression=CompressionType.ZSTD)
        self._mcap.start(profile="ros2", library=f"semfuse {__version__}")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[int, int] = {}

    def write(
        self, topic: str, msgtype: str, stamp_ns: int, msg: Any, *, latched: bool = False
    ) -> None:
        """Append ``msg`` (a message object of ``msgtype`` in the store) on ``topic``."""
        channel = self._channels.get(topic)
        if channel is None:
            schema = self._schemas.get(msgtype)
            if schema is None:
                text, _ = self._store.generate_msgdef(msgtype, ros_version=2)
                schema = self._mcap.register_schema(msgtype, "ros2msg", text.encode())
                self._schemas[msgtype] = schema
            qos = _LATCHED_QOS if latched else _DEFAULT_QOS
            channel = self._mcap.register_channel(
                topic, "cdr", schema, metadata={"offered_qos_profiles": qos}
            )
            self._channels[topic] = channel
        seq = self._sequence.get(channel, 0)
        self._sequence[channel] = seq + 1
        data = bytes(self._store.serialize_cdr(msg, msgtype))
        self._mcap.add_message(channel, int(stamp_ns), data, int(stamp_ns), seq)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record (string keys and values) in the file."""
        self._mcap.add_metadata(name, data)

    def finish(self) -> None:
        """Write the summary; the caller closes the file."""
        self._mcap.finish()  # type: ignore[no-untyped-call]


class _McapLogWriter(LogWriter):
    kind = "mcap"

    def __init__(self, path: Path, *, overwrite: bool = False) -> None:
        super().__init__(path, overwrite=overwrite)
        self._file = self.tmp.open("wb")
        self._stream = McapRos2Stream(self._file)
        # Right after the header, where provenance.written_by_semfuse looks for it.
        self._stream.add_metadata(provenance.METADATA_NAME, provenance.mcap_metadata())

    def _write(self, topic: str, msgtype: str, stamp_ns: int, msg: Any, *, latched: bool) -> None:
        self._stream.write(topic, msgtype, stamp_ns, msg, latched=latched)

    def _finish_partial(self) -> None:
        self._stream.finish()
        self._file.close()

    def _close_handles(self) -> None:
        self._file.close()


class _Bag1Writer(LogWriter):
    kind = "bag"

    def __init__(self, path: Path, *, overwrite: bool = False) -> None:
        super().__init__(path, overwrite=overwrite)
        self._bag = Bag1Writer(self.tmp)
        self._bag.set_compression(Bag1Writer.CompressionFormat.LZ4)
        self._bag.open()
        self._cache: dict[str, object] = {}

    def _write(self, topic: str, msgtype: str, stamp_ns: int, msg: Any, *, latched: bool) -> None:
        conn = self._connections.get(topic)
        if conn is None:
            conn = self._bag.add_connection(
                topic, msgtype, typestore=ros1_store(), latching=1 if latched else None
            )
            self._connections[topic] = conn
        ros1 = migrate_message(ros2_store(), ros1_store(), msgtype, msgtype, self._cache, msg)
        self._bag.write(conn, int(stamp_ns), ros1_store().serialize_ros1(ros1, msgtype))

    def _finish_partial(self) -> None:
        self._bag.close()

    def _close_handles(self) -> None:
        self._bag.abort()

    def _commit(self) -> None:
        # The marker names the bag's size, so it is staged first and renamed after the bag.
        marker = Partial(provenance.bag_marker_path(self.path))
        try:
            marker.tmp.write_text(
                json.dumps(provenance.bag_marker(self.path, self.tmp)), encoding="utf-8"
            )
            super()._commit()
            marker.commit()
        finally:
            marker.discard()


class _Bag2Writer(LogWriter):
    kind = "ros2"

    def __init__(self, path: Path, storage: StoragePlugin, *, overwrite: bool = False) -> None:
        super().__init__(path, overwrite=overwrite)
        self._bag = Bag2Writer(self.tmp, version=9, storage_plugin=storage)
        self._bag.open()

    def _write(self, topic: str, msgtype: str, stamp_ns: int, msg: Any, *, latched: bool) -> None:
        conn = self._connections.get(topic)
        if conn is None:
            conn = self._bag.add_connection(topic, msgtype, typestore=ros2_store())
            self._connections[topic] = conn
        self._bag.write(conn, int(stamp_ns), ros2_store().serialize_cdr(msg, msgtype))

    def _finish_partial(self) -> None:
        self._bag.close()
        # rosbag2 names its data file after the folder; keep that name after the rename.
        for child in self.tmp.iterdir():
            if child.name.startswith(self.tmp.name):
                child.rename(child.with_name(self.path.name + child.name[len(self.tmp.name) :]))
        meta = self.tmp / "metadata.yaml"
        meta.write_text(meta.read_text().replace(self.tmp.name, self.path.name))
        marker = json.dumps(provenance.folder_marker(self.tmp))
        (self.tmp / provenance.MARKER).write_text(marker, encoding="utf-8")

    def _close_handles(self) -> None:
        # rosbags' ROS 2 writer has no abort; its database goes with the partial folder.
        return


def open_writer(
    path: Path | str,
    fmt: LogFormat | None = None,
    *,
    ros2_storage: Literal["sqlite3", "mcap"] = "sqlite3",
    overwrite: bool = False,
) -> LogWriter:
    """A writer for ``path``: an ``.mcap`` file, a ``.bag`` file or a ROS 2 bag folder.

    ``fmt`` defaults from the suffix (``.mcap``, ``.bag``, otherwise a ROS 2 folder). A
    missing or empty path is written; an existing log only with ``overwrite`` and only
    when semfuse wrote it (:func:`~semfuse_cli.logs.provenance.check_replaceable`), and
    only once the new one is complete.

    Raises:
        LogWriteError: an unknown format, a missing folder, a path that may not be
            replaced, or a file that cannot be created.
    """
    target = Path(path)
    kind = fmt or {".mcap": "mcap", ".bag": "bag"}.get(target.suffix.lower(), "ros2")
    if kind not in FORMATS:
        raise LogWriteError(f"unknown log format {kind!r}; use one of {', '.join(FORMATS)}")
    if not target.parent.is_dir():
        raise LogWriteError(f"{target}: the folder {target.parent} does not exist")
    try:
        if kind == "mcap":
            return _McapLogWriter(target, overwrite=overwrite)
        if kind == "bag":
            return _Bag1Writer(target, overwrite=overwrite)
        plugin = StoragePlugin.MCAP if ros2_storage == "mcap" else StoragePlugin.SQLITE3
        return _Bag2Writer(target, plugin, overwrite=overwrite)
    except _WRITE_ERRORS as err:
        _remove_partial(target)
        raise LogWriteError(f"{target}: cannot write: {err}") from err
    except BaseException:  # Ctrl-C while the writer opened its partial log: none is left
        _remove_partial(target)
        raise


def _remove_partial(target: Path) -> None:
    """The partial log a writer that failed to open may have left (file or folder)."""
    tmp = partial_path(target)
    if tmp.is_dir() and not tmp.is_symlink():
        shutil.rmtree(tmp, ignore_errors=True)
    else:
        tmp.unlink(missing_ok=True)
