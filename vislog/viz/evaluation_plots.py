"""Plots of the Monte Carlo evaluation (paper §4, Figs. 2-3; ``vislog evaluate``).

matplotlib's object API only (``matplotlib.figure.Figure`` on the Agg canvas): no pyplot, no
global state, never shown. Each ``figure_*`` function takes an
:class:`~vislog.evaluation.montecarlo.EvaluationResult` and returns a Figure;
:func:`save_png` writes it atomically (temporary file, then rename) and without a date or
version string, so the same result gives the same bytes.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from vislog.evaluation.montecarlo import EvalSetup, EvaluationResult, motion_cells

#: Raster resolution; PNG size in px = figure size in inches × DPI.
DPI = 100
NOISE_SIZE_IN = (11.0, 4.4)
MOTION_SIZE_IN = (12.0, 7.6)
DISCRETE_SIZE_IN = (13.0, 4.4)

_STYLE = {
    "planar": {"color": "#1f77b4", "marker": "o", "label": "planar differential (paper)"},
    "eight_point": {"color": "#d62728", "marker": "s", "label": "differential 8-point (Ma et al.)"},
    "linear": {"color": "#7f7f7f", "marker": "o", "label": "linear (homography decomposition)"},
    "refined": {"color": "#2ca02c", "marker": "s", "label": "refined (LM on reprojection)"},
}


def _new_figure(size: tuple[float, float]) -> Figure:
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _setup_text(res: EvaluationResult, noise: bool = True) -> str:
    s: EvalSetup = res.setup
    parts = [
        f"{res.trials} trials per case, seed {res.seed}",
        f"{s.n_points} points, {s.fov_deg:g}° FOV (f = {s.focal_px:g} px, "
        f"{s.image_size_px[0]}×{s.image_size_px[1]} px)",
    ]
    if res.experiment == "discrete":
        parts.append(
            f"d0 = {s.reference_distance:g}, rotation {s.pose_rotation_range_deg[0]:g}–"
            f"{s.pose_rotation_range_deg[1]:g}°, |p|/d0 {s.pose_translation_range[0]:g}–"
            f"{s.pose_translation_range[1]:g}"
        )
    else:
        parts.append(
            f"8-point depths {s.depth_min:g}–{s.depth_max:g}, plane at {s.plane_distance:g} "
            f"(focal lengths); |v| {s.speed_range[0]:g}–{s.speed_range[1]:g} /frame, "
            f"|ω| {s.rate_range_deg[0]:g}–{s.rate_range_deg[1]:g}°/frame"
        )
    if not noise:
        parts.append(f"noise {s.motion_noise_px:g} px on points and velocities")
    return "; ".join(parts[:2]) + "\n" + "; ".join(parts[2:])


def _band(
    ax: Axes,
    x: NDArray[np.float64],
    mean: NDArray[np.float64],
    std: NDArray[np.float64],
    median: NDArray[np.float64] | None,
    key: str,
) -> None:
    st = _STYLE[key]
    ax.plot(
        x, mean, color=st["color"], marker=st["marker"], ms=4, lw=1.6, label=f"{st['label']}: mean"
    )
    ax.fill_between(
        x,
        np.maximum(mean - std, 0.0),
        mean + std,
        color=st["color"],
        alpha=0.15,
        lw=0,
        label="± 1 std",
    )
    if median is not None:
        ax.plot(x, median, color=st["color"], ls="--", lw=1.0, label="median")


def figure_noise(res: EvaluationResult) -> Figure:
    """Fig. 2: translation-direction and relative angular-velocity error against noise (px)."""
    t = res.table
    fig = _new_figure(NOISE_SIZE_IN)
    axes = fig.subplots(1, 2)
    panels = (
        ("t_err_deg", "translation direction error ∠(v, v̂) [deg]"),
        ("w_err_rel", "angular velocity error ‖ω − ω̂‖ / ‖ω‖ [–]"),
    )
    for ax, (metric, ylabel) in zip(axes, panels, strict=True):
        for alg in ("planar", "eight_point"):
            sel = t["algorithm"] == alg
            _band(
                ax,
                t["noise_px"][sel],
                t[f"{metric}_mean"][sel],
                t[f"{metric}_std"][sel],
                t[f"{metric}_median"][sel],
                alg,
            )
        ax.set_xlabel("noise σ on image points and velocities [px]")
        ax.set_ylabel(ylabel)
        ax.set_xlim(left=0.0)
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=7.5)
    axes[0].set_ylim(
        0.0, min(95.0, float(np.nanmax(t["t_err_deg_mean"] + t["t_err_deg_std"])) * 1.05 + 1e-9)
    )
    s = res.setup
    fig.suptitle(
        f"Noise sensitivity (paper Fig. 2): translation along camera {s.noise_translation_axis} "
        "(lateral), rotation about a random axis; noise on points and velocities\n"
        + _setup_text(res),
        fontsize=9,
    )
    return fig


def figure_motion(res: EvaluationResult) -> Figure:
    """Fig. 3: mean ± std error per (translation axis, rotation axis) cell, both algorithms."""
    t = res.table
    cells = motion_cells()
    fig = _new_figure(MOTION_SIZE_IN)
    axes = fig.subplots(2, 1, sharex=True)
    xpos = np.arange(len(cells), dtype=np.float64)
    width = 0.38
    panels = (
        ("t_err_deg", "translation direction\nerror [deg]"),
        ("w_err_rel", "angular velocity error\n‖ω − ω̂‖ / ‖ω‖ [–]"),
    )
    for ax, (metric, ylabel) in zip(axes, panels, strict=True):
        for k, alg in enumerate(("planar", "eight_point")):
            sel = t["algorithm"] == alg
            mean = t[f"{metric}_mean"][sel]
            std = t[f"{metric}_std"][sel]
            st = _STYLE[alg]
            off = (k - 0.5) * width
            ax.bar(
                xpos + off,
                mean,
                width,
                color=st["color"],
                alpha=0.85,
                label=f"{st['label']}: mean ± std",
            )
            ax.errorbar(
                xpos + off,
                mean,
                yerr=[np.minimum(std, mean), std],
                fmt="none",
                ecolor="black",
                elinewidth=0.8,
                capsize=2.5,
            )
            ax.plot(
                xpos + off,
                t[f"{metric}_median"][sel],
                ls="none",
                marker="_",
                ms=10,
                color="black",
                label="median" if k == 0 else None,
            )
        for b in (2.5, 5.5):
            ax.axvline(b, color="0.5", lw=0.8)
        ax.set_ylabel(ylabel)
        top = float(np.nanmax(t[f"{metric}_mean"] + t[f"{metric}_std"]))
        ax.set_ylim(0.0, 1.18 * top if np.isfinite(top) and top > 0 else 1.0)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].legend(loc="upper center", fontsize=8, ncol=3)
    axes[1].set_xticks(xpos)
    axes[1].set_xticklabels([f"T {a} / R {b}" for a, b in cells])
    axes[1].set_xlabel(
        "translation axis / rotation axis (camera frame; z = optical axis = plane normal)"
    )
    fig.suptitle("Motion sensitivity (paper Fig. 3)\n" + _setup_text(res, noise=False), fontsize=9)
    return fig


def figure_discrete(res: EvaluationResult) -> Figure:
    """Discrete pose estimator against noise: rotation, translation and normal errors."""
    t = res.table
    fig = _new_figure(DISCRETE_SIZE_IN)
    axes = fig.subplots(1, 3)
    panels = (
        ("r_err_deg", "rotation error (geodesic) [deg]"),
        ("p_err_rel", "position error ‖p̂ − p‖ / ‖p‖ [–]"),
        ("n_err_deg", "plane normal error ∠(n, n̂) [deg]"),
    )
    for ax, (metric, ylabel) in zip(axes, panels, strict=True):
        for method in ("linear", "refined"):
            sel = t["method"] == method
            med = t.get(f"{metric}_median")
            _band(
                ax,
                t["noise_px"][sel],
                t[f"{metric}_mean"][sel],
                t[f"{metric}_std"][sel],
                None if med is None else med[sel],
                method,
            )
        ax.set_xlabel("noise σ on current and reference points [px]")
        ax.set_ylabel(ylabel)
        ax.set_xlim(left=0.0)
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=7.5)
    fig.suptitle(
        "Discrete planar pose estimator (reference image): linear vs refined\n" + _setup_text(res),
        fontsize=9,
    )
    return fig


FIGURES = {"noise": figure_noise, "motion": figure_motion, "discrete": figure_discrete}


def figure_for(res: EvaluationResult) -> Figure:
    """The figure of ``res.experiment``."""
    return FIGURES[res.experiment](res)


def save_png(fig: Figure, path: str | os.PathLike[str]) -> Path:
    """Write ``fig`` as PNG atomically (:mod:`vislog.io.atomic`)."""
    from vislog.io.atomic import atomic_output

    out = Path(path)
    with atomic_output(out) as fh:
        fig.savefig(fh, format="png", dpi=DPI, metadata={"Software": None})
    return out
