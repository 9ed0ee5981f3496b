"""Pass 2 over a log: the sensor frames, decoded and matched, as one time-ordered stream.

Messages of the selected topics are decoded into frames and pushed into the cloud path's
:class:`~semfuse_cli.sync.ScanSynchronizer` and the image path's
:class:`~semfuse_cli.sync.ImageSynchronizer`; what they release comes out as
``("scan", SyncedScan)`` and ``("image", SyncedImage)`` events. Memory is bounded by the
synchronizers' reorder window, not by the log's length.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Literal

from semfuse_cli.errors import SemfuseError
from semfuse_cli.frames import DepthFrame, ImageFrame, LidarScan
from semfuse_cli.logs import Log, decode_message
from semfuse_cli.logs.decode import decode_compressed_image, depth_from_image
from semfuse_cli.pipeline.resolution import FrameScaler
from semfuse_cli.pipeline.timing import StageTimer
from semfuse_cli.pipeline.topics import TopicSelection
from semfuse_cli.sync import (
    ImageSynchronizer,
    ScanSynchronizer,
    SensorFrame,
    SyncConfig,
    SyncedImage,
    SyncedScan,
    SyncGeometry,
)

Event = tuple[Literal["scan"], SyncedScan] | tuple[Literal["image"], SyncedImage]


@dataclass(slots=True)
class StreamStats:
    """What pass 2 read: messages per sensor kind and the ones that could not be decoded."""

    messages: dict[str, int] = field(default_factory=dict)
    undecodable: dict[str, int] = field(default_factory=dict)
    first_error: str | None = None


class FrameStream:
    """Decode the selected sensor topics and run both synchronizers over them.

    Example::

        stream = FrameStream(log, selection, cfg.sync, geometry, image_path=True)
        for kind, item in stream.events(start_ns, end_ns):
            ...
        stream.scan_sync.diagnostics()
    """

    def __init__(
        self,
        log: Log,
        selection: TopicSelection,
        config: SyncConfig,
        geometry: SyncGeometry,
        *,
        image_path: bool,
        timer: StageTimer | None = None,
        scalers: Mapping[str, FrameScaler] | None = None,
        jpeg_reduction: Mapping[str, int] | None = None,
    ) -> None:
        self.log = log
        self.timer = timer or StageTimer()
        self.stats = StreamStats()
        self.scalers = dict(scalers or {})
        self.jpeg_reduction = dict(jpeg_reduction or {})
        self.kind_of: dict[str, str] = {}
        for kind in ("lidar", "rgb", "depth", "thermal"):
            topic = getattr(selection, kind)
            if topic is not None:
                self.kind_of[topic] = kind
        kinds = set(self.kind_of.values())
        self.scan_sync: ScanSynchronizer | None = None
        self.image_sync: ImageSynchronizer | None = None
        if "lidar" in kinds:
            streams = [k for k in ("rgb", "depth", "thermal") if k in kinds]
            self.scan_sync = ScanSynchronizer(config, geometry, streams)
        if image_path and "rgb" in kinds:
            others = [k for k in ("depth", "thermal", "lidar") if k in kinds]
            self.image_sync = ImageSynchronizer(config, geometry, others)

    def _frames(
        self, start_ns: int | None, end_ns: int | None
    ) -> Iterator[tuple[str, SensorFrame]]:
        stats = self.stats
        for msg in self.log.messages(list(self.kind_of), start_ns, end_ns):
            kind = self.kind_of[msg.topic]
            stats.messages[kind] = stats.messages.get(kind, 0) + 1
            try:
                with self.timer.stage(f"decode_{kind}"):
                    reduce = self.jpeg_reduction.get(kind, 1)
                    decoded: object
                    if reduce > 1 and msg.msgtype == "sensor_msgs/msg/CompressedImage":
                        decoded = decode_compressed_image(msg, reduce)
                    else:
                        decoded = decode_message(msg)
                    frame: object = decoded
                    if kind == "depth" and isinstance(decoded, ImageFrame):
                        frame = depth_from_image(decoded)
                    scaler = self.scalers.get(kind)
                    if scaler is not None and isinstance(frame, DepthFrame):
                        frame = scaler.depth(frame)
                    elif scaler is not None and isinstance(frame, ImageFrame):
                        frame = scaler.image(frame)
            except SemfuseError as err:
                stats.undecodable[kind] = stats.undecodable.get(kind, 0) + 1
                stats.first_error = stats.first_error or f"{msg.topic}: {err}"
                continue
            if isinstance(frame, LidarScan | ImageFrame | DepthFrame):
                yield kind, frame

    def events(self, start_ns: int | None = None, end_ns: int | None = None) -> Iterator[Event]:
        """The matched scans and RGB frames, each path in time order."""
        scan_sync, image_sync = self.scan_sync, self.image_sync
        for kind, frame in self._frames(start_ns, end_ns):
            if scan_sync is not None:
                for synced in scan_sync.push(kind, frame):
                    yield "scan", synced
            if image_sync is not None:
                for image in image_sync.push(kind, frame):
                    yield "image", image
        if scan_sync is not None:
            for synced in scan_sync.flush():
                yield "scan", synced
        if image_sync is not None:
            for image in image_sync.flush():
                yield "image", image
