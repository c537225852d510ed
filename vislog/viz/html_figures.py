"""The Plotly figures of the interactive report page (``index.html``, :mod:`vislog.viz.html_report`).

Each estimate table on the page is a :class:`Track`; a single-flight page has one (two when the
table is smoothed: the smoothed values and the per-frame ``raw_*`` ones), a comparison page one
per table, overlaid on the same axes with a legend entry per track that toggles all of its
traces. Positions are in the pad frame ``w`` (NED: x north, y east, z down; ``frame="enu"``
draws series converted by :mod:`vislog.viz.enu`), attitudes as ZYX Euler angles in degrees,
velocities in the body frame, times in s on the truth's time base (estimate time + the
report's ``t_offset_s``). Every trace is decimated by :mod:`vislog.viz.decimate` to about
``n_out`` points and its count is recorded in a :class:`PointCount`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import plotly.graph_objects as go
from numpy.typing import NDArray
from plotly.subplots import make_subplots

from vislog.evaluation.series import PoseSeries
from vislog.geometry.so3 import euler_zyx_from_matrix, matrix_from_quat_wxyz
from vislog.viz.decimate import DEFAULT_POINTS, minmax_indices, status_indices, union_indices
from vislog.viz.html_page import esc

FloatArray = NDArray[np.float64]

#: Track colours (matplotlib's tab10, as the PNG figures).
COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf")
TRUTH_COLOR = "#000000"
#: Status colours: ``ok`` green, the failure reasons in this order, then grey.
STATUS_COLORS = ("#d62728", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf")


@dataclass(frozen=True, slots=True)
class PointCount:
    """How many points one trace of a figure draws out of how many the table holds."""

    figure: str
    trace: str
    shown: int
    total: int


@dataclass(frozen=True, slots=True)
class Track:
    """One estimate table on the page.

    Attributes
    ----------
    label : str
        Legend name.
    est : PoseSeries
        The estimates (times on the estimate's base; ``t_offset_s`` is added for display).
    t_offset_s : float
        Seconds added to the estimate times (the report's ``--t-offset``).
    errors : mapping of str to (M,) arrays, optional
        The report's per-frame error columns (``t_truth_s``, ``err_3d_m``, ``err_att_deg``,
        ``err_v_mps``, ``err_w_radps``, ``height_m``); None for a track without errors (raw).
    std : mapping of str to (F,) float arrays, optional
        1σ columns of the table (``x_std_m``, ..., ``wz_std_radps``, ``docs/cli.md``): bands
        around position, body velocity and angular velocity.
    color : str
        CSS colour of its traces.
    """

    label: str
    est: PoseSeries
    t_offset_s: float = 0.0
    errors: Mapping[str, NDArray[Any]] | None = None
    std: Mapping[str, FloatArray] | None = None
    color: str = COLORS[0]
    dash: str = "solid"


@dataclass(slots=True)
class Counts:
    """The :class:`PointCount` of every trace drawn, in drawing order."""

    items: list[PointCount] = field(default_factory=list)

    def add(self, figure: str, trace: str, shown: Any, total: Any) -> None:
        self.items.append(PointCount(figure, trace, int(shown), int(total)))


def euler_deg(q: FloatArray) -> FloatArray:
    """(F, 3) roll, pitch, yaw in degrees of ``(F, 4)`` quaternions (NaN rows stay NaN)."""
    out = np.full((q.shape[0], 3), np.nan)
    ok = np.all(np.isfinite(q), axis=-1) & (np.linalg.norm(q, axis=-1) > 1e-12)
    if np.any(ok):
        out[ok] = euler_zyx_from_matrix(matrix_from_quat_wxyz(q[ok]))
    return np.degrees(out)


def _sorted(s: PoseSeries) -> PoseSeries:
    return s.take(np.argsort(s.t_s, kind="stable"))


def _frames(s: PoseSeries) -> NDArray[np.int64]:
    return s.frame if s.frame is not None else np.arange(len(s), dtype=np.int64)


def _f32(a: NDArray[Any]) -> NDArray[np.float32]:
    """Values drawn (not times): float32 on the page, 7 significant digits, half the bytes."""
    return np.asarray(a, dtype=np.float32)


def _i32(a: NDArray[Any]) -> NDArray[np.int32]:
    """Frame numbers on the page (hover): int32."""
    return np.asarray(a, dtype=np.int32)


def _rgba(color: str, alpha: float) -> str:
    r, g, b = (int(color[i : i + 2], 16) for i in (1, 3, 5))
    return f"rgba({r},{g},{b},{alpha})"


def _yaw_near(yaw_deg: FloatArray, t: FloatArray, t_ref: FloatArray, ref: FloatArray) -> FloatArray:
    """``yaw_deg`` moved by multiples of 360° to within ±180° of the (unwrapped) ``ref``."""
    ok = np.isfinite(ref)
    if not np.any(ok):
        return yaw_deg
    r = np.interp(t, t_ref[ok], ref[ok])
    return r + (np.mod(yaw_deg - r + 180.0, 360.0) - 180.0)


def _state_rows(frame: str, has_v: bool, has_w: bool) -> list[tuple[str, str, int]]:
    """(y label, quantity, component) of the state rows of the time figure."""
    from vislog.viz.enu import BODY_AXES, WORLD_AXES

    rows = [(f"{WORLD_AXES[frame][i]} [m]", "p", i) for i in range(3)]
    rows += [(f"{n} [deg]", "e", i) for i, n in enumerate(("roll", "pitch", "yaw"))]
    if has_v:
        rows += [(f"v {BODY_AXES[frame][i]} [m/s]", "v", i) for i in range(3)]
    if has_w:
        rows += [(f"ω{'xyz'[i]} [rad/s]", "w", i) for i in range(3)]
    return rows


_STD_KEYS = {"p": ("x_std_m", "y_std_m", "z_std_m"), "v": ("vx_std_mps", "vy_std_mps", "vz_std_mps"),
             "w": ("wx_std_radps", "wy_std_radps", "wz_std_radps")}  # fmt: skip
_ERROR_ROWS = (
    ("err_3d_m", "position error ‖e‖ [m]"),
    ("err_att_deg", "attitude error [deg]"),
    ("err_v_mps", "velocity error ‖Δv‖ [m/s]"),
    ("err_w_radps", "ang. velocity error ‖Δω‖ [rad/s]"),
)


def _values(s: PoseSeries, qty: str, comp: int, euler: FloatArray) -> FloatArray | None:
    if qty == "p":
        return s.p_w_b[:, comp]
    if qty == "e":
        return euler[:, comp]
    arr = s.v_b if qty == "v" else s.omega_b
    return None if arr is None else arr[:, comp]


def status_labels(s: PoseSeries, kind: str) -> NDArray[np.str_] | None:
    """Per-frame statuses of ``kind`` (``pose`` or ``velocity``): the table's, else ``ok`` /
    ``no estimate`` from the finite numbers (a TUM file, a table without statuses)."""
    st = s.pose_status if kind == "pose" else s.velocity_status
    if st is not None:
        return np.where(np.char.str_len(st) == 0, "(empty)", st)
    if kind == "pose":
        return np.where(s.pose_valid, "ok", "no estimate")
    if s.v_b is None and s.omega_b is None:
        return None
    return np.where(s.velocity_valid, "ok", "no estimate")


class _TimeFigure:
    """Builder of the time figure: one shared x axis, rows of states, errors and statuses."""

    def __init__(self, truth: PoseSeries, tracks: list[Track], frame: str, n_out: int) -> None:
        self.truth, self.tracks, self.frame, self.n_out = _sorted(truth), tracks, frame, n_out
        self.counts = Counts()
        has_v = self.truth.v_b is not None or any(t.est.v_b is not None for t in tracks)
        has_w = self.truth.omega_b is not None or any(t.est.omega_b is not None for t in tracks)
        self.rows = _state_rows(frame, has_v, has_w)
        self.err_rows = [
            (k, lab) for k, lab in _ERROR_ROWS
            if any(t.errors is not None and np.any(np.isfinite(np.asarray(t.errors.get(k, [np.nan]), dtype=float))) for t in tracks)
        ]  # fmt: skip
        n = len(self.rows) + len(self.err_rows) + 1
        self.n_rows = n
        self.fig = make_subplots(rows=n, cols=1, shared_xaxes=True, vertical_spacing=0.25 / n)
        self.fig.update_layout(
            height=120 * n + 120, hovermode="closest", margin={"l": 70, "r": 20, "t": 40, "b": 40},
            legend={"orientation": "h", "y": 1.0, "yanchor": "bottom"},
        )  # fmt: skip

    def _line(self, row: int, x: FloatArray, y: FloatArray, frames: NDArray[np.int64] | None,
              name: str, group: str, color: str, *, first: bool, marker: bool, dash: str = "solid") -> None:  # fmt: skip
        idx = minmax_indices(y, self.n_out)
        self.counts.add("time", f"{name}: {self._ylabel(row)}", idx.size, np.isfinite(y).sum())
        kw: dict[str, Any] = {}
        if frames is not None:
            kw = {"customdata": _i32(frames[idx]),
                  "hovertemplate": f"{name}<br>frame %{{customdata}}<br>t = %{{x:.3f}} s<br>%{{y:.4g}}<extra></extra>"}  # fmt: skip
        self.fig.add_trace(
            go.Scatter(
                x=x[idx], y=_f32(y[idx]), name=name, legendgroup=group, showlegend=first,
                mode="lines+markers" if marker else "lines",
                line={"color": color, "width": 1.0 if marker else 1.6, "dash": dash},
                marker={"size": 3}, **kw,
            ),
            row=row, col=1,
        )  # fmt: skip

    def _band(self, row: int, x: FloatArray, y: FloatArray, sd: FloatArray, tr: Track) -> None:
        lo, hi = y - sd, y + sd
        idx = union_indices(lo, hi, n_out=self.n_out)
        idx = idx[np.isfinite(lo[idx]) & np.isfinite(hi[idx])]
        self.counts.add("time", f"{tr.label} 1σ band: {self._ylabel(row)}", 2 * idx.size,
                        2 * int(np.count_nonzero(np.isfinite(lo) & np.isfinite(hi))))  # fmt: skip
        common = {"legendgroup": tr.label, "showlegend": False, "hoverinfo": "skip", "mode": "lines",
                  "line": {"width": 0, "color": tr.color}}  # fmt: skip
        self.fig.add_trace(go.Scatter(x=x[idx], y=_f32(lo[idx]), **common), row=row, col=1)
        self.fig.add_trace(
            go.Scatter(x=x[idx], y=_f32(hi[idx]), fill="tonexty", fillcolor=_rgba(tr.color, 0.2),
                       name=f"{tr.label} ±1σ", **common),
            row=row, col=1,
        )  # fmt: skip

    def _ylabel(self, row: int) -> str:
        if row <= len(self.rows):
            return self.rows[row - 1][0]
        if row <= len(self.rows) + len(self.err_rows):
            return self.err_rows[row - len(self.rows) - 1][1]
        return "status"

    def build(self) -> go.Figure:
        tru = self.truth
        e_t = euler_deg(tru.q_w_b)
        e_t[:, 2] = np.degrees(np.unwrap(np.radians(np.nan_to_num(e_t[:, 2]))))
        e_t[~np.all(np.isfinite(euler_deg(tru.q_w_b)), axis=-1)] = np.nan
        for r, (_, qty, comp) in enumerate(self.rows, start=1):
            yt = _values(tru, qty, comp, e_t)
            if yt is not None:
                self._line(r, tru.t_s, yt, None, "truth", "truth", TRUTH_COLOR, first=r == 1,
                           marker=False)  # fmt: skip
        for tr in self.tracks:
            est = _sorted(tr.est)
            te = est.t_s + tr.t_offset_s
            e_e = euler_deg(est.q_w_b)
            e_e[:, 2] = _yaw_near(e_e[:, 2], te, tru.t_s, e_t[:, 2])
            std = None if tr.std is None else {k: np.asarray(v)[np.argsort(tr.est.t_s, kind="stable")] for k, v in tr.std.items()}  # fmt: skip
            first = True
            for r, (_, qty, comp) in enumerate(self.rows, start=1):
                y = _values(est, qty, comp, e_e)
                if y is None or not np.any(np.isfinite(y)):
                    continue
                if std is not None and qty in _STD_KEYS and _STD_KEYS[qty][comp] in std:
                    sd = std[_STD_KEYS[qty][comp]]
                    if np.any(np.isfinite(sd)):
                        self._band(r, te, y, sd, tr)
                self._line(r, te, y, _frames(est), tr.label, tr.label, tr.color, first=first,
                           marker=True, dash=tr.dash)  # fmt: skip
                first = False
        for i, (key, _) in enumerate(self.err_rows):
            r = len(self.rows) + 1 + i
            for tr in self.tracks:
                if tr.errors is None or key not in tr.errors:
                    continue
                t = np.asarray(tr.errors["t_truth_s"], dtype=np.float64)
                o = np.argsort(t, kind="stable")
                fr = tr.errors.get("frame")
                frames = None if fr is None else np.asarray(fr, dtype=np.int64)[o]
                self._line(r, t[o], np.asarray(tr.errors[key], dtype=np.float64)[o], frames,
                           tr.label, tr.label, tr.color, first=False, marker=True, dash=tr.dash)  # fmt: skip
        self._statuses(self.n_rows)
        for r in range(1, self.n_rows + 1):
            self.fig.update_yaxes(title_text=self._ylabel(r), title_font={"size": 10}, row=r, col=1)
        self.fig.update_xaxes(title_text="time [s]", row=self.n_rows, col=1)
        self.fig.update_yaxes(exponentformat="e")  # not SI prefixes: "6f" is 6e-15, not feet
        return self.fig

    def _statuses(self, row: int) -> None:
        """The status timeline: a line per track and kind, a colour per status (one trace per
        status and line, so every array is numeric: frames in ``customdata``, the line's index
        as y, its name on the axis)."""
        lines: list[str] = []
        parts: list[tuple[str, int, FloatArray, NDArray[np.int64]]] = []
        for tr in self.tracks:
            est = _sorted(tr.est)
            te = est.t_s + tr.t_offset_s
            for kind in ("pose", "velocity"):
                st = status_labels(est, kind)
                if st is None:
                    continue
                idx = status_indices(st, self.n_out)
                line = f"{tr.label} {kind}"
                self.counts.add("time", f"status: {line}", idx.size, st.size)
                for s in np.unique(st[idx]):
                    sel = idx[st[idx] == s]
                    parts.append((str(s), len(lines), te[sel], _frames(est)[sel]))
                lines.append(line)
        statuses = sorted({p[0] for p in parts}, key=lambda s: (s != "ok", s))
        others = [s for s in statuses if s != "ok"]
        for s, k, x, frames in sorted(parts, key=lambda p: statuses.index(p[0])):
            color = "#2ca02c" if s == "ok" else STATUS_COLORS[others.index(s) % len(STATUS_COLORS)]
            first = not any(t.legendgroup == f"status:{s}" for t in self.fig.data)
            self.fig.add_trace(
                go.Scatter(
                    x=x, y=np.full(x.size, k, dtype=np.int8), mode="markers", name=f"status: {s}",
                    legendgroup=f"status:{s}", showlegend=first,
                    marker={"color": color, "size": 7, "symbol": "line-ns-open", "line": {"width": 2, "color": color}},
                    customdata=_i32(frames),
                    hovertemplate=f"frame %{{customdata}}<br>t = %{{x:.3f}} s<br>{esc(lines[k])}: {esc(s)}<extra></extra>",
                ),
                row=row, col=1,
            )  # fmt: skip
        self.fig.update_yaxes(tickvals=list(range(len(lines))), ticktext=lines,
                              range=[-0.6, len(lines) - 0.4], row=row, col=1)  # fmt: skip


def time_figure(
    truth: PoseSeries, tracks: list[Track], *, frame: str = "ned", n_out: int = DEFAULT_POINTS
) -> tuple[go.Figure, str, Counts]:
    """Position, attitude, velocities (with 1σ bands), errors and the status timeline over time.

    One figure of rows with one shared x axis (Plotly's ``shared_xaxes``: zooming or panning
    one row moves them all). Returns the figure, the Plotly subplot id of the status timeline
    (``"x9y9"``: hovering a point there shows its frame, time and status) and the point counts.
    """
    b = _TimeFigure(truth, tracks, frame, n_out)
    fig = b.build()
    sub = "xy" if b.n_rows == 1 else f"x{b.n_rows}y{b.n_rows}"
    return fig, sub, b.counts


def trajectory_figure(
    truth: PoseSeries, tracks: list[Track], counts: Counts, *, n_out: int = DEFAULT_POINTS
) -> go.Figure:
    """The trajectory in 3-D (east, north, height) and as top (east vs north, equal scale) and
    side (horizontal distance to the pad centre vs height) views, estimates over the truth.

    Always drawn in the pad frame's geographic axes (east, north, up = ``-z``), whatever
    ``--frame``; the pad centre is the origin.
    """
    fig = make_subplots(
        rows=1, cols=3, specs=[[{"type": "scene"}, {"type": "xy"}, {"type": "xy"}]],
        subplot_titles=("3-D (east, north, height)", "top view", "side view"),
        column_widths=[0.4, 0.3, 0.3],
    )  # fmt: skip
    series: list[tuple[str, str, PoseSeries, str, Track | None, str]] = [
        ("truth", "truth", _sorted(truth), TRUTH_COLOR, None, "solid")
    ]
    series += [(t.label, t.label, _sorted(t.est), t.color, t, t.dash) for t in tracks]
    for name, group, s, color, tr, dash in series:
        p = s.p_w_b
        idx = union_indices(p[:, 0], p[:, 1], p[:, 2], n_out=n_out)
        idx = idx[np.all(np.isfinite(p[idx]), axis=-1)]
        counts.add(
            "trajectory", name, idx.size, int(np.count_nonzero(np.all(np.isfinite(p), axis=-1)))
        )
        east, north, up = _f32(p[idx, 1]), _f32(p[idx, 0]), _f32(-p[idx, 2])
        horiz = np.hypot(east, north)
        is_truth = tr is None
        mode = "lines" if is_truth else "markers"
        common: dict[str, Any] = {"name": name, "legendgroup": group, "mode": mode}
        line = {"color": color, "width": 3 if is_truth else 1, "dash": dash}
        mk = {"color": color, "size": 2 if not is_truth else 1}
        cd = None if is_truth else _i32(_frames(s)[idx])
        ht = None if is_truth else f"{name}<br>frame %{{customdata}}<extra></extra>"
        fig.add_trace(go.Scatter3d(x=east, y=north, z=up, line=line, marker=mk, showlegend=True,
                                   customdata=cd, hovertemplate=ht, **common), row=1, col=1)  # fmt: skip
        fig.add_trace(go.Scatter(x=east, y=north, line=line, marker={**mk, "size": 4}, showlegend=False,
                                 customdata=cd, hovertemplate=ht, **common), row=1, col=2)  # fmt: skip
        fig.add_trace(go.Scatter(x=horiz, y=up, line=line, marker={**mk, "size": 4}, showlegend=False,
                                 customdata=cd, hovertemplate=ht, **common), row=1, col=3)  # fmt: skip
    pad = {"mode": "markers", "marker": {"symbol": "cross", "size": 10, "color": "#ff7f0e"},
           "name": "pad centre", "legendgroup": "pad"}  # fmt: skip
    fig.add_trace(go.Scatter(x=[0.0], y=[0.0], showlegend=True, **pad), row=1, col=2)
    fig.add_trace(go.Scatter(x=[0.0], y=[0.0], showlegend=False, **pad), row=1, col=3)
    fig.update_xaxes(title_text="east [m]", row=1, col=2)
    fig.update_yaxes(title_text="north [m]", scaleanchor="x", scaleratio=1.0, row=1, col=2)
    fig.update_xaxes(title_text="horizontal distance to the pad centre [m]", row=1, col=3)
    fig.update_yaxes(title_text="height above the pad (−z) [m]", row=1, col=3)
    fig.update_layout(
        height=520, margin={"l": 60, "r": 20, "t": 60, "b": 40},
        scene={"xaxis_title": "east [m]", "yaxis_title": "north [m]", "zaxis_title": "height [m]",
               "aspectmode": "data"},
    )  # fmt: skip
    return fig


def height_figure(tracks: list[Track], counts: Counts, *, n_out: int = DEFAULT_POINTS) -> go.Figure:
    """Position and attitude errors against the true height above the pad (a dot per frame)."""
    fig = make_subplots(rows=1, cols=2, subplot_titles=("position error ‖e‖", "attitude error"))
    for tr in tracks:
        if tr.errors is None:
            continue
        h = np.asarray(tr.errors["height_m"], dtype=np.float64)
        fr = tr.errors.get("frame")
        for col, (key, unit) in enumerate((("err_3d_m", "m"), ("err_att_deg", "deg")), start=1):
            e = np.asarray(tr.errors[key], dtype=np.float64)
            e = np.where(np.isfinite(h), e, np.nan)
            idx = minmax_indices(e, n_out)
            counts.add(
                "error vs height", f"{tr.label}: {key}", idx.size, np.count_nonzero(np.isfinite(e))
            )
            cd = None if fr is None else _i32(np.asarray(fr)[idx])
            fig.add_trace(
                go.Scatter(x=_f32(h[idx]), y=_f32(e[idx]), mode="markers", name=tr.label, legendgroup=tr.label,
                           showlegend=col == 1, marker={"color": tr.color, "size": 4, "opacity": 0.6},
                           customdata=cd,
                           hovertemplate=f"{tr.label}<br>frame %{{customdata}}<br>height %{{x:.3g}} m<br>%{{y:.4g}} {unit}<extra></extra>"),
                row=1, col=col,
            )  # fmt: skip
    for col, ylab in ((1, "position error [m]"), (2, "attitude error [deg]")):
        fig.update_xaxes(title_text="height above the pad (truth −z) [m]", row=1, col=col)
        fig.update_yaxes(title_text=ylab, rangemode="tozero", row=1, col=col)
    fig.update_yaxes(exponentformat="e")
    fig.update_layout(height=420, margin={"l": 60, "r": 20, "t": 60, "b": 40})
    return fig
