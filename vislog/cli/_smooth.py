"""``vislog estimate --smooth``: the per-frame estimates smoothed over the whole log.

One small adapter between :class:`~vislog.estimation.pipeline.FrameEstimates` and
:func:`vislog.fusion.smooth_trajectory`: the standard columns get the smoothed values, the
per-frame ones stay under the prefix ``raw_`` and ``smooth_status`` says per frame what the
smoother did (``docs/smoothing.md``). Per-frame covariances are used when the estimates carry
them (``pose_cov``/``velocity_cov``), else the smoother estimates the noise from the data.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import TYPE_CHECKING, Annotated, Any

import typer

from vislog.errors import UsageError

if TYPE_CHECKING:
    import numpy as np

#: Columns that hold smoothed values with ``--smooth`` (their per-frame values: ``raw_`` + name).
SMOOTHED_COLUMNS = (
    "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz", "roll_rad", "pitch_rad", "yaw_rad",
    "vx_mps", "vy_mps", "vz_mps", "wx_radps", "wy_radps", "wz_radps",
    "x_std_m", "y_std_m", "z_std_m", "rx_std_rad", "ry_std_rad", "rz_std_rad",
    "vx_std_mps", "vy_std_mps", "vz_std_mps", "wx_std_radps", "wy_std_radps", "wz_std_radps",
)  # fmt: skip
RAW_PREFIX = "raw_"

SmoothOption = Annotated[
    bool,
    typer.Option(
        "--smooth",
        help="Smooth pose and velocity over the whole log (RTS smoother, docs/smoothing.md): "
        "the standard columns hold smoothed values, the per-frame ones raw_*, and "
        "smooth_status says measured, bridged, gated or unbridged.",
    ),
]
SmoothAccelOption = Annotated[
    float | None,
    typer.Option(
        "--smooth-accel-std",
        metavar="MPS2",
        help="With --smooth: std of the acceleration's random walk over 1 s (white jerk), "
        "m/s^2. Default: fitted to the log (maximum likelihood).",
    ),
]
SmoothGyroOption = Annotated[
    float | None,
    typer.Option(
        "--smooth-gyro-std",
        metavar="RADPS2",
        help="With --smooth: std of the angular acceleration's random walk over 1 s (white "
        "angular jerk), rad/s^2. Default: fitted to the log.",
    ),
]
SmoothBridgeOption = Annotated[
    float,
    typer.Option(
        "--smooth-max-bridge-s",
        metavar="S",
        help="With --smooth: frames farther than this from any measured frame are NaN "
        "(smooth_status unbridged), s.",
    ),
]


def check_smooth_options(accel_std: float | None, gyro_std: float | None, bridge_s: float) -> None:
    """Usage errors for non-positive or non-finite ``--smooth-*`` values."""
    for flag, v in (
        ("--smooth-accel-std", accel_std),
        ("--smooth-gyro-std", gyro_std),
        ("--smooth-max-bridge-s", bridge_s),
    ):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise UsageError(f"{flag} {v}: expected a positive number")


def smooth_estimates(
    est: Any, *, accel_std: float | None, gyro_std: float | None, max_bridge_s: float = 0.5,
    workers: int | None = None,
) -> tuple[Any, dict[str, np.ndarray], dict[str, Any]]:  # fmt: skip
    """Smooth ``est``; returns the smoothed estimates, the extra columns and a summary dict.

    ``workers``: the smoother's threads (``--workers``; None: every core).

    The extra columns are ``raw_<name>`` for every :data:`SMOOTHED_COLUMNS` name the table
    has, then ``smooth_status``.
    """
    import numpy as np

    from vislog.fusion import SmoothConfig, smooth_trajectory
    from vislog.geometry.so3 import euler_zyx_from_matrix

    t0 = time.perf_counter()
    raw = est.columns()
    order = np.argsort(est.t_ns, kind="stable")
    t_s = (est.t_ns[order] - (est.t_ns[order[0]] if len(order) else 0)) * 1e-9
    covs = {}
    for name in ("pose_cov", "velocity_cov"):  # fvel's per-frame covariances, when present
        cov = getattr(est, name, None)
        covs[name] = None if cov is None else np.asarray(cov)[order]
    cfg = SmoothConfig(
        accel_std_mps2=accel_std, gyro_std_radps2=gyro_std, max_bridge_s=max_bridge_s,
        workers=workers,
    )  # fmt: skip
    res = smooth_trajectory(
        t_s, est.R_w_b[order], est.p_w_b[order], est.v_b[order], est.omega_b[order],
        est.pose_ok[order], est.velocity_ok[order], config=cfg, **covs,
    )  # fmt: skip
    inv = np.empty_like(order)
    inv[order] = np.arange(len(order))
    fields: dict[str, Any] = {
        "p_w_b": res.p_w_b[inv], "R_w_b": res.R_w_b[inv], "q_w_b": res.q_w_b[inv],
        "euler_zyx": euler_zyx_from_matrix(res.R_w_b[inv]),
        "v_b": res.v_b[inv], "omega_b": res.omega_b[inv],
    }  # fmt: skip
    names = {f.name for f in dataclasses.fields(est)}
    for name, cov in (("pose_cov", res.pose_cov), ("velocity_cov", res.velocity_cov)):
        if name in names:
            fields[name] = cov[inv]
    smoothed = dataclasses.replace(est, **fields)
    extra: dict[str, np.ndarray] = {RAW_PREFIX + k: raw[k] for k in SMOOTHED_COLUMNS if k in raw}
    extra["smooth_status"] = res.status[inv]
    summary = {"smooth": res.summary(), "smooth_s": time.perf_counter() - t0}
    return smoothed, extra, summary


def smooth_summary_line(summary: dict[str, Any]) -> str:
    """The stderr line of ``vislog estimate --smooth``."""
    s = summary["smooth"]
    fit = s["fitted"]
    walk = s.get("gyro_order") == 2  # then gyro_std is in rad/s per root second (docs/smoothing.md)
    gyro_unit = "rad/s/sqrt(s)" if walk else "rad/s^2"
    level = float(s.get("gyro_cv_level", 1.0))  # cross-validation's factor on the fitted density
    cv = f", x{level:g} by cross-validation" if level != 1.0 else ""
    return (
        f"vislog estimate: smoothed: measured {s['measured']}, bridged {s['bridged']}, "
        f"gated {s['gated']}, unbridged {s['unbridged']} (velocities gated "
        f"{s['velocity_gated']}); accel_std {s['accel_std_mps2']:.4g} m/s^2"
        f" ({'fitted' if fit['accel_std_mps2'] else 'given'}), gyro_std "
        f"{s['gyro_std_radps2']:.4g} {gyro_unit} ({'fitted' if fit['gyro_std_radps2'] else 'given'}"
        f"{cv}{', rates as a random walk' if walk else ''});"
        f" {summary['smooth_s']:.2f} s"
    )
