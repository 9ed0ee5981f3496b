"""What a run dropped, by reason, and whether so much was lost that the run failed.

A scan is dropped when its PointCloud2 does not decode, when it has no valid point, or when
the cloud path's synchronizer skips it (its sweep outside the odometry, no TF to the base, a missing
camera frame under a ``skip`` policy). Camera frames are dropped when they do not decode or
when a synchronizer rejects them. ``process`` prints these counts at its end and keeps them
in ``run.json`` (``dropped``); a run that dropped more than half its scans, or whose points
all came out ``unlabeled``, fails with the dominant reason (:func:`run_problem`).

Example::

    drops = tally_drops(undecodable, scan_diag, image_diag, scans_stored=19, no_valid_points=0)
    drops.lines()        # ["dropped: 1 of 20 scans (outside the odometry: 1)"]
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from semfuse_cli.sync import SyncDiagnostics

_CAMERAS = ("rgb", "depth", "thermal")
UNDECODABLE = "undecodable"
NO_VALID_POINTS = "no_valid_points"

_REASONS = {
    "no_pose": "outside the odometry",
    "no_tf": "no TF path to the base frame",
    "no_camera_info": "no CameraInfo",
    UNDECODABLE: "undecodable",
    NO_VALID_POINTS: "no valid point",
}

# A run's main reason for dropping its scans, as the error says it.
_WHY = {
    "no_pose": "their sweeps lie outside the odometry",
    "no_tf": "no TF path from the LiDAR to the base frame",
    UNDECODABLE: "their PointCloud2 messages do not decode",
    NO_VALID_POINTS: "no valid point in the scan",
}


@dataclass(frozen=True, slots=True)
class DropReport:
    """Scans and camera frames a run dropped.

    Attributes:
        scans_seen: scans the run read in its window (kept and dropped).
        scans: dropped scans by reason (``no_pose``, ``undecodable``, ...).
        frames: dropped camera frames by kind (``rgb``, ``depth``, ``thermal``), then reason.
    """

    scans_seen: int = 0
    scans: Mapping[str, int] = field(default_factory=dict)
    frames: Mapping[str, Mapping[str, int]] = field(default_factory=dict)

    @property
    def scans_dropped(self) -> int:
        return sum(self.scans.values())

    def dominant(self) -> tuple[str, int] | None:
        """The reason that dropped the most scans, with its count."""
        if not self.scans:
            return None
        reason = max(self.scans, key=lambda r: self.scans[r])
        return reason, self.scans[reason]

    def lines(self) -> list[str]:
        """What ``process`` prints at its end (nothing when nothing was dropped)."""
        out = []
        if self.scans:
            reasons = _by_reason(self.scans)
            out.append(f"dropped: {self.scans_dropped} of {self.scans_seen} scans ({reasons})")
        for kind, counts in self.frames.items():
            out.append(f"dropped: {sum(counts.values())} {kind} frames ({_by_reason(counts)})")
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "scans_seen": self.scans_seen,
            "scans": dict(self.scans),
            "frames": {kind: dict(reasons) for kind, reasons in self.frames.items()},
        }


def tally_drops(
    undecodable: Mapping[str, int],
    scan_sync: SyncDiagnostics | None,
    image_sync: SyncDiagnostics | None,
    *,
    scans_stored: int,
    no_valid_points: int,
) -> DropReport:
    """The drops of a finished (or stopped) run.

    Args:
        undecodable: pass 2's messages that did not decode, by sensor kind.
        scan_sync, image_sync: the two synchronizers' diagnostics (None: not run).
        scans_stored: scans labeled and stored.
        no_valid_points: scans dropped for having no valid return.
    """
    scans: dict[str, int] = {}
    _add(scans, UNDECODABLE, undecodable.get("lidar", 0))
    _add(scans, NO_VALID_POINTS, no_valid_points)
    if scan_sync is not None:
        for reason, n in scan_sync.skipped.items():
            _add(scans, reason, n)
    frames: dict[str, dict[str, int]] = {}
    for kind in _CAMERAS:
        _add(frames.setdefault(kind, {}), UNDECODABLE, undecodable.get(kind, 0))
    # A camera frame is checked by both synchronizers alike: count it once (the larger).
    rejected: dict[tuple[str, str], int] = {}
    for diag in (scan_sync, image_sync):
        if diag is None:
            continue
        for key, n in diag.invalid_frames.items():
            kind, _, reason = key.partition(":")
            if kind not in _CAMERAS:  # the image path's LiDAR partner: counted as scans
                continue
            rejected[kind, reason] = max(rejected.get((kind, reason), 0), n)
    if image_sync is not None:  # the image path's reference: its RGB frames
        for reason, n in image_sync.skipped.items():
            rejected["rgb", reason] = max(rejected.get(("rgb", reason), 0), n)
    for (kind, reason), n in rejected.items():
        _add(frames.setdefault(kind, {}), reason, n)
    frames = {kind: reasons for kind, reasons in frames.items() if reasons}
    return DropReport(scans_stored + sum(scans.values()), scans, frames)


@dataclass(frozen=True, slots=True)
class RunFacts:
    """What :func:`run_problem` explains a failed run with.

    Attributes:
        scans_stored, points: what the cloud path labeled.
        labeled_points: points with a label other than ``unlabeled``.
        points_in_fov: points inside a camera's view.
        lidar_model: whether a LiDAR segmentation model ran.
        camera_models: whether a camera model labeled the points (segmentation, detection).
        scan_stamps_ns: first and last scan header stamp read, or None.
        odometry_ns: the trajectory's first and last stamp, or None.
        first_decode_error: the first message that did not decode.
    """

    scans_stored: int
    points: int
    labeled_points: int
    points_in_fov: int
    lidar_model: bool
    camera_models: bool = False
    scan_stamps_ns: tuple[int, int] | None = None
    odometry_ns: tuple[int, int] | None = None
    first_decode_error: str | None = None


def run_problem(drops: DropReport, facts: RunFacts) -> str | None:
    """Why a run that ran to its end is still a failure, or None: more than half of its
    scans dropped, or no point with a label other than ``unlabeled``."""
    dominant = drops.dominant()
    if dominant is not None and 2 * drops.scans_dropped > drops.scans_seen:
        reason, n = dominant
        why = _WHY.get(reason, reason.replace("_", " "))
        lost = f"{drops.scans_dropped} of {drops.scans_seen} scans were dropped"
        most = "" if n == drops.scans_dropped else f", {n} for the main reason"
        return f"{lost}{most}: {why}{_hint(reason, facts)}"
    if facts.scans_stored and facts.points and not facts.labeled_points:
        if facts.lidar_model:
            cause = (
                "the LiDAR model labeled every point unlabeled; check the label_map of "
                "models.lidar_segmentation's manifest"
            )
        elif not facts.camera_models:
            cause = (
                "no model that labels points ran (models.lidar_segmentation, "
                "rgb_segmentation, rgb_detection and thermal_detection are off or unfed); "
                "turn one on"
            )
        else:
            cause = (
                f"no LiDAR model ran and {facts.points_in_fov} points fell into a camera's "
                "view; turn models.lidar_segmentation on, or check the camera's TF "
                "extrinsics (geometry.tf.extrinsics) and its CameraInfo"
            )
        return (
            f"none of the {facts.points} points of the {facts.scans_stored} scans got a label "
            f"other than unlabeled: {cause}."
        )
    return None


def _hint(reason: str, facts: RunFacts) -> str:
    if reason == "no_pose":
        stamps, odom = facts.scan_stamps_ns, facts.odometry_ns
        where = ""
        if stamps is not None and odom is not None:
            where = (
                f" (cloud stamps {_s(stamps[0])} .. {_s(stamps[1])} s, odometry "
                f"{_s(odom[0])} .. {_s(odom[1])} s)"
            )
        return (
            f"{where}; check the header stamps of the clouds and of the odometry, or shift "
            "the LiDAR's clock with sync.lidar.offset_ns (a scan's whole sweep, its stamp "
            "and its points' times, must lie within the odometry)."
        )
    if reason == UNDECODABLE:
        first = f" (first: {facts.first_decode_error})" if facts.first_decode_error else ""
        return f"{first}; `semfuse info` shows the topic's messages and their damage."
    if reason == NO_VALID_POINTS:
        return (
            "; every return was NaN, zero or out of range: check the PointCloud2 fields "
            "and point_step (`semfuse info` lists them)."
        )
    if reason == "no_tf":
        return "; add the LiDAR's mounting to geometry.tf.extrinsics."
    if reason.startswith("missing_"):
        kind = reason.removeprefix("missing_")
        return (
            f" (no {kind} frame within the tolerance); widen sync.{kind}.tolerance_ns or "
            f"set sync.{kind}.missing: keep."
        )
    return "."


def _s(ns: int) -> str:
    """Seconds since the epoch, to 0.1 s: far-off clocks show at a glance (0.0 .. 1.7e9)."""
    return f"{ns / 1e9:.1f}"


def _by_reason(counts: Mapping[str, int]) -> str:
    items = sorted(counts.items(), key=lambda kv: -kv[1])
    return ", ".join(f"{_REASONS.get(r, r.replace('_', ' '))}: {n}" for r, n in items)


def _add(counts: dict[str, int], reason: str, n: int) -> None:
    if n:
        counts[reason] = counts.get(reason, 0) + n
