"""One figure comparing several estimate files against one truth (``vislog report A B ...``).

Top row: the 3-D position error and the attitude error over time, one line per estimate file;
bottom row: their cumulative distributions. matplotlib's object API only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from vislog.evaluation.metrics import Report


def figure_comparison(labels: Sequence[str], reports: Sequence[Report]) -> Figure:
    """Position (m) and attitude (deg) errors, estimate − truth unaligned, one line per file.

    Parameters
    ----------
    labels : sequence of str
        One name per report (the legend).
    reports : sequence of Report
        From :func:`vislog.evaluation.metrics.compare_to_truth`, against the same truth.
    """
    from vislog.viz.plots import DPI

    fig = Figure(figsize=(12.0, 8.0), dpi=DPI, layout="constrained")
    axes = fig.subplots(2, 2)
    panels = (("err_3d_m", "position error ‖p̂ − p‖ [m]"), ("err_att_deg", "attitude error [deg]"))
    for col, (key, name) in enumerate(panels):
        for lab, rep in zip(labels, reports, strict=True):
            t = np.asarray(rep.errors["t_truth_s"], dtype=np.float64)
            e = np.asarray(rep.errors[key], dtype=np.float64)
            order = np.argsort(t, kind="stable")
            axes[0, col].plot(t[order], e[order], linewidth=0.8, label=lab)
            x = np.sort(e[np.isfinite(e)])
            if x.size:
                axes[1, col].step(x, np.arange(1, x.size + 1) / x.size, where="post", label=lab)
        axes[0, col].set_xlabel("time [s]")
        axes[0, col].set_ylabel(name)
        axes[1, col].set_xlabel(name)
        axes[1, col].set_ylabel("fraction of frames")
        for ax in axes[:, col]:
            ax.grid(True, alpha=0.3)
            ax.legend(loc="best", fontsize="small")
    fig.suptitle(f"{len(labels)} estimates against one truth (unaligned errors)")
    return fig
