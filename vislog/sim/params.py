"""Physical parameters of the simulated helicopter (``HelicopterParams``), SI units.

The default set is the Gavrilets X-Cell 60 set; ``docs/simulation.md`` §2 lists every value with
its source. Every field names its unit in its suffix and states its source and how sure the value
is:

- **[S]** taken from a named source (RobotZoo.jl ``src/helicopter.jl``, citing Gavrilets 2015,
  *Handbook of Unmanned Aerial Vehicles*);
- **[E]** an engineering estimate (momentum / blade-element theory, or chosen for the simulator);
- **[R]** a remembered value that was not verified in any source.

No Koo-Sastry / Yamaha R-50 set was found in a verifiable source, so none is shipped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Standard gravity, m/s².
G_MPS2 = 9.81

#: Default landing-gear contact points in the body frame (FRD), m: the four skid ends, 0.30 m
#: below the c.g., skids 0.50 m long and 0.40 m apart. [E] (X-Cell class airframe).
DEFAULT_GEAR_POINTS_B_M: tuple[tuple[float, float, float], ...] = (
    (0.25, -0.20, 0.30),
    (0.25, 0.20, 0.30),
    (-0.25, -0.20, 0.30),
    (-0.25, 0.20, 0.30),
)


@dataclass(frozen=True, slots=True, kw_only=True)
class HelicopterParams:
    """Rigid-body, rotor and limit parameters of the helicopter model (eqs. (11)-(13)).

    Attributes
    ----------
    mass_kg : float
        Mass ``m``. 8.2 kg [S: RobotZoo.jl / Gavrilets].
    Ixx_kgm2, Iyy_kgm2, Izz_kgm2 : float
        Principal moments of inertia about the body axes (FRD). 0.18, 0.34, 0.28 kg m²
        [S: RobotZoo.jl / Gavrilets].
    Ixz_kgm2 : float
        Product of inertia ``∫ x z dm`` (inertia matrix entry ``-Ixz``). 0 [S: diagonal in
        Gavrilets; a second X-Cell model has 0.046 kg m²].
    g_mps2 : float
        Gravity, 9.81 m/s².
    h_M_m, l_M_m, y_M_m : float
        Main-rotor hub position relative to the c.g.: ``r_M = (-l_M, y_M, -h_M)`` in ``b``, m.
        ``h_M`` = 0.235 m above the c.g. [S: Gavrilets]; ``l_M = y_M = 0`` [S: implicit].
    l_T_m, h_T_m : float
        Tail-rotor hub position ``r_T = (-l_T, 0, -h_T)`` in ``b``, m. 0.91 m aft, 0.08 m up
        [S: Gavrilets].
    K_a_Nm_per_rad, K_b_Nm_per_rad : float
        Hub flapping stiffness ``∂M_M/∂a1s`` and ``∂R_M/∂b1s``, N m/rad. 54 N m/rad [R: Gavrilets
        K_β; a Prouty-formula cross-check with a second X-Cell's blade data gives 42 N m/rad].
    C_MQ, D_MQ_Nm : float
        Main-rotor torque ``Q_M = C_MQ T_M^1.5 + D_MQ``. ``C_MQ`` = 0.0032 N^-0.5 m (momentum
        theory, κ = 1.15) and ``D_MQ`` = 1.75 N m (profile torque, σ ≈ 0.048, C_d0 = 0.01) [E];
        uncertain by a factor of about 3 (RobotZoo uses a constant 14.7 N m).
    C_TQ, D_TQ_Nm : float
        Tail-rotor torque ``Q_T = C_TQ |T_T|^1.5 + D_TQ``: 0.0041 N^-0.5 m, 0.011 N m [E].
    rotor_direction : int
        +1: main rotor turns clockwise seen from above (tail thrust along -y_b, the signs of
        ``docs/simulation.md``); -1: counter-clockwise (Prouty's signs on the ``Q_M`` terms).
    flap_max_rad : float
        Limit on ``|a1s|`` and ``|b1s|``, 0.25 rad [E].
    T_M_max_N : float
        Upper limit of the main-rotor thrust (lower limit 0): 2.5 m g [E].
    T_T_min_N, T_T_max_N : float
        Tail-rotor thrust limits, -20 N and 30 N [E].
    actuator_tau_s : float
        Time constant of a first-order lag between the commanded and the applied controls (all
        four: ``T_M, T_T, a1s, b1s``; rotor flapping plus servo). 0 (default) switches the lag
        off, as in the paper's model, where the controls act directly; 0.05 s is the suggested
        realistic value [E] (servo bandwidth ≈ 38 rad/s, DanIsraelMalta/Helicopter-Simulation).
    gear_points_b_m : tuple of (x, y, z) tuples
        Landing-gear contact points in ``b`` (FRD), m; touchdown is the first time one of them
        reaches the pad plane [E].
    rotor_radius_m : float
        Main-rotor radius ``R``, 0.775 m [S: RobotZoo.jl / Gavrilets]; sets the ground effect.
    air_density_kgpm3 : float
        Air density ``ρ``, 1.204 kg/m³ [S: RobotZoo.jl / Gavrilets].
    fuselage_area_m2 : (S_x, S_y, S_z)
        Fuselage drag areas along the body axes for the relative wind,
        ``F_i = −½ ρ S_i v_i |v|``: 0.1, 0.22, 0.15 m² [R: Gavrilets, Mettler & Feron 2001,
        X-Cell 60].
    """

    mass_kg: float = 8.2
    Ixx_kgm2: float = 0.18
    Iyy_kgm2: float = 0.34
    Izz_kgm2: float = 0.28
    Ixz_kgm2: float = 0.0
    g_mps2: float = G_MPS2
    h_M_m: float = 0.235
    l_M_m: float = 0.0
    y_M_m: float = 0.0
    l_T_m: float = 0.91
    h_T_m: float = 0.08
    K_a_Nm_per_rad: float = 54.0
    K_b_Nm_per_rad: float = 54.0
    C_MQ: float = 0.0032
    D_MQ_Nm: float = 1.75
    C_TQ: float = 0.0041
    D_TQ_Nm: float = 0.011
    rotor_direction: int = 1
    flap_max_rad: float = 0.25
    T_M_max_N: float = 2.5 * 8.2 * G_MPS2
    T_T_min_N: float = -20.0
    T_T_max_N: float = 30.0
    actuator_tau_s: float = 0.0
    gear_points_b_m: tuple[tuple[float, float, float], ...] = DEFAULT_GEAR_POINTS_B_M
    rotor_radius_m: float = 0.775
    air_density_kgpm3: float = 1.204
    fuselage_area_m2: tuple[float, float, float] = (0.1, 0.22, 0.15)

    def __post_init__(self) -> None:
        positive = ("mass_kg", "Ixx_kgm2", "Iyy_kgm2", "Izz_kgm2", "flap_max_rad", "T_M_max_N")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"HelicopterParams.{name} must be finite and > 0, got {value}")
        for name in ("K_a_Nm_per_rad", "K_b_Nm_per_rad", "C_MQ", "D_MQ_Nm", "C_TQ", "D_TQ_Nm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"HelicopterParams.{name} must be finite and >= 0, got {value}")
        if self.rotor_direction not in (1, -1):
            raise ValueError(
                f"HelicopterParams.rotor_direction must be +1 or -1, got {self.rotor_direction}"
            )
        if not self.T_T_min_N < self.T_T_max_N:
            raise ValueError("HelicopterParams.T_T_min_N must be < T_T_max_N")
        if not (math.isfinite(self.actuator_tau_s) and self.actuator_tau_s >= 0.0):
            raise ValueError(
                f"HelicopterParams.actuator_tau_s must be >= 0 (0 = no lag), got {self.actuator_tau_s}"
            )
        if self.Ixx_kgm2 * self.Izz_kgm2 <= self.Ixz_kgm2**2:
            raise ValueError("HelicopterParams: inertia matrix is not positive definite")
        if len(self.gear_points_b_m) == 0 or any(len(p) != 3 for p in self.gear_points_b_m):
            raise ValueError(
                "HelicopterParams.gear_points_b_m must be a non-empty tuple of (x, y, z)"
            )

    @property
    def inertia_kgm2(self) -> FloatArray:
        """Inertia matrix ``J`` (3, 3) about the c.g. in ``b``, kg m²."""
        return np.array(
            [
                [self.Ixx_kgm2, 0.0, -self.Ixz_kgm2],
                [0.0, self.Iyy_kgm2, 0.0],
                [-self.Ixz_kgm2, 0.0, self.Izz_kgm2],
            ]
        )

    @property
    def weight_N(self) -> float:
        """``m g``, N."""
        return self.mass_kg * self.g_mps2

    @property
    def lag_enabled(self) -> bool:
        """Whether the first-order actuator lag is on (``actuator_tau_s > 0``)."""
        return self.actuator_tau_s > 0.0

    @property
    def gear_points_array_b_m(self) -> FloatArray:
        """Landing-gear contact points ``(K, 3)`` in ``b``, m."""
        return np.asarray(self.gear_points_b_m, dtype=np.float64).reshape(-1, 3)
