"""SO(3) helpers against closed forms and OpenCV."""

from __future__ import annotations

import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from vislog.geometry import so3

vec3 = arrays(np.float64, 3, elements=st.floats(-3.0, 3.0))


@settings(max_examples=200, deadline=None)
@given(w=vec3)
def test_exp_log_roundtrip_and_orthonormality(w: np.ndarray) -> None:
    R = so3.exp_so3(w)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) > 0
    np.testing.assert_allclose(so3.exp_so3(so3.log_so3(R)), R, atol=1e-9)
    np.testing.assert_allclose(R, cv2.Rodrigues(w)[0], atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(w=vec3)
def test_quaternion_roundtrip(w: np.ndarray) -> None:
    R = so3.exp_so3(w)
    q = so3.quat_wxyz_from_matrix(R)
    assert q[0] >= 0 and np.isclose(np.linalg.norm(q), 1.0)
    np.testing.assert_allclose(so3.matrix_from_quat_wxyz(q), R, atol=1e-12)


def test_quaternion_product_matches_matrix_product() -> None:
    rng = np.random.default_rng(0)
    R1, R2 = so3.exp_so3(rng.normal(size=3)), so3.exp_so3(rng.normal(size=3))
    q = so3.quat_wxyz_multiply(so3.quat_wxyz_from_matrix(R1), so3.quat_wxyz_from_matrix(R2))
    np.testing.assert_allclose(so3.matrix_from_quat_wxyz(q), R1 @ R2, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(roll=st.floats(-3.1, 3.1), pitch=st.floats(-1.55, 1.55), yaw=st.floats(-3.1, 3.1))
def test_euler_zyx_is_rz_ry_rx(roll: float, pitch: float, yaw: float) -> None:
    R = so3.matrix_from_euler_zyx(roll, pitch, yaw)
    np.testing.assert_allclose(R, so3.rot_z(yaw) @ so3.rot_y(pitch) @ so3.rot_x(roll), atol=1e-15)
    np.testing.assert_allclose(so3.euler_zyx_from_matrix(R), [roll, pitch, yaw], atol=1e-7)


def test_hat_vee_and_cross_product() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(2, 5, 3))
    np.testing.assert_allclose(so3.hat(a) @ b[..., None], np.cross(a, b)[..., None], atol=1e-14)
    np.testing.assert_allclose(so3.vee(so3.hat(a)), a)


def test_rotation_angle_and_slerp() -> None:
    R = so3.rot_z(0.7)
    assert np.isclose(so3.rotation_angle(R), 0.7)
    q0 = so3.quat_wxyz_from_matrix(np.eye(3))
    q1 = so3.quat_wxyz_from_matrix(R)
    qm = so3.slerp_wxyz(q0, q1, 0.25)
    np.testing.assert_allclose(so3.matrix_from_quat_wxyz(qm), so3.rot_z(0.175), atol=1e-12)


def test_project_to_so3() -> None:
    R = so3.exp_so3(np.array([0.3, -0.2, 0.1]))
    noisy = R + 1e-3 * np.random.default_rng(0).normal(size=(3, 3))
    P = so3.project_to_so3(noisy)
    np.testing.assert_allclose(P @ P.T, np.eye(3), atol=1e-12)
    assert so3.rotation_angle(P.T @ R) < 3e-3
