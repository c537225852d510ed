"""Rotations, batch-first: every function takes ``(..., 3)`` vectors or ``(..., 3, 3)`` matrices.

Conventions (``docs/conventions.md``):

- ``R_a_b`` maps coordinates in frame ``b`` to frame ``a``: ``q_a = R_a_b @ q_b``.
- Quaternions are Hamilton, unit, scalar first ``(qw, qx, qy, qz)`` and returned with
  ``qw >= 0``.
- Euler angles are aerospace ZYX (intrinsic yaw, pitch, roll):
  ``R_w_b = Rz(yaw) @ Ry(pitch) @ Rx(roll)``, angles in rad, ordered ``(roll, pitch, yaw)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def hat(w: FloatArray) -> FloatArray:
    """Skew-symmetric matrix ``hat(w) @ x == cross(w, x)``; ``(..., 3) -> (..., 3, 3)``."""
    w = np.asarray(w, dtype=np.float64)
    W = np.zeros((*w.shape[:-1], 3, 3))
    W[..., 0, 1] = -w[..., 2]
    W[..., 0, 2] = w[..., 1]
    W[..., 1, 0] = w[..., 2]
    W[..., 1, 2] = -w[..., 0]
    W[..., 2, 0] = -w[..., 1]
    W[..., 2, 1] = w[..., 0]
    return W


def vee(W: FloatArray) -> FloatArray:
    """Inverse of :func:`hat` applied to the skew part of ``W``; ``(..., 3, 3) -> (..., 3)``."""
    W = np.asarray(W, dtype=np.float64)
    return 0.5 * np.stack(
        [W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0], W[..., 1, 0] - W[..., 0, 1]],
        axis=-1,
    )


def exp_so3(w: FloatArray) -> FloatArray:
    """Rodrigues' formula: rotation matrix of the rotation vector ``w`` (rad); ``(..., 3)``."""
    w = np.asarray(w, dtype=np.float64)
    theta2 = np.sum(w * w, axis=-1)[..., None, None]
    theta = np.sqrt(theta2)
    small = theta2 < 1e-12
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
    W = hat(w)
    return np.eye(3) + a * W + b * (W @ W)


def log_so3(R: FloatArray) -> FloatArray:
    """Rotation vector (rad) of ``R``; ``(..., 3, 3) -> (..., 3)``; angle in ``[0, pi]``."""
    R = np.asarray(R, dtype=np.float64)
    q = quat_wxyz_from_matrix(R)
    v = q[..., 1:]
    s = np.sqrt(np.einsum("...i,...i->...", v, v))
    angle = 2.0 * np.arctan2(s, q[..., 0])
    scale = np.where(s < 1e-12, 2.0, angle / np.where(s < 1e-12, 1.0, s))
    return v * scale[..., None]


def rotation_angle(R: FloatArray) -> FloatArray:
    """Geodesic angle (rad) of the rotation ``R``: ``arccos((tr R - 1) / 2)``, computed stably."""
    return np.linalg.norm(log_so3(R), axis=-1)


def angle_between_rotations(R1: FloatArray, R2: FloatArray) -> FloatArray:
    """Geodesic distance (rad) between rotations: ``angle(R1^T R2)``."""
    R1 = np.asarray(R1, dtype=np.float64)
    R2 = np.asarray(R2, dtype=np.float64)
    return rotation_angle(np.swapaxes(R1, -1, -2) @ R2)


