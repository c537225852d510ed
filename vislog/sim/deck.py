"""Ship-deck motion: a ship under way with heave, roll, pitch, surge, sway and yaw from a sea state.

Model (``docs/simulation.md`` §"Ship deck"; numbers and their sources there):

1. **Waves.** A Pierson-Moskowitz spectrum in its two-parameter (Bretschneider) form,
   ``S(ω) = (5/16) H_s² ω_p⁴ ω⁻⁵ exp(−(5/4)(ω_p/ω)⁴)``, with the significant wave height ``H_s``
   of the WMO sea-state code (midpoints, :data:`SEA_STATE_HS_M`) and the fully developed peak
   ``ω_p = 0.402 √(g/H_s)``. It is cut into ``n_waves`` components over ``[0.5 ω_p, 3 ω_p]``
   (frequencies jittered inside their bins, phases uniform), amplitude ``a_i = √(2 S(ω_i) Δω)``,
   all from a seeded ``numpy.random.Generator``.
2. **Encounter.** The ship sails at ``U`` on heading ``χ``; waves meet it at ``β`` relative to
   the bow (180° = head seas): ``ω_e = |ω − ω² U cos β / g|``.
3. **Responses (RAOs).** Each degree of freedom responds to each component as a damped
   second-order system ``G(ω_e) = 1/(1 − r² + 2iζr)``, ``r = ω_e/ω_n``: heave ``a G_z``, pitch
   ``c_θ k a |cos β| G_θ``, roll ``c_φ k a |sin β| G_φ`` (``k a`` is the wave slope,
   ``k = ω²/g``), surge ``c_x a |cos β| G_z``, sway ``c_y a |sin β| G_φ``, yaw
   ``c_ψ k a |sin 2β| G_θ``; the gains are chosen so that sea state 4 sits near the STANAG 4154
   deck-motion limits (RMS roll 2.5°, pitch 1.5°).
4. **Deck pose.** Ship frame ``S`` (x forward, y starboard, z down):
   ``p_S = U t (cos χ, sin χ, 0) + R_z(χ) (surge, sway, heave)``,
   ``R_S = R_z(χ + yaw) R_y(pitch) R_x(roll)``; the pad (deck frame ``D``) sits at the lever arm
   ``r`` in ``S``: ``p_D = p_S + R_S r``, ``R_D = R_S``.

Everything is a finite sum of sinusoids, so poses, velocities and body rates are closed-form
(:meth:`ShipDeck.sample`). Sea state 0 has no deck model: the static pad of the default scenario.
This module is pure numpy (no scenario import, so :mod:`vislog.sim.scenario` can import it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Significant wave height of WMO sea states 0..6 (midpoint of each code's range), m.
SEA_STATE_HS_M: tuple[float, ...] = (0.0, 0.05, 0.3, 0.875, 1.875, 3.25, 5.0)
#: Highest sea state of the model.
MAX_SEA_STATE = len(SEA_STATE_HS_M) - 1

_G = 9.80665
#: Natural frequency (rad/s) and damping ratio of heave/pitch and of roll [engineering values
#: of a ~60 m patrol vessel].
_WN_HEAVE, _ZETA_HEAVE = 1.0, 0.5
_WN_ROLL, _ZETA_ROLL = 0.6, 0.15
#: RAO gains on the wave slope (pitch, roll, yaw) and elevation (surge, sway), calibrated so that
#: sea state 4 at the default headings gives RMS roll ≈ 2.5°, pitch ≈ 1.5° (STANAG 4154 limits).
_C_PITCH, _C_ROLL, _C_YAW = 0.92, 5.7, 0.1
_C_SURGE, _C_SWAY = 0.1, 0.3


@dataclass(frozen=True, slots=True, kw_only=True)
class DeckConfig:
    """Ship and sea of a deck landing (the ``[deck]`` table of a scenario TOML).

    Attributes
    ----------
    sea_state : int
        WMO sea state 0..6; 0 is the static pad (no deck motion at all).
    ship_speed_mps : float
        Forward speed ``U``, m/s (default 5 kn).
    ship_heading_deg : float
        Heading ``χ`` of the ship in the inertial NED frame, degrees.
    wave_heading_deg : float
        Direction the waves come from relative to the bow, degrees (180 = head seas).
    pad_offset_m : (x, y, z)
        Pad centre in the ship frame (x forward, y starboard, z down), m.
    n_waves : int
        Wave components of the spectrum.
    quiescent_window_s : float
        The final descent starts once the estimated deck tilt has stayed below
        ``quiescent_tilt_deg`` for this long (after ``hover_until_s``), s.
    quiescent_tilt_deg : float
        Tilt threshold of a quiescent period, degrees.
    max_wait_s : float
        Longest wait for a quiescent period after ``hover_until_s``; then the descent starts
        anyway, s.
    """

    sea_state: int = 0
    ship_speed_mps: float = 2.5
    ship_heading_deg: float = 0.0
    wave_heading_deg: float = 150.0
    pad_offset_m: tuple[float, float, float] = (-10.0, 0.0, -2.0)
    n_waves: int = 24
    quiescent_window_s: float = 3.0
    quiescent_tilt_deg: float = 3.5
    max_wait_s: float = 20.0

    def __post_init__(self) -> None:
        for name in ("sea_state", "n_waves"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int):
                raise ValueError(f"key 'deck.{name}': must be an integer, got {v!r}")
        if not 0 <= self.sea_state <= MAX_SEA_STATE:
            raise ValueError(
                f"key 'deck.sea_state': must be 0..{MAX_SEA_STATE}, got {self.sea_state!r}"
            )
        if self.n_waves < 1:
            raise ValueError(f"key 'deck.n_waves': must be >= 1, got {self.n_waves!r}")
        for name in (
            "ship_speed_mps",
            "ship_heading_deg",
            "wave_heading_deg",
            "quiescent_window_s",
            "quiescent_tilt_deg",
            "max_wait_s",
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"key 'deck.{name}': must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        for name in ("quiescent_window_s", "quiescent_tilt_deg", "max_wait_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"key 'deck.{name}': must be >= 0, got {getattr(self, name)!r}")
        try:
            off = tuple(float(x) for x in self.pad_offset_m)
        except (TypeError, ValueError):
            off = ()
        if len(off) != 3 or not all(math.isfinite(x) for x in off):
            raise ValueError(
                f"key 'deck.pad_offset_m': must be 3 finite numbers, got {self.pad_offset_m!r}"
            )
        object.__setattr__(self, "pad_offset_m", off)

    @property
    def moving(self) -> bool:
        """True when the deck moves (sea state above 0)."""
        return self.sea_state > 0


#: Keys of the ``[deck]`` table.
DECK_KEYS: tuple[str, ...] = tuple(f.name for f in fields(DeckConfig))


def deck_config_from_mapping(data: Any) -> DeckConfig:
    """A :class:`DeckConfig` from a ``[deck]`` TOML table; ``ValueError`` names the bad key."""
    if not isinstance(data, dict):
        raise ValueError(f"key 'deck': must be a table, got {data!r}")
    unknown = sorted(set(data) - set(DECK_KEYS))
    if unknown:
        raise ValueError(f"key 'deck.{unknown[0]}': unknown; allowed keys: {', '.join(DECK_KEYS)}")
    kw = dict(data)
    if "pad_offset_m" in kw and not isinstance(kw["pad_offset_m"], list):
        raise ValueError(f"key 'deck.pad_offset_m': must be 3 numbers, got {kw['pad_offset_m']!r}")
    return DeckConfig(**kw)


def pm_spectrum(omega: FloatArray, hs_m: float) -> FloatArray:
    """Pierson-Moskowitz wave spectrum ``S(ω)`` (m² s) for significant height ``hs_m``.

    ``S = (5/16) H_s² ω_p⁴ ω⁻⁵ exp(−1.25 (ω_p/ω)⁴)`` with ``ω_p = 0.402 √(g/H_s)``; its zeroth
    moment is ``H_s²/16``.
    """
    w = np.asarray(omega, dtype=np.float64)
    wp = 0.402 * math.sqrt(_G / hs_m)
    return np.asarray(5.0 / 16.0 * hs_m**2 * wp**4 / w**5 * np.exp(-1.25 * (wp / w) ** 4))


def _second_order(w: FloatArray, wn: float, zeta: float) -> FloatArray:
    r = w / wn
    return np.asarray(1.0 / (1.0 - r * r + 2j * zeta * r))


def _rz(a: FloatArray) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack(
        [np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2
    )


def _ry(a: FloatArray) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack(
        [np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2
    )


def _rx(a: FloatArray) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack(
        [np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2
    )


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class DeckSamples:
    """Deck pose and velocity at times ``t_s`` (the rows of ``deck.csv``).

    Attributes
    ----------
    t_s : (N,) float64
        Times, s.
    p_n_d : (N, 3) float64
        Pad centre in the inertial NED frame ``n``, m.
    R_n_d : (N, 3, 3) float64
        Deck attitude (deck frame to ``n``).
    v_n : (N, 3) float64
        Velocity of the pad centre in ``n``, m/s.
    omega_d : (N, 3) float64
        Angular velocity of the deck in the deck frame (``Ṙ = R [ω]×``), rad/s.
    heave_m, roll_rad, pitch_rad, yaw_rad : (N,) float64
        Ship motions (heave of the ship origin, down positive) and the Euler angles of ``R_S``
        relative to the mean heading.
    """

    t_s: FloatArray
    p_n_d: FloatArray
    R_n_d: FloatArray
    v_n: FloatArray
    omega_d: FloatArray
    heave_m: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    yaw_rad: FloatArray


class ShipDeck:
    """The seeded deck motion of a :class:`DeckConfig` (also a ``PadMotion`` of the scenario).

    Parameters
    ----------
    config : DeckConfig
        Ship, sea state (must be >= 1) and pad lever arm.
    seed : int
        Seed of the wave frequencies and phases (``SeedSequence([seed, 16])``).
    """

    def __init__(self, config: DeckConfig, seed: int) -> None:
        if not config.moving:
            raise ValueError("ShipDeck needs sea_state >= 1 (0 is the static pad)")
        self.config = config
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 16]))
        hs = SEA_STATE_HS_M[config.sea_state]
        wp = 0.402 * math.sqrt(_G / hs)
        n = config.n_waves
        lo, hi = 0.5 * wp, 3.0 * wp
        dw = (hi - lo) / n
        w = lo + (np.arange(n) + rng.uniform(0.0, 1.0, n)) * dw
        phase = rng.uniform(0.0, 2.0 * math.pi, n)
        a = np.sqrt(2.0 * pm_spectrum(w, hs) * dw)
        k = w * w / _G
        beta = math.radians(config.wave_heading_deg)
        U = config.ship_speed_mps
        we = np.abs(w - k * U * math.cos(beta))
        gz = _second_order(we, _WN_HEAVE, _ZETA_HEAVE)
        gr = _second_order(we, _WN_ROLL, _ZETA_ROLL)
        cb, sb, s2b = abs(math.cos(beta)), abs(math.sin(beta)), abs(math.sin(2 * beta))
        # Rows: surge, sway, heave, roll, pitch, yaw (complex responses to unit elevation).
        resp = np.stack(
            [
                _C_SURGE * cb * gz,
                _C_SWAY * sb * gr,
                gz,
                _C_ROLL * sb * k * gr * 1j,
                _C_PITCH * cb * k * gz * 1j,
                _C_YAW * s2b * k * gz * 1j,
            ]
        )
        self.omega_e = we
        self.amp = np.abs(resp) * a  # (6, n)
        self.phase = phase + np.angle(resp)  # (6, n)
        chi = math.radians(config.ship_heading_deg)
        self._chi = chi
        self._u_n = U * np.array([math.cos(chi), math.sin(chi), 0.0])
        self._r = np.asarray(config.pad_offset_m, dtype=np.float64)

    def dof(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The six ship motions and their rates at times ``t_s`` (N,): two (N, 6) arrays.

        Columns ``surge, sway, heave`` (m, m/s) and ``roll, pitch, yaw`` (rad, rad/s).
        """
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        arg = t[:, None, None] * self.omega_e[None, None, :] + self.phase[None, :, :]
        val = np.sum(self.amp * np.sin(arg), axis=-1)
        rate = np.sum(self.amp * self.omega_e * np.cos(arg), axis=-1)
        return val, rate

    def sample(self, t_s: FloatArray) -> DeckSamples:
        """Closed-form deck pose, velocity and body rate at times ``t_s`` (N,) s."""
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        q, qd = self.dof(t)
        roll, pitch, yaw = q[:, 3], q[:, 4], q[:, 5]
        droll, dpitch, dyaw = qd[:, 3], qd[:, 4], qd[:, 5]
        Rh = _rz(np.full_like(t, self._chi))
        R = _rz(self._chi + yaw) @ _ry(pitch) @ _rx(roll)
        sr, cr, sp, cp = np.sin(roll), np.cos(roll), np.sin(pitch), np.cos(pitch)
        # Body rates of R = Rz(ψ) Ry(θ) Rx(φ): p = φ̇ − ψ̇ sθ, q = θ̇ cφ + ψ̇ sφ cθ, r = ψ̇ cφ cθ − θ̇ sφ.
        omega = np.stack(
            [droll - dyaw * sp, dpitch * cr + dyaw * sr * cp, dyaw * cr * cp - dpitch * sr], -1
        )
        p_s = t[:, None] * self._u_n + np.einsum("nij,nj->ni", Rh, q[:, 0:3])
        v_s = self._u_n + np.einsum("nij,nj->ni", Rh, qd[:, 0:3])
        Rr = np.einsum("nij,j->ni", R, self._r)
        p = p_s + Rr
        v = v_s + np.einsum("nij,nj->ni", R, np.cross(omega, self._r))
        return DeckSamples(
            t_s=t, p_n_d=p, R_n_d=R, v_n=v, omega_d=omega, heave_m=q[:, 2], roll_rad=roll,
            pitch_rad=pitch, yaw_rad=yaw,
        )  # fmt: skip

    def state_at(self, t_s: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(p_n_d (3,), R_n_d (3, 3), v_n (3,), omega_d (3,))`` at one time: the same closed
        form as :meth:`sample`, with scalar rotations (fast path of the closed loop)."""
        arg = self.omega_e * float(t_s) + self.phase
        q = (self.amp * np.sin(arg)).sum(axis=1).tolist()
        qd = (self.amp * self.omega_e * np.cos(arg)).sum(axis=1).tolist()
        sr, cr = math.sin(q[3]), math.cos(q[3])
        sp, cp = math.sin(q[4]), math.cos(q[4])
        sy, cy = math.sin(self._chi + q[5]), math.cos(self._chi + q[5])
        R = np.array(
            [
                [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                [-sp, cp * sr, cp * cr],
            ]
        )
        w = np.array(
            [
                qd[3] - qd[5] * sp,
                qd[4] * cr + qd[5] * sr * cp,
                qd[5] * cr * cp - qd[4] * sr,
            ]
        )
        ch, sh = math.cos(self._chi), math.sin(self._chi)
        r = self._r
        p = (
            np.array(
                [
                    self._u_n[0] * t_s + ch * q[0] - sh * q[1],
                    self._u_n[1] * t_s + sh * q[0] + ch * q[1],
                    q[2],
                ]
            )
            + R @ r
        )
        wxr = np.array(
            [w[1] * r[2] - w[2] * r[1], w[2] * r[0] - w[0] * r[2], w[0] * r[1] - w[1] * r[0]]
        )
        v = self._u_n + np.array([ch * qd[0] - sh * qd[1], sh * qd[0] + ch * qd[1], qd[2]])
        return p, R, v + R @ wxr, w

    def pose(self, t_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(p_n_d (3,), R_n_d (3, 3), v_n (3,))`` at one time (the ``PadMotion`` protocol)."""
        p, R, v, _ = self.state_at(t_s)
        return p, R, v

    def rms(self) -> dict[str, float]:
        """RMS of the ship motions (exact for the sum of sinusoids): heave (m), heave rate (m/s),
        roll and pitch (degrees), and the pad's vertical speed from heave, roll and pitch (m/s,
        small-angle)."""
        a, w = self.amp, self.omega_e
        x, y = self._r[0], self._r[1]

        def r(v: FloatArray) -> float:
            return float(np.sqrt(0.5 * np.sum(v * v)))

        # Small-angle pad heave rate: ż + ẏ... = ḣ − x θ̇ + y φ̇ (complex sum over components).
        c = self.amp * np.exp(1j * self.phase) * (1j * w)
        pad_rate = c[2] - x * c[4] + y * c[3]
        return {
            "heave_m": r(a[2]),
            "heave_rate_mps": r(a[2] * w),
            "roll_deg": math.degrees(r(a[3])),
            "pitch_deg": math.degrees(r(a[4])),
            "pad_vertical_speed_mps": float(np.sqrt(0.5 * np.sum(np.abs(pad_rate) ** 2))),
        }


def build_deck(config: DeckConfig | None, seed: int) -> ShipDeck | None:
    """The deck model of ``config`` seeded with ``seed``; ``None`` for no config or sea state 0."""
    if config is None or not config.moving:
        return None
    return ShipDeck(config, seed)
