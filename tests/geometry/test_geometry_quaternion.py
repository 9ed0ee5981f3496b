"""Quaternions (x, y, z, w) and SO(3)/SE(3) helpers: known values and invariants."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from semfuse_cli.geometry import (
    invert_transform,
    is_rigid,
    make_transform,
    matrix_to_quat,
    quat_conjugate,
    quat_exp,
    quat_log,
    quat_multiply,
    quat_normalize,
    quat_rotate,
    quat_slerp,
    quat_to_matrix,
    so3_exp,
    so3_log,
    transform_from_quat,
    transform_points,
    transform_to_quat,
)
from semfuse_cli.geometry.se3 import skew, so3_right_jacobian_inv

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
quats = arrays(np.float64, 4, elements=finite).filter(lambda q: np.linalg.norm(q) > 0.1)
rotvecs = arrays(np.float64, 3, elements=st.floats(-3.0, 3.0)).filter(
    lambda v: np.linalg.norm(v) < 3.1
)
SQ = math.sqrt(0.5)


def test_ros_order_rotation_about_z() -> None:
    # 90 deg about z in (x, y, z, w): x axis goes to y, y axis to -x.
    q = np.array([0.0, 0.0, SQ, SQ])
    rot = quat_to_matrix(q)
    np.testing.assert_allclose(rot @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(rot @ [0, 1, 0], [-1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(quat_log(q), [0, 0, math.pi / 2], atol=1e-15)


def test_matches_opencv_rodrigues() -> None:
    rv = np.array([0.3, -1.1, 0.7])
    expected, _ = cv2.Rodrigues(rv)
    np.testing.assert_allclose(so3_exp(rv), expected, atol=1e-14)
    np.testing.assert_allclose(so3_log(expected), rv, atol=1e-12)


def test_normalize_rejects_zero() -> None:
    with pytest.raises(ValueError, match="zero or non-finite"):
        quat_normalize([0.0, 0.0, 0.0, 0.0])


@settings(max_examples=60, deadline=None)
@given(quats)
def test_matrix_round_trip(q: np.ndarray) -> None:
    rot = quat_to_matrix(q)
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0, abs=1e-12)
    back = matrix_to_quat(rot)
    assert back[3] >= 0.0
    # q and -q are the same rotation.
    assert abs(abs(float(np.dot(back, quat_normalize(q)))) - 1.0) < 1e-12


@settings(max_examples=60, deadline=None)
@given(quats, quats, arrays(np.float64, 3, elements=finite))
def test_product_is_composition(a: np.ndarray, b: np.ndarray, v: np.ndarray) -> None:
    ab = quat_multiply(a, b)
    np.testing.assert_allclose(
        quat_to_matrix(ab), quat_to_matrix(a) @ quat_to_matrix(b), atol=1e-12
    )
    np.testing.assert_allclose(quat_rotate(a, v), quat_to_matrix(a) @ v, atol=1e-12)
    ident = quat_multiply(quat_normalize(a), quat_conjugate(quat_normalize(a)))
    np.testing.assert_allclose(ident, [0, 0, 0, 1], atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(rotvecs)
def test_exp_log_round_trip(v: np.ndarray) -> None:
    q = quat_exp(v)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(quat_log(q), v, atol=1e-10)


@settings(max_examples=60, deadline=None)
@given(quats, quats, st.floats(0.0, 1.0))
def test_slerp_endpoints_and_unit_norm(a: np.ndarray, b: np.ndarray, s: float) -> None:
    a, b = quat_normalize(a), quat_normalize(b)
    q = quat_slerp(a, b, s)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(quat_slerp(a, b, 0.0), a, atol=1e-14)
    end = quat_slerp(a, b, 1.0)
    assert abs(abs(float(np.dot(end, b))) - 1.0) < 1e-12
    # Constant angular rate: the angle to a grows linearly with s along the short arc.
    total = np.linalg.norm(quat_log(quat_multiply(quat_conjugate(a), b)))
    part = np.linalg.norm(quat_log(quat_multiply(quat_conjugate(a), q)))
    assert part == pytest.approx(s * total, abs=1e-9)


def test_slerp_halfway_hand_computed() -> None:
    q = quat_slerp([0, 0, 0, 1], [0, 0, SQ, SQ], 0.5)
    half = math.pi / 8
    np.testing.assert_allclose(q, [0, 0, math.sin(half), math.cos(half)], atol=1e-15)


def test_transform_helpers() -> None:
    t = transform_from_quat([1.0, 2.0, 3.0], [0.0, 0.0, SQ, SQ])
    assert is_rigid(t)
    np.testing.assert_allclose(transform_points(t, [[1.0, 0.0, 0.0]]), [[1.0, 3.0, 3.0]])
    np.testing.assert_allclose(invert_transform(t) @ t, np.eye(4), atol=1e-15)
    trans, q = transform_to_quat(t)
    np.testing.assert_allclose(trans, [1, 2, 3])
    np.testing.assert_allclose(q, [0, 0, SQ, SQ], atol=1e-15)
    per_point = np.stack([t, np.eye(4)])
    np.testing.assert_allclose(
        transform_points(per_point, [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]),
        [[1.0, 3.0, 3.0], [1.0, 0.0, 0.0]],
    )
    assert not is_rigid(make_transform(2.0 * np.eye(3), [0, 0, 0]))
    assert not is_rigid(np.full((4, 4), np.nan))


def test_right_jacobian_inverse_matches_finite_differences() -> None:
    phi = np.array([0.4, -0.3, 0.9])
    omega = np.array([0.2, 0.5, -0.1])
    h = 1e-6
    # R(t) = exp(phi) exp(omega t)  =>  dphi/dt at t = 0 is J_r^-1(phi) omega.
    moved = so3_log(so3_exp(phi) @ so3_exp(omega * h))
    np.testing.assert_allclose((moved - phi) / h, so3_right_jacobian_inv(phi) @ omega, atol=1e-5)
    np.testing.assert_allclose(skew([1, 2, 3]) @ [4, 5, 6], np.cross([1, 2, 3], [4, 5, 6]))
