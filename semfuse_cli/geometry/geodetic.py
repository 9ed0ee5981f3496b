"""WGS84 coordinates, a local east-north-up (ENU) tangent plane, and the rigid fit that
aligns a map to it.

* :func:`geodetic_to_enu` / :func:`enu_to_geodetic`: latitude, longitude (degrees) and
  ellipsoidal height (m) to and from ENU metres about an origin, through ECEF on the WGS84
  ellipsoid (exact; the inverse uses Bowring's closed form, sub-millimetre below 10 km).
* :func:`fit_rigid`: the rotation and translation that best map one point set onto another
  in the least-squares sense (Umeyama 1991, without scale; Horn's solution by SVD, with
  the reflection guard).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import F64
from semfuse_cli.geometry.errors import GeometryError

#: WGS84 semi-major axis (m) and flattening.
WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
_E2 = WGS84_F * (2.0 - WGS84_F)
_B = WGS84_A * (1.0 - WGS84_F)
_EP2 = (WGS84_A**2 - _B**2) / _B**2


def geodetic_to_ecef(lat_deg: ArrayLike, lon_deg: ArrayLike, height_m: ArrayLike) -> F64:
    """``(N, 3)`` Earth-centred, Earth-fixed metres of WGS84 coordinates."""
    lat, lon = np.radians(np.asarray(lat_deg, np.float64)), np.radians(np.asarray(lon_deg))
    h = np.asarray(height_m, np.float64)
    n = WGS84_A / np.sqrt(1.0 - _E2 * np.sin(lat) ** 2)
    out: F64 = np.stack(
        [
            (n + h) * np.cos(lat) * np.cos(lon),
            (n + h) * np.cos(lat) * np.sin(lon),
            (n * (1.0 - _E2) + h) * np.sin(lat),
        ],
        axis=-1,
    )
    return out


def ecef_to_geodetic(ecef: ArrayLike) -> F64:
    """``(N, 3)`` latitude, longitude (degrees) and height (m) of ECEF points (Bowring)."""
    p = np.asarray(ecef, np.float64).reshape(-1, 3)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    r = np.hypot(x, y)
    theta = np.arctan2(z * WGS84_A, r * _B)
    lat = np.arctan2(z + _EP2 * _B * np.sin(theta) ** 3, r - _E2 * WGS84_A * np.cos(theta) ** 3)
    n = WGS84_A / np.sqrt(1.0 - _E2 * np.sin(lat) ** 2)
    height = r / np.cos(lat) - n
    out: F64 = np.stack([np.degrees(lat), np.degrees(np.arctan2(y, x)), height], axis=1)
    return out


def _enu_rotation(lat_deg: float, lon_deg: float) -> F64:
    """Rows: east, north, up unit vectors at the origin, in ECEF."""
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    out: F64 = np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])
    return out


@dataclass(frozen=True, slots=True)
class GeodeticOrigin:
    """The origin of a local ENU plane: latitude, longitude (degrees), height (m)."""

    lat_deg: float
    lon_deg: float
    height_m: float


def geodetic_to_enu(geodetic: ArrayLike, origin: GeodeticOrigin) -> F64:
    """``(N, 3)`` ENU metres of ``(N, 3)`` latitude, longitude, height rows."""
    g = np.asarray(geodetic, np.float64).reshape(-1, 3)
    ecef = geodetic_to_ecef(g[:, 0], g[:, 1], g[:, 2])
    base = geodetic_to_ecef(origin.lat_deg, origin.lon_deg, origin.height_m)
    out: F64 = (ecef - base) @ _enu_rotation(origin.lat_deg, origin.lon_deg).T
    return out


def enu_to_geodetic(enu: ArrayLike, origin: GeodeticOrigin) -> F64:
    """``(N, 3)`` latitude, longitude (degrees), height (m) of ENU points about ``origin``."""
    e = np.asarray(enu, np.float64).reshape(-1, 3)
    base = geodetic_to_ecef(origin.lat_deg, origin.lon_deg, origin.height_m)
    return ecef_to_geodetic(e @ _enu_rotation(origin.lat_deg, origin.lon_deg) + base)


def fit_rigid(source: ArrayLike, target: ArrayLike) -> tuple[F64, float]:
    """``T (4, 4)`` with ``target ≈ R source + t`` (least squares, no scale) and the RMS of
    the residuals in metres.

    The points must not all lie on one line (then the rotation about it is undetermined):
    a flight that goes straight only cannot be aligned.

    Raises:
        GeometryError: fewer than 3 pairs, shapes that differ, or collinear points.
    """
    src = np.asarray(source, np.float64).reshape(-1, 3)
    dst = np.asarray(target, np.float64).reshape(-1, 3)
    if src.shape != dst.shape or src.shape[0] < 3:
        raise GeometryError(
            f"a rigid fit needs at least 3 matching point pairs, got {src.shape[0]} and "
            f"{dst.shape[0]}; record a longer stretch of GNSS fixes."
        )
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    cov = (dst - mu_d).T @ (src - mu_s) / src.shape[0]
    u, sing, vt = np.linalg.svd(cov)
    if sing[1] <= 1e-9 * max(sing[0], 1e-12):
        raise GeometryError(
            "the positions to align lie on a line, so the rotation about it is undetermined; "
            "a flight needs a turn (or a second direction) to be aligned to GNSS."
        )
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    rot = u @ np.diag([1.0, 1.0, d]) @ vt
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = mu_d - rot @ mu_s
    residual = dst - (src @ rot.T + out[:3, 3])
    return out, float(np.sqrt(np.mean(np.sum(residual**2, axis=1))))
