"""Writers for MCAP (ros2 profile), ROS 1 bags and ROS 2 bag folders.

Messages are ROS 2 Humble objects (see :mod:`semfuse_cli.logs.encode`); for ``.bag`` they
are migrated to the ROS 1 Noetic definitions first (``Header.seq`` added, ``CameraInfo``'s
``d k r p`` renamed ``D K R P``). Output is written under a temporary name and renamed when
the writer closes cleanly, so an interrupted run leaves no half log. The same messages give
the same bytes, so generated logs are reproducible.
"""

from __future__ import annotations

import shutil
from abc import ABC, abstractmethod
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Literal, Self

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.convert.converter import migrate_message
from rosbags.rosbag1 import Writer as Bag1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Bag2Writer
from rosbags.typesys.store import Typestore

from semfuse_cli import __version__
from semfuse_cli.logs._typestores import ros1_store, ros2_store
from semfuse_cli.logs.errors import LogWriteError

LogFormat = Literal["mcap", "bag", "ros2"]
FORMATS: tuple[LogFormat, ...] = ("mcap", "bag", "ros2")

# ros2 bag QoS of a latched topic (transient local), as rosbag2 records it.
_LATCHED_QOS = (
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n"
    "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n"
    "    nsec: 4294967295\n  avoid_ros_namespace_conventions: false"
)
_DEFAULT_QOS = _LATCHED_QOS.replace("durability: 1", "durability: 2")


class LogWriter(ABC):
    """``write`` messages in time order, then ``close`` (or leave the ``with`` block).

    The common part of every format: a temporary path, the atomic rename, one connection
    per topic.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.tmp = path.with_name(f".{path.name}.partial")
        if self.tmp.exists():
            _remove(self.tmp)
        self._connections: dict[str, Any] = {}

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    @abstractmethod
    def write(
        self, topic: str, msgtype: str, stamp_ns: int, msg: Any, *, latched: bool = False
    ) -> None:
        """Append ``msg`` (a ROS 2 message object of ``msgtype``) on ``topic``."""

    @abstractmethod
    def close(self) -> None:
        """Finish the log and move it to its final path."""

    def _finish(self) -> None:
        if self.path.exists():
            _remove(self.path)
        self.tmp.rename(self.path)

    def abort(self) -> None:
        if self.tmp.exists():
            _remove(self.tmp)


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
    def __init__(self, path: Path) -> None:
        super().__init__(path)
        self._file = self.tmp.open("wb")
        self._stream = McapRos2Stream(self._file)

    def write(
        self, topic: str, msgtype: str, stamp_ns: int, msg: Any, *, latched: bool = False
    ) -> None:
        self._stream.write(topic, msgtype, stamp_ns, msg, latched=latched)

    def close(self) -> None:
        self._stream.finish()
        self._file.close()
        self._finish()

    def abort(self) -> None:
        self._file.close()
        super().abort()


class _Bag1Writer(LogWriter):
    def __init__(self, path: Path) -> None:
        super().__init__(path)
        self._bag = Bag1Writer(self.tmp)
        self._bag.set_compression(Bag1Writer.CompressionFormat.LZ4)
        self._bag.open()
        self._cache: dict[str, object] = {}

    def write(
        self, topic: str, msgtype: str, stamp_ns: int, msg: Any, *, latched: bool = False
    ) -> None:
        conn = self._connections.get(topic)
        if conn is None:
            conn = self._bag.add_connection(
                topic, msgtype, typestore=ros1_store(), latching=1 if latched else None
            )
            self._connections[topic] = conn
        ros1 = migrate_message(ros2_store(), ros1_store(), msgtype, msgtype, self._cache, msg)
        self._bag.write(conn, int(stamp_ns), ros1_store().serialize_ros1(ros1, msgtype))

    def close(self) -> None:
        self._bag.close()
        self._finish()

    def abort(self) -> None:
        self._bag.abort()
        super().abort()


class _Bag2Writer(LogWriter):
    def __init__(self, path: Path, storage: StoragePlugin) -> None:
        super().__init__(path)
        self._bag = Bag2Writer(self.tmp, version=9, storage_plugin=storage)
        self._bag.open()

    def write(
        self, topic: str, msgtype: str, stamp_ns: int, msg: Any, *, latched: bool = False
    ) -> None:
        conn = self._connections.get(topic)
        if conn is None:
            conn = self._bag.add_connection(topic, msgtype, typestore=ros2_store())
            self._connections[topic] = conn
        self._bag.write(conn, int(stamp_ns), ros2_store().serialize_cdr(msg, msgtype))

    def close(self) -> None:
        self._bag.close()
        # rosbag2 names its data file after the folder; keep that name after the rename.
        for child in self.tmp.iterdir():
            if child.name.startswith(self.tmp.name):
                child.rename(child.with_name(self.path.name + child.name[len(self.tmp.name) :]))
        meta = self.tmp / "metadata.yaml"
        meta.write_text(meta.read_text().replace(self.tmp.name, self.path.name))
        self._finish()


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path)
    else:
        path.unlink()


def open_writer(
    path: Path | str,
    fmt: LogFormat | None = None,
    *,
    ros2_storage: Literal["sqlite3", "mcap"] = "sqlite3",
) -> LogWriter:
    """A writer for ``path``: an ``.mcap`` file, a ``.bag`` file or a ROS 2 bag folder.

    ``fmt`` defaults from the suffix (``.mcap``, ``.bag``, otherwise a ROS 2 folder). An
    existing output is replaced only when the new one is complete.
    """
    target = Path(path)
    kind = fmt or {".mcap": "mcap", ".bag": "bag"}.get(target.suffix.lower(), "ros2")
    if kind not in FORMATS:
        raise LogWriteError(f"unknown log format {kind!r}; use one of {', '.join(FORMATS)}")
    if not target.parent.is_dir():
        raise LogWriteError(f"{target}: the folder {target.parent} does not exist")
    try:
        if kind == "mcap":
            return _McapLogWriter(target)
        if kind == "bag":
            return _Bag1Writer(target)
        plugin = StoragePlugin.MCAP if ros2_storage == "mcap" else StoragePlugin.SQLITE3
        return _Bag2Writer(target, plugin)
    except OSError as err:
        raise LogWriteError(f"{target}: cannot write: {err}") from err
