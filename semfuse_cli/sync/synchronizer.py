"""Streaming synchronizers for pass 2 of the pipeline (paper Sec. III-C).

Push time-ordered sensor frames as ``(kind, frame)`` with ``kind`` in ``lidar``, ``rgb``,
``depth``, ``thermal``; matched records come out as soon as no better match can arrive:

* :class:`ScanSynchronizer` (cloud path): each scan with the nearest RGB frame, the depth
  aligned with that RGB frame and the nearest thermal frame -> :class:`SyncedScan`;
* :class:`ImageSynchronizer` (image path): each RGB frame with its depth, the nearest
  thermal frame, the nearest scan and the pose at its stamp -> :class:`SyncedImage`.

Memory is bounded by ``sync.reorder_window_ns`` plus the tolerances, not by the log length.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Collection, Iterable, Iterator
from typing import Generic, TypeVar

from semfuse_cli.frames import DepthFrame, ImageFrame, LidarScan
from semfuse_cli.sync._matcher import NearestMatcher, Pending, Resolution, TargetSpec
from semfuse_cli.sync.config import StreamConfig, SyncConfig
from semfuse_cli.sync.diagnostics import Counts, PairStats
from semfuse_cli.sync.errors import SyncError, UnknownStreamError
from semfuse_cli.sync.records import SyncDiagnostics, SyncedImage, SyncedScan, SyncedView
from semfuse_cli.sync.validation import SensorFrame, SyncGeometry

KINDS = ("lidar", "rgb", "depth", "thermal")
_TYPES: dict[str, type] = {
    "lidar": LidarScan,
    "rgb": ImageFrame,
    "depth": DepthFrame,
    "thermal": ImageFrame,
}

Out = TypeVar("Out", SyncedScan, SyncedImage)
_F = TypeVar("_F")
#: A span of stamps ``[first, end)``, each side None where it is open.
Span = tuple[int | None, int | None]


def within(stamp_ns: int, span: Span) -> bool:
    """Whether ``stamp_ns`` lies in ``span``."""
    lo, hi = span
    return (lo is None or stamp_ns >= lo) and (hi is None or stamp_ns < hi)


def base_kind(key: str) -> str:
    """The sensor kind of a stream key: ``rgb@cam_back`` -> ``rgb`` (a camera beyond the
    first of its kind has its own key)."""
    return key.partition("@")[0]


def _ms(ns: float) -> str:
    return f"{ns / 1e6:.1f} ms"


class _Synchronizer(Generic[Out]):
    """Shared machinery: type checks, clock offsets, validation, policies, diagnostics."""

    path = ""
    reference = ""

    def __init__(
        self,
        config: SyncConfig | None,
        geometry: SyncGeometry | None,
        streams: Collection[str],
    ) -> None:
        self.config = config or SyncConfig()
        self.geometry = geometry or SyncGeometry()
        # The camera name of each camera stream key (its offset: sync.camera_offsets_ns).
        self.camera_of: dict[str, str] = {}
        unknown = sorted({base_kind(s) for s in streams} - set(KINDS))
        if unknown:
            raise UnknownStreamError(
                f"unknown stream kind {unknown[0]!r}; the kinds are {', '.join(KINDS)}."
            )
        self.streams = frozenset(streams) | {self.reference}
        specs = self._targets()
        self._matcher = NearestMatcher(specs, self.config.reorder_window_ns)
        self._pairs = {
            s.kind: PairStats(
                s.anchor or self.reference, s.kind, s.tolerance_ns, self.config.histogram_bins
            )
            for s in specs
        }
        self._frames_in = Counts()
        self._skipped = Counts()
        self._invalid = Counts()
        self._out_of_order = Counts()
        self._late = Counts()
        self._emitted = 0
        # The stamps whose skips and rejected frames are counted: a --workers window counts
        # only what it keeps, so that the windows' counts add up to the flight's.
        self.counted_ns: Span = (None, None)

    # ------------------------------------------------------------------- subclass hooks
    def _targets(self) -> list[TargetSpec]:
        raise NotImplementedError

    def _stream_config(self, kind: str) -> tuple[int, str]:
        """(tolerance, missing policy) of a target stream."""
        raise NotImplementedError

    def _build(self, item: Pending) -> Out:
        raise NotImplementedError

    # ------------------------------------------------------------------------ public API
    def push(self, kind: str, frame: SensorFrame) -> list[Out]:
        """Add one frame; returns the records that became complete (in reference order).

        Raises:
            UnknownStreamError: an unknown kind or a frame of the wrong type.
            SyncError: a frame fails a check or a match is missing under an ``error`` policy.
        """
        expected = _TYPES.get(base_kind(kind))
        if expected is None:
            raise UnknownStreamError(
                f"unknown stream kind {kind!r}; push one of {', '.join(KINDS)}."
            )
        if not isinstance(frame, expected):
            raise UnknownStreamError(
                f"a {kind!r} frame must be a {expected.__name__}, got {type(frame).__name__}."
            )
        self._frames_in.add(kind)
        if kind not in self.streams:
            return []
        frame = self._on_common_clock(kind, frame)
        if self._matcher.is_late(frame.stamp_ns):
            self._late.add(kind)
        if not self._accept(kind, frame):
            return self._collect(final=False)
        if kind == self.reference:
            self._matcher.add_reference(frame.stamp_ns, frame)
        elif self._matcher.add_target(kind, frame.stamp_ns, frame):
            self._out_of_order.add(kind)
        return self._collect(final=False)

    def flush(self) -> list[Out]:
        """End of input: complete every pending reference with what was buffered."""
        return self._collect(final=True)

    def run(self, frames: Iterable[tuple[str, SensorFrame]]) -> Iterator[Out]:
        """Synchronize a whole stream of ``(kind, frame)``; flushes at the end."""
        for kind, frame in frames:
            yield from self.push(kind, frame)
        yield from self.flush()

    def diagnostics(self) -> SyncDiagnostics:
        """A snapshot of the statistics so far (call after :meth:`flush` for the totals)."""
        pairs = []
        for kind, stats in self._pairs.items():
            stats.unused_targets = self._matcher.unused_dropped[kind] + (
                self._matcher.buffers[kind].unused()
            )
            pairs.append(stats.snapshot())
        return SyncDiagnostics(
            path=self.path,
            frames_in=self._frames_in.as_dict(),
            emitted=self._emitted,
            skipped=self._skipped.as_dict(),
            invalid_frames=self._invalid.as_dict(),
            out_of_order=self._out_of_order.as_dict(),
            late=self._late.as_dict(),
            pairs=tuple(pairs),
        )

    # ------------------------------------------------------------------------- helpers
    def _offset(self, kind: str) -> int:
        cfg = self.config
        camera = self.camera_of.get(kind)
        if camera is not None and camera in cfg.camera_offsets_ns:
            return int(cfg.camera_offsets_ns[camera])
        offsets = {
            "lidar": cfg.lidar.offset_ns,
            "rgb": cfg.rgb.offset_ns,
            "depth": cfg.depth.offset_ns,
            "thermal": cfg.thermal.offset_ns,
        }
        return offsets[base_kind(kind)]

    def _on_common_clock(self, kind: str, frame: SensorFrame) -> SensorFrame:
        offset = self._offset(kind)
        if offset == 0:
            return frame
        return dataclasses.replace(frame, stamp_ns=frame.stamp_ns + offset)

    def _accept(self, kind: str, frame: SensorFrame) -> bool:
        problem = self.geometry.check(kind, frame)
        if problem is None:
            return True
        policy = {
            "no_pose": self.config.on_missing_pose,
            "no_tf": self.config.on_missing_tf,
            "no_camera_info": self.config.on_missing_camera_info,
        }.get(problem.reason, "skip")
        if policy == "error":
            raise SyncError(problem.message)
        if not within(frame.stamp_ns, self.counted_ns):
            return False
        if kind == self.reference:
            self._skipped.add(problem.reason)
        else:
            self._invalid.add(f"{kind}:{problem.reason}")
        return False

    def _collect(self, final: bool) -> list[Out]:
        out: list[Out] = []
        for item in self._matcher.ready(final):
            if self._apply_policies(item):
                out.append(self._build(item))
        self._emitted += len(out)
        return out

    def _apply_policies(self, item: Pending) -> bool:
        """Record the matches; False when a missing frame skips the reference."""
        keep = True
        for kind, res in item.resolved.items():
            if not res.attempted:
                continue
            stats = self._pairs[kind]
            if res.entry is not None:
                assert res.anchor_stamp is not None
                stats.add_match(res.entry.stamp - res.anchor_stamp)
                continue
            stats.add_miss()
            tolerance, policy = self._stream_config(kind)
            if policy == "error":
                raise SyncError(self._missing_message(item, kind, res, tolerance))
            if policy == "skip" and keep:
                if within(item.stamp, self.counted_ns):
                    self._skipped.add(f"missing_{kind}")
                keep = False
        return keep

    def _missing_message(self, item: Pending, kind: str, res: Resolution, tol: int) -> str:
        ref = f"{self.reference} frame at {item.stamp} ns"
        if res.nearest_dt_ns is None:
            near = f"no {kind} frame was buffered"
        else:
            near = f"the nearest {kind} frame is {_ms(res.nearest_dt_ns)} away"
        return (
            f"no {kind} frame within {_ms(tol)} of the {ref} ({near}). Check the {kind} topic "
            f"and sync.{kind}.offset_ns, widen the tolerance, or set the missing policy to "
            "keep or skip."
        )


class ScanSynchronizer(_Synchronizer[SyncedScan]):
    """Cloud path: each LiDAR scan with its nearest RGB (+ aligned depth) and thermal frames.

    Example::

        sync = ScanSynchronizer(config.sync, SyncGeometry(trajectory, tf, infos))
        for synced in sync.run(frames):   # frames: Iterator[tuple[str, frame]]
            ...
        report["sync"]["scan"] = sync.diagnostics().to_dict()
    """

    path = "scan"
    reference = "lidar"

    def __init__(
        self,
        config: SyncConfig | None = None,
        geometry: SyncGeometry | None = None,
        streams: Collection[str] = ("rgb", "depth", "thermal"),
    ) -> None:
        """Args:
        config: tolerances, offsets and policies.
        geometry: trajectory, TF and camera infos to check frames against (optional).
        streams: the camera streams the log has; others are not waited for or counted.
        """
        for key in streams:
            kind, _, camera = key.partition("@")
            rgb = f"rgb@{camera}" if camera else "rgb"
            if kind == "depth" and rgb not in streams:
                raise SyncError(
                    f"the {key} stream is matched through the RGB frame, but the {rgb} stream "
                    "is not enabled; enable it or drop the depth from the streams."
                )
        super().__init__(config, geometry, streams)

    def _targets(self) -> list[TargetSpec]:
        cfg = self.config
        specs = []
        for key in _ordered(self.streams):
            kind, _, camera = key.partition("@")
            if kind == "rgb":
                specs.append(TargetSpec(key, cfg.rgb.tolerance_ns))
            elif kind == "depth":
                anchor = f"rgb@{camera}" if camera else "rgb"
                specs.append(TargetSpec(key, cfg.depth.tolerance_ns, anchor=anchor))
            elif kind == "thermal":
                specs.append(TargetSpec(key, cfg.thermal.tolerance_ns))
        return specs

    def _stream_config(self, kind: str) -> tuple[int, str]:
        stream: StreamConfig = getattr(self.config, base_kind(kind))
        return stream.tolerance_ns, stream.missing

    def _build(self, item: Pending) -> SyncedScan:
        assert isinstance(item.frame, LidarScan)
        rgb, dt_rgb = _pick(item, "rgb", ImageFrame)
        depth, dt_depth = _pick(item, "depth", DepthFrame)
        thermal, dt_thermal = _pick(item, "thermal", ImageFrame)
        others = []
        for key in _ordered(self.streams):
            kind, _, camera = key.partition("@")
            if not camera or kind == "depth":
                continue
            image, dt = _pick(item, key, ImageFrame)
            view_depth, dt_view_depth = _pick(item, f"depth@{camera}", DepthFrame)
            others.append(SyncedView(camera, kind, image, view_depth, dt, dt_view_depth))
        return SyncedScan(
            item.frame, rgb, depth, thermal, dt_rgb, dt_depth, dt_thermal, tuple(others)
        )


class ImageSynchronizer(_Synchronizer[SyncedImage]):
    """Image path: each RGB frame with its depth, nearest thermal frame, scan and pose."""

    path = "image"
    reference = "rgb"

    def __init__(
        self,
        config: SyncConfig | None = None,
        geometry: SyncGeometry | None = None,
        streams: Collection[str] = ("depth", "thermal", "lidar"),
        camera: str = "",
    ) -> None:
        """Args as :class:`ScanSynchronizer`; ``geometry.trajectory`` gives the poses.
        ``camera``: the name of the RGB camera whose frames are pushed as ``rgb`` (each
        camera of a rig has a synchronizer of its own), copied into the records."""
        self.camera = camera
        super().__init__(config, geometry, streams)

    def _targets(self) -> list[TargetSpec]:
        cfg = self.config
        specs = []
        if "depth" in self.streams:
            specs.append(TargetSpec("depth", cfg.depth.tolerance_ns))
        if "thermal" in self.streams:
            specs.append(TargetSpec("thermal", cfg.thermal.tolerance_ns))
        if "lidar" in self.streams:
            specs.append(TargetSpec("lidar", cfg.lidar.image_tolerance_ns))
        return specs

    def _stream_config(self, kind: str) -> tuple[int, str]:
        if kind == "lidar":
            return self.config.lidar.image_tolerance_ns, self.config.lidar.image_missing
        stream: StreamConfig = getattr(self.config, kind)
        return stream.tolerance_ns, stream.missing

    def _build(self, item: Pending) -> SyncedImage:
        assert isinstance(item.frame, ImageFrame)
        depth, dt_depth = _pick(item, "depth", DepthFrame)
        thermal, dt_thermal = _pick(item, "thermal", ImageFrame)
        scan, dt_scan = _pick(item, "lidar", LidarScan)
        traj = self.geometry.trajectory
        pose = traj.pose_at(item.stamp) if traj is not None else None
        return SyncedImage(
            item.frame, depth, thermal, scan, pose, dt_depth, dt_thermal, dt_scan, self.camera
        )


def _ordered(streams: Collection[str]) -> list[str]:
    """Stream keys in a fixed order: the first camera's plain keys, then the others'."""
    order = {"rgb": 0, "depth": 1, "thermal": 2}  # an RGB stream before the depth on it
    plain = [k for k in ("rgb", "depth", "thermal") if k in streams]
    named = [k for k in streams if "@" in k]
    return plain + sorted(named, key=lambda k: (k.partition("@")[2], order.get(base_kind(k), 3)))


def _pick(item: Pending, kind: str, frame_type: type[_F]) -> tuple[_F | None, int | None]:
    """The frame of stream ``kind`` matched to ``item`` (a ``frame_type``) and its offset
    from the anchor's stamp, or ``(None, None)`` where none was matched."""
    res = item.resolved.get(kind)
    if res is None or res.entry is None or res.anchor_stamp is None:
        return None, None
    frame = res.entry.frame
    assert isinstance(frame, frame_type)
    return frame, res.entry.stamp - res.anchor_stamp
