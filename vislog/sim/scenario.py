"""Landing scenario (defaults: the paper's Fig. 4) and its TOML loader.

Fig. 4 of Shakernia et al. (CDC 1999) starts the helicopter ``(2, 1, 5)`` m away from the desired
landing configuration, read here as "5 m higher" in NED: start ``p_d + (2, 1, −5)`` with heading
0.4 rad, at rest in hover trim. The reference blends smoothly to ``p_d = (0, 0, −2)``, ``ψ_d = 0``
over ``approach_s`` = 12 s, hovers until ``hover_until_s`` = 18 s, then ramps (over
``descent_ramp_s``) into a 0.4 m/s descent that continues until the landing gear touches the pad.

A TOML scenario file holds any subset of the fields of :class:`Scenario` as top-level keys; see
``docs/simulation.md`` for an example. A moving pad (ship deck) enters through
:attr:`Scenario.pad_motion` (a :class:`PadMotion`; code only, not TOML).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from vislog.errors import ConfigError
from vislog.sim.attitude_margin import no_lag_phase_margin_deg
from vislog.sim.deck import DeckConfig, deck_config_from_mapping
from vislog.sim.reference_path import BlendTerm, CompositePath, RampTerm

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]

#: Values of :attr:`Scenario.vision`: projected points plus noise, or rendered images whose
#: features the video front end finds (``docs/simulation-vision.md``, section 7).
VISION_MODES = ("points", "images")


#: Gyro white noise density, rad/s/sqrt(Hz): the ADIS16448 datasheet's rate noise density,
#: 0.0135 deg/s/sqrt(Hz) (``docs/simulation.md`` §9, "IMU").
GYRO_NOISE_RAD_S_RTHZ = 0.0135 * math.pi / 180.0
#: Gyro bias random walk, rad/s^2/sqrt(Hz): Kalibr's example IMU file for the ADIS16448
#: (a datasheet gives no rate random walk; ``docs/simulation.md`` §9, "IMU").
GYRO_BIAS_RW_RAD_S2_RTHZ = 4.0e-6
#: Accelerometer white noise density, m/s^2/sqrt(Hz): the ADIS16448 datasheet's 0.23 mg/sqrt(Hz).
ACCEL_NOISE_MPS2_RTHZ = 0.23e-3 * 9.80665
#: Accelerometer bias random walk, m/s^3/sqrt(Hz): Kalibr's example IMU file for the ADIS16448.
ACCEL_BIAS_RW_MPS3_RTHZ = 2.0e-4
#: Values of :attr:`Scenario.imu_attitude`: the ``imu`` observer's attitude from its complementary
#: filter on the gyro, the accelerometer and the camera's heading
#: (:mod:`vislog.sim.observers.ahrs`), or the truth with a white error (an ideal AHRS).
IMU_ATTITUDE_MODES = ("filter", "ideal")
#: Values of :attr:`Scenario.kalman_attitude`: the ``kalman`` observer's attitude and rates from
#: each frame's vision estimate, or from its filter on the commanded moments
#: (:mod:`vislog.sim.observers.attitude_model`).
KALMAN_ATTITUDE_MODES = ("vision", "model")
#: Values of :attr:`Scenario.kalman_position`: the ``kalman`` observer's position filter with
#: white acceleration alone, or with the commanded thrust's acceleration as its known input
#: (needs ``kalman_attitude = "model"``).
KALMAN_POSITION_MODES = ("constant_velocity", "model")
#: Default gains of that filter (``docs/simulation.md`` §9, "IMU"): tilt from the accelerometer
#: ``k_P`` 1/s, ``k_I`` 1/s^2; heading from the camera ``k_P`` 1/s, ``k_I`` 1/s^2.
AHRS_TILT_KP_PER_S = 0.1
AHRS_TILT_KI_PER_S2 = 0.0025
AHRS_HEADING_KP_PER_S = 0.5
AHRS_HEADING_KI_PER_S2 = 0.02
#: Values of :attr:`Scenario.attitude_gains`: the given bandwidths as they are, or the roll/pitch
#: bandwidth lowered until the linearised roll loop keeps ``attitude_phase_margin_deg`` with the
#: actuator lags and the camera delay (:mod:`vislog.sim.attitude_design`).
ATTITUDE_GAIN_MODES = ("fixed", "lag_aware")


class PadMotion(Protocol):
    """Pose of a moving pad (e.g. a ship deck) in the world frame ``w`` at time ``t_s``.

    ``p_w_pad`` (3,) m and ``R_w_pad`` (3, 3) place the pad frame (pad surface ``z = 0``) in
    ``w``; ``v_w_pad`` (3,) m/s is the velocity of the pad centre. The closed loop uses it for the
    contact test and the relative touchdown speed. Only the static pad (``None``) is exercised by
    the shipped scenarios.
    """

    def pose(self, t_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(p_w_pad, R_w_pad, v_w_pad)`` at ``t_s``."""
        ...


