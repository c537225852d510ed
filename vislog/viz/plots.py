"""Report plots: estimates against truth, trajectory views, errors over time and height, CDFs.

matplotlib's object API only (``matplotlib.figure.Figure``): no pyplot, no global figure state,
never shown. Every ``figure_*`` function returns a Figure; :func:`save_figure` writes it
atomically and deterministically (no dates or version strings in the file). Units are in every
axis label; positions are in the pad frame ``w`` (NED: x north, y east, z down), heights are
``−z`` above the pad.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from vislog.evaluation.metrics import Report
from vislog.evaluation.series import PoseSeries
from vislog.geometry.so3 import euler_zyx_from_matrix, matrix_from_quat_wxyz
from vislog.io.atomic import write_bytes_atomic

FloatArray = NDArray[np.float64]

#: Resolution of raster output; figure sizes are in inches, so PNG size = size × DPI.
DPI = 100
PLOT_FORMATS: tuple[str, ...] = ("png", "svg", "pdf")

TRUTH_STYLE: dict[str, Any] = {"color": "black", "linewidth": 1.4, "label": "truth", "zorder": 3}
EST_STYLE: dict[str, Any] = {
    "color": "tab:blue",
    "linewidth": 0.6,
    "alpha": 0.8,
    "marker": ".",
    "markersize": 3,
    "label": "estimate",
}
AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")
#: The per-frame values of a smoothed table (``raw_*``), and the smoothed line over them.
RAW_STYLE: dict[str, Any] = {
    "color": "tab:orange", "linestyle": "none", "marker": ".", "markersize": 2.5,
    "alpha": 0.6, "label": "per-frame (raw)", "zorder": 1,
}  # fmt: skip
SMOOTH_STYLE: dict[str, Any] = {"marker": "", "linewidth": 1.2, "alpha": 1.0, "zorder": 2}


def _new_figure(width_in: float, height_in: float) -> Figure:
    return Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained")


def _yaw_deg(q: FloatArray) -> FloatArray:
    out = np.full(q.shape[0], np.nan)
    ok = np.all(np.isfinite(q), axis=-1) & (np.linalg.norm(q, axis=-1) > 1e-12)
    if np.any(ok):
        out[ok] = euler_zyx_from_matrix(matrix_from_quat_wxyz(q[ok]))[:, 2]
    return np.degrees(out)


def _sorted(s: PoseSeries) -> PoseSeries:
    return s.take(np.argsort(s.t_s, kind="stable"))


def _mark_failures(ax: Axes, t: FloatArray, failed: NDArray[np.bool_], label: bool) -> None:
    """A rug of red ticks along the bottom of ``ax`` at the frames without an estimate."""
    if not np.any(failed):
        return
    ax.plot(
        t[failed],
        np.zeros(int(np.count_nonzero(failed))),
        linestyle="none",
        marker="|",
        markersize=8,
        color="tab:red",
        transform=ax.get_xaxis_transform(),
        clip_on=False,
        label="no estimate" if label else None,
    )


def figure_states(
    truth: PoseSeries,
    est: PoseSeries,
    *,
    t_offset_s: float = 0.0,
    label: str = "estimate",
    frame: str = "ned",
    raw: PoseSeries | None = None,
) -> Figure:
    """x, y, z and yaw of the estimates against the truth over time (the paper's Fig. 4, top).

    Estimate times are shifted by ``t_offset_s`` into the truth's time base. Yaw is in degrees;
    the truth is unwrapped and each estimate is drawn within ±180° of the truth at its time.
    Frames without a pose are marked by red ticks at the bottom of each panel. ``frame``
    names the axes (``ned``, or ``enu`` for series converted by :func:`vislog.viz.enu.to_enu`).
    ``raw`` (the per-frame values of a smoothed table) is drawn as light dots, the estimate as
    smoothed.
    """
    from vislog.viz.enu import WORLD_AXES

    truth = _sorted(truth)
    est = _sorted(est)
    te = est.t_s + t_offset_s
    raw_panels = _raw_states(truth, raw, t_offset_s)
    failed = ~est.pose_valid
    fig = _new_figure(10.0, 9.0)
    axes = fig.subplots(4, 1, sharex=True)
    yaw_t = np.degrees(np.unwrap(np.radians(_yaw_deg(truth.q_w_b))))
    yaw_e = _yaw_deg(est.q_w_b)
    if len(truth):
        ref = np.interp(te, truth.t_s, yaw_t)
        yaw_e = ref + (np.mod(yaw_e - ref + 180.0, 360.0) - 180.0)
    panels = (
        *((f"{WORLD_AXES[frame][i]} [m]", truth.p_w_b[:, i], est.p_w_b[:, i]) for i in range(3)),
        ("yaw [deg]", yaw_t, yaw_e),
    )
    for i, (ax, (ylabel, yt, ye)) in enumerate(zip(axes, panels, strict=True)):
        ax.plot(truth.t_s, yt, **TRUTH_STYLE)
        if raw_panels is not None:
            ax.plot(raw_panels[0], raw_panels[1][i], **RAW_STYLE)
        if raw_panels is None:
            ax.plot(te, ye, **{**EST_STYLE, "label": label})
        else:
            ax.plot(te, ye, **{**EST_STYLE, **SMOOTH_STYLE, "label": label + " (smoothed)"})
        _mark_failures(ax, te, failed, label=i == 0)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"Estimated pose against truth (pad frame, {frame.upper()})")
    return fig


def figure_velocities(
    truth: PoseSeries,
    est: PoseSeries,
    *,
    t_offset_s: float = 0.0,
    label: str = "estimate",
    frame: str = "ned",
    raw: PoseSeries | None = None,
) -> Figure:
    """Body linear and angular velocity of the estimates against the truth over time.

    Panels without data on either side say so. Frames without a velocity estimate are marked
    by red ticks. ``frame``: body axes FRD (``ned``) or FLU (``enu``, converted series).
    ``raw``: as in :func:`figure_states`.
    """
    from vislog.viz.enu import BODY_AXES, BODY_NAME

    truth = _sorted(truth)
    est = _sorted(est)
    raw = None if raw is None else _sorted(raw)
    te = est.t_s + t_offset_s
    fig = _new_figure(12.0, 8.0)
    axes = fig.subplots(3, 2, sharex=True)
    groups = (
        (0, "v", "m/s", truth.v_b, est.v_b, BODY_AXES[frame]),
        (1, "ω", "rad/s", truth.omega_b, est.omega_b, ("roll rate", "pitch rate", "yaw rate")),
    )
    for col, sym, unit, vt, ve, names in groups:
        for row in range(3):
            ax = axes[row, col]
            if vt is not None:
                ax.plot(truth.t_s, vt[:, row], **TRUTH_STYLE)
            vr = None if raw is None else (raw.v_b if col == 0 else raw.omega_b)
            if raw is not None and vr is not None:
                ax.plot(raw.t_s + t_offset_s, vr[:, row], **RAW_STYLE)
            if ve is not None:
                style = {**EST_STYLE, "label": label}
                if vr is not None:
                    style.update(SMOOTH_STYLE, label=label + " (smoothed)")
                ax.plot(te, ve[:, row], **style)
                failed = ~np.all(np.isfinite(ve), axis=-1)
                _mark_failures(ax, te, failed, label=row == 0)
            if vt is None or ve is None:
                missing = "truth" if vt is None else "estimates"
                ax.text(
                    0.5,
                    0.5,
                    f"no {sym} in the {missing}",
                    ha="center",
                    va="center",
                    transform=ax.transAxes,
                    color="gray",
                )
            ax.set_ylabel(f"{sym}{'xyz'[row]} ({names[row]}) [{unit}]")
            ax.grid(True, alpha=0.3)
        if axes[0, col].get_legend_handles_labels()[0]:
            axes[0, col].legend(loc="best", fontsize="small")
        axes[2, col].set_xlabel("time [s]")
    axes[0, 0].set_title(f"linear velocity (body frame, {BODY_NAME[frame]})")
    axes[0, 1].set_title("angular velocity (body frame)")
    fig.suptitle("Estimated body velocities against truth")
    return fig


def _raw_states(
    truth: PoseSeries, raw: PoseSeries | None, t_offset_s: float
) -> tuple[FloatArray, list[FloatArray]] | None:
    """Times and x, y, z, yaw (deg, within ±180° of the truth) of the raw estimates."""
    if raw is None:
        return None
    raw = _sorted(raw)
    tr = raw.t_s + t_offset_s
    yaw = _yaw_deg(raw.q_w_b)
    if len(truth):
        ref = np.interp(tr, truth.t_s, np.degrees(np.unwrap(np.radians(_yaw_deg(truth.q_w_b)))))
        yaw = ref + (np.mod(yaw - ref + 180.0, 360.0) - 180.0)
    return tr, [raw.p_w_b[:, 0], raw.p_w_b[:, 1], raw.p_w_b[:, 2], yaw]


def figure_trajectory(
    truth: PoseSeries, est: PoseSeries, *, label: str = "estimate", frame: str = "ned"
) -> Figure:
    """Top view (east vs north, equal scale) and side view (horizontal distance vs height).

    The pad centre is the origin; start and end of the truth are marked. The series are NED;
    ``frame="enu"`` labels the (same) top view as ROS does: x east, y north, height z up.
    """
    truth = _sorted(truth)
    est = _sorted(est)
    fig = _new_figure(12.0, 5.5)
    top, side = fig.subplots(1, 2, width_ratios=[1.0, 1.3])
    for ax, (xt, yt, xe, ye) in (
        (top, (truth.p_w_b[:, 1], truth.p_w_b[:, 0], est.p_w_b[:, 1], est.p_w_b[:, 0])),
        (
            side,
            (
                np.hypot(truth.p_w_b[:, 0], truth.p_w_b[:, 1]),
                -truth.p_w_b[:, 2],
                np.hypot(est.p_w_b[:, 0], est.p_w_b[:, 1]),
                -est.p_w_b[:, 2],
            ),
        ),
    ):
        ax.plot(xt, yt, **TRUTH_STYLE)
        ax.plot(xe, ye, **{**EST_STYLE, "linestyle": "none", "alpha": 0.6, "label": label})
        if len(truth):
            ax.plot(xt[0], yt[0], "o", color="black", markerfacecolor="white", label="start")
            ax.plot(xt[-1], yt[-1], "s", color="black", label="end")
        ax.plot(
            0.0,
            0.0,
            marker="P",
            color="tab:orange",
            markersize=12,
            linestyle="none",
            label="pad centre",
        )
        ax.grid(True, alpha=0.3)
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x (east) [m]" if frame == "enu" else "y (east) [m]")
    top.set_ylabel("y (north) [m]" if frame == "enu" else "x (north) [m]")
    top.set_title("top view")
    side.set_xlabel("horizontal distance to the pad centre [m]")
    side.set_ylabel(
        "height above the pad (z up) [m]" if frame == "enu" else "height above the pad (−z) [m]"
    )
    side.set_title("side view")
    side.axhline(0.0, color="tab:brown", linewidth=2.0, label="pad plane")
    side.legend(loc="best", fontsize="small")
    fig.suptitle("Trajectory: estimate against truth")
    return fig


def _no_data(ax: Axes, message: str) -> None:
    ax.text(
        0.5,
        0.65,
        message,
        ha="center",
        va="center",
        transform=ax.transAxes,
        color="gray",
        bbox={"facecolor": "white", "edgecolor": "none"},
    )


def _finite_any(errors: Mapping[str, NDArray[Any]], keys: Sequence[str]) -> bool:
    return any(np.any(np.isfinite(np.asarray(errors[k], dtype=np.float64))) for k in keys)


def figure_errors_time(errors: Mapping[str, NDArray[Any]], *, frame: str = "ned") -> Figure:
    """Per-axis errors (estimate − truth) over time: position, attitude and, where present,
    linear and angular velocity. ``errors`` are the per-frame columns of a :class:`Report`
    (for ``frame="enu"`` converted by :func:`vislog.viz.enu.enu_errors`)."""
    from vislog.viz.enu import WORLD_AXES

    t = np.asarray(errors["t_truth_s"], dtype=np.float64)
    rows: list[tuple[str, tuple[str, ...], tuple[str, ...]]] = [
        (
            "position error [m]",
            ("err_x_m", "err_y_m", "err_z_m"),
            WORLD_AXES[frame],
        ),
        (
            "attitude error [deg]",
            ("err_roll_deg", "err_pitch_deg", "err_yaw_deg"),
            ("roll", "pitch", "yaw"),
        ),
    ]
    vel = ("err_vx_mps", "err_vy_mps", "err_vz_mps")
    ang = ("err_wx_radps", "err_wy_radps", "err_wz_radps")
    if _finite_any(errors, vel):
        rows.append(("body velocity error [m/s]", vel, ("vx", "vy", "vz")))
    if _finite_any(errors, ang):
        rows.append(("angular velocity error [rad/s]", ang, ("ωx", "ωy", "ωz")))
    fig = _new_figure(10.0, 2.4 * len(rows) + 1.0)
    axes = np.atleast_1d(fig.subplots(len(rows), 1, sharex=True))
    order = np.argsort(t, kind="stable")
    for ax, (label, keys, names) in zip(axes, rows, strict=True):
        for key, name, color in zip(keys, names, AXIS_COLORS, strict=True):
            ax.plot(
                t[order],
                np.asarray(errors[key], dtype=np.float64)[order],
                color=color,
                linewidth=0.7,
                alpha=0.85,
                label=name,
            )
        ax.axhline(0.0, color="gray", linewidth=0.8)
        if not _finite_any(errors, keys):
            _no_data(ax, "no valid estimate in the matched frames")
        if t.size and np.ptp(t) > 0:
            ax.set_xlim(float(np.min(t)), float(np.max(t)))
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small", ncols=3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Errors over time (estimate − truth)")
    return fig


def _binned_rmse(h: FloatArray, e: FloatArray, n_bins: int = 10) -> tuple[FloatArray, FloatArray]:
    ok = np.isfinite(h) & np.isfinite(e)
    if np.count_nonzero(ok) < 2 or np.ptp(h[ok]) <= 0:
        return np.zeros(0), np.zeros(0)
    edges = np.linspace(np.min(h[ok]), np.max(h[ok]), n_bins + 1)
    idx = np.clip(np.searchsorted(edges, h[ok], side="right") - 1, 0, n_bins - 1)
    sums = np.bincount(idx, weights=e[ok] ** 2, minlength=n_bins)
    counts = np.bincount(idx, minlength=n_bins)
    centres = 0.5 * (edges[:-1] + edges[1:])
    keep = counts > 0
    return centres[keep], np.sqrt(sums[keep] / counts[keep])


def figure_error_vs_height(errors: Mapping[str, NDArray[Any]]) -> Figure:
    """Horizontal and vertical position error, and attitude error, against height above the pad.

    Dots are frames; lines are the RMSE in 10 equal-width height bins.
    """
    h = np.asarray(errors["height_m"], dtype=np.float64)
    fig = _new_figure(12.0, 5.0)
    ax_p, ax_a = fig.subplots(1, 2, sharex=True)
    series = (
        (ax_p, "err_horiz_m", "horizontal", "tab:blue"),
        (ax_p, "err_vert_m", "vertical |dz|", "tab:orange"),
        (ax_a, "err_att_deg", "attitude (geodesic)", "tab:purple"),
    )
    for ax, key, name, color in series:
        e = np.asarray(errors[key], dtype=np.float64)
        ax.plot(
            h,
            e,
            linestyle="none",
            marker=".",
            markersize=3,
            alpha=0.4,
            color=color,
            label=f"{name}, per frame",
        )
        hc, rmse = _binned_rmse(h, e)
        ax.plot(
            hc,
            rmse,
            color=color,
            linewidth=2.0,
            marker="o",
            markersize=4,
            label=f"{name}, RMSE per height bin",
        )
    hf = h[np.isfinite(h)]
    if hf.size and np.ptp(hf) > 0:
        pad = 0.03 * float(np.ptp(hf))
        ax_p.set_xlim(float(np.min(hf)) - pad, float(np.max(hf)) + pad)
    if not _finite_any(errors, ("err_3d_m",)):
        _no_data(ax_p, "no valid estimate in the matched frames")
        _no_data(ax_a, "no valid estimate in the matched frames")
    ax_p.set_ylabel("position error [m]")
    ax_p.set_title("position error against height")
    ax_a.set_ylabel("attitude error [deg]")
    ax_a.set_title("attitude error against height")
    for ax in (ax_p, ax_a):
        ax.set_xlabel("height above the pad (truth −z) [m]")
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize="small")
    fig.suptitle("Error against height above the pad")
    return fig


def _cdf(ax: Axes, values: FloatArray, label: str, unit: str, color: str) -> bool:
    x = np.sort(values[np.isfinite(values)])
    if x.size == 0:
        return False
    y = np.arange(1, x.size + 1) / x.size
    med, p95 = float(np.median(x)), float(np.percentile(x, 95.0))
    ax.step(
        np.concatenate([[0.0], x]),
        np.concatenate([[0.0], y]),
        where="post",
        color=color,
        linewidth=1.5,
        label=f"{label}: median {med:.3g}, p95 {p95:.3g} {unit}",
    )
    return True


def figure_error_cdf(errors: Mapping[str, NDArray[Any]], *, label: str = "estimate") -> Figure:
    """Cumulative distributions of the error magnitudes: the pose estimator's (position,
    attitude) and the velocity estimator's (linear, angular). ``label`` names the estimator."""
    fig = _new_figure(11.0, 8.0)
    axes = fig.subplots(2, 2)
    panels = (
        (
            axes[0, 0],
            "position error [m]",
            "m",
            (("err_3d_m", "3-D"), ("err_horiz_m", "horizontal"), ("err_vert_m", "vertical")),
        ),
        (
            axes[0, 1],
            "attitude error [deg]",
            "deg",
            (("err_att_deg", "geodesic"), ("err_yaw_deg", "|yaw|")),
        ),
        (
            axes[1, 0],
            "body velocity error [m/s]",
            "m/s",
            (("err_v_mps", "‖v̂ − v‖"), ("err_speed_mps", "|speed|")),
        ),
        (axes[1, 1], "angular velocity error [rad/s]", "rad/s", (("err_w_radps", "‖ω̂ − ω‖"),)),
    )
    for ax, xlabel, unit, keys in panels:
        drawn = False
        for (key, name), color in zip(keys, ("tab:blue", "tab:orange", "tab:green"), strict=False):
            vals = np.abs(np.asarray(errors[key], dtype=np.float64))
            drawn |= _cdf(ax, vals, name, unit, color)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("fraction of frames")
        ax.set_ylim(0.0, 1.02)
        ax.grid(True, alpha=0.3)
        if drawn:
            ax.set_xlim(left=0.0)
            ax.legend(loc="lower right", fontsize="small")
        else:
            ax.text(
                0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes, color="gray"
            )
    axes[0, 0].set_title(f"pose ({label})")
    axes[0, 1].set_title(f"pose ({label})")
    axes[1, 0].set_title(f"velocity ({label})")
    axes[1, 1].set_title(f"velocity ({label})")
    fig.suptitle("Error CDFs")
    return fig


