"""A camera's calibration over a log: each ``CameraInfo`` applies from its stamp on.

Drivers publish ``CameraInfo`` with every frame; almost always it never changes. When it
does (KITTI's per-drive ``P2``, a camera recalibrated or zoomed mid-log), every frame must
be projected with the calibration in effect at its stamp: :class:`CalibrationTimeline`
keeps the distinct values in stamp order and answers which one applies (the first also
before its stamp), and :class:`CameraModels` the camera model of each.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import I64
from semfuse_cli.frames import CameraInfo
from semfuse_cli.geometry.camera import CameraModel


def same_calibration(a: CameraInfo, b: CameraInfo) -> bool:
    """True when two ``CameraInfo`` describe the same camera (their stamps aside)."""
    return (
        a.frame_id == b.frame_id
        and (a.width, a.height) == (b.width, b.height)
        and a.distortion_model == b.distortion_model
        and all(np.array_equal(x, y) for x, y in ((a.k, b.k), (a.d, b.d), (a.r, b.r), (a.p, b.p)))
    )


@dataclass(frozen=True, slots=True, eq=False)
class CalibrationTimeline:
    """The distinct calibrations of one camera, in stamp order (at least one)."""

    infos: tuple[CameraInfo, ...]

    def __post_init__(self) -> None:
        if not self.infos:
            raise ValueError("a calibration timeline needs at least one CameraInfo")

    @classmethod
    def from_infos(cls, infos: Iterable[CameraInfo]) -> CalibrationTimeline:
        """The changes among ``infos`` (any order): a message equal to the one before it
        is a re-publication, not a change."""
        kept: list[CameraInfo] = []
        for info in sorted(infos, key=lambda i: i.stamp_ns):
            if not kept or not same_calibration(kept[-1], info):
                kept.append(info)
        return cls(tuple(kept))

    @property
    def first(self) -> CameraInfo:
        return self.infos[0]

    @property
    def changes(self) -> int:
        """How often the calibration changes during the log."""
        return len(self.infos) - 1

    @property
    def stamps_ns(self) -> I64:
        return np.array([i.stamp_ns for i in self.infos], dtype=np.int64)

    @property
    def sizes(self) -> frozenset[tuple[int, int]]:
        """Every ``(width, height)`` the camera has during the log."""
        return frozenset((i.width, i.height) for i in self.infos)

    def index_at(self, stamp_ns: int) -> int:
        """The calibration in effect at ``stamp_ns``."""
        found = int(np.searchsorted(self.stamps_ns, stamp_ns, side="right")) - 1
        return max(found, 0)

    def at(self, stamp_ns: int) -> CameraInfo:
        return self.infos[self.index_at(stamp_ns)]

    def map(self, change: Callable[[CameraInfo], CameraInfo]) -> CalibrationTimeline:
        """Every calibration changed alike (scaled to a working size, say)."""
        return CalibrationTimeline(tuple(change(i) for i in self.infos))


class CameraModels:
    """The camera model of each calibration of one camera, looked up by stamp."""

    def __init__(self, timeline: CalibrationTimeline, rectified: bool = False) -> None:
        self.timeline = timeline
        self.models = tuple(CameraModel.from_camera_info(i, rectified) for i in timeline.infos)
        self._stamps = timeline.stamps_ns

    @property
    def first(self) -> CameraModel:
        return self.models[0]

    def index_at(self, stamp_ns: int) -> int:
        found = int(np.searchsorted(self._stamps, stamp_ns, side="right")) - 1
        return max(found, 0)

    def at(self, stamp_ns: int) -> CameraModel:
        """The camera model in effect at ``stamp_ns``."""
        return self.models[self.index_at(stamp_ns)]
