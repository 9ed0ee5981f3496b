"""The sensor rig: static extrinsics ``T_base_sensor`` and the ``/tf_static`` edges."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import F64
from semfuse_cli.frames import Transform
from semfuse_cli.sim.config import SimConfig
from semfuse_cli.sim.mounts import Extrinsic

Mat4 = F64


def rot_x(a: float) -> F64:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> F64:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> F64:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_matrix(roll: float, pitch: float, yaw: float) -> F64:
    """ROS fixed-axis roll-pitch-yaw (radians): ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def extrinsic_matrix(edge: Extrinsic) -> Mat4:
    """``T_parent_child (4, 4)`` of one configured edge (angles in degrees)."""
    out = np.eye(4)
    out[:3, :3] = rpy_matrix(*np.radians(edge.rpy_deg))
    out[:3, 3] = edge.xyz
    # Rounding away 1e-17 residues keeps identical configs bit-identical across platforms.
    return np.round(out, 12) + 0.0


def chain_matrix(chain: tuple[Extrinsic, ...]) -> Mat4:
    """``T_base_frame`` of a chain ``base_link -> ... -> frame``."""
    out = np.eye(4)
    for edge in chain:
        out = out @ extrinsic_matrix(edge)
    return out


@dataclass(frozen=True, slots=True, eq=False)
class Rig:
    """Where each sensor sits on ``base_link``.

    Attributes:
        t_base_lidar / t_base_thermal: ``(4, 4) float64`` ``T_base_sensor`` of the LiDAR
            frame and the thermal optical frame.
        t_base_cameras: ``T_base_sensor`` of each camera's optical frame, in config order.
        static_transforms: every configured edge, for ``/tf_static``.
    """

    t_base_lidar: Mat4
    t_base_cameras: tuple[Mat4, ...]
    t_base_thermal: Mat4
    static_transforms: tuple[Transform, ...]

    @property
    def t_base_camera(self) -> Mat4:
        """The first camera's ``T_base_sensor`` (the default rig's one camera)."""
        return self.t_base_cameras[0]


def build_rig(config: SimConfig) -> Rig:
    """The rig of ``config``; ``/tf_static`` lists the edges of the enabled sensors once."""
    chains = [config.lidar.extrinsics]
    chains += [cam.extrinsics for cam in config.cameras if cam.enabled]
    if config.thermal.enabled:
        chains.append(config.thermal.extrinsics)
    edges: dict[str, Transform] = {}
    for chain in chains:
        for edge in chain:
            edges.setdefault(
                edge.child,
                Transform(
                    stamp_ns=config.start_time_ns,
                    parent_frame_id=edge.parent,
                    child_frame_id=edge.child,
                    transform=extrinsic_matrix(edge),
                    static=True,
                ),
            )
    return Rig(
        t_base_lidar=chain_matrix(config.lidar.extrinsics),
        t_base_cameras=tuple(chain_matrix(cam.extrinsics) for cam in config.cameras),
        t_base_thermal=chain_matrix(config.thermal.extrinsics),
        static_transforms=tuple(edges.values()),
    )
