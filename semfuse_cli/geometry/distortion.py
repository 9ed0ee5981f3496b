"""Lens distortion models of ``sensor_msgs/CameraInfo``, forward and inverse, vectorized.

Coordinates are normalized image coordinates (before the intrinsic matrix). Models and
coefficient order follow ROS / OpenCV:

* ``plumb_bob`` (Brown-Conrady): ``k1, k2, p1, p2, k3``;
* ``rational_polynomial``: ``k1, k2, p1, p2, k3, k4, k5, k6`` with radial factor
  ``(1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)``;
* ``equidistant`` (Kannala-Brandt, OpenCV ``fisheye``): ``k1, k2, k3, k4`` with
  ``theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)``;
* ``none``: no distortion.

The inverse has no closed form; it runs Newton's method on all points at once and marks
points where it does not converge (outside the invertible part of the model) with NaN.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import F64
from semfuse_cli.geometry.errors import CameraModelError

SUPPORTED_MODELS = ("none", "plumb_bob", "rational_polynomial", "equidistant")
_ALIASES = {"": "none", "fisheye": "equidistant"}
_NUM_COEFFS = {"none": 0, "plumb_bob": 5, "rational_polynomial": 8, "equidistant": 4}
_NEWTON_ITERATIONS = 30
_NEWTON_TOL = 1e-13
_RESIDUAL_TOL = 1e-9


@dataclass(frozen=True, slots=True, eq=False)
class Distortion:
    """A distortion model with its coefficients padded to the model's full length.

    Attributes:
        model: one of :data:`SUPPORTED_MODELS`.
        coeffs: ``(n,) float64`` with ``n`` = 0, 5, 8 or 4 for the models above.
        limit: where the model stops being invertible: the largest normalized radius
            (pinhole family) or incidence angle in rad (``equidistant``) up to which the
            radial map still increases. Points beyond it are not projected, as a
            polynomial fitted to the lens folds back and would put far-off points into the
            image.
    """

    model: str
    coeffs: F64
    limit: float = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "limit", _invertible_limit(self.model, self.coeffs))

    @classmethod
    def from_ros(cls, model: str, d: ArrayLike) -> Distortion:
        """Validate a ``CameraInfo`` ``distortion_model`` and ``D``.

        Shorter ``D`` is zero-padded; longer ``D`` is accepted when the extra entries are
        zero (e.g. 14 OpenCV coefficients with unused thin-prism terms). All-zero
        coefficients become ``none``.

        Raises:
            CameraModelError: an unknown model, non-finite or non-zero extra coefficients.
        """
        name = _ALIASES.get(model, model)
        coeffs = np.asarray(d, dtype=np.float64).ravel()
        if name not in _NUM_COEFFS:
            raise CameraModelError(
                f"distortion model {model!r} is not supported; semfuse handles "
                f"{', '.join(SUPPORTED_MODELS)}. Rectify the images, or calibrate with one of "
                "these models."
            )
        if not np.all(np.isfinite(coeffs)):
            raise CameraModelError(f"distortion coefficients {coeffs.tolist()} are not finite.")
        n = _NUM_COEFFS[name]
        if coeffs.size > n and np.any(coeffs[n:] != 0.0):
            raise CameraModelError(
                f"distortion model {name!r} takes {n} coefficients, but D has {coeffs.size} "
                f"with non-zero extra terms {coeffs[n:].tolist()}; those models are not "
                "supported."
            )
        full = np.zeros(n, dtype=np.float64)
        full[: min(n, coeffs.size)] = coeffs[:n]
        if not np.any(full):
            return cls("none", np.zeros(0, dtype=np.float64))
        return cls(name, full)

    def distort(self, points: ArrayLike) -> tuple[F64, F64]:
        """Distorted normalized coordinates ``(xd, yd)``, each ``(N,)``, of points ``(N, 3)``.

        NaN for points beyond :attr:`limit` and, for the pinhole-family models, for points
        with ``z <= 0``.
        """
        p = np.asarray(points, dtype=np.float64)
        if self.model == "equidistant":
            return _equidistant_distort(self.coeffs, self.limit, p[:, 0], p[:, 1], p[:, 2])
        xd = np.full(p.shape[0], np.nan)
        yd = np.full(p.shape[0], np.nan)
        # Only points in front get the (expensive) polynomial; a 360 deg scan is half behind.
        front = np.flatnonzero(p[:, 2] > 0.0)
        q = p[front]
        inv_z = 1.0 / q[:, 2]
        x = q[:, 0] * inv_z
        y = q[:, 1] * inv_z
        if self.model != "none":
            x, y = _radtan_forward(self._radtan_coeffs(), self.model, self.limit, x, y)
        xd[front] = x
        yd[front] = y
        return xd, yd

    def undistort(self, xd: ArrayLike, yd: ArrayLike) -> F64:
        """Unit rays ``(N, 3)`` in the camera frame of distorted normalized coordinates.

        Rays are NaN where the inverse does not exist (Newton did not converge, or the
        point lies in the folded-over outer part of the model).
        """
        xd = np.asarray(xd, dtype=np.float64).ravel()
        yd = np.asarray(yd, dtype=np.float64).ravel()
        if self.model == "equidistant":
            return _equidistant_undistort(self.coeffs, xd, yd)
        if self.model == "none":
            x, y = xd, yd
        else:
            x, y = _radtan_undistort(self._radtan_coeffs(), xd, yd)
        rays = np.stack([x, y, np.ones_like(x)], axis=1)
        unit: F64 = rays / np.linalg.norm(rays, axis=1, keepdims=True)
        return unit

    def _radtan_coeffs(self) -> F64:
        full = np.zeros(8, dtype=np.float64)
        full[: self.coeffs.size] = self.coeffs
        return full


def _radial(c: F64, r2: F64) -> tuple[F64, F64]:
    """Radial factor ``a(r^2)`` and its derivative ``da/d(r^2)``."""
    k1, k2, _, _, k3, k4, k5, k6 = c
    num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
    dnum = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3)
    dden = k4 + r2 * (2.0 * k5 + 3.0 * r2 * k6)
    return num / den, (dnum * den - num * dden) / (den * den)


def _radtan_forward(c: F64, model: str, limit: float, x: F64, y: F64) -> tuple[F64, F64]:
    """Forward distortion without derivatives (the hot path); NaN beyond ``limit``."""
    k1, k2, p1, p2, k3, k4, k5, k6 = c
    r2 = x * x + y * y
    a = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    if model == "rational_polynomial":
        a /= 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
    xy2 = 2.0 * x * y
    xd = x * a + p1 * xy2 + p2 * (r2 + 2.0 * x * x)
    yd = y * a + p1 * (r2 + 2.0 * y * y) + p2 * xy2
    if np.isfinite(limit):
        beyond = r2 > limit * limit
        xd[beyond] = np.nan
        yd[beyond] = np.nan
    return xd, yd


def _invertible_limit(model: str, coeffs: F64) -> float:
    """First radius (or angle) where the radial map stops increasing; inf if it never does."""
    if model == "none":
        return float("inf")
    if model == "equidistant":
        theta = np.linspace(0.0, np.pi, 4001)[1:]
        _, slope = _theta_d(coeffs, theta)
        bad = np.flatnonzero(slope <= 0.0)
        return float(theta[max(bad[0] - 1, 0)]) if bad.size else float(np.pi)
    c = np.zeros(8)
    c[: coeffs.size] = coeffs
    # Normalized radius up to 20 (87 deg off axis), finer near the centre.
    r = np.geomspace(1e-3, 20.0, 4000)
    a, da = _radial(c, r * r)
    bad = np.flatnonzero((a + 2.0 * r * r * da <= 0.0) | (a <= 0.0))
    return float(r[max(bad[0] - 1, 0)]) if bad.size else float("inf")


def _radtan_distort(c: F64, x: F64, y: F64) -> tuple[F64, F64]:
    p1, p2 = c[2], c[3]
    r2 = x * x + y * y
    a, _ = _radial(c, r2)
    xy = x * y
    xd = x * a + 2.0 * p1 * xy + p2 * (r2 + 2.0 * x * x)
    yd = y * a + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * xy
    return xd, yd


def _radtan_undistort(c: F64, xd: F64, yd: F64) -> tuple[F64, F64]:
    """Newton's method on ``distort(x, y) = (xd, yd)`` with the analytic 2x2 Jacobian."""
    p1, p2 = c[2], c[3]
    x, y = xd.copy(), yd.copy()
    det = np.ones_like(x)
    for _ in range(_NEWTON_ITERATIONS):
        r2 = x * x + y * y
        a, da = _radial(c, r2)
        xy = x * y
        fx = x * a + 2.0 * p1 * xy + p2 * (r2 + 2.0 * x * x) - xd
        fy = y * a + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * xy - yd
        j00 = a + 2.0 * x * x * da + 2.0 * p1 * y + 6.0 * p2 * x
        j11 = a + 2.0 * y * y * da + 6.0 * p1 * y + 2.0 * p2 * x
        j01 = 2.0 * xy * da + 2.0 * p1 * x + 2.0 * p2 * y
        det = j00 * j11 - j01 * j01
        with np.errstate(divide="ignore", invalid="ignore"):
            dx = (j11 * fx - j01 * fy) / det
            dy = (j00 * fy - j01 * fx) / det
        x -= dx
        y -= dy
        step = np.abs(dx) + np.abs(dy)
        if not np.any(step > _NEWTON_TOL):  # NaN steps count as done; checked below
            break
    rx, ry = _radtan_distort(c, x, y)
    r2 = x * x + y * y
    a, da = _radial(c, r2)
    # The physical branch: the radial map r -> r a(r^2) still increases and keeps its sign
    # (beyond the fold, Newton can land on a second, mirrored solution).
    physical = (a > 0.0) & (a + 2.0 * r2 * da > 0.0) & (det > 0.0)
    ok = (np.abs(rx - xd) + np.abs(ry - yd) < _RESIDUAL_TOL) & physical
    return np.where(ok, x, np.nan), np.where(ok, y, np.nan)


