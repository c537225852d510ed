"""Vision position and velocity with attitude and body rates from a simulated IMU.

:class:`ImuAidedObserver` takes attitude and body rates from :class:`SimulatedImu`, and position
and velocity from vision. ``method="attitude_aided"`` (default) solves the attitude-aided linear
least squares (:func:`attitude_aided_position`, :func:`attitude_aided_velocity`;
``docs/simulation-vision.md``), which is well conditioned far from the pad; ``method="planar"``
uses the paper's estimates and only replaces the attitude and rates. Frames with too few
features or an unusable estimate return ``None`` (the closed loop keeps its last estimate).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from vislog.data import Reference
from vislog.geometry.camera import CameraModel
from vislog.geometry.so3 import exp_so3, hat
from vislog.sim.camera_sim import FrameMeasurement, MeasurementSource
from vislog.sim.observers.ahrs import (
    IMU_ATTITUDE_MODES,
    AhrsGains,
    ComplementaryAhrs,
    heading_from_pad,
    quat_from_matrix,
    tilt_from_specific_force,
)
from vislog.sim.observers.base import (
    StateEstimate,
    VisionObserverBase,
    frame_usable,
    predict_estimate,
)
from vislog.sim.params import G_MPS2
from vislog.sim.state import RigidBodyState

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Fewest features the attitude-aided least squares accepts (2 would do; 3 gives redundancy).
MIN_AIDED_POINTS = 3


def pad_points_from_reference(
    reference: Reference, camera: CameraModel
) -> tuple[IntArray, FloatArray]:
    """Pad-frame coordinates of the reference features, from the reference image and ``d0``.

    Back-projects each reference pixel onto the plane ``n_c0^T X = d0``:
    ``X_c0 = d0 x0 / (n_c0^T x0)``, ``X_w = R_w_c0 X_c0 + p_w_c0``.

    Returns
    -------
    feature_ids : (M,) int64
    points_w : (M, 3) float64
        m, in the pad frame ``w``.
    """
    xy = camera.normalized_from_pixel(reference.uv_px)
    x0 = np.column_stack([xy, np.ones(xy.shape[0])])
    X_c0 = reference.distance_m * x0 / (x0 @ reference.normal_c0)[:, None]
    assert reference.R_w_c0 is not None and reference.p_w_c0 is not None
    return reference.feature_ids.copy(), X_c0 @ reference.R_w_c0.T + reference.p_w_c0


def attitude_aided_position(
    x_norm: FloatArray, points_w: FloatArray, R_w_c: FloatArray
) -> tuple[FloatArray, float]:
    """Camera position from bearings to known pad points and a known camera attitude.

    Solves ``hat(x_i) R_w_c^T (X_i - p_w_c) = 0`` for ``p_w_c`` by linear least squares
    (``docs/simulation-vision.md``, observer ``imu``): two independent rows per point, three
    unknowns.

    Parameters
    ----------
    x_norm : (K, 2)
        Normalized image points (undistorted) of the visible features.
    points_w : (K, 3)
        Their pad-frame positions, m.
    R_w_c : (3, 3)
        Camera attitude (e.g. IMU attitude times the mount ``R_b_c``).

    Returns
    -------
    p_w_c : (3,)
        m.
    cond : float
        Condition number of the normal matrix (inf when it is singular).
    """
    x = np.column_stack([x_norm, np.ones(x_norm.shape[0])])
    S = hat(x)  # (K, 3, 3)
    A = S @ R_w_c.T  # (K, 3, 3): rows multiply p
    b = np.einsum("kij,kj->ki", A, points_w)
    A2 = A.reshape(-1, 3)
    b2 = b.reshape(-1)
    N = A2.T @ A2
    sv = np.linalg.svd(N, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    p, *_ = np.linalg.lstsq(A2, b2, rcond=None)
    return p, cond


def attitude_aided_velocity(
    x_norm: FloatArray,
    xdot_norm: FloatArray,
    depth_m: FloatArray,
    omega_c: FloatArray,
) -> FloatArray:
    """Camera linear velocity in ``c`` from image velocities, known depths and known rates.

    From paper eq. (2), ``dX/dt = -hat(omega_c) X - v_c`` with ``X = Z x``, the image motion is
    ``Z dx = (I - x e3^T)(-hat(omega_c) X - v_c)`` (first two rows); this is linear in ``v_c``
    and solved by least squares over the visible points.

    Parameters
    ----------
    x_norm, xdot_norm : (K, 2)
        Normalized image points and their velocities (1/s).
    depth_m : (K,)
        Depths ``Z`` (m), e.g. from :func:`attitude_aided_position`.
    omega_c : (3,)
        Camera angular velocity in ``c``, rad/s.

    Returns
    -------
    (3,) float64
        ``v_c = R_w_c^T dp_w_c/dt``, m/s.
    """
    K = x_norm.shape[0]
    x = np.column_stack([x_norm, np.ones(K)])
    P = np.zeros((K, 2, 3))
    P[:, 0, 0] = 1.0
    P[:, 1, 1] = 1.0
    P[:, :, 2] = -x_norm  # rows 1-2 of (I - x e3^T)
    X = depth_m[:, None] * x
    rot = -np.cross(omega_c, X)  # -hat(omega) X
    rhs = np.einsum("kij,kj->ki", P, rot) - depth_m[:, None] * xdot_norm  # = P v_c
    v, *_ = np.linalg.lstsq(P.reshape(-1, 3), rhs.reshape(-1), rcond=None)
    return np.asarray(v)


@dataclass(frozen=True, slots=True, kw_only=True)
class ImuConfig:
    """Simulated IMU: attitude (its own filter's output) and a gyro with bias random walk.

    With ``rate_hz = 0`` (the default here) every call of :meth:`SimulatedImu.measure` is a new
    sample with white errors and no bias (the untimed model). With ``rate_hz > 0`` the IMU
    samples at its own rate and the gyro bias performs a random walk (``docs/simulation.md``
    §9, "IMU"): :meth:`~vislog.sim.observers.build_observer` sets it from the scenario's
    ``imu_rate_hz``, ``gyro_noise_rad_s_rthz`` and ``gyro_bias_rw_rad_s2_rthz``
    (:meth:`from_densities`).

    Attributes
    ----------
    attitude_noise_rad : float
        Std of each component of the attitude error rotation vector, rad (default 0.3 deg),
        white from sample to sample.
    gyro_noise_radps : float
        Std of each gyro component's white noise per sample, rad/s (``N sqrt(rate_hz)`` for a
        noise density ``N``).
    rate_hz : float
        Output rate, Hz; 0: untimed (a sample per call, no bias).
    gyro_bias_rw_radps2_rthz : float
        Bias random walk ``K``, rad/s^2/sqrt(Hz): each bias component's variance grows as
        ``K^2 t`` (t in s); the bias is 0 at the first sample (a gyro calibrated at rest).
    attitude : {"ideal", "filter"}
        ``"ideal"``: the attitude is the truth with the white error ``attitude_noise_rad`` per
        sample; ``"filter"``: the output of :class:`~vislog.sim.observers.ahrs.ComplementaryAhrs`
        on this IMU's gyro and accelerometer (and the camera's heading), whose gyro-bias
        estimate is also taken off the rates (timed IMU only).
    ahrs : AhrsGains
        The filter's gains (``attitude="filter"``).
    """

    attitude_noise_rad: float = float(np.deg2rad(0.3))
    gyro_noise_radps: float = 0.005
    rate_hz: float = 0.0
    gyro_bias_rw_radps2_rthz: float = 0.0
    accel_noise_mps2: float = 0.0
    accel_bias_rw_mps3_rthz: float = 0.0
    attitude: str = "ideal"
    ahrs: AhrsGains = field(default_factory=AhrsGains)

    def __post_init__(self) -> None:
        if self.attitude not in IMU_ATTITUDE_MODES:
            raise ValueError(
                f"imu attitude must be one of {', '.join(IMU_ATTITUDE_MODES)}, "
                f"got {self.attitude!r}"
            )
        if self.attitude == "filter" and not self.rate_hz > 0.0:
            raise ValueError("the attitude filter needs a timed IMU (rate_hz > 0)")

    @classmethod
    def from_densities(
        cls,
        rate_hz: float,
        gyro_noise_rad_s_rthz: float,
        gyro_bias_rw_rad_s2_rthz: float,
        *,
        accel_noise_mps2_rthz: float = 0.0,
        accel_bias_rw_mps3_rthz: float = 0.0,
        attitude_noise_rad: float = float(np.deg2rad(0.3)),
        attitude: str = "ideal",
        ahrs: AhrsGains | None = None,
    ) -> ImuConfig:
        """The timed IMU of noise densities ``N`` (gyro rad/s/sqrt(Hz), accelerometer
        m/s^2/sqrt(Hz)) and bias random walks ``K`` (rad/s^2/sqrt(Hz), m/s^3/sqrt(Hz)) at
        ``rate_hz``: per-sample white std ``N sqrt(rate_hz)`` (the discrete form of a
        continuous white noise averaged over one sample period; Allan deviation
        ``N / sqrt(tau)``)."""
        if not rate_hz > 0.0:
            raise ValueError(f"imu rate must be > 0 Hz, got {rate_hz}")
        return cls(
            attitude_noise_rad=attitude_noise_rad,
            gyro_noise_radps=float(gyro_noise_rad_s_rthz) * math.sqrt(rate_hz),
            rate_hz=float(rate_hz),
            gyro_bias_rw_radps2_rthz=float(gyro_bias_rw_rad_s2_rthz),
            accel_noise_mps2=float(accel_noise_mps2_rthz) * math.sqrt(rate_hz),
            accel_bias_rw_mps3_rthz=float(accel_bias_rw_mps3_rthz),
            attitude=attitude,
            ahrs=AhrsGains() if ahrs is None else ahrs,
        )


class SimulatedImu:
    """``R_meas = R_w_b exp(hat(n_R))``, ``omega_meas = omega_b + b_g + n_w`` from a seeded rng;
    with ``config.attitude == "filter"`` instead ``R_meas`` is the attitude filter's
    (:class:`~vislog.sim.observers.ahrs.ComplementaryAhrs`, held in :attr:`ahrs`, stepped with
    each new sample's gyro delta angle and specific force, and corrected by the camera's
    headings of :meth:`heading_measurement`) and ``omega_meas`` has its bias estimate removed.

    Timed (``config.rate_hz > 0``): sample ``k`` belongs to ``[k, k + 1) / rate_hz``; a call
    at ``t_ns`` returns the sample of its period, measured from the state of the first call
    that reaches that period (later calls in the same period get the same sample, as from a
    sensor that has not produced a new one). Between two samples ``m`` periods apart each bias
    moves by ``N(0, K^2 m / rate_hz)`` per component (the sum of the skipped steps' random-walk
    increments, one draw). A timed IMU also has an accelerometer: the specific force
    ``f_b = R_w_b^T (a_w - g e3) + b_a + n_a``, ``a_w`` the mean acceleration since the previous
    sample (a delta-velocity sensor; the first sample is taken at rest). Each new sample appends
    ``t_ns`` to :attr:`history_t_ns` and ``a_w_meas`` to :attr:`history_a_w`, ``a_w_meas = R_meas f_b + g e3`` the acceleration
    in ``w`` that the IMU's own attitude gives (m/s^2; what an INS integrates).
    """

    def __init__(self, config: ImuConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = rng
        self.bias_radps = np.zeros(3)
        self.accel_bias_mps2 = np.zeros(3)
        self.history_t_ns: list[int] = []
        self.history_a_w: list[FloatArray] = []
        self._k: int | None = None
        self._held: tuple[FloatArray, FloatArray] | None = None
        self._last_v: tuple[int, FloatArray] | None = None
        #: The attitude filter (``config.attitude == "filter"``; made at the first sample).
        self.ahrs: ComplementaryAhrs | None = None
        self._last_R: FloatArray | None = None
        self._pending: list[tuple[int, int, float]] = []

    def measure(
        self, truth: RigidBodyState, t_ns: int | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """``(R_w_b (3, 3), omega_b (3,) rad/s)`` as measured (the sample of ``t_ns``'s period
        when the IMU is timed; ``t_ns`` is then required)."""
        cfg = self.config
        if cfg.rate_hz <= 0.0:
            n_R = self.rng.standard_normal(3) * cfg.attitude_noise_rad
            n_w = self.rng.standard_normal(3) * cfg.gyro_noise_radps
            return truth.R_w_b @ exp_so3(n_R), truth.omega_b + self.bias_radps + n_w
        if t_ns is None:
            raise ValueError("a timed IMU (rate_hz > 0) needs the time of the call")
        k = math.floor(int(t_ns) * cfg.rate_hz * 1e-9 + 1e-9)
        if self._k is not None and k <= self._k and self._held is not None:
            return self._held
        accel = cfg.accel_noise_mps2 > 0.0 or cfg.accel_bias_rw_mps3_rthz > 0.0
        if self._k is not None:
            periods = math.sqrt((k - self._k) / cfg.rate_hz)
            if cfg.gyro_bias_rw_radps2_rthz > 0.0:
                step = cfg.gyro_bias_rw_radps2_rthz * periods
                self.bias_radps = self.bias_radps + step * self.rng.standard_normal(3)
            if cfg.accel_bias_rw_mps3_rthz > 0.0:
                step = cfg.accel_bias_rw_mps3_rthz * periods
                self.accel_bias_mps2 = self.accel_bias_mps2 + step * self.rng.standard_normal(3)
        m_periods = 1 if self._k is None else k - self._k
        self._k = k
        n_att = None if cfg.attitude == "filter" else self.rng.standard_normal(3)
        n_w = self.rng.standard_normal(3) * cfg.gyro_noise_radps
        a_w = np.zeros(3)
        if self._last_v is not None and int(t_ns) > self._last_v[0]:
            a_w = (truth.v_w - self._last_v[1]) / ((int(t_ns) - self._last_v[0]) * 1e-9)
        self._last_v = (int(t_ns), np.array(truth.v_w, dtype=np.float64))
        g = np.array([0.0, 0.0, G_MPS2])
        f_b = truth.R_w_b.T @ (a_w - g) + self.accel_bias_mps2
        if accel:
            f_b = f_b + self.rng.standard_normal(3) * cfg.accel_noise_mps2
        omega = truth.omega_b + self.bias_radps + n_w
        if cfg.attitude == "filter":
            R_meas = self._filter(truth, int(t_ns), f_b, n_w, m_periods)
            assert self.ahrs is not None
            omega = omega - self.ahrs.bias_radps
        else:
            assert n_att is not None
            R_meas = truth.R_w_b @ exp_so3(n_att * cfg.attitude_noise_rad)
        out = (R_meas, omega)
        self._held = out
        self.history_t_ns.append(int(t_ns))
        self.history_a_w.append(R_meas @ f_b + g)
        return out

    def _filter(self, truth: RigidBodyState, t_ns: int, f_b: FloatArray, n_w: FloatArray,
                m_periods: int) -> FloatArray:  # fmt: skip
        """Step the attitude filter with this sample and return its ``R_w_b`` (3, 3).

        The gyro's delta angle since the previous sample is the true rotation between the
        two states (``log(R_prevᵀ R)``, a delta-angle sensor) plus the bias over the interval
        ``T`` and the angle random walk ``N sqrt(T)`` (this sample's white noise scaled by
        ``sqrt(m) / rate``, ``m`` periods since the previous sample: ``N sqrt(rate) sqrt(m) /
        rate = N sqrt(T)``). The first sample starts the filter at rest: tilt from the
        accelerometer, heading the true one (aligned before the flight). Camera headings that
        have arrived by ``t_ns`` (:meth:`heading_measurement`) are applied after the step."""
        cfg = self.config
        R = np.asarray(truth.R_w_b, dtype=np.float64)
        if self.ahrs is None or self._last_R is None:
            yaw = math.atan2(float(R[1, 0]), float(R[0, 0]))
            self.ahrs = ComplementaryAhrs(cfg.ahrs, tilt_from_specific_force(f_b, yaw), t_ns)
        else:
            T = m_periods / cfg.rate_hz
            dq = quat_from_matrix(self._last_R.T @ R)
            sw = math.copysign(1.0, dq[0])
            vn = math.sqrt(dq[1] ** 2 + dq[2] ** 2 + dq[3] ** 2)
            ang = 2.0 * math.atan2(vn, abs(dq[0]))
            sc = sw * ang / vn if vn > 1e-15 else 2.0 * sw
            scale = math.sqrt(m_periods) / cfg.rate_hz
            b = self.bias_radps
            dtheta = (
                sc * dq[1] + float(b[0]) * T + float(n_w[0]) * scale,
                sc * dq[2] + float(b[1]) * T + float(n_w[1]) * scale,
                sc * dq[3] + float(b[2]) * T + float(n_w[2]) * scale,
            )
            self.ahrs.update(dtheta, (float(f_b[0]), float(f_b[1]), float(f_b[2])), T, t_ns)
        self._last_R = R
        while self._pending and self._pending[0][0] <= t_ns:
            _, t_frame, psi = self._pending.pop(0)
            self.ahrs.heading(psi, t_frame)
        return self.ahrs.R_w_b

    def heading_measurement(self, psi_rad: float, t_frame_ns: int, arrive_ns: int) -> None:
        """A camera heading ``psi_rad`` (rad) of the frame taken at ``t_frame_ns``, reaching the
        attitude filter at ``arrive_ns`` (the frame's latency): applied at the first IMU sample
        at or after then (a no-op unless ``config.attitude == "filter"``)."""
        if self.config.attitude == "filter":
            self._pending.append((int(arrive_ns), int(t_frame_ns), float(psi_rad)))

    def integrate(self, p_w: FloatArray, v_w: FloatArray, t0_ns: int, t1_ns: int
                  ) -> tuple[FloatArray, FloatArray]:  # fmt: skip
        """Dead reckoning of ``(p_w, v_w)`` (m, m/s) from ``t0_ns`` to ``t1_ns`` with the
        measured accelerations of :attr:`history_a_w`: each sample's ``a_w_meas`` held over the
        interval it averages (from the previous sample to its own time), constant velocity
        after the newest sample. Returns the new ``(p_w, v_w)``."""
        p = np.array(p_w, dtype=np.float64)
        v = np.array(v_w, dtype=np.float64)
        ts = self.history_t_ns
        t = int(t0_ns)
        j = bisect.bisect_right(ts, t)
        while j < len(ts) and t < t1_ns:
            end = min(ts[j], int(t1_ns))
            d = (end - t) * 1e-9
            a = self.history_a_w[j]
            p += v * d + 0.5 * a * d * d
            v += a * d
            t = end
            j += 1
        if t < t1_ns:
            p += v * ((int(t1_ns) - t) * 1e-9)
        return p, v


class ImuAidedObserver(VisionObserverBase):
    """Vision position and velocity, attitude and body rates from a simulated IMU.

    Parameters
    ----------
    camera_sim, reference :
        As for :class:`VisionObserver`.
    imu : SimulatedImu
    method : {"attitude_aided", "planar"}
        How vision gives position and velocity (module docstring).
    heading_delay_s : float
        From a frame's stamp to its heading reaching the IMU's attitude filter, s (the
        camera's ``exposure_s / 2 + camera_latency_s``; :meth:`SimulatedImu.heading_measurement`).
    """

    name = "imu"

    def __init__(
        self,
        camera_sim: MeasurementSource,
        reference: Reference,
        imu: SimulatedImu,
        *,
        method: str = "attitude_aided",
        refine: bool = True,
        robust: bool = False,
        heading_delay_s: float = 0.0,
    ) -> None:
        super().__init__(camera_sim, reference, refine=refine, robust=robust)
        self.heading_delay_ns = round(float(heading_delay_s) * 1e9)
        if method not in ("attitude_aided", "planar"):
            raise ValueError(f"unknown IMU-aided method {method!r}")
        self.imu = imu
        self.method = method
        self._ids, self._points_w = pad_points_from_reference(reference, self.camera)
        self._last_rate: tuple[int, FloatArray] | None = None  # (t_ns, omega_b) of the IMU

    def observe(self, t_ns: int, truth: RigidBodyState) -> StateEstimate | None:
        """Simulate one frame and an IMU sample; fuse them into a state estimate."""
        m = self.camera_sim.measure(t_ns, truth)
        self.frames.append(m)
        R_w_b, omega_b = self.imu.measure(truth, int(t_ns))
        flow_omega_b = self._rate_at(int(t_ns), omega_b, m.velocity_lag_s)
        if self.imu.config.attitude == "filter":
            self._heading(m, R_w_b, int(t_ns))
        if self.method == "planar":
            res = self._planar(m)
            self.results.append(res)
            if not all(frame_usable(res)):
                return None
            p_w_b = np.asarray(res.p_w_b[0], dtype=np.float64)
            v_w = R_w_b @ np.asarray(res.v_b[0])
        else:
            self.results.append(None)
            pv = self._aided(m, R_w_b, flow_omega_b)
            if pv is None:
                return None
            p_w_b, v_w = pv
        return self._record(
            StateEstimate(t_ns=int(t_ns), p_w_b=p_w_b, v_w=v_w, R_w_b=R_w_b, omega_b=omega_b)
        )

    def _rate_at(self, t_ns: int, omega_b: FloatArray, lag_s: float) -> FloatArray:
        """The gyro rate ``lag_s`` before ``t_ns``, when the image velocities are that old:
        linear between the last two IMU samples (rad/s; with no lag, ``omega_b`` itself).

        Images in the loop give backward differences, the motion between the last two frames;
        their rotational part must be removed with the rate of that interval, not of its end
        (with the end's the loop diverged within 4 s at 2 px)."""
        prev = self._last_rate
        self._last_rate = (t_ns, omega_b)
        if lag_s <= 0.0 or prev is None or t_ns <= prev[0]:
            return omega_b
        frac = min(lag_s / ((t_ns - prev[0]) * 1e-9), 1.0)
        return np.asarray(omega_b + frac * (prev[1] - omega_b), dtype=np.float64)

    @property
    def imu_rate_hz(self) -> float:
        """The IMU's own output rate, Hz (0: untimed, sampled with each camera frame)."""
        return float(self.imu.config.rate_hz)

    def predict(self, held: StateEstimate, t_ns: int, truth: RigidBodyState) -> StateEstimate:
        """``held`` (a frame's estimate) brought to the control tick ``t_ns`` (``truth``: the
        state there, sampled by the IMU first): with a timed IMU its position and velocity are
        dead-reckoned through the frame's age with the accelerometer
        (:meth:`SimulatedImu.integrate`); untimed, the constant-velocity
        :func:`~vislog.sim.observers.base.predict_estimate`. The attitude is predicted with the
        frame's rate (the loop then replaces it with the IMU's, :meth:`attitude_now`)."""
        base = predict_estimate(held, t_ns)
        if self.imu.config.rate_hz <= 0.0:
            return base
        self.imu.measure(truth, int(t_ns))
        p, v = self.imu.integrate(held.p_w_b, held.v_w, int(held.t_ns), int(t_ns))
        return StateEstimate(
            t_ns=int(t_ns), p_w_b=p, v_w=v, R_w_b=base.R_w_b, omega_b=base.omega_b,
            valid=held.valid,
        )  # fmt: skip

    def attitude_now(self, truth: RigidBodyState, t_ns: int) -> tuple[FloatArray, FloatArray]:
        """The IMU's newest sample ``(R_w_b, omega_b)`` at ``t_ns`` (``truth``: the state
        there): the closed loop takes the attitude and rates from here at each control tick
        when the IMU is timed or the camera is delayed, since the IMU does not wait for the
        camera (``docs/simulation.md`` §9)."""
        return self.imu.measure(truth, int(t_ns))

    def _heading(self, m: FrameMeasurement, R_w_b: FloatArray, t_ns: int) -> None:
        """The pad's heading in frame ``m`` (:func:`~vislog.sim.observers.ahrs.heading_from_pad`
        with the IMU's tilt at the frame) sent to the IMU's filter, arriving
        ``heading_delay_ns`` after the frame's stamp ``t_ns``."""
        known = np.isin(m.feature_id, self._ids)
        if int(known.sum()) < MIN_AIDED_POINTS:
            return
        idx = np.searchsorted(self._ids, m.feature_id[known])
        x = self.camera.normalized_from_pixel(m.uv_px[known])
        psi = heading_from_pad(x, self._points_w[idx], R_w_b, self.camera_sim.config.R_b_c)
        if psi is not None:
            self.imu.heading_measurement(psi, t_ns, t_ns + self.heading_delay_ns)

    def _aided(
        self, m: FrameMeasurement, R_w_b: FloatArray, omega_b: FloatArray
    ) -> tuple[FloatArray, FloatArray] | None:
        known = np.isin(m.feature_id, self._ids)
        if int(known.sum()) < MIN_AIDED_POINTS:
            return None
        idx = np.searchsorted(self._ids, m.feature_id[known])
        X_w = self._points_w[idx]
        cfg = self.camera_sim.config
        R_w_c = R_w_b @ cfg.R_b_c
        x = self.camera.normalized_from_pixel(m.uv_px[known])
        xdot = self.camera.normalized_velocity_from_pixel(m.uv_px[known], m.duv_pxps[known])
        p_w_c, cond = attitude_aided_position(x, X_w, R_w_c)
        if not np.isfinite(cond) or cond > 1e8:
            return None
        depth = (X_w - p_w_c) @ R_w_c[:, 2]
        if np.any(depth <= 0):
            return None
        omega_c = cfg.R_b_c.T @ omega_b
        # a feature without an image velocity (first seen in this frame, images in the loop)
        # still places the camera but cannot enter the velocity solve
        flow = np.all(np.isfinite(xdot), axis=1)
        if int(flow.sum()) < MIN_AIDED_POINTS:
            return None
        v_c = attitude_aided_velocity(x[flow], xdot[flow], depth[flow], omega_c)
        p_w_b = p_w_c - R_w_b @ cfg.p_b_c
        # dp_w_c/dt = v_w + R_w_b (omega_b x p_b_c)
        v_w = R_w_c @ v_c - R_w_b @ np.cross(omega_b, cfg.p_b_c)
        return p_w_b, v_w