@dataclass(frozen=True, slots=True, kw_only=True)
class Scenario:
    """Closed-loop landing scenario.

    Attributes
    ----------
    p_d_m : (x, y, z)
        Desired landing configuration (hover point before the descent) in ``w``, m.
    psi_d_rad : float
        Desired heading, rad.
    start_offset_m : (x, y, z)
        Start position relative to ``p_d_m``, m (``z < 0`` is higher).
    psi0_rad : float
        Initial heading, rad.
    approach_s : float
        Duration of the smooth approach blend from the start to ``p_d_m``, s.
    hover_until_s : float
        Time the descent starts, s (``≥ approach_s``).
    descent_rate_mps : float
        Final descent speed (down), m/s.
    descent_ramp_s : float
        Duration of the smooth ramp from hover into the descent, s.
    trajectory_order : int
        Smooth-step order of the blends: 5 (minimum jerk) or 7 (minimum snap).
    duration_s : float
        Simulated time limit, s (the run stops earlier at touchdown).
    physics_hz, control_hz, camera_hz : float
        RK4 rate, controller rate (a divisor of the physics rate) and camera / recording rate.
    noise_px : float
        Pixel noise std of the simulated feature points (vision side).
    flow_noise_pxps : float
        Noise std of the simulated image velocities, px/s (default 2 px per 1/30 s frame).
    dropout_prob : float
        Probability that a camera frame yields no estimate (vision side), in [0, 1).
    seed : int
        Seed of the ``numpy.random.Generator`` of all noise.
    camera_f_px : float
        Focal length of the simulated down-looking camera, px (vision side).
    image_width_px, image_height_px : int
        Image size of the simulated camera, px (vision side).
    pad_motion : PadMotion or None
        Moving-pad hook (ship deck); ``None`` is the static pad at the origin of ``w``.
    deck : DeckConfig or None
        Ship-deck landing (:mod:`vislog.sim.deck`; TOML ``[deck]`` table or ``deck_sea_state``);
        ``None`` or sea state 0 is the static pad. Positions are then read in the deck frame.
    vision : {"points", "images"}
        What the vision observers measure (:data:`VISION_MODES`): ``"points"`` projects the pad
        features and adds noise (:class:`vislog.sim.camera_sim.CameraSim`); ``"images"`` renders
        each camera frame and finds its features with the video front end (a measurement
        source wired from a layer above the core: :mod:`vislog.video.sim_camera`).

    The flight conditions (``docs/simulation.md`` §9; every default is the paper's setup: calm
    air, instantaneous controls, no camera delay):

    wind_speed_mps, wind_from_deg : float
        Mean wind, m/s (at most :data:`MAX_WIND_MPS`), and the direction it blows FROM,
        degrees clockwise from north (``w``'s x axis).
    turbulence : str
        Dryden turbulence level: ``none``, ``light``, ``moderate`` or ``severe``
        (:mod:`vislog.sim.air`).
    gust_mps, gust_start_s, gust_length_m : float
        1-cosine gust along the mean wind: amplitude (m/s), start time (s), gust length ``d_m``
        (m).
    ground_effect : bool
        Cheeseman-Bennett ground effect on the main-rotor thrust near the pad.
    camera_latency_s : float
        Delay from the end of a frame's exposure to its estimate reaching the controller, s.
    exposure_s : float
        Exposure time, s (less than a frame period): the frame sees the state at mid-exposure.
    servo_tau_s, servo_speed_s_per_60deg : float
        Collective and cyclic servos: lag time constant (s; 0 = off) and slew (s per 60°).
    rotor_thrust_tau_s, flapping_tau_s : float
        Lag of the main-rotor thrust and of the flapping behind their servos, s (0 = off).
    imu_rate_hz : float
        Output rate of the ``imu`` observer's IMU, Hz (at most ``physics_hz``).
    gyro_noise_rad_s_rthz, gyro_bias_rw_rad_s2_rthz : float
        Its gyro's white noise density (rad/s/sqrt(Hz)) and bias random walk
        (rad/s^2/sqrt(Hz)); defaults from the ADIS16448 (``docs/simulation.md`` §9, "IMU").
    accel_noise_mps2_rthz, accel_bias_rw_mps3_rthz : float
        Its accelerometer's white noise density (m/s^2/sqrt(Hz)) and bias random walk
        (m/s^3/sqrt(Hz)), likewise.
    imu_attitude : {"filter", "ideal"}
        Where the ``imu`` observer's attitude comes from (:data:`IMU_ATTITUDE_MODES`).
    kalman_attitude : {"vision", "model"}
        Where the ``kalman`` observer's attitude and rates come from
        (:data:`KALMAN_ATTITUDE_MODES`): each frame's vision estimate, or a filter of them whose
        process model is the rotation driven by the commanded moments.
    kalman_position : {"constant_velocity", "model"}
        The ``kalman`` observer's position filter (:data:`KALMAN_POSITION_MODES`): white
        acceleration, or the commanded thrust's acceleration plus white acceleration (with
        ``kalman_attitude = "model"`` only).
    ahrs_tilt_kp_per_s, ahrs_tilt_ki_per_s2, ahrs_heading_kp_per_s, ahrs_heading_ki_per_s2 : float
        That filter's gains: proportional (1/s) and integral (1/s^2) of the accelerometer's tilt
        and of the camera's heading corrections (:class:`vislog.sim.observers.ahrs.AhrsGains`).
    attitude_gains : {"fixed", "lag_aware"}
        How the attitude loop's gains are set (:data:`ATTITUDE_GAIN_MODES`,
        :mod:`vislog.sim.attitude_design`): ``fixed`` flies the bandwidths below as given (the
        defaults are the paper's gains); ``lag_aware`` lowers the roll/pitch bandwidth until the
        linearised roll loop keeps ``attitude_phase_margin_deg``.
    attitude_wn_radps, attitude_wn_yaw_radps : float
        Attitude-loop natural frequency of roll and pitch, and of yaw, rad/s (``lag_aware``: the
        largest roll/pitch value it may pick).
    attitude_zeta : float
        Attitude-loop damping ratio.
    attitude_phase_margin_deg : float
        Phase margin ``lag_aware`` keeps, deg: above 0 and below the loop's margin without
        lags or delays, :func:`vislog.sim.attitude_margin.no_lag_phase_margin_deg` (69.9 deg
        at ``attitude_zeta = 0.8``), which a small enough ω_n always reaches.
    """

    p_d_m: Vec3 = (0.0, 0.0, -2.0)
    psi_d_rad: float = 0.0
    start_offset_m: Vec3 = (2.0, 1.0, -5.0)
    psi0_rad: float = 0.4
    approach_s: float = 12.0
    hover_until_s: float = 18.0
    descent_rate_mps: float = 0.4
    descent_ramp_s: float = 1.0
    trajectory_order: int = 7
    duration_s: float = 30.0
    physics_hz: float = 1000.0
    control_hz: float = 100.0
    camera_hz: float = 30.0
    noise_px: float = 2.0
    flow_noise_pxps: float = 60.0
    dropout_prob: float = 0.0
    seed: int = 0
    camera_f_px: float = 400.0
    image_width_px: int = 640
    image_height_px: int = 480
    pad_motion: PadMotion | None = None
    deck: DeckConfig | None = None
    vision: str = "points"
    wind_speed_mps: float = 0.0
    wind_from_deg: float = 0.0
    turbulence: str = "none"
    gust_mps: float = 0.0
    gust_start_s: float = 20.0
    gust_length_m: float = 20.0
    ground_effect: bool = False
    camera_latency_s: float = 0.0
    exposure_s: float = 0.0
    servo_tau_s: float = 0.0
    servo_speed_s_per_60deg: float = 0.10
    rotor_thrust_tau_s: float = 0.0
    flapping_tau_s: float = 0.0
    imu_rate_hz: float = 200.0
    gyro_noise_rad_s_rthz: float = GYRO_NOISE_RAD_S_RTHZ
    gyro_bias_rw_rad_s2_rthz: float = GYRO_BIAS_RW_RAD_S2_RTHZ
    accel_noise_mps2_rthz: float = ACCEL_NOISE_MPS2_RTHZ
    accel_bias_rw_mps3_rthz: float = ACCEL_BIAS_RW_MPS3_RTHZ
    imu_attitude: str = "filter"
    kalman_attitude: str = "vision"
    kalman_position: str = "constant_velocity"
    ahrs_tilt_kp_per_s: float = AHRS_TILT_KP_PER_S
    ahrs_tilt_ki_per_s2: float = AHRS_TILT_KI_PER_S2
    ahrs_heading_kp_per_s: float = AHRS_HEADING_KP_PER_S
    ahrs_heading_ki_per_s2: float = AHRS_HEADING_KI_PER_S2
    attitude_gains: str = "fixed"
    attitude_wn_radps: float = 8.0
    attitude_wn_yaw_radps: float = 4.0
    attitude_zeta: float = 0.8
    attitude_phase_margin_deg: float = 20.0

    def __post_init__(self) -> None:
        if self.vision not in VISION_MODES:
            raise ValueError(
                f"key 'vision': must be one of {', '.join(VISION_MODES)}, got {self.vision!r}"
            )
        _check_conditions(self)
        for name in ("p_d_m", "start_offset_m"):
            value = getattr(self, name)
            try:
                vec = tuple(float(x) for x in value)
            except (TypeError, ValueError):
                raise ValueError(f"key '{name}': must be 3 numbers, got {value!r}") from None
            if len(vec) != 3 or not all(math.isfinite(x) for x in vec):
                raise ValueError(f"key '{name}': must be 3 finite numbers, got {value!r}")
            object.__setattr__(self, name, vec)
        for name in (
            "psi_d_rad",
            "psi0_rad",
            "approach_s",
            "hover_until_s",
            "descent_rate_mps",
            "descent_ramp_s",
            "duration_s",
            "physics_hz",
            "control_hz",
            "camera_hz",
            "noise_px",
            "flow_noise_pxps",
            "dropout_prob",
            "camera_f_px",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"key '{name}': must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"key '{name}': must be finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("trajectory_order", "seed", "image_width_px", "image_height_px"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"key '{name}': must be an integer, got {value!r}")
        positive = (
            "approach_s",
            "descent_rate_mps",
            "descent_ramp_s",
            "duration_s",
            "physics_hz",
            "control_hz",
            "camera_hz",
            "camera_f_px",
            "image_width_px",
            "image_height_px",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"key '{name}': must be > 0, got {getattr(self, name)!r}")
        for name in ("noise_px", "flow_noise_pxps"):
            if getattr(self, name) < 0:
                raise ValueError(f"key '{name}': must be >= 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.dropout_prob < 1.0:
            raise ValueError(f"key 'dropout_prob': must be in [0, 1), got {self.dropout_prob!r}")
        if self.seed < 0:
            raise ValueError(f"key 'seed': must be >= 0, got {self.seed!r}")
        if self.trajectory_order not in (5, 7):
            raise ValueError(
                f"key 'trajectory_order': must be 5 or 7, got {self.trajectory_order!r}"
            )
        if self.hover_until_s < self.approach_s:
            raise ValueError(
                f"key 'hover_until_s': must be >= approach_s ({self.approach_s}), "
                f"got {self.hover_until_s!r}"
            )
        dt_ns = 1e9 / self.physics_hz
        if abs(dt_ns - round(dt_ns)) > 1e-6:
            raise ValueError(
                f"key 'physics_hz': 1e9 / physics_hz must be a whole number of ns, "
                f"got {self.physics_hz!r}"
            )
        ratio = self.physics_hz / self.control_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"key 'control_hz': must divide physics_hz ({self.physics_hz}), "
                f"got {self.control_hz!r}"
            )
        if self.camera_hz > self.physics_hz:
            raise ValueError(
                f"key 'camera_hz': must be <= physics_hz ({self.physics_hz}), got {self.camera_hz!r}"
            )
        if self.imu_rate_hz > self.physics_hz:
            raise ValueError(
                f"key 'imu_rate_hz': must be <= physics_hz ({self.physics_hz}), "
                f"got {self.imu_rate_hz!r}"
            )
        if self.exposure_s >= 1.0 / self.camera_hz:
            raise ValueError(
                f"key 'exposure_s': must be shorter than a frame (1 / camera_hz = "
                f"{1.0 / self.camera_hz:.4g} s), got {self.exposure_s!r}"
            )

    @property
    def start_p_w_b(self) -> FloatArray:
        """Start position ``p_d + start_offset`` (3,) in ``w``, m."""
        return np.add(self.p_d_m, self.start_offset_m)

    @property
    def physics_dt_ns(self) -> int:
        """Physics step, ns."""
        return round(1e9 / self.physics_hz)

    @property
    def control_every(self) -> int:
        """Physics steps per control step."""
        return round(self.physics_hz / self.control_hz)

    def reference(self) -> CompositePath:
        """The reference path of the flat outputs: approach blend, hover, smooth descent."""
        p0 = self.start_p_w_b
        return CompositePath(
            p0_m=p0,
            psi0_rad=self.psi0_rad,
            terms=(
                BlendTerm(
                    t0_s=0.0,
                    duration_s=self.approach_s,
                    delta_p_m=np.asarray(self.p_d_m) - p0,
                    delta_psi_rad=self.psi_d_rad - self.psi0_rad,
                    order=self.trajectory_order,
                ),
                RampTerm(
                    t0_s=self.hover_until_s,
                    duration_s=self.descent_ramp_s,
                    velocity_mps=np.array([0.0, 0.0, self.descent_rate_mps]),
                    order=self.trajectory_order,
                ),
            ),
        )


#: Largest mean wind (and wind plus gust) the model is stated for, m/s: advance ratio
#: ``V / (Ω R) ≤ 0.1`` of the X-Cell rotor (ΩR ≈ 129 m/s), below which the model's neglect of
#: blade flapping with airspeed and of translational lift holds [E].
MAX_WIND_MPS = 12.0
#: Largest camera latency accepted, s (a late estimate is still a frame, not a stall).
MAX_CAMERA_LATENCY_S = 1.0
#: Turbulence levels (:data:`vislog.sim.air.TURBULENCE_LEVELS`).
TURBULENCE_LEVELS = ("none", "light", "moderate", "severe")
#: The flight-condition keys (``docs/simulation.md`` §9), in their documented order.
CONDITION_KEYS = (
    "wind_speed_mps",
    "wind_from_deg",
    "turbulence",
    "gust_mps",
    "gust_start_s",
    "gust_length_m",
    "ground_effect",
    "camera_latency_s",
    "exposure_s",
    "servo_tau_s",
    "servo_speed_s_per_60deg",
    "rotor_thrust_tau_s",
    "flapping_tau_s",
    "imu_rate_hz",
    "gyro_noise_rad_s_rthz",
    "gyro_bias_rw_rad_s2_rthz",
    "accel_noise_mps2_rthz",
    "accel_bias_rw_mps3_rthz",
    "imu_attitude",
    "kalman_attitude",
    "kalman_position",
    "ahrs_tilt_kp_per_s",
    "ahrs_tilt_ki_per_s2",
    "ahrs_heading_kp_per_s",
    "ahrs_heading_ki_per_s2",
    "attitude_gains",
    "attitude_wn_radps",
    "attitude_wn_yaw_radps",
    "attitude_zeta",
    "attitude_phase_margin_deg",
)


#: The condition keys whose value is one of a few names (``_check_conditions``).
_CHOICE_KEYS = {
    "turbulence": TURBULENCE_LEVELS,
    "imu_attitude": IMU_ATTITUDE_MODES,
    "kalman_attitude": KALMAN_ATTITUDE_MODES,
    "kalman_position": KALMAN_POSITION_MODES,
    "attitude_gains": ATTITUDE_GAIN_MODES,
}


def _check_conditions(sc: Scenario) -> None:
    """Validate the flight-condition fields (errors name the key; ``ValueError``)."""
    for name in CONDITION_KEYS:
        value = getattr(sc, name)
        if name in _CHOICE_KEYS:
            if value not in _CHOICE_KEYS[name]:
                raise ValueError(
                    f"key '{name}': must be one of {', '.join(_CHOICE_KEYS[name])}, got {value!r}"
                )
            continue
        if name == "ground_effect":
            if not isinstance(value, bool):
                raise ValueError(f"key 'ground_effect': must be true or false, got {value!r}")
            continue
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"key '{name}': must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"key '{name}': must be finite, got {value!r}")
        if name != "wind_from_deg" and value < 0:
            raise ValueError(f"key '{name}': must be >= 0, got {value!r}")
        object.__setattr__(sc, name, float(value))
    if sc.kalman_position == "model" and sc.kalman_attitude != "model":
        raise ValueError(
            "key 'kalman_position': 'model' rotates the commanded thrust by the attitude "
            'filter\'s attitude: it needs kalman_attitude = "model", got '
            f"{sc.kalman_attitude!r}"
        )
    for name in (
        "gust_length_m",
        "servo_speed_s_per_60deg",
        "imu_rate_hz",
        "attitude_wn_radps",
        "attitude_wn_yaw_radps",
        "attitude_zeta",
        "attitude_phase_margin_deg",
    ):
        if not getattr(sc, name) > 0:
            raise ValueError(f"key '{name}': must be > 0, got {getattr(sc, name)!r}")
    for name in ("wind_speed_mps", "gust_mps"):
        if getattr(sc, name) > MAX_WIND_MPS:
            raise ValueError(
                f"key '{name}': {getattr(sc, name)} m/s is above the {MAX_WIND_MPS} m/s the "
                "helicopter model is stated for (docs/simulation.md section 9)"
            )
    if sc.wind_speed_mps + sc.gust_mps > MAX_WIND_MPS:
        raise ValueError(
            f"key 'gust_mps': wind_speed_mps + gust_mps = {sc.wind_speed_mps + sc.gust_mps} m/s "
            f"is above the {MAX_WIND_MPS} m/s the helicopter model is stated for"
        )
    reachable = no_lag_phase_margin_deg(sc.attitude_zeta)
    if not sc.attitude_phase_margin_deg < reachable:
        raise ValueError(
            f"key 'attitude_phase_margin_deg': must be below {reachable:.1f} deg, the attitude "
            f"loop's margin without lags or delays at attitude_zeta = {sc.attitude_zeta:g} "
            f"(docs/simulation.md section 9), got {sc.attitude_phase_margin_deg!r}"
        )
    if sc.camera_latency_s > MAX_CAMERA_LATENCY_S:
        raise ValueError(
            f"key 'camera_latency_s': must be <= {MAX_CAMERA_LATENCY_S} s, "
            f"got {sc.camera_latency_s!r}"
        )


def has_plant_conditions(sc: Scenario) -> bool:
    """Whether the plant differs from the paper's (air, ground effect, servos or rotor lag)."""
    return (
        sc.wind_speed_mps > 0.0
        or sc.turbulence != "none"
        or sc.gust_mps > 0.0
        or sc.ground_effect
        or sc.servo_tau_s > 0.0
        or sc.rotor_thrust_tau_s > 0.0
        or sc.flapping_tau_s > 0.0
    )


#: The air keys of :data:`CONDITION_KEYS` (wind, turbulence, gusts, ground effect): modelled
#: over the static pad only; over a ship's deck the air is its airwake (docs/simulation.md §9).
AIR_KEYS = (
    "wind_speed_mps",
    "wind_from_deg",
    "turbulence",
    "gust_mps",
    "gust_start_s",
    "gust_length_m",
    "ground_effect",
)


def air_key_set(sc: Scenario) -> str | None:
    """The first of :data:`AIR_KEYS` that differs from the default, ``None`` if none does."""
    base = Scenario()
    return next((k for k in AIR_KEYS if getattr(sc, k) != getattr(base, k)), None)


#: Keys a scenario TOML file may contain (every field except the code-only ``pad_motion``;
#: ``deck`` is a table, ``deck_sea_state`` its short form).
SCENARIO_KEYS: tuple[str, ...] = (
    *tuple(f.name for f in fields(Scenario) if f.name != "pad_motion"),
    "deck_sea_state",
)


def scenario_from_mapping(data: dict[str, object], *, source: str = "scenario") -> Scenario:
    """Build a :class:`Scenario` from a mapping of TOML keys; errors name ``source`` and the key.

    Raises
    ------
    ConfigError
        On an unknown key or an invalid value.
    """
    unknown = sorted(set(data) - set(SCENARIO_KEYS))
    if unknown:
        raise ConfigError(
            f"{source}: unknown key '{unknown[0]}'"
            + (f" (and {len(unknown) - 1} more)" if len(unknown) > 1 else "")
            + f"; allowed keys: {', '.join(SCENARIO_KEYS)}"
        )
    kwargs: dict[str, object] = {}
    try:
        deck = _deck_from_mapping(data)
    except ValueError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    if deck is not None:
        kwargs["deck"] = deck
    for key, value in data.items():
        if key in ("deck", "deck_sea_state"):
            continue
        if key in ("p_d_m", "start_offset_m"):
            if not isinstance(value, list) or len(value) != 3:
                raise ConfigError(
                    f"{source}: key '{key}': must be an array of 3 numbers, got {value!r}"
                )
            if any(isinstance(x, bool) or not isinstance(x, int | float) for x in value):
                raise ConfigError(
                    f"{source}: key '{key}': must be an array of 3 numbers, got {value!r}"
                )
            kwargs[key] = tuple(float(x) for x in value)
        else:
            kwargs[key] = value
    try:
        return Scenario(**kwargs)  # type: ignore[arg-type]
    except ValueError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def _deck_from_mapping(data: dict[str, object]) -> DeckConfig | None:
    """The ``[deck]`` table and/or ``deck_sea_state`` (which wins) of a scenario mapping."""
    if "deck" not in data and "deck_sea_state" not in data:
        return None
    raw = data.get("deck", {})
    if not isinstance(raw, dict):
        raise ValueError(f"key 'deck': must be a table such as [deck] sea_state = 4, got {raw!r}")
    table = dict(raw)
    if "deck_sea_state" in data:
        table["sea_state"] = data["deck_sea_state"]
    return deck_config_from_mapping(table)


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario from a TOML file (top-level keys = :data:`SCENARIO_KEYS`).

    Raises
    ------
    ConfigError
        If the file is missing or unreadable, is not valid TOML, has an unknown key or an
        invalid value (the message names the file and the key).
    """
    import tomllib  # here: a loop from defaults or a mapping reads no TOML

    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: scenario file not found; check the path") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read scenario file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc}); fix the file") from None
    return scenario_from_mapping(data, source=str(path))