def _theta_d(c: F64, theta: F64) -> tuple[F64, F64]:
    """``theta_d(theta)`` and its derivative for the equidistant model."""
    k1, k2, k3, k4 = c
    t2 = theta * theta
    poly = 1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))
    dpoly = 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)))
    return theta * poly, dpoly


def _equidistant_distort(c: F64, limit: float, x: F64, y: F64, z: F64) -> tuple[F64, F64]:
    r = np.hypot(x, y)
    theta = np.arctan2(r, z)
    td, _ = _theta_d(c, theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(r > 0.0, td / r, 0.0)
    scale[theta > limit] = np.nan
    return x * scale, y * scale


def _equidistant_undistort(c: F64, xd: F64, yd: F64) -> F64:
    td = np.hypot(xd, yd)
    theta = td.copy()
    slope = np.ones_like(theta)
    for _ in range(_NEWTON_ITERATIONS):
        f, slope = _theta_d(c, theta)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = (f - td) / slope
        theta -= step
        if not np.any(np.abs(step) > _NEWTON_TOL):
            break
    f, slope = _theta_d(c, theta)
    ok = (np.abs(f - td) < _RESIDUAL_TOL) & (slope > 0.0) & (theta >= 0.0) & (theta < np.pi)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(td > 0.0, np.sin(theta) / td, 0.0)
    rays = np.stack([xd * scale, yd * scale, np.cos(theta)], axis=1)
    rays[~ok] = np.nan
    return rays
