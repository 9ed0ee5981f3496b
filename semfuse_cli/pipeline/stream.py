"""Pass 2 over a log: the sensor frames, decoded and matched, as one time-ordered stream.

Messages of the selected topics are decoded into frames and pushed into the cloud path's
:class:`~semfuse_cli.sync.ScanSynchronizer` and the image path's
:class:`~semfuse_cli.sync.ImageSynchronizer`; what they release comes out as
``("scan", SyncedScan)`` and ``("image", SyncedImage)`` events. Memory is bounded by the
synchronizers' reorder window, not by the log's length.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar, cast

import numpy as np

from semfuse_cli.errors import SemfuseError
from semfuse_cli.frames import DepthFrame, ImageFrame, LidarScan
from semfuse_cli.logs import Log, decode_message
from semfuse_cli.logs.decode import (
    DEFAULT_BOUNDS,
    ImageBounds,
    decode_compressed_image,
    depth_from_image,
)
from semfuse_cli.logs.decode._common import stamp_ns
from semfuse_cli.logs.records import LogMessage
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
    SyncedView,
    SyncGeometry,
)
from semfuse_cli.sync.synchronizer import Span, base_kind, within

Event = tuple[Literal["scan"], SyncedScan] | tuple[Literal["image"], SyncedImage]


@dataclass(slots=True)
class StreamStats:
    """What pass 2 read: messages per sensor kind, the ones that could not be decoded and
    the first and last header stamp of the scans (a run that drops its scans for want of
    a pose says how far their clock is from the odometry's)."""

    messages: dict[str, int] = field(default_factory=dict)
    undecodable: dict[str, int] = field(default_factory=dict)
    first_error: str | None = None
    scan_stamps_ns: tuple[int, int] | None = None

    def saw_scan(self, stamp_ns: int) -> None:
        span = self.scan_stamps_ns
        if span is None:
            self.scan_stamps_ns = (stamp_ns, stamp_ns)
        elif not span[0] <= stamp_ns <= span[1]:
            self.scan_stamps_ns = (min(span[0], stamp_ns), max(span[1], stamp_ns))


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
        bounds: ImageBounds = DEFAULT_BOUNDS,
        kept: Span = (None, None),
    ) -> None:
        """``bounds``: the largest image a message may declare (larger ones are counted as
        undecodable without decoding them). ``kept``: the log times the run keeps (a
        ``--workers`` window's span); only their messages, undecodable messages and
        synchronizer skips are counted (the warm-up and the tail it reads are another
        window's to count)."""
        self.log = log
        self.kept = kept
        self.bounds = bounds
        self.timer = timer or StageTimer()
        self.stats = StreamStats()
        self.scalers = dict(scalers or {})
        self.jpeg_reduction = dict(jpeg_reduction or {})
        self.kind_of: dict[str, str] = {}  # topic -> stream key (rgb, rgb@cam_back, ...)
        self._decoded: OrderedDict[int, tuple[object, object]] = OrderedDict()
        if selection.lidar is not None:
            self.kind_of[selection.lidar] = "lidar"
        for cam in selection.cameras:
            self.kind_of[cam.image] = cam.key
            if cam.depth is not None:
                self.kind_of[cam.depth] = cam.depth_key
        keys = set(self.kind_of.values())
        self.scan_sync: ScanSynchronizer | None = None
        if "lidar" in keys:
            self.scan_sync = ScanSynchronizer(config, geometry, sorted(keys - {"lidar"}))
            self.scan_sync.counted_ns = kept
            for cam in selection.cameras:
                self.scan_sync.camera_of.update({cam.key: cam.name, cam.depth_key: cam.name})
        # One image path per RGB camera: its frames are pushed as that synchronizer's
        # "rgb", its depth as "depth", the first thermal camera and the LiDAR as they are.
        self.image_syncs: list[tuple[ImageSynchronizer, dict[str, str]]] = []
        for cam in selection.of_kind("rgb") if image_path else ():
            local = {cam.key: "rgb", "thermal": "thermal", "lidar": "lidar"}
            if cam.depth is not None:
                local[cam.depth_key] = "depth"
            others = ["depth"] if cam.depth is not None else []
            others += [k for k in ("thermal", "lidar") if k in keys]
            sync = ImageSynchronizer(config, geometry, others, camera=cam.name)
            sync.camera_of.update({"rgb": cam.name, "depth": cam.name})
            sync.counted_ns = kept
            self.image_syncs.append((sync, local))

    @property
    def image_sync(self) -> ImageSynchronizer | None:
        """The first RGB camera's image synchronizer (None: no image path)."""
        return self.image_syncs[0][0] if self.image_syncs else None

    def _decode(self, kind: str, msg: LogMessage) -> SensorFrame | None:
        """Decode (and scale) one message; None, counted, when it does not decode."""
        stats = self.stats
        key, kind = kind, base_kind(kind)
        try:
            with self.timer.stage(f"decode_{kind}"):
                reduce = self.jpeg_reduction.get(key, 1)
                decoded: object
                if reduce > 1 and msg.msgtype == "sensor_msgs/msg/CompressedImage":
                    decoded = decode_compressed_image(msg, reduce, self.bounds)
                else:
                    decoded = decode_message(msg, self.bounds)
                frame: object = decoded
                scaler = self.scalers.get(kind)
                if kind == "depth" and isinstance(decoded, ImageFrame):
                    # Scaled before the conversion to metres: the same pixels, fewer converted.
                    raw = decoded if scaler is None else scaler.depth_image(decoded)
                    frame = depth_from_image(raw)
                elif scaler is not None and isinstance(decoded, DepthFrame):
                    frame = scaler.depth(decoded)
                elif scaler is not None and isinstance(decoded, ImageFrame):
                    frame = scaler.image(decoded)
        except SemfuseError as err:
            if within(msg.log_time_ns, self.kept):
                stats.undecodable[kind] = stats.undecodable.get(kind, 0) + 1
                stats.first_error = stats.first_error or f"{msg.topic}: {err}"
            return None
        if isinstance(frame, LidarScan | ImageFrame | DepthFrame):
            return frame
        return None

    def _frames(
        self, start_ns: int | None, end_ns: int | None, lazy: bool
    ) -> Iterator[tuple[str, SensorFrame]]:
        stats = self.stats
        for msg in self.log.messages(list(self.kind_of), start_ns, end_ns):
            kind = self.kind_of[msg.topic]
            if within(msg.log_time_ns, self.kept):
                sensor = base_kind(kind)
                stats.messages[sensor] = stats.messages.get(sensor, 0) + 1
            frame: SensorFrame | None = _pending(kind, msg) if lazy and kind != "lidar" else None
            if frame is None:
                frame = self._decode(kind, msg)
            if frame is not None:
                if kind == "lidar":
                    stats.saw_scan(frame.stamp_ns)
                yield kind, frame

    def events(
        self, start_ns: int | None = None, end_ns: int | None = None, *, lazy: bool = False
    ) -> Iterator[Event]:
        """The matched scans and RGB frames, each path in time order.

        With ``lazy``, camera frames are matched by their header alone and decoded only when
        :meth:`resolve_scan` or :meth:`resolve_image` asks for them: at 30 Hz cameras and a
        10 Hz LiDAR, two thirds of the frames are never used and never decoded.
        """
        scan_sync = self.scan_sync
        for kind, frame in self._frames(start_ns, end_ns, lazy):
            if scan_sync is not None:
                for synced in scan_sync.push(kind, frame):
                    yield "scan", synced
            for image_sync, local in self.image_syncs:
                if kind in local:
                    for image in image_sync.push(local[kind], frame):
                        yield "image", image
        if scan_sync is not None:
            for synced in scan_sync.flush():
                yield "scan", synced
        for image_sync, _ in self.image_syncs:
            for image in image_sync.flush():
                yield "image", image

    # ------------------------------------------------------------------ lazy decoding
    def _resolve(self, frame: _F | None) -> _F | None:
        """The decoded frame of a pending one (decoded once, whichever path asks first);
        None when it does not decode. Decoded frames pass through."""
        if not isinstance(frame, _PendingImage | _PendingDepth):
            return frame
        cache = self._decoded
        hit = cache.get(id(frame))
        if hit is not None and hit[0] is frame:
            cache.move_to_end(id(frame))
            return cast("_F | None", hit[1])
        assert frame.message is not None  # _pending always sets it
        decoded = self._decode(frame.kind, frame.message)
        cache[id(frame)] = (frame, decoded)  # the pending frame is kept: its id stays unique
        while len(cache) > _DECODED_CACHE:
            cache.popitem(last=False)
        return cast("_F | None", decoded)

    def resolve_scan(self, synced: SyncedScan) -> SyncedScan:
        """``synced`` with its camera frames decoded (a frame that does not decode: None)."""
        rgb = self._resolve(synced.rgb)
        depth = self._resolve(synced.depth) if rgb is not None else None
        others = tuple(self._resolve_view(v) for v in synced.others)
        changes = self._changes(synced, rgb, depth) or {}
        if any(a is not b for a, b in zip(others, synced.others, strict=True)):
            changes["others"] = others
        if not changes:
            return synced
        return dataclasses.replace(
            synced, dt_rgb_ns=synced.dt_rgb_ns if rgb is not None else None, **changes
        )

    def _resolve_view(self, view: SyncedView) -> SyncedView:
        """A further camera's frames decoded (a frame that does not decode: None)."""
        image = self._resolve(view.image)
        depth = self._resolve(view.depth) if image is not None else None
        if image is view.image and depth is view.depth:
            return view
        return dataclasses.replace(
            view,
            image=image,
            depth=depth,
            dt_ns=view.dt_ns if image is not None else None,
            dt_depth_ns=view.dt_depth_ns if depth is not None else None,
        )

    def resolve_image(self, synced: SyncedImage) -> SyncedImage | None:
        """``synced`` with its frames decoded; None when its RGB frame does not decode."""
        rgb = self._resolve(synced.rgb)
        if rgb is None:
            return None
        changes = self._changes(synced, rgb, self._resolve(synced.depth))
        return synced if changes is None else dataclasses.replace(synced, **changes)

    def _changes(
        self, synced: SyncedScan | SyncedImage, rgb: ImageFrame | None, depth: DepthFrame | None
    ) -> dict[str, Any] | None:
        """The fields of ``synced`` to replace for these frames and its resolved thermal
        frame (time differences of frames that did not decode dropped); None: unchanged."""
        thermal = self._resolve(synced.thermal)
        if rgb is synced.rgb and depth is synced.depth and thermal is synced.thermal:
            return None
        return {
            "rgb": rgb,
            "depth": depth,
            "thermal": thermal,
            "dt_depth_ns": synced.dt_depth_ns if depth is not None else None,
            "dt_thermal_ns": synced.dt_thermal_ns if thermal is not None else None,
        }


