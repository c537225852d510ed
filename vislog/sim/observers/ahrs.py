"""The ``imu`` observer's attitude filter: an explicit complementary filter on SO(3) with gyro-bias
estimation (Mahony, Hamel & Pflimlin, IEEE TAC 53(5), 2008), fed by the simulated IMU.

The filter integrates the gyro's delta angles and corrects two directions (``docs/simulation.md``
§9, "IMU"):

- **tilt** from the accelerometer's gravity direction at every IMU sample: the measured
  direction of ``w``'s down axis in the body, ``v = −f_b / |f_b|`` (``f_b`` the specific force,
  m/s^2), against the estimate's ``v̂ = R̂ᵀ e3``; while the aircraft accelerates ``v`` is the
  apparent vertical, off the true one by ``atan(|a_horizontal| / g)``;
- **heading** from the camera: the pad's yaw in a frame (:func:`heading_from_pad`), compared
  with the filter's yaw at the frame's own time (kept in a history, so a late frame corrects
  the attitude it saw, not the newer one; the camera's latency), applied when the frame
  arrives.

With ``c`` the correction (rad; body frame: ``c = v × v̂`` for the tilt, ``c = wrap(ψ_cam −
ψ̂(t_frame)) v̂`` for the heading, ``v̂`` the estimated vertical, so the two act on orthogonal
axes) the filter is, per IMU sample of length ``T`` s::

    b̂ ← b̂ − k_I c T,     R̂ ← R̂ exp(hat(Δθ − b̂ T + k_P c T))

``Δθ`` the gyro's delta angle (rad, bias included), ``k_P`` (1/s) and ``k_I`` (1/s^2) the
tilt's or the heading's gains (the heading at the camera frames, ``T`` the frame interval).
Linearised about the truth, each corrected axis's error ``δ`` obeys ``δ'' + k_P δ' + k_I δ =
0`` (driven by the bias ``b``, the step ``b̂ → b``; by a constant horizontal acceleration,
``δ → atan(a/g)``): the closed forms of ``tests/sim/test_sim_ahrs.py``. Plain floats and a unit
quaternion ``(w, x, y, z)`` of ``R_w_b`` (body to ``w``): it runs at the IMU rate for the whole
flight.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vislog.sim.scenario import (
    AHRS_HEADING_KI_PER_S2,
    AHRS_HEADING_KP_PER_S,
    AHRS_TILT_KI_PER_S2,
    AHRS_TILT_KP_PER_S,
    IMU_ATTITUDE_MODES,
)

__all__ = [
    "IMU_ATTITUDE_MODES",
    "AhrsGains",
    "ComplementaryAhrs",
    "heading_from_pad",
    "matrix_from_quat",
    "quat_from_matrix",
    "tilt_from_specific_force",
]

FloatArray = NDArray[np.float64]
#: How long the filter keeps its attitude history for late camera frames, s (the largest
#: camera latency, 1 s, plus a frame's exposure).
HISTORY_S = 1.2


@dataclass(frozen=True, slots=True, kw_only=True)
class AhrsGains:
    """Gains of :class:`ComplementaryAhrs` (module docstring).

    Attributes
    ----------
    tilt_kp_per_s, tilt_ki_per_s2 : float
        ``k_P`` (1/s) and ``k_I`` (1/s^2) of the accelerometer's tilt correction.
    heading_kp_per_s, heading_ki_per_s2 : float
        ``k_P`` (1/s) and ``k_I`` (1/s^2) of the camera's heading correction.
    """

    tilt_kp_per_s: float = AHRS_TILT_KP_PER_S
    tilt_ki_per_s2: float = AHRS_TILT_KI_PER_S2
    heading_kp_per_s: float = AHRS_HEADING_KP_PER_S
    heading_ki_per_s2: float = AHRS_HEADING_KI_PER_S2


def _qmul_exp(q: list[float], ax: float, ay: float, az: float) -> list[float]:
    """``q ⊗ exp(a / 2)``: the quaternion of ``R(q) exp(hat(a))`` (``a`` rad, body), normalised."""
    w, x, y, z = q
    th = math.sqrt(ax * ax + ay * ay + az * az)
    if th < 1e-12:
        c, s = 1.0, 0.5
    else:
        c, s = math.cos(0.5 * th), math.sin(0.5 * th) / th
    bx, by, bz = s * ax, s * ay, s * az
    nw = w * c - x * bx - y * by - z * bz
    nx = w * bx + x * c + y * bz - z * by
    ny = w * by - x * bz + y * c + z * bx
    nz = w * bz + x * by - y * bx + z * c
    n = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    return [nw * n, nx * n, ny * n, nz * n]


def _down_in_body(q: list[float]) -> tuple[float, float, float]:
    """``R(q)ᵀ e3``: ``w``'s down axis in the body (the third row of ``R_w_b``)."""
    w, x, y, z = q
    return 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)