def save_figure(fig: Figure, path: str | Path, fmt: str = "png") -> None:
    """Write ``fig`` atomically as ``fmt`` (png, svg, pdf) without dates or version strings.

    The same figure gives byte-identical files on every run.
    """
    import matplotlib

    if fmt not in PLOT_FORMATS:
        raise ValueError(f"plot format must be one of {PLOT_FORMATS}, got {fmt!r}")
    metadata: dict[str, Any] = {
        "png": {"Software": None},
        "svg": {"Date": None, "Creator": None},
        "pdf": {"CreationDate": None, "ModDate": None, "Producer": None, "Creator": None},
    }[fmt]
    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": "vislog", "svg.fonttype": "path"}):
        fig.savefig(buf, format=fmt, dpi=DPI, metadata=metadata)
    write_bytes_atomic(path, buf.getvalue())


def write_report_plots(
    out_dir: str | Path,
    report: Report,
    estimates: PoseSeries,
    truth: PoseSeries,
    *,
    fmt: str = "png",
    label: str = "estimate",
    frame: str = "ned",
    raw: PoseSeries | None = None,
) -> list[Path]:
    """Write every report plot into ``out_dir``; returns the paths written.

    ``frame="enu"`` draws positions in ENU and body velocities in FLU (:mod:`vislog.viz.enu`).

    Files: ``states``, ``velocities`` (when either side has velocities), ``trajectory``,
    ``errors_time``, ``error_vs_height``, ``error_cdf`` (``.png`` or ``fmt``). With ``raw``
    (the per-frame values of a smoothed table), ``states`` and ``velocities`` show the raw
    and the smoothed estimates against the truth on the same axes.
    """
    out = Path(out_dir)
    t_off = report.association.t_offset_s
    ned_truth, ned_est, errors = truth, estimates, report.errors
    if frame == "enu":
        from vislog.viz.enu import enu_errors, to_enu

        truth, estimates, errors = to_enu(truth), to_enu(estimates), enu_errors(errors)
        raw = None if raw is None else to_enu(raw)
    figures: list[tuple[str, Figure]] = [
        (
            "states",
            figure_states(truth, estimates, t_offset_s=t_off, label=label, frame=frame, raw=raw),
        ),
    ]
    if any(a is not None for a in (truth.v_b, truth.omega_b, estimates.v_b, estimates.omega_b)):
        fig = figure_velocities(
            truth, estimates, t_offset_s=t_off, label=label, frame=frame, raw=raw
        )
        figures.append(("velocities", fig))
    figures += [
        ("trajectory", figure_trajectory(ned_truth, ned_est, label=label, frame=frame)),
        ("errors_time", figure_errors_time(errors, frame=frame)),
        ("error_vs_height", figure_error_vs_height(report.errors)),
        ("error_cdf", figure_error_cdf(report.errors, label=label)),
    ]
    paths: list[Path] = []
    for name, fig in figures:
        path = out / f"{name}.{fmt}"
        save_figure(fig, path, fmt)
        paths.append(path)
    return paths
