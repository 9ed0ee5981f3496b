"""The platform's true motion ``T_map_base(t)``: along its route at constant speed.

A UAV flies the road centre lines at ``height_m`` with its nose along the path; it banks
into turns (``roll = -atan(v^2 kappa / g)``, with the curvature smoothed over 4 m as a
multirotor's attitude controller does), pitches forward ~0.6 deg per m/s against the drag,
and wobbles slightly (sums of slow sinusoids). A car keeps level at ground height.
Velocities are central differences of the poses, so they are consistent with them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import F64
from semfuse_cli.sim.config import SimConfig
from semfuse_cli.sim.paths import PathLoop
from semfuse_cli.sim.rng import stream

GRAVITY = 9.81
_BANK_SMOOTHING_M = 4.0
_DIFF_NS = 2_000_000


def rpy_to_matrix(roll: F64, pitch: F64, yaw: F64) -> F64:
    """``(N, 3, 3)`` rotations ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    out = np.empty((*np.shape(roll), 3, 3))
    out[..., 0, 0] = cy * cp
    out[..., 0, 1] = cy * sp * sr - sy * cr
    out[..., 0, 2] = cy * sp * cr + sy * sr
    out[..., 1, 0] = sy * cp
    out[..., 1, 1] = sy * sp * sr + cy * cr
    out[..., 1, 2] = sy * sp * cr - cy * sr
    out[..., 2, 0] = -sp
    out[..., 2, 1] = cp * sr
    out[..., 2, 2] = cp * cr
    return out


def so3_log(rot: F64) -> F64:
    """Rotation vectors ``(N, 3)`` of rotations ``(N, 3, 3)`` (angles below pi)."""
    cos = np.clip((np.trace(rot, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    vee = np.stack(
        [
            rot[..., 2, 1] - rot[..., 1, 2],
            rot[..., 0, 2] - rot[..., 2, 0],
            rot[..., 1, 0] - rot[..., 0, 1],
        ],
        -1,
    )
    sin = np.sin(angle)
    scale = np.where(sin > 1e-9, angle / np.maximum(2.0 * sin, 1e-300), 0.5)
    return np.asarray(vee * scale[..., None], np.float64)


@dataclass(frozen=True, slots=True, eq=False)
class Trajectory:
    """True pose of ``base_link`` in ``map`` as a function of time (ns since the epoch)."""

    route: PathLoop
    start_ns: int
    start_s: float
    speed: float
    height: float
    banking: bool
    forward_pitch: float
    wobble: float
    wave: float
    phases: F64
    bank_s: F64
    bank_roll: F64

    def _arc(self, t_ns: ArrayLike) -> tuple[F64, F64]:
        t = (np.asarray(t_ns, np.int64) - self.start_ns).astype(np.float64) * 1e-9
        return t, self.start_s + self.speed * t

    def poses(self, t_ns: ArrayLike) -> F64:
        """``(N, 4, 4) float64`` ``T_map_base`` at the stamps ``t_ns (N,) int``."""
        t, s = self._arc(np.atleast_1d(t_ns))
        xy = self.route.position(s)
        yaw = self.route.heading(s)
        roll = np.zeros_like(t)
        pitch = np.full_like(t, self.forward_pitch)
        z = np.full_like(t, self.height)
        if self.banking:
            roll = np.interp(np.mod(s, self.route.length), self.bank_s, self.bank_roll)
        if self.wobble > 0:
            ph = self.phases
            w = self.wobble
            roll = roll + w * (
                np.sin(2 * np.pi * 0.37 * t + ph[0]) + 0.5 * np.sin(2 * np.pi * 0.93 * t + ph[1])
            )
            pitch = pitch + w * (
                np.sin(2 * np.pi * 0.29 * t + ph[2]) + 0.5 * np.sin(2 * np.pi * 1.1 * t + ph[3])
            )
            yaw = yaw + 0.5 * w * np.sin(2 * np.pi * 0.21 * t + ph[4])
        if self.wave > 0:
            z = z + self.wave * np.sin(2 * np.pi * t / 23.0 + self.phases[5])
        out = np.zeros((t.shape[0], 4, 4))
        out[:, :3, :3] = rpy_to_matrix(roll, pitch, yaw)
        out[:, 0, 3], out[:, 1, 3], out[:, 2, 3] = xy[:, 0], xy[:, 1], z
        out[:, 3, 3] = 1.0
        return out

    def velocities(self, t_ns: ArrayLike) -> tuple[F64, F64]:
        """Linear and angular velocity ``(N, 3)`` each, in ``base_link`` (the odometry twist)."""
        t = np.atleast_1d(np.asarray(t_ns, np.int64))
        before, after = self.poses(t - _DIFF_NS), self.poses(t + _DIFF_NS)
        now = self.poses(t)
        dt = 2 * _DIFF_NS * 1e-9
        v_map = (after[:, :3, 3] - before[:, :3, 3]) / dt
        lin = np.einsum("nji,nj->ni", now[:, :3, :3], v_map)
        rel = np.einsum("nji,njk->nik", before[:, :3, :3], after[:, :3, :3])
        ang = so3_log(rel) / dt
        return lin, ang


def build_trajectory(config: SimConfig, route: PathLoop, start_s: float) -> Trajectory:
    """The trajectory of ``config``'s platform on ``route``."""
    plat = config.platform
    uav = plat.kind == "uav"
    # bank angle from the curvature smoothed over a few metres of path
    step = 0.05
    s = np.arange(0.0, route.length, step)
    kappa = route.curvature(s)
    width = max(1, int(_BANK_SMOOTHING_M / step))
    kernel = np.ones(width) / width
    padded = np.concatenate([kappa[-width:], kappa, kappa[:width]])
    smooth = np.convolve(padded, kernel, mode="same")[width:-width]
    roll = -np.arctan(plat.speed_mps**2 * smooth / GRAVITY)
    return Trajectory(
        route=route,
        start_ns=config.start_time_ns,
        start_s=start_s,
        speed=plat.speed_mps,
        height=plat.height_m,
        banking=uav,
        forward_pitch=np.radians(0.6 * plat.speed_mps) if uav else 0.0,
        wobble=np.radians(plat.wobble_deg) if uav else 0.0,
        wave=plat.altitude_wave_m if uav else 0.0,
        phases=stream(config.seed, "wobble").uniform(0, 2 * np.pi, 6),
        bank_s=np.append(s, route.length),
        bank_roll=np.append(roll, roll[0]),
    )
