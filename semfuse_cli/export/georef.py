"""Georeferencing a run: the rigid transform from its map frame to a local east-north-up
plane fixed by the log's GNSS track (``sensor_msgs/NavSatFix``).

Method:

1. The fixes with a position (``status >= 0``, finite latitude and longitude), stamped by
   their header (their log time where the header has none), inside the trajectory's time
   span.
2. The origin of the ENU plane is the first such fix; every fix becomes ENU metres
   (WGS84 through ECEF, :mod:`~semfuse_cli.geometry.geodetic`).
3. The odometry position (``trajectory_tum.txt``, the poses at the scan stamps) is
   interpolated linearly at each fix stamp. The GNSS antenna is taken to sit at the
   odometry's child frame (``base_link``); a lever arm of ``d`` metres adds at most ``d``
   to the residual.
4. ``T_enu_map`` is the least-squares rigid fit (Umeyama, no scale) of those odometry
   positions onto the ENU positions; its RMS residual is reported beside it.

A map point ``p`` then lies at ``enu_to_geodetic(T_enu_map p, origin)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semfuse_cli._arrays import F64, I64, Floats
from semfuse_cli.errors import SemfuseError
from semfuse_cli.export.errors import ExportInputError
from semfuse_cli.export.trajectory import PoseTrack
from semfuse_cli.geometry.geodetic import (
    GeodeticOrigin,
    enu_to_geodetic,
    fit_rigid,
    geodetic_to_enu,
)

NAVSATFIX = "sensor_msgs/msg/NavSatFix"
#: Fewest fixes inside the trajectory's span for a fit.
MIN_FIXES = 3


@dataclass(frozen=True, slots=True, eq=False)
class GnssTrack:
    """GNSS fixes: ``stamps_ns (K,) int64`` increasing, ``geodetic (K, 3) float64``
    latitude, longitude (degrees), height (m)."""

    topic: str
    stamps_ns: I64
    geodetic: F64


@dataclass(frozen=True, slots=True, eq=False)
class GeoReference:
    """A map frame placed on the Earth.

    Attributes:
        origin: the ENU plane's origin (the first fix used).
        T_enu_map: ``(4, 4) float64`` map frame to ENU.
        rms_m: RMS distance of the fixes from the fitted odometry positions, m.
        fixes: fixes the fit used; ``topic``: their topic.
    """

    origin: GeodeticOrigin
    T_enu_map: F64
    rms_m: float
    fixes: int
    topic: str

    def to_geodetic(self, xyz_map: Floats) -> F64:
        """``(N, 3)`` latitude, longitude (degrees) and height (m) of map-frame points."""
        p = np.asarray(xyz_map, np.float64).reshape(-1, 3)
        enu = p @ self.T_enu_map[:3, :3].T + self.T_enu_map[:3, 3]
        return enu_to_geodetic(enu, self.origin)

    def describe(self) -> dict[str, object]:
        """The reference as JSON-ready values (for the files that carry it)."""
        return {
            "method": "Umeyama rigid fit of the odometry positions to the GNSS fixes in ENU",
            "origin": {
                "lat_deg": self.origin.lat_deg,
                "lon_deg": self.origin.lon_deg,
                "height_m": self.origin.height_m,
            },
            "T_enu_map": self.T_enu_map.tolist(),
            "rms_m": round(self.rms_m, 4),
            "fixes": self.fixes,
            "topic": self.topic,
        }


def read_gnss(log_path: str | Path) -> GnssTrack | None:
    """The fixes of the log's first ``NavSatFix`` topic, or None when it has none.

    Raises:
        ExportInputError: the log cannot be read.
    """
    from semfuse_cli.logs import open_log
    from semfuse_cli.logs.decode._common import stamp_ns

    try:
        with open_log(log_path) as log:
            topics = sorted(t for t, s in log.topics.items() if s.msgtype == NAVSATFIX)
            if not topics:
                return None
            stamps, rows = [], []
            for message in log.messages([topics[0]]):
                fix = message.data
                if int(fix.status.status) < 0:  # STATUS_NO_FIX
                    continue
                stamps.append(stamp_ns(fix.header.stamp) or message.log_time_ns)
                rows.append((float(fix.latitude), float(fix.longitude), float(fix.altitude)))
    except SemfuseError as err:
        raise ExportInputError(f"cannot read the GNSS fixes of {log_path}: {err}") from err
    geodetic = np.asarray(rows, np.float64).reshape(-1, 3)
    keep = np.isfinite(geodetic[:, :2]).all(axis=1)
    geodetic[~np.isfinite(geodetic[:, 2]), 2] = 0.0
    stamp_arr = np.asarray(stamps, np.int64)[keep]
    order = np.argsort(stamp_arr, kind="stable")
    return GnssTrack(topics[0], stamp_arr[order], geodetic[keep][order])


def georeference(gnss: GnssTrack, track: PoseTrack) -> GeoReference:
    """Fit the map frame of ``track`` to the ENU plane of ``gnss`` (see the module doc).

    Raises:
        ExportInputError: fewer than :data:`MIN_FIXES` fixes inside the trajectory's span,
            or positions on one line.
    """
    stamps = track.stamps_ns
    inside = (gnss.stamps_ns >= stamps[0]) & (gnss.stamps_ns <= stamps[-1]) if len(track) else None
    if inside is None or int(inside.sum()) < MIN_FIXES:
        held = 0 if inside is None else int(inside.sum())
        raise ExportInputError(
            f"{gnss.topic} has {held} GNSS fixes inside the trajectory's time span, and the "
            f"alignment to WGS84 needs at least {MIN_FIXES}; record GNSS during the flight."
        )
    at = gnss.stamps_ns[inside]
    fixes = gnss.geodetic[inside]
    first = fixes[0]
    origin = GeodeticOrigin(float(first[0]), float(first[1]), float(first[2]))
    enu = geodetic_to_enu(fixes, origin)
    rel = (at - stamps[0]).astype(np.float64)
    base = (stamps - stamps[0]).astype(np.float64)
    odom = np.stack([np.interp(rel, base, track.poses[:, axis, 3]) for axis in range(3)], axis=1)
    try:
        transform, rms = fit_rigid(odom, enu)
    except SemfuseError as err:
        raise ExportInputError(f"cannot align the map to {gnss.topic}: {err}") from err
    if not math.isfinite(rms):
        raise ExportInputError(f"the alignment to {gnss.topic} is not finite; check the fixes.")
    return GeoReference(origin, transform, rms, int(at.shape[0]), gnss.topic)


def run_georeference(
    log_path: str | Path | None, track: PoseTrack | None
) -> tuple[GeoReference | None, str]:
    """The georeference of a run from its log's GNSS and its trajectory, or None, with a
    sentence that says which (for the command's output).

    Raises:
        ExportInputError: the log has fixes, but too few or on one line.
    """
    if log_path is None or not Path(log_path).exists():
        return None, f"no WGS84 coordinates: the run's log {log_path} is not there (--log LOG)"
    gnss = read_gnss(log_path)
    if gnss is None:
        return None, "no WGS84 coordinates: the log has no sensor_msgs/NavSatFix"
    if track is None:
        return None, "no WGS84 coordinates: the run has no trajectory to align"
    ref = georeference(gnss, track)
    return ref, f"WGS84 from {ref.fixes} fixes of {ref.topic} (RMS {ref.rms_m:.2f} m)"
