"""Odometry as a state estimator would publish it: the true pose with drift and noise.

``T_odom(t_k) = D(t_k) @ T_true(t_k) @ N_k``. The drift ``D`` is a random walk in position
(``sigma_p sqrt(dt)`` per step) and in yaw about the start position
(``sigma_yaw sqrt(dt)``), identity at the first message. ``N_k`` is white noise (translation
``position_noise_m``, rotation ``rotation_noise_deg`` per axis). The twist is the true body
velocity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import F64, I64
from semfuse_cli.frames import PoseStamped
from semfuse_cli.sim.config import OdometryConfig
from semfuse_cli.sim.rng import stream
from semfuse_cli.sim.trajectory import Trajectory, rpy_to_matrix


@dataclass(frozen=True, slots=True, eq=False)
class OdometryBatch:
    """Odometry for consecutive stamps: ``stamps (K,) int64``, true and published poses
    ``(K, 4, 4)``, body twist ``(K, 3)`` linear and angular."""

    stamps: I64
    true: F64
    published: F64
    linear: F64
    angular: F64

    def record(self, k: int, frame_id: str, child: str, *, published: bool) -> PoseStamped:
        """Message ``k`` as a pose record (published or true pose, true twist)."""
        poses = self.published if published else self.true
        return PoseStamped(
            int(self.stamps[k]),
            frame_id,
            child,
            poses[k].copy(),
            self.linear[k].copy(),
            self.angular[k].copy(),
        )


class OdometrySource:
    """Produces odometry in chunks; the drift state carries over between chunks."""

    def __init__(self, config: OdometryConfig, trajectory: Trajectory, seed: int) -> None:
        self.config = config
        self.trajectory = trajectory
        self.seed = seed
        self._drift_p = np.zeros(3)
        self._drift_yaw = 0.0
        start = trajectory.poses(np.array([trajectory.start_ns]))[0]
        self._anchor = start[:3, 3].copy()
        self._chunk = 0

    def batch(self, stamps: I64) -> OdometryBatch:
        """Odometry at ``stamps`` (the next consecutive messages)."""
        cfg = self.config
        k = stamps.shape[0]
        rng = stream(self.seed, "odometry", self._chunk)
        self._chunk += 1
        dt = cfg.period_ns * 1e-9
        steps_p = rng.standard_normal((k, 3)) * cfg.drift_position_m_per_sqrt_s * np.sqrt(dt)
        steps_y = rng.standard_normal(k) * np.radians(cfg.drift_yaw_deg_per_sqrt_s) * np.sqrt(dt)
        if self._chunk == 1:
            steps_p[0] = 0.0  # identity drift at the first message
            steps_y[0] = 0.0
        drift_p = self._drift_p + np.cumsum(steps_p, axis=0)
        drift_y = self._drift_yaw + np.cumsum(steps_y)
        self._drift_p, self._drift_yaw = drift_p[-1].copy(), float(drift_y[-1])
        true = self.trajectory.poses(stamps)
        lin, ang = self.trajectory.velocities(stamps)
        # D = Trans(anchor + drift_p) Rz(yaw) Trans(-anchor)
        rz = rpy_to_matrix(np.zeros(k), np.zeros(k), drift_y)
        drift = np.zeros((k, 4, 4))
        drift[:, :3, :3] = rz
        drift[:, :3, 3] = self._anchor + drift_p - np.einsum("nij,j->ni", rz, self._anchor)
        drift[:, 3, 3] = 1.0
        noise = np.zeros((k, 4, 4))
        rot_n = rng.standard_normal((k, 3)) * np.radians(cfg.rotation_noise_deg)
        noise[:, :3, :3] = rpy_to_matrix(rot_n[:, 0], rot_n[:, 1], rot_n[:, 2])
        noise[:, :3, 3] = rng.standard_normal((k, 3)) * cfg.position_noise_m
        noise[:, 3, 3] = 1.0
        published = drift @ true @ noise
        return OdometryBatch(stamps, true, published, lin, ang)