def _yaw(q: list[float]) -> float:
    """Heading ``ψ = atan2(R[1, 0], R[0, 0])`` of ``R_w_b = R_z(ψ) R_y(θ) R_x(φ)``, rad."""
    w, x, y, z = q
    return math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def quat_from_matrix(R: FloatArray) -> list[float]:
    """Unit quaternion ``(w, x, y, z)`` of a rotation matrix (3, 3) (Shepperd's method)."""
    m = [[float(R[i, j]) for j in range(3)] for i in range(3)]
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s]
    elif m[0][0] > m[1][1] and m[0][0] > m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[0][0] - m[1][1] - m[2][2])
        q = [(m[2][1] - m[1][2]) / s, 0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s]
    elif m[1][1] > m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[1][1] - m[0][0] - m[2][2])
        q = [(m[0][2] - m[2][0]) / s, (m[0][1] + m[1][0]) / s, 0.25 * s, (m[1][2] + m[2][1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2][2] - m[0][0] - m[1][1])
        q = [(m[1][0] - m[0][1]) / s, (m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, 0.25 * s]
    n = math.sqrt(sum(c * c for c in q))
    return [c / n for c in q]


def matrix_from_quat(q: list[float]) -> FloatArray:
    """Rotation matrix (3, 3) of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = q
    return np.array(
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    )


def tilt_from_specific_force(f_b: FloatArray, yaw_rad: float) -> list[float]:
    """The attitude whose down axis is the accelerometer's (``R ᵀe3 = −f_b/|f_b|``, the filter's
    start at rest) with heading ``yaw_rad``: quaternion ``(w, x, y, z)`` of ``R_z(ψ) R_y(θ)
    R_x(φ)``, ``φ = atan2(v_y, v_z)``, ``θ = −asin(v_x)``."""
    v = -np.asarray(f_b, dtype=np.float64) / float(np.linalg.norm(f_b))
    phi = math.atan2(float(v[1]), float(v[2]))
    theta = -math.asin(max(-1.0, min(1.0, float(v[0]))))
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return [
        cy * cp * cr + sy * sp * sr,
        cy * cp * sr - sy * sp * cr,
        cy * sp * cr + sy * cp * sr,
        sy * cp * cr - cy * sp * sr,
    ]


class ComplementaryAhrs:
    """Explicit complementary filter of ``R_w_b`` with gyro-bias estimate (module docstring).

    Parameters
    ----------
    gains : AhrsGains
    q0 : list of 4 floats
        Initial attitude, unit quaternion ``(w, x, y, z)`` of ``R_w_b``.
    t0_ns : int
        Time of ``q0``, ns.
    """

    def __init__(self, gains: AhrsGains, q0: list[float], t0_ns: int) -> None:
        self.gains = gains
        self.q = list(q0)
        self.bias = [0.0, 0.0, 0.0]
        self._t: list[int] = [int(t0_ns)]
        self._q: list[list[float]] = [list(q0)]
        self._last_heading_ns: int | None = None

    def update(self, dtheta: tuple[float, float, float], f_b: tuple[float, float, float],
               dt_s: float, t_ns: int) -> None:  # fmt: skip
        """One IMU sample: ``dtheta`` the gyro's delta angle over ``dt_s`` (rad, body, bias
        included), ``f_b`` the specific force at ``t_ns`` (m/s^2, body)."""
        g = self.gains
        fx, fy, fz = f_b
        fn = math.sqrt(fx * fx + fy * fy + fz * fz)
        cx = cy = cz = 0.0
        if fn > 1e-9:
            vx, vy, vz = -fx / fn, -fy / fn, -fz / fn
            hx, hy, hz = _down_in_body(self.q)
            cx, cy, cz = vy * hz - vz * hy, vz * hx - vx * hz, vx * hy - vy * hx
        b = self.bias
        ki, kp = g.tilt_ki_per_s2 * dt_s, g.tilt_kp_per_s * dt_s
        b[0] -= ki * cx
        b[1] -= ki * cy
        b[2] -= ki * cz
        self.q = _qmul_exp(
            self.q,
            dtheta[0] - b[0] * dt_s + kp * cx,
            dtheta[1] - b[1] * dt_s + kp * cy,
            dtheta[2] - b[2] * dt_s + kp * cz,
        )
        self._remember(int(t_ns))

    def heading(self, psi_rad: float, t_frame_ns: int) -> None:
        """A camera heading ``psi_rad`` (rad) of the frame taken at ``t_frame_ns``, applied now:
        its innovation against the filter's yaw at ``t_frame_ns`` (the newest sample at or
        before it) corrects the current attitude about the estimated vertical, with the
        heading gains over the interval since the previous frame (at most 1 s)."""
        t_frame_ns = int(t_frame_ns)
        last, self._last_heading_ns = self._last_heading_ns, t_frame_ns
        if last is None or t_frame_ns <= last:
            return
        T = min((t_frame_ns - last) * 1e-9, 1.0)
        j = bisect.bisect_right(self._t, t_frame_ns) - 1
        q_then = self._q[max(j, 0)]
        e = _wrap(float(psi_rad) - _yaw(q_then))
        hx, hy, hz = _down_in_body(self.q)
        g = self.gains
        ki = g.heading_ki_per_s2 * T * e
        self.bias[0] -= ki * hx
        self.bias[1] -= ki * hy
        self.bias[2] -= ki * hz
        k = min(g.heading_kp_per_s * T, 1.0) * e
        self.q = _qmul_exp(self.q, k * hx, k * hy, k * hz)
        self._q[-1] = list(self.q)

    def _remember(self, t_ns: int) -> None:
        self._t.append(t_ns)
        self._q.append(self.q)
        if self._t[0] < t_ns - 2 * round(HISTORY_S * 1e9):
            cut = bisect.bisect_left(self._t, t_ns - round(HISTORY_S * 1e9))
            del self._t[:cut]
            del self._q[:cut]

    @property
    def R_w_b(self) -> FloatArray:
        """The estimate ``R_w_b`` (3, 3)."""
        return matrix_from_quat(self.q)

    @property
    def bias_radps(self) -> FloatArray:
        """The gyro-bias estimate ``b̂`` (3,), rad/s."""
        return np.array(self.bias)


def heading_from_pad(
    x_norm: FloatArray, points_w: FloatArray, R_w_b: FloatArray, R_b_c: FloatArray
) -> float | None:
    """The body's heading from bearings to pad points, with the tilt of ``R_w_b`` (rad).

    With ``R_w_b = R_z(ψ) T`` (``T`` its tilt, yaw-free) each bearing's direction in ``w`` is
    ``R_z(ψ) r_i``, ``r_i = T R_b_c (x_i, 1)``; the pad points lie on the plane ``z = 0`` of
    ``w`` (the pad frame), so ``X_i,xy = p_xy + h R_2(ψ) q_i`` with ``q_i = r_i,xy / r_i,z``
    (ground coordinates per metre of height ``h`` of the camera above the pad). That is a 2-D
    similarity, solved in closed form from the centred sets: ``ψ = atan2(Σ q̃ × X̃, Σ q̃ · X̃)``.

    Parameters
    ----------
    x_norm : (K, 2)
        Normalized image points of pad features, K ≥ 3.
    points_w : (K, 3)
        Their positions in ``w`` (m; ``z = 0``).
    R_w_b : (3, 3)
        Attitude whose tilt is used (the filter's at the frame).
    R_b_c : (3, 3)
        Camera mount.

    Returns
    -------
    float or None
        ``ψ`` (rad), or ``None`` when a bearing does not point down at the plane or the points
        are degenerate.
    """
    psi = math.atan2(float(R_w_b[1, 0]), float(R_w_b[0, 0]))
    c, s = math.cos(psi), math.sin(psi)
    Rz_T = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    M = Rz_T @ R_w_b @ R_b_c
    r = x_norm @ M[:, :2].T + M[:, 2]
    if x_norm.shape[0] < 3 or not np.all(r[:, 2] > 1e-6):
        return None
    q = r[:, :2] / r[:, 2:3]
    qc = q - q.mean(axis=0)
    Xc = points_w[:, :2] - points_w[:, :2].mean(axis=0)
    dot = float(np.sum(qc * Xc))
    cross = float(np.sum(qc[:, 0] * Xc[:, 1] - qc[:, 1] * Xc[:, 0]))
    if not dot * dot + cross * cross > 1e-18:
        return None
    return math.atan2(cross, dot)