# Decoded frames kept for the other path (a frame both paths use is decoded once); both
# paths release a frame within a few frames of each other.
_DECODED_CACHE = 16
_F = TypeVar("_F", ImageFrame, DepthFrame)
_NO_PIXELS = np.zeros((0, 0), dtype=np.uint8)
_NO_DEPTH = np.zeros((0, 0), dtype=np.float32)


@dataclass(frozen=True, slots=True, eq=False)
class _PendingImage(ImageFrame):
    """An image known by its header only, decoded on demand (see ``events(lazy=True)``)."""

    kind: str = ""
    message: LogMessage | None = None


@dataclass(frozen=True, slots=True, eq=False)
class _PendingDepth(DepthFrame):
    """A depth image known by its header only."""

    kind: str = ""
    message: LogMessage | None = None


def _pending(kind: str, msg: LogMessage) -> ImageFrame | DepthFrame | None:
    """A pending frame from the message header, or None when it has no usable header (then
    it is decoded at once, and its error reported as usual)."""
    header = getattr(msg.data, "header", None)
    try:
        stamp = stamp_ns(header.stamp)  # type: ignore[union-attr]
        frame_id = str(header.frame_id).lstrip("/")  # type: ignore[union-attr]
    except (AttributeError, TypeError, ValueError):
        return None
    if base_kind(kind) == "depth":
        return _PendingDepth(stamp, frame_id, _NO_DEPTH, kind, msg)
    return _PendingImage(stamp, frame_id, _NO_PIXELS, "pending", "pending", kind, msg)
