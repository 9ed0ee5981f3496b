"""Vectorized rigid transforms: ``(..., 4, 4) float64`` homogeneous matrices ``T_target_source``.

A point in the source frame maps into the target frame as ``p_target = T @ p_source``;
composition reads right to left: ``T_a_c = T_a_b @ T_b_c``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import F64
from semfuse_cli.geometry.quaternion import matrix_to_quat, quat_exp, quat_log, quat_to_matrix

Mat = F64


def make_transform(rotation: ArrayLike, translation: ArrayLike) -> Mat:
    """Homogeneous transforms ``(..., 4, 4)`` from rotations ``(..., 3, 3)`` and ``(..., 3)``."""
    rot = np.asarray(rotation, dtype=np.float64)
    trans = np.asarray(translation, dtype=np.float64)
    lead = np.broadcast_shapes(rot.shape[:-2], trans.shape[:-1])
    out = np.zeros((*lead, 4, 4), dtype=np.float64)
    out[..., :3, :3] = rot
    out[..., :3, 3] = trans
    out[..., 3, 3] = 1.0
    return out


def transform_from_quat(translation: ArrayLike, quat_xyzw: ArrayLike) -> Mat:
    """Transforms ``(..., 4, 4)`` from translations ``(..., 3)`` and quaternions ``(..., 4)``."""
    return make_transform(quat_to_matrix(quat_xyzw), translation)


def transform_to_quat(transform: ArrayLike) -> tuple[F64, F64]:
    """Split ``(..., 4, 4)`` into translations ``(..., 3)`` and quaternions ``(..., 4)`` (xyzw)."""
    t = np.asarray(transform, dtype=np.float64)
    return t[..., :3, 3].copy(), matrix_to_quat(t[..., :3, :3])


def invert_transform(transform: ArrayLike) -> Mat:
    """Inverse of rigid transforms ``(..., 4, 4)`` using ``R^T`` (no general matrix inverse)."""
    t = np.asarray(transform, dtype=np.float64)
    rot_t = np.swapaxes(t[..., :3, :3], -1, -2)
    return make_transform(rot_t, -np.einsum("...ij,...j->...i", rot_t, t[..., :3, 3]))


def transform_points(transform: ArrayLike, points: ArrayLike) -> F64:
    """Apply one ``(4, 4)`` transform, or one per point ``(N, 4, 4)``, to points ``(N, 3)``."""
    t = np.asarray(transform, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    if t.ndim == 2:
        # einsum, not ``p @ R.T``: a tall-skinny BLAS product gains nothing from OpenBLAS
        # threads and, on a busy machine, their spin-waiting made it 10-30x slower.
        single: F64 = np.einsum("ij,nj->ni", t[:3, :3], p)
        single += t[:3, 3]
        return single
    out: F64 = np.einsum("nij,nj->ni", t[..., :3, :3], p) + t[..., :3, 3]
    return out


def is_rigid(transform: ArrayLike, atol: float = 1e-6) -> bool:
    """True when every ``(..., 4, 4)`` matrix is a finite proper rigid transform."""
    t = np.asarray(transform, dtype=np.float64)
    if t.shape[-2:] != (4, 4) or not np.all(np.isfinite(t)):
        return False
    rot = t[..., :3, :3]
    eye = np.broadcast_to(np.eye(3), rot.shape)
    ortho = np.allclose(np.swapaxes(rot, -1, -2) @ rot, eye, atol=atol)
    bottom = np.allclose(t[..., 3, :], [0.0, 0.0, 0.0, 1.0], atol=atol)
    return bool(ortho and bottom and np.all(np.linalg.det(rot) > 0.0))


def skew(v: ArrayLike) -> Mat:
    """Skew-symmetric matrices ``(..., 3, 3)`` with ``skew(a) @ b == cross(a, b)``."""
    x, y, z = np.moveaxis(np.asarray(v, dtype=np.float64), -1, 0)
    zero = np.zeros_like(x)
    return np.stack(
        [
            np.stack([zero, -z, y], axis=-1),
            np.stack([z, zero, -x], axis=-1),
            np.stack([-y, x, zero], axis=-1),
        ],
        axis=-2,
    )


def so3_exp(rotvec: ArrayLike) -> Mat:
    """Rotation matrices ``(..., 3, 3)`` of rotation vectors ``(..., 3)``."""
    return quat_to_matrix(quat_exp(rotvec))


def so3_log(rotation: ArrayLike) -> F64:
    """Rotation vectors ``(..., 3)`` of rotation matrices ``(..., 3, 3)``."""
    return quat_log(matrix_to_quat(rotation))


def so3_right_jacobian_inv(rotvec: ArrayLike) -> Mat:
    """Inverse right Jacobian ``J_r^-1(phi)`` of SO(3), ``(..., 3, 3)``.

    Maps a body angular velocity to the rate of the rotation vector: if
    ``R(t) = exp(phi(t))`` then ``dphi/dt = J_r^-1(phi) @ omega_body``.
    """
    phi = np.asarray(rotvec, dtype=np.float64)
    theta = np.linalg.norm(phi, axis=-1)[..., None, None]
    small = theta < 1e-5
    safe = np.where(small, 1.0, theta)
    # (1/theta^2 - (1 + cos) / (2 theta sin)) -> 1/12 as theta -> 0.
    coef = np.where(
        small,
        1.0 / 12.0,
        1.0 / safe**2 - (1.0 + np.cos(safe)) / (2.0 * safe * np.sin(safe)),
    )
    k = skew(phi)
    return np.eye(3) + 0.5 * k + coef * (k @ k)