def matrix_from_quat_wxyz(q: FloatArray) -> FloatArray:
    """Rotation matrix of Hamilton quaternions ``(qw, qx, qy, qz)``; normalised first."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty((*q.shape[:-1], 3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def quat_wxyz_from_matrix(R: FloatArray) -> FloatArray:
    """Hamilton quaternion ``(qw, qx, qy, qz)`` with ``qw >= 0`` of rotation matrices.

    Uses the branch-free "largest diagonal" method (Shepperd), vectorised over the batch.
    """
    R = np.asarray(R, dtype=np.float64)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    # Four candidate (unnormalised) quaternions; pick the numerically largest per element.
    c0 = np.stack(
        [
            1 + tr,
            R[..., 2, 1] - R[..., 1, 2],
            R[..., 0, 2] - R[..., 2, 0],
            R[..., 1, 0] - R[..., 0, 1],
        ],
        axis=-1,
    )
    c1 = np.stack(
        [
            R[..., 2, 1] - R[..., 1, 2],
            1 + m00 - m11 - m22,
            R[..., 0, 1] + R[..., 1, 0],
            R[..., 0, 2] + R[..., 2, 0],
        ],
        axis=-1,
    )
    c2 = np.stack(
        [
            R[..., 0, 2] - R[..., 2, 0],
            R[..., 0, 1] + R[..., 1, 0],
            1 - m00 + m11 - m22,
            R[..., 1, 2] + R[..., 2, 1],
        ],
        axis=-1,
    )
    c3 = np.stack(
        [
            R[..., 1, 0] - R[..., 0, 1],
            R[..., 0, 2] + R[..., 2, 0],
            R[..., 1, 2] + R[..., 2, 1],
            1 - m00 - m11 + m22,
        ],
        axis=-1,
    )
    cands = np.stack([c0, c1, c2, c3], axis=-2)
    diag = np.stack([tr, m00, m11, m22], axis=-1)
    k = np.argmax(diag, axis=-1)
    q = np.take_along_axis(cands, k[..., None, None], axis=-2)[..., 0, :]
    q = q / np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]
    return np.where(q[..., :1] < 0, -q, q)


def quat_wxyz_multiply(q1: FloatArray, q2: FloatArray) -> FloatArray:
    """Hamilton product ``q1 ⊗ q2`` (rotation ``q1`` after ``q2``)."""
    a = np.asarray(q1, dtype=np.float64)
    b = np.asarray(q2, dtype=np.float64)
    w1, x1, y1, z1 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    w2, x2, y2, z2 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def rot_x(angle: FloatArray | float) -> FloatArray:
    """Rotation about x by ``angle`` rad; ``(...) -> (..., 3, 3)``."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([o, z, z, z, c, -s, z, s, c], axis=-1).reshape((*a.shape, 3, 3))


def rot_y(angle: FloatArray | float) -> FloatArray:
    """Rotation about y by ``angle`` rad; ``(...) -> (..., 3, 3)``."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, z, s, z, o, z, -s, z, c], axis=-1).reshape((*a.shape, 3, 3))


def rot_z(angle: FloatArray | float) -> FloatArray:
    """Rotation about z by ``angle`` rad; ``(...) -> (..., 3, 3)``."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, -s, z, s, c, z, z, z, o], axis=-1).reshape((*a.shape, 3, 3))


def matrix_from_euler_zyx(
    roll: FloatArray | float, pitch: FloatArray | float, yaw: FloatArray | float
) -> FloatArray:
    """``R_w_b = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (aerospace ZYX), angles in rad."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def euler_zyx_from_matrix(R: FloatArray) -> FloatArray:
    """Aerospace ZYX angles ``(roll, pitch, yaw)`` in rad of ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Pitch is in ``[-pi/2, pi/2]``; at gimbal lock (``|pitch| = pi/2``) roll is set to 0.
    """
    R = np.asarray(R, dtype=np.float64)
    pitch = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    lock = np.abs(R[..., 2, 0]) > 1.0 - 1e-12
    roll = np.where(lock, 0.0, np.arctan2(R[..., 2, 1], R[..., 2, 2]))
    yaw = np.where(
        lock,
        np.arctan2(-R[..., 0, 1], R[..., 1, 1]),
        np.arctan2(R[..., 1, 0], R[..., 0, 0]),
    )
    return np.stack([roll, pitch, yaw], axis=-1)


def project_to_so3(M: FloatArray) -> FloatArray:
    """Closest rotation (Frobenius norm) to each ``(..., 3, 3)`` matrix, by SVD."""
    M = np.asarray(M, dtype=np.float64)
    U, _, Vt = np.linalg.svd(M)
    D = np.ones((*M.shape[:-2], 3))
    D[..., 2] = np.sign(np.linalg.det(U @ Vt))
    return (U * D[..., None, :]) @ Vt


def slerp_wxyz(q0: FloatArray, q1: FloatArray, s: FloatArray | float) -> FloatArray:
    """Spherical linear interpolation between unit quaternions, ``s`` in ``[0, 1]``."""
    a = np.asarray(q0, dtype=np.float64)
    b = np.asarray(q1, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)[..., None]
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    small = theta < 1e-8
    sin_t = np.where(small, 1.0, np.sin(theta))
    wa = np.where(small, 1.0 - s, np.sin((1.0 - s) * theta) / sin_t)
    wb = np.where(small, s, np.sin(s * theta) / sin_t)
    q = wa * a + wb * b
    return q / np.linalg.norm(q, axis=-1, keepdims=True)
