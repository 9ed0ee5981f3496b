"""Vectorized unit quaternions in ROS order ``(x, y, z, w)``, float64.

Every function takes arrays of shape ``(..., 4)`` (quaternions) or ``(..., 3, 3)`` (rotation
matrices) and broadcasts over the leading axes. The scalar part is last, as in
``geometry_msgs/Quaternion`` and ``tf2``; a quaternion ``q`` rotates a vector ``v`` as
``q * (v, 0) * conj(q)``, which equals ``quat_to_matrix(q) @ v``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import F64

Quat = F64

# Below this angle (rad) the series expansions replace sin(x)/x and friends.
_SMALL_ANGLE = 1e-8


def quat_normalize(q: ArrayLike) -> Quat:
    """Unit quaternions ``(..., 4)``; raises ``ValueError`` for zero or non-finite input."""
    q = np.asarray(q, dtype=np.float64)
    # np.linalg.norm's own expression for real input, without its per-call overhead
    # (these functions run per message and per pose query, on a few quaternions).
    norm = np.sqrt(np.add.reduce(q * q, axis=-1, keepdims=True))
    if not np.isfinite(norm).all() or (norm == 0.0).any():
        raise ValueError("quaternion with zero or non-finite norm cannot be normalized")
    out: Quat = q / norm
    return out


def quat_conjugate(q: ArrayLike) -> Quat:
    """Conjugate (the inverse of a unit quaternion), ``(..., 4)``."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def quat_multiply(a: ArrayLike, b: ArrayLike) -> Quat:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``), broadcast ``(..., 4)``."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.float64)
    out[..., 0] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 1] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 2] = aw * bz + ax * by - ay * bx + az * bw
    out[..., 3] = aw * bw - ax * bx - ay * by - az * bz
    return out


def quat_to_matrix(q: ArrayLike) -> F64:
    """Rotation matrices ``(..., 3, 3)`` of quaternions ``(..., 4)`` (normalized first)."""
    u = quat_normalize(q)
    x, y, z, w = u[..., 0], u[..., 1], u[..., 2], u[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    out = np.empty((*u.shape[:-1], 3, 3), dtype=np.float64)
    out[..., 0, 0] = 1 - 2 * (yy + zz)
    out[..., 0, 1] = 2 * (xy - wz)
    out[..., 0, 2] = 2 * (xz + wy)
    out[..., 1, 0] = 2 * (xy + wz)
    out[..., 1, 1] = 1 - 2 * (xx + zz)
    out[..., 1, 2] = 2 * (yz - wx)
    out[..., 2, 0] = 2 * (xz - wy)
    out[..., 2, 1] = 2 * (yz + wx)
    out[..., 2, 2] = 1 - 2 * (xx + yy)
    return out


def matrix_to_quat(rot: ArrayLike) -> Quat:
    """Unit quaternions ``(..., 4)`` with ``w >= 0`` of rotation matrices ``(..., 3, 3)``.

    Shepperd's method, vectorized: each matrix uses the branch with the largest diagonal
    term, so the square root never sees a small argument.
    """
    m = np.asarray(rot, dtype=np.float64)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    # Four candidate solutions; pick the best conditioned per matrix.
    cand = np.stack(
        [
            np.stack(
                [
                    m[..., 2, 1] - m[..., 1, 2],
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 1, 0] - m[..., 0, 1],
                    1.0 + trace,
                ],
                axis=-1,
            ),
            np.stack(
                [
                    1.0 + m00 - m11 - m22,
                    m[..., 0, 1] + m[..., 1, 0],
                    m[..., 0, 2] + m[..., 2, 0],
                    m[..., 2, 1] - m[..., 1, 2],
                ],
                axis=-1,
            ),
            np.stack(
                [
                    m[..., 0, 1] + m[..., 1, 0],
                    1.0 - m00 + m11 - m22,
                    m[..., 1, 2] + m[..., 2, 1],
                    m[..., 0, 2] - m[..., 2, 0],
                ],
                axis=-1,
            ),
            np.stack(
                [
                    m[..., 0, 2] + m[..., 2, 0],
                    m[..., 1, 2] + m[..., 2, 1],
                    1.0 - m00 - m11 + m22,
                    m[..., 1, 0] - m[..., 0, 1],
                ],
                axis=-1,
            ),
        ],
        axis=-2,
    )
    pivot = np.stack([trace, m00, m11, m22], axis=-1)
    best = np.argmax(pivot, axis=-1)
    q = np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :]
    q = quat_normalize(q)
    return np.where(q[..., 3:] < 0.0, -q, q)


def quat_exp(rotvec: ArrayLike) -> Quat:
    """Unit quaternions ``(..., 4)`` of rotation vectors ``(..., 3)`` (axis * angle, rad)."""
    v = np.asarray(rotvec, dtype=np.float64)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * angle
    small = angle < _SMALL_ANGLE
    # sin(a/2)/a -> 1/2 - a^2/48 for tiny angles.
    scale = np.where(small, 0.5 - angle * angle / 48.0, np.sin(half) / np.where(small, 1.0, angle))
    return np.concatenate([v * scale, np.cos(half)], axis=-1)


def quat_log(q: ArrayLike) -> F64:
    """Rotation vectors ``(..., 3)`` (angle in ``[0, pi]``) of quaternions ``(..., 4)``."""
    q = quat_normalize(q)
    # q and -q are the same rotation; the one with w >= 0 has the short angle.
    q = np.where(q[..., 3:] < 0.0, -q, q)
    xyz = q[..., :3]
    sin_half = np.linalg.norm(xyz, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(sin_half, q[..., 3:])
    small = sin_half < _SMALL_ANGLE
    scale = np.where(
        small, 2.0 / np.maximum(q[..., 3:], _SMALL_ANGLE), angle / np.where(small, 1.0, sin_half)
    )
    return xyz * scale


def quat_slerp(q0: ArrayLike, q1: ArrayLike, s: ArrayLike) -> Quat:
    """Spherical linear interpolation, ``q0 * (conj(q0) * q1) ** s``, along the short arc.

    ``q0``, ``q1`` broadcast ``(..., 4)``, ``s`` ``(...)``; ``s`` outside ``[0, 1]``
    extrapolates with the same angular rate. ``s = 0`` returns ``q0`` and ``s = 1`` returns
    ``q1`` (up to sign) to rounding.
    """
    q0 = quat_normalize(q0)
    q1 = quat_normalize(q1)
    s = np.asarray(s, dtype=np.float64)[..., None]
    delta = quat_multiply(quat_conjugate(q0), q1)
    return quat_normalize(quat_multiply(q0, quat_exp(s * quat_log(delta))))


def quat_rotate(q: ArrayLike, v: ArrayLike) -> F64:
    """Rotate vectors ``(..., 3)`` by quaternions ``(..., 4)``."""
    rot = quat_to_matrix(q)
    v = np.asarray(v, dtype=np.float64)
    out: F64 = np.einsum("...ij,...j->...i", rot, v)
    return out
