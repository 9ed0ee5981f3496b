"""At most so many camera frames per second through the image models (``models.image_rate_hz``).

On a CPU the RGB models can cost far more than a scan's LiDAR work (the real set's tiled
DeepLab alternative with YOLOX: docs/models.md, "End to end"): a budget of frames per second
keeps a run at the LiDAR's rate. Each camera's frames are taken when at least ``1 / rate``
(10 % slack) after the last frame taken of that camera; a scan whose camera frame is not
taken is fused with the last frame taken of that camera (:class:`FrameHold`; its results are
cached, its camera pose is the one at its own stamp, Eq. 1), while that frame is at most two
budget periods older than the scan, else without that camera; the image path skips the
frame. The cloud path and the image path each keep a gate: both see the frames nearest to
the scans in order, so they take the same ones (a frame only one of them takes is segmented
once more, not wrong). A ``process --workers`` window's warm-up frames, which the cloud path
does not see, pass a gate of their own, so that both paths' gates start at the window's
first frame.
"""

from __future__ import annotations

import dataclasses
import threading
from typing import Generic, TypeVar

from semfuse_cli.sync import SyncedScan, SyncedView

T = TypeVar("T")


class FrameGate:
    """Admits at most ``rate_hz`` frames per second per camera (None: every frame)."""

    def __init__(self, rate_hz: float | None) -> None:
        self.rate_hz = rate_hz
        self.period_ns = int(1e9 / rate_hz) if rate_hz else 0
        self._last: dict[str, int] = {}
        self._lock = threading.Lock()
        self.skipped: dict[str, int] = {}

    def admit(self, camera: str, stamp_ns: int) -> bool:
        """Whether ``camera``'s frame at ``stamp_ns`` goes through the image models."""
        if not self.period_ns:
            return True
        with self._lock:
            last = self._last.get(camera)
            if last is not None and 0 <= stamp_ns - last < 0.9 * self.period_ns:
                self.skipped[camera] = self.skipped.get(camera, 0) + 1
                return False
            self._last[camera] = stamp_ns
            return True


class FrameHold(Generic[T]):
    """The last taken frame of each camera (with what came with it), for the scans whose
    own frame the budget does not take; it keeps nothing where holding is off (``rate_hz``
    None or ``hold`` false)."""

    def __init__(self, rate_hz: float | None, hold: bool = True) -> None:
        self.max_age_ns = int(2e9 / rate_hz) if rate_hz and hold else 0
        self._kept: dict[str, tuple[int, T]] = {}
        self.used: dict[str, int] = {}

    def keep(self, camera: str, stamp_ns: int, value: T) -> None:
        """Remember ``value``, the frame at ``stamp_ns`` the gate took of ``camera``."""
        if self.max_age_ns:
            self._kept[camera] = (stamp_ns, value)

    def get(self, camera: str, scan_ns: int) -> T | None:
        """The kept frame of ``camera`` if it is at most two budget periods from ``scan_ns``."""
        kept = self._kept.get(camera)
        if kept is None or abs(scan_ns - kept[0]) > self.max_age_ns:
            return None
        self.used[camera] = self.used.get(camera, 0) + 1
        return kept[1]


class FrameBudget:
    """The cloud path's budget: each scan's RGB frames through the gate, the frames it
    does not take replaced by their camera's held frame (or left out)."""

    def __init__(self, rate_hz: float | None, hold: bool = True) -> None:
        self.gate = FrameGate(rate_hz)
        self.hold: FrameHold[SyncedView] = FrameHold(rate_hz, hold)

    def apply(self, synced: SyncedScan) -> SyncedScan:
        """``synced`` with each RGB frame the frame budget does not take replaced by the
        camera's last taken one, or left out (:mod:`semfuse_cli.pipeline.frame_gate`)."""
        scan_ns, rgb = synced.scan.stamp_ns, synced.rgb
        if rgb is not None:
            own = SyncedView(
                rgb.frame_id, "rgb", rgb, synced.depth, synced.dt_rgb_ns, synced.dt_depth_ns
            )
            first = self._view(own, scan_ns)
            if first is not own:
                synced = dataclasses.replace(
                    synced,
                    rgb=first.image,
                    depth=first.depth,
                    dt_rgb_ns=first.dt_ns,
                    dt_depth_ns=first.dt_depth_ns,
                )
        others = tuple(self._view(v, scan_ns) for v in synced.others)
        if all(a is b for a, b in zip(others, synced.others, strict=True)):
            return synced
        return dataclasses.replace(synced, others=others)

    def _view(self, view: SyncedView, scan_ns: int) -> SyncedView:
        """``view`` (one camera's frames for the scan at ``scan_ns``) itself when the gate
        takes its frame, else its camera's held frame, else it without frames."""
        image = view.image
        if view.kind != "rgb" or image is None:
            return view
        if self.gate.admit(image.frame_id, image.stamp_ns):
            self.hold.keep(image.frame_id, image.stamp_ns, view)
            return view
        held = self.hold.get(image.frame_id, scan_ns)
        if held is None or held.image is None:
            return dataclasses.replace(view, image=None, depth=None, dt_ns=None, dt_depth_ns=None)
        return dataclasses.replace(held, dt_ns=held.image.stamp_ns - scan_ns)
