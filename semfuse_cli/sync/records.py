"""What the synchronizers produce: matched frames and diagnostics (frozen dataclasses).

Every frame in these records carries its stamp on the common clock (header stamp plus the
sensor's configured ``offset_ns``); time differences are ``int`` ns, ``target - reference``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from semfuse_cli._arrays import F64
from semfuse_cli.frames import DepthFrame, ImageFrame, LidarScan


@dataclass(frozen=True, slots=True, eq=False)
class SyncedView:
    """One more camera's frames matched to a scan (a rig's cameras beyond the first RGB
    and the first thermal one).

    Attributes:
        camera: the camera's name.
        kind: ``rgb`` or ``thermal``.
        image: nearest frame within the kind's tolerance, or None.
        depth: the depth frame aligned with ``image`` (RGB cameras), or None.
        dt_ns: ``image - scan``, or None; dt_depth_ns: ``depth - image``, or None.
    """

    camera: str
    kind: str
    image: ImageFrame | None = None
    depth: DepthFrame | None = None
    dt_ns: int | None = None
    dt_depth_ns: int | None = None

    @property
    def key(self) -> str:
        """The camera's stream key (``rgb@cam_back``)."""
        return f"{self.kind}@{self.camera}"


@dataclass(frozen=True, slots=True, eq=False)
class SyncedScan:
    """One LiDAR scan with its nearest camera frames (the cloud path).

    Attributes:
        scan: the scan (reference).
        rgb: nearest RGB frame within ``sync.rgb.tolerance_ns``, or None.
        depth: the depth frame aligned with ``rgb`` (nearest to the RGB stamp), or None.
        thermal: nearest thermal frame within ``sync.thermal.tolerance_ns``, or None.
        dt_rgb_ns: ``rgb - scan`` stamp difference, or None.
        dt_depth_ns: ``depth - rgb``, or None.
        dt_thermal_ns: ``thermal - scan``, or None.
        others: the rig's other cameras' frames (see :class:`SyncedView`).
    """

    scan: LidarScan
    rgb: ImageFrame | None = None
    depth: DepthFrame | None = None
    thermal: ImageFrame | None = None
    dt_rgb_ns: int | None = None
    dt_depth_ns: int | None = None
    dt_thermal_ns: int | None = None
    others: tuple[SyncedView, ...] = ()


@dataclass(frozen=True, slots=True, eq=False)
class SyncedImage:
    """One RGB frame with its depth, nearest thermal frame, pose and scan (the image path).

    Attributes:
        rgb: the RGB frame (reference).
        depth: nearest depth frame within ``sync.depth.tolerance_ns``, or None.
        thermal: nearest thermal frame within ``sync.thermal.tolerance_ns``, or None.
        scan: nearest scan within ``sync.lidar.image_tolerance_ns``, or None.
        pose: ``T_world_base (4, 4) float64`` at the RGB stamp, or None without odometry.
        dt_depth_ns, dt_thermal_ns, dt_scan_ns: ``target - rgb`` stamp differences or None.
        camera: the RGB camera's name ("" where the run has one camera unnamed).
    """

    rgb: ImageFrame
    depth: DepthFrame | None = None
    thermal: ImageFrame | None = None
    scan: LidarScan | None = None
    pose: F64 | None = None
    dt_depth_ns: int | None = None
    dt_thermal_ns: int | None = None
    dt_scan_ns: int | None = None
    camera: str = ""


@dataclass(frozen=True, slots=True)
class PairDiagnostics:
    """Matching statistics of one sensor pair (reference -> target).

    Attributes:
        reference, target: stream kinds, e.g. ``lidar`` and ``rgb``.
        tolerance_ns: the pair's matching tolerance.
        matched: references that got a target frame.
        unmatched: references that got none within the tolerance.
        unused_targets: target frames that matched no reference.
        histogram_edges_ns: ``(bins + 1,)`` edges over ``[-tolerance, +tolerance]``.
        histogram_counts: ``(bins,)`` counts of signed ``target - reference`` differences.
        worst_skew_ns: the largest ``|dt|`` among matches, or None without matches.
        mean_dt_ns: mean signed difference (a constant offset shows up here), or None.
        mean_abs_dt_ns: mean ``|dt|``, or None.
    """

    reference: str
    target: str
    tolerance_ns: int
    matched: int
    unmatched: int
    unused_targets: int
    histogram_edges_ns: tuple[int, ...]
    histogram_counts: tuple[int, ...]
    worst_skew_ns: int | None
    mean_dt_ns: float | None
    mean_abs_dt_ns: float | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-able mapping (ints, floats, lists, None)."""
        return {
            "reference": self.reference,
            "target": self.target,
            "tolerance_ns": self.tolerance_ns,
            "matched": self.matched,
            "unmatched": self.unmatched,
            "unused_targets": self.unused_targets,
            "histogram_edges_ns": list(self.histogram_edges_ns),
            "histogram_counts": list(self.histogram_counts),
            "worst_skew_ns": self.worst_skew_ns,
            "mean_dt_ns": self.mean_dt_ns,
            "mean_abs_dt_ns": self.mean_abs_dt_ns,
        }


@dataclass(frozen=True, slots=True)
class SyncDiagnostics:
    """What one synchronizer saw and did, for the run report.

    Attributes:
        path: ``scan`` (cloud path) or ``image`` (image path).
        frames_in: frames pushed per stream kind.
        emitted: records produced.
        skipped: references dropped, by reason (``no_pose``, ``no_tf``,
            ``no_camera_info``, ``no_valid_points``, ``missing_rgb``, ...).
        invalid_frames: non-reference frames dropped before matching, by
            ``"<kind>:<reason>"``.
        out_of_order: frames older than their stream's newest frame, per kind.
        late: frames older than the reorder window when they arrived, per kind (some of
            their partners may have been dropped already).
        pairs: one entry per sensor pair.
    """

    path: str
    frames_in: Mapping[str, int] = field(default_factory=dict)
    emitted: int = 0
    skipped: Mapping[str, int] = field(default_factory=dict)
    invalid_frames: Mapping[str, int] = field(default_factory=dict)
    out_of_order: Mapping[str, int] = field(default_factory=dict)
    late: Mapping[str, int] = field(default_factory=dict)
    pairs: tuple[PairDiagnostics, ...] = ()

    def pair(self, reference: str, target: str) -> PairDiagnostics:
        """The statistics of one pair; ``KeyError`` if that pair was not matched."""
        for p in self.pairs:
            if p.reference == reference and p.target == target:
                return p
        raise KeyError(f"no diagnostics for the pair {reference} -> {target}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able mapping for the run report."""
        return {
            "path": self.path,
            "frames_in": dict(self.frames_in),
            "emitted": self.emitted,
            "skipped": dict(self.skipped),
            "invalid_frames": dict(self.invalid_frames),
            "out_of_order": dict(self.out_of_order),
            "late": dict(self.late),
            "pairs": [p.to_dict() for p in self.pairs],
        }
