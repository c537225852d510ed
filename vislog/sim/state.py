"""State and input records of the helicopter simulator.

Frames (``docs/conventions.md``): ``w`` is the pad frame (NED, origin at the pad centre, pad surface
``z = 0``), ``b`` the body frame (FRD); ``q_w = R_w_b q_b + p_w_b``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vislog.geometry.so3 import euler_zyx_from_matrix

FloatArray = NDArray[np.float64]


def _vec(value: object, shape: tuple[int, ...], name: str) -> FloatArray:
    arr = np.array(value, dtype=np.float64)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True)
class Controls:
    """The four inputs of the helicopter model, eq. (11).

    Attributes
    ----------
    T_M_N : float
        Main-rotor thrust, N (along the rotor-disc normal, upward).
    T_T_N : float
        Tail-rotor thrust, N (positive pushes the tail along ``-y_b``).
    a1s_rad : float
        Longitudinal flapping angle, rad (positive tilts the disc aft: nose-up moment).
    b1s_rad : float
        Lateral flapping angle, rad (positive tilts the disc to the right: right-roll moment).
    """

    T_M_N: float
    T_T_N: float
    a1s_rad: float
    b1s_rad: float

    def as_tuple(self) -> tuple[float, float, float, float]:
        """``(T_M_N, T_T_N, a1s_rad, b1s_rad)`` as Python floats."""
        return (float(self.T_M_N), float(self.T_T_N), float(self.a1s_rad), float(self.b1s_rad))

    def as_array(self) -> FloatArray:
        """``(4,)`` array ``[T_M_N, T_T_N, a1s_rad, b1s_rad]``."""
        return np.array(self.as_tuple())


@dataclass(frozen=True, slots=True)
class RigidBodyState:
    """Full simulator state: rigid body plus (optionally) the lagged actuator outputs.

    Attributes
    ----------
    p_w_b : (3,) float64
        Position of the body origin (c.g.) in ``w``, m.
    v_w : (3,) float64
        Velocity ``ṗ_w_b`` expressed in ``w``, m/s.
    R_w_b : (3, 3) float64
        Attitude, body to pad frame, ``R = Rz(ψ) Ry(θ) Rx(φ)``.
    omega_b : (3,) float64
        Body angular velocity, ``hat(ω_b) = R_w_bᵀ Ṙ_w_b``, rad/s.
    u_applied : (4,) float64 or None
        Applied controls ``[T_M_N, T_T_N, a1s_rad, b1s_rad]`` when the actuator lag is on
        (``HelicopterParams.actuator_tau_s > 0``); ``None`` otherwise.
    """

    p_w_b: FloatArray
    v_w: FloatArray
    R_w_b: FloatArray
    omega_b: FloatArray
    u_applied: FloatArray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "p_w_b", _vec(self.p_w_b, (3,), "RigidBodyState.p_w_b"))
        object.__setattr__(self, "v_w", _vec(self.v_w, (3,), "RigidBodyState.v_w"))
        object.__setattr__(self, "R_w_b", _vec(self.R_w_b, (3, 3), "RigidBodyState.R_w_b"))
        object.__setattr__(self, "omega_b", _vec(self.omega_b, (3,), "RigidBodyState.omega_b"))
        if self.u_applied is not None:
            object.__setattr__(
                self, "u_applied", _vec(self.u_applied, (4,), "RigidBodyState.u_applied")
            )

    @property
    def v_b(self) -> FloatArray:
        """Body-frame velocity ``v_b = R_w_bᵀ ṗ_w_b``, m/s."""
        return np.asarray(self.R_w_b.T @ self.v_w)

    @property
    def euler_rad(self) -> FloatArray:
        """Aerospace ZYX angles ``(roll, pitch, yaw)``, rad."""
        return np.asarray(euler_zyx_from_matrix(self.R_w_b))

    def to_vector(self) -> list[float]:
        """Flat state ``[p(3), v(3), R row-major(9), ω(3), u_applied(4, if any)]`` as floats."""
        out = [float(x) for x in self.p_w_b]
        out += [float(x) for x in self.v_w]
        out += [float(x) for x in self.R_w_b.ravel()]
        out += [float(x) for x in self.omega_b]
        if self.u_applied is not None:
            out += [float(x) for x in self.u_applied]
        return out

    @classmethod
    def from_vector(cls, x: list[float] | tuple[float, ...] | FloatArray) -> RigidBodyState:
        """Inverse of :meth:`to_vector`: 18 entries (no lag) or 22 entries (with lag)."""
        a = np.asarray(x, dtype=np.float64)
        if a.shape not in ((18,), (22,)):
            raise ValueError(f"state vector must have 18 or 22 entries, got shape {a.shape}")
        return cls(
            p_w_b=a[0:3],
            v_w=a[3:6],
            R_w_b=a[6:15].reshape(3, 3),
            omega_b=a[15:18],
            u_applied=a[18:22] if a.shape[0] == 22 else None,
        )


@dataclass(frozen=True, slots=True)
class StateDerivative:
    """Time derivative of :class:`RigidBodyState` (eqs. (11)-(13)).

    Attributes
    ----------
    p_dot : (3,) float64
        ``ṗ_w_b = v_w``, m/s.
    v_dot : (3,) float64
        ``p̈ = (1/m) R f_b + g e3``, m/s², in ``w``.
    R_dot : (3, 3) float64
        ``Ṙ = R hat(ω)``, 1/s.
    omega_dot : (3,) float64
        ``ω̇ = J⁻¹ (τ_b − ω × J ω)``, rad/s².
    u_dot : (4,) float64 or None
        Rate of the lagged actuator outputs, per second of each control's unit; ``None`` when
        the lag is off.
    """

    p_dot: FloatArray
    v_dot: FloatArray
    R_dot: FloatArray
    omega_dot: FloatArray
    u_dot: FloatArray | None = None

    def to_vector(self) -> list[float]:
        """Flat derivative in the layout of :meth:`RigidBodyState.to_vector`."""
        out = [float(x) for x in np.concatenate([self.p_dot, self.v_dot, self.R_dot.ravel()])]
        out += [float(x) for x in self.omega_dot]
        if self.u_dot is not None:
            out += [float(x) for x in self.u_dot]
        return out


def tilt_rad(R_w_b: FloatArray) -> float:
    """Angle between the body z axis and the pad normal ``e3``, rad (``arccos(R[2, 2])``)."""
    return math.acos(max(-1.0, min(1.0, float(R_w_b[2, 2]))))
