"""Monte Carlo performance evaluation of the estimators: the paper's §4 (Figs. 2 and 3).

Three experiments, each a table of error statistics over independent random trials:

- :func:`run_noise` (Fig. 2): translation-direction and angular-velocity errors of the planar
  differential algorithm (``vislog.estimation.differential``) and the differential 8-point
  algorithm (``vislog.estimation.eight_point``) against the image noise level.
- :func:`run_motion` (Fig. 3): the same errors over the 3 × 3 grid of translation axis ×
  rotation axis at a fixed noise level (3 px).
- :func:`run_discrete`: the discrete (reference-image) pose estimator, linear against refined,
  against the noise level.

Protocol (paper §4; ``docs/evaluation.md`` has it in full, with the reasons for the specifics the
paper leaves open, which are fields of :class:`EvalSetup`):

- 50 points drawn uniformly in normalized coordinates within ``±tan 30°`` (a 60° field of view;
  a 640 × 640 px image with ``f = 554`` px).
- 8-point algorithm: depths ``Z ~ U[100, 400]`` focal lengths. Planar algorithm: the same image
  points on the fronto-parallel plane ``Z = 250`` (``n = e3``, ``d = 250``).
- Time unit one frame: speed ``|v| ~ U[10, 20]`` focal lengths/frame (4-8 % of the plane
  distance per frame), rotation rate ``|ω| ~ U[2°, 4°]``/frame (median flow ≈ 40 px/frame in the
  noise experiment). These are 4× the magnitudes first tried (``docs/evaluation.md``, "Choice of
  motion magnitude"); at those (median flow ≈ 10 px/frame) the 8-point algorithm breaks down at 3 px for every motion,
  translation along the optical axis included (see ``docs/evaluation.md``).
  Exact instantaneous flow of the paper's motion model ``Ẋ = −(ω̂X + v)``; i.i.d. Gaussian
  noise of ``σ_px / f`` on both the image points and the image velocities (per frame).
- Noise experiment: translation along the camera x axis (lateral), rotation about a uniformly
  random axis. Motion experiment: translation along ``+e_a``, rotation about ``+e_b``.

Randomness: trial ``i`` draws everything from its own stream
``np.random.default_rng(SeedSequence(seed).spawn(trials)[i])``, and uses the same draws
(points, depths, magnitudes, unit noise) at every noise level and in every grid cell (common
random numbers). Trials are processed in fixed chunks of :data:`CHUNK` frames through the
batched estimators, so the results do not depend on the number of worker processes.

Metrics (``docs/evaluation.md``), per (case, algorithm), over the trials whose estimate is
usable: translation-direction angle ``∠(v, v̂)`` (deg), relative angular-velocity error
``‖ω − ω̂‖/‖ω‖``, their mean, standard deviation and median, and the bias (the error of the mean
estimate): ``∠(mean v̂/‖v̂‖, v/‖v‖)`` and ``‖mean (ω̂ − ω)/‖ω‖‖``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.estimation.differential import estimate_velocity_planar
from vislog.estimation.discrete import estimate_pose_linear, refine_pose
from vislog.estimation.eight_point import estimate_velocity_eight_point
from vislog.estimation.status import Status, usable
from vislog.geometry.so3 import angle_between_rotations, exp_so3

FloatArray = NDArray[np.float64]
Column = NDArray[Any]
Table = dict[str, Column]
ProgressFn = Callable[[int, int], None]

#: Trials per batch (frames per estimator call). Fixed, so results do not depend on ``jobs``.
CHUNK = 64
#: Unit vectors of the camera axes, by name.
AXES: dict[str, FloatArray] = {
    "x": np.array([1.0, 0.0, 0.0]),
    "y": np.array([0.0, 1.0, 0.0]),
    "z": np.array([0.0, 0.0, 1.0]),
}
VELOCITY_ALGORITHMS = ("planar", "eight_point")
DISCRETE_METHODS = ("linear", "refined")


@dataclass(frozen=True)
class EvalSetup:
    """Parameters of the Monte Carlo protocol (the paper leaves those marked * open).

    Attributes
    ----------
    focal_px : float
        Focal length* (px); noise in px is divided by it. 554 px gives 60° over 640 px.
    image_size_px : (int, int)
        Nominal image size* (width, height) covering the field of view.
    fov_deg : float
        Full field of view; points are uniform in ``±tan(fov/2)`` in both normalized coordinates.
    n_points : int
        Points per trial (50).
    depth_min, depth_max : float
        Depth range of the 8-point scene (focal lengths; 100 and 400).
    plane_distance : float
        Distance of the fronto-parallel plane of the planar scene, ``(zmin + zmax) / 2 = 250``.
    speed_range : (float, float)
        ``|v|`` range* in focal lengths per frame.
    rate_range_deg : (float, float)
        ``|ω|`` range* in degrees per frame.
    noise_levels_px : tuple of float
        Noise levels of the noise experiments (px).
    motion_noise_px : float
        Noise level of the motion grid (3 px).
    noise_translation_axis : str
        Translation axis of the noise experiment (``"x"``: lateral).
    pose_rotation_range_deg, pose_translation_range : (float, float)
        Discrete experiment*: rotation angle of the current camera relative to the reference
        (deg, random axis) and ``|p| / d0`` (random direction).
    reference_distance : float
        Discrete experiment: distance ``d0`` of the reference camera to the plane (250).
    """

    focal_px: float = 554.0
    image_size_px: tuple[int, int] = (640, 640)
    fov_deg: float = 60.0
    n_points: int = 50
    depth_min: float = 100.0
    depth_max: float = 400.0
    plane_distance: float = 250.0
    speed_range: tuple[float, float] = (10.0, 20.0)
    rate_range_deg: tuple[float, float] = (2.0, 4.0)
    noise_levels_px: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0)
    motion_noise_px: float = 3.0
    noise_translation_axis: str = "x"
    pose_rotation_range_deg: tuple[float, float] = (5.0, 20.0)
    pose_translation_range: tuple[float, float] = (0.1, 0.3)
    reference_distance: float = 250.0
    units: dict[str, str] = field(
        default_factory=lambda: {
            "length": "focal lengths (normalized image units x depth)",
            "time": "frames (velocities per frame)",
            "noise": "px at focal_px, i.i.d. Gaussian on x and xdot (x and x0 for discrete)",
        }
    )

    def __post_init__(self) -> None:
        if self.n_points < 8:
            raise ValueError(f"n_points must be >= 8, got {self.n_points}")
        if self.noise_translation_axis not in AXES:
            raise ValueError(
                f"noise_translation_axis must be x, y or z, got {self.noise_translation_axis!r}"
            )
        if not self.noise_levels_px or min(self.noise_levels_px) < 0:
            raise ValueError("noise_levels_px must be a non-empty tuple of levels >= 0")

    def describe(self) -> dict[str, Any]:
        """JSON-serializable description (for the output's metadata)."""
        return asdict(self)


@dataclass(frozen=True)
class EvaluationResult:
    """One experiment's result table and how it was made.

    Attributes
    ----------
    experiment : str
        ``"noise"``, ``"motion"`` or ``"discrete"``.
    table : dict of str to (R,) arrays
        Columns in output order, one row per (case, algorithm).
    setup : EvalSetup
    trials, seed : int
    """

    experiment: str
    table: Table
    setup: EvalSetup
    trials: int
    seed: int

    @property
    def columns(self) -> list[str]:
        return list(self.table)

    def rows(self) -> list[tuple[Any, ...]]:
        """The table as row tuples (Python scalars)."""
        cols = [self.table[c].tolist() for c in self.table]
        return list(zip(*cols, strict=True))

    def metadata(self) -> dict[str, Any]:
        return {
            "experiment": self.experiment,
            "trials": self.trials,
            "seed": self.seed,
            "setup": self.setup.describe(),
        }


# --------------------------------------------------------------------------------------------
# scene generation (pure functions of the per-trial draws)


def _unit(a: FloatArray) -> FloatArray:
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    return a / np.where(n > 0, n, 1.0)


def _angle_deg(a: FloatArray, b: FloatArray) -> FloatArray:
    """Angle between vectors ``(..., 3)`` in degrees (stable atan2 form)."""
    c = np.linalg.norm(np.cross(a, b), axis=-1)
    d = np.sum(a * b, axis=-1)
    return np.degrees(np.arctan2(c, d))


def image_flow(X: FloatArray, omega: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Normalized image points and exact image velocities of static points.

    Paper eq. (2)-(3): ``Ẋ = −(ω̂X + v)``, ``x = X/Z``, ``ẋ = (Ẋ − x Ż)/Z``.

    Parameters
    ----------
    X : (F, N, 3)
        Points in the camera frame (``Z > 0``).
    omega, v : (F, 3)
        Camera angular (rad/frame) and linear velocity, camera frame.

    Returns
    -------
    x, xdot : (F, N, 2)
    """
    Z = X[..., 2:3]
    x = X[..., :2] / Z
    Xd = -(np.cross(omega[:, None, :], X) + v[:, None, :])
    xd = (Xd[..., :2] - x * Xd[..., 2:3]) / Z
    return x, xd


def _velocity_draws(seeds: Sequence[np.random.SeedSequence], s: EvalSetup) -> dict[str, FloatArray]:
    """Per-trial random draws of the velocity experiments, stacked over trials ``T``."""
    N = s.n_points
    keys = ("xy", "depth_u", "speed_u", "rate_u", "axis", "zx", "zxd")
    out: dict[str, list[FloatArray]] = {k: [] for k in keys}
    for ss in seeds:
        rng = np.random.default_rng(ss)
        out["xy"].append(rng.uniform(-1.0, 1.0, (N, 2)))
        out["depth_u"].append(rng.random(N))
        out["speed_u"].append(rng.random(1))
        out["rate_u"].append(rng.random(1))
        out["axis"].append(rng.standard_normal(3))
        out["zx"].append(rng.standard_normal((N, 2)))
        out["zxd"].append(rng.standard_normal((N, 2)))
    return {k: np.stack(v) for k, v in out.items()}


def _velocity_errors(
    s: EvalSetup,
    draws: dict[str, FloatArray],
    v_axes: FloatArray,
    w_axes: FloatArray | None,
    noise_px: FloatArray,
) -> dict[str, FloatArray]:
    """Run both velocity algorithms on ``C`` cases × ``T`` trials.

    ``v_axes (C, 3)``: translation direction per case; ``w_axes (C, 3)`` rotation axis per
    case, or None for the per-trial random axis; ``noise_px (C,)``. Returns per-trial arrays
    ``(C, T)`` (errors) and ``(C, T, 3)`` (estimated unit translation, scaled ω error vector).
    """
    C, T, N = v_axes.shape[0], draws["xy"].shape[0], s.n_points
    tan_half = np.tan(np.radians(s.fov_deg) / 2.0)
    xy = draws["xy"] * tan_half  # (T, N, 2)
    speed = s.speed_range[0] + (s.speed_range[1] - s.speed_range[0]) * draws["speed_u"]  # (T, 1)
    r0, r1 = np.radians(s.rate_range_deg)
    rate = r0 + (r1 - r0) * draws["rate_u"]
    v = speed[None, :, :] * v_axes[:, None, :]  # (C, T, 3)
    if w_axes is None:
        omega = np.broadcast_to(rate * _unit(draws["axis"]), (C, T, 3))
    else:
        omega = rate[None, :, :] * w_axes[:, None, :]
    sigma = (noise_px / s.focal_px)[:, None, None, None]  # (C, 1, 1, 1)
    rays = np.concatenate([xy, np.ones((T, N, 1))], axis=-1)
    Z8 = s.depth_min + (s.depth_max - s.depth_min) * draws["depth_u"]
    scenes = {"planar": rays * s.plane_distance, "eight_point": rays * Z8[..., None]}
    n_true = AXES["z"]
    out: dict[str, FloatArray] = {}
    vf = v.reshape(C * T, 3)
    wf = np.ascontiguousarray(omega).reshape(C * T, 3)
    for alg in VELOCITY_ALGORITHMS:
        X = np.broadcast_to(scenes[alg], (C, T, N, 3)).reshape(C * T, N, 3)
        x, xd = image_flow(X, wf, vf)
        x = (x.reshape(C, T, N, 2) + sigma * draws["zx"]).reshape(C * T, N, 2)
        xd = (xd.reshape(C, T, N, 2) + sigma * draws["zxd"]).reshape(C * T, N, 2)
        if alg == "planar":
            pe = estimate_velocity_planar(x, xd, n_prior=n_true)
            ok = pe.status == Status.OK
            v_hat = pe.v_over_d * s.plane_distance
            w_hat = pe.omega
            n_err = _angle_deg(pe.n, np.broadcast_to(n_true, pe.n.shape))
            v_err = np.abs(np.linalg.norm(v_hat, axis=1) - np.linalg.norm(vf, axis=1))
            v_err = v_err / np.linalg.norm(vf, axis=1)
        else:
            ee = estimate_velocity_eight_point(x, xd)
            ok = ee.status == Status.OK
            v_hat = ee.v_dir
            w_hat = ee.omega
            n_err = np.full(C * T, np.nan)
            v_err = np.full(C * T, np.nan)
        t_err = np.where(ok, _angle_deg(v_hat, vf), np.nan)
        w_norm = np.linalg.norm(wf, axis=1)
        w_vec = np.where(ok[:, None], (w_hat - wf) / w_norm[:, None], np.nan)
        out[f"{alg}.t_err_deg"] = t_err.reshape(C, T)
        out[f"{alg}.w_err_rel"] = np.linalg.norm(w_vec, axis=1).reshape(C, T)
        out[f"{alg}.v_err_rel"] = np.where(ok, v_err, np.nan).reshape(C, T)
        out[f"{alg}.n_err_deg"] = np.where(ok, n_err, np.nan).reshape(C, T)
        out[f"{alg}.t_hat"] = np.where(ok[:, None], _unit(v_hat), np.nan).reshape(C, T, 3)
        out[f"{alg}.w_vec"] = w_vec.reshape(C, T, 3)
    return out


def _noise_chunk(s: EvalSetup, seeds: Sequence[np.random.SeedSequence]) -> dict[str, FloatArray]:
    levels = np.asarray(s.noise_levels_px, dtype=np.float64)
    v_axes = np.broadcast_to(AXES[s.noise_translation_axis], (levels.size, 3))
    return _velocity_errors(s, _velocity_draws(seeds, s), v_axes, None, levels)


def motion_cells() -> list[tuple[str, str]]:
    """The Fig. 3 grid, row-major: (translation axis, rotation axis)."""
    return [(a, b) for a in "xyz" for b in "xyz"]


def _motion_chunk(s: EvalSetup, seeds: Sequence[np.random.SeedSequence]) -> dict[str, FloatArray]:
    cells = motion_cells()
    v_axes = np.stack([AXES[a] for a, _ in cells])
    w_axes = np.stack([AXES[b] for _, b in cells])
    noise = np.full(len(cells), s.motion_noise_px)
    return _velocity_errors(s, _velocity_draws(seeds, s), v_axes, w_axes, noise)


def _discrete_chunk(s: EvalSetup, seeds: Sequence[np.random.SeedSequence]) -> dict[str, FloatArray]:
    """Discrete experiment on ``L`` noise levels × ``T`` trials (reference-image homography)."""
    N = s.n_points
    draws: dict[str, list[FloatArray]] = {
        k: [] for k in ("xy0", "raxis", "ang", "pdir", "pmag", "zx", "zx0")
    }
    for ss in seeds:
        rng = np.random.default_rng(ss)
        draws["xy0"].append(rng.uniform(-1.0, 1.0, (N, 2)))
        draws["raxis"].append(rng.standard_normal(3))
        draws["ang"].append(rng.random(1))
        draws["pdir"].append(rng.standard_normal(3))
        draws["pmag"].append(rng.random(1))
        draws["zx"].append(rng.standard_normal((N, 2)))
        draws["zx0"].append(rng.standard_normal((N, 2)))
    d = {k: np.stack(v) for k, v in draws.items()}
    T = d["xy0"].shape[0]
    levels = np.asarray(s.noise_levels_px, dtype=np.float64)
    L = levels.size
    d0 = s.reference_distance
    n_c0 = AXES["z"]
    tan_half = np.tan(np.radians(s.fov_deg) / 2.0)
    a0, a1 = np.radians(s.pose_rotation_range_deg)
    angle = a0 + (a1 - a0) * d["ang"]
    R = exp_so3(_unit(d["raxis"]) * angle)  # R_c0_c, (T, 3, 3)
    pm0, pm1 = s.pose_translation_range
    p = _unit(d["pdir"]) * (pm0 + (pm1 - pm0) * d["pmag"]) * d0  # p_c0_c, (T, 3)
    X0 = np.concatenate([d["xy0"] * tan_half, np.ones((T, N, 1))], axis=-1) * d0
    X = np.einsum("tji,tnj->tni", R, X0 - p[:, None, :])  # X = R^T (X0 - p)
    x_true = X[..., :2] / X[..., 2:3]
    x0_true = X0[..., :2] / X0[..., 2:3]
    n_true = np.einsum("tji,j->ti", R, n_c0)
    d_true = d0 - p @ n_c0
    sigma = (levels / s.focal_px)[:, None, None, None]
    x = (x_true[None] + sigma * d["zx"][None]).reshape(L * T, N, 2)
    x0 = (x0_true[None] + sigma * d["zx0"][None]).reshape(L * T, N, 2)
    Rf = np.broadcast_to(R, (L, T, 3, 3)).reshape(L * T, 3, 3)
    pf = np.broadcast_to(p, (L, T, 3)).reshape(L * T, 3)
    nf = np.broadcast_to(n_true, (L, T, 3)).reshape(L * T, 3)
    df = np.broadcast_to(d_true, (L, T)).reshape(L * T)
    lin = estimate_pose_linear(x, x0, None, n_c0=n_c0, d0=d0)
    ref = refine_pose(lin, x, x0, None, n_c0=n_c0, d0=d0, focal_px=(s.focal_px, s.focal_px))
    out: dict[str, FloatArray] = {}
    for name, est in (("linear", lin), ("refined", ref)):
        ok = usable(est.status)
        errs = {
            "r_err_deg": np.degrees(angle_between_rotations(est.R, Rf)),
            "t_err_deg": _angle_deg(est.p, pf),
            "p_err_rel": np.linalg.norm(est.p - pf, axis=1) / np.linalg.norm(pf, axis=1),
            "n_err_deg": _angle_deg(est.n, nf),
            "d_err_rel": np.abs(est.d - df) / df,
        }
        for k, e in errs.items():
            out[f"{name}.{k}"] = np.where(ok, e, np.nan).reshape(L, T)
    return out


# --------------------------------------------------------------------------------------------
# execution: fixed chunks, optional process pool, ordered reassembly


def _run_chunks(
    fn: Callable[[EvalSetup, Sequence[np.random.SeedSequence]], dict[str, FloatArray]],
    setup: EvalSetup,
    trials: int,
    seed: int,
    jobs: int,
    progress: ProgressFn | None,
) -> dict[str, FloatArray]:
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    seeds = np.random.SeedSequence(seed).spawn(trials)
    chunks = [seeds[i : i + CHUNK] for i in range(0, trials, CHUNK)]
    parts: list[dict[str, FloatArray]] = []
    done = 0
    if jobs == 1 or len(chunks) == 1:
        for c in chunks:
            parts.append(fn(setup, c))
            done += len(c)
            if progress is not None:
                progress(done, trials)
    else:
        with ProcessPoolExecutor(max_workers=min(jobs, len(chunks))) as pool:
            futures = [pool.submit(fn, setup, c) for c in chunks]
            for c, fut in zip(chunks, futures, strict=True):
                parts.append(fut.result())
                done += len(c)
                if progress is not None:
                    progress(done, trials)
    return {k: np.concatenate([p[k] for p in parts], axis=1) for k in parts[0]}


def _stats(e: FloatArray, prefix: str) -> dict[str, FloatArray]:
    """Mean, std (ddof 0) and median over trials (axis 1), ignoring failed (NaN) trials."""
    n_ok = np.sum(np.isfinite(e), axis=1)
    has = n_ok > 0
    safe = np.where(has[:, None], e, 0.0)
    with np.errstate(invalid="ignore"):
        mean = np.where(has, np.nansum(safe, axis=1) / np.maximum(n_ok, 1), np.nan)
        var = np.nansum(np.where(np.isfinite(e), (e - mean[:, None]) ** 2, 0.0), axis=1)
        std = np.where(has, np.sqrt(var / np.maximum(n_ok, 1)), np.nan)
        med = np.array(
            [
                np.median(row[np.isfinite(row)]) if k else np.nan
                for row, k in zip(e, has, strict=True)
            ]
        )
    return {f"{prefix}_mean": mean, f"{prefix}_std": std, f"{prefix}_median": med}


def _velocity_table(
    res: dict[str, FloatArray], cases: dict[str, Column], v_axes: FloatArray, trials: int
) -> Table:
    """Rows: for each case, one per algorithm (planar first). ``cases``: leading columns."""
    C = v_axes.shape[0]
    blocks: list[Table] = []
    for alg in VELOCITY_ALGORITHMS:
        t_err, w_err = res[f"{alg}.t_err_deg"], res[f"{alg}.w_err_rel"]
        row: Table = {k: np.asarray(v) for k, v in cases.items()}
        row["algorithm"] = np.array([alg] * C)
        st_t, st_w = _stats(t_err, "t_err_deg"), _stats(w_err, "w_err_rel")
        for k in ("mean", "std"):
            row[f"t_err_deg_{k}"] = st_t[f"t_err_deg_{k}"]
        for k in ("mean", "std"):
            row[f"w_err_rel_{k}"] = st_w[f"w_err_rel_{k}"]
        row["t_err_deg_median"] = st_t["t_err_deg_median"]
        row["w_err_rel_median"] = st_w["w_err_rel_median"]
        t_mean = _nanmean_rows(res[f"{alg}.t_hat"])
        row["t_bias_deg"] = _angle_deg(t_mean, v_axes)
        w_mean = _nanmean_rows(res[f"{alg}.w_vec"])
        row["w_bias_rel"] = np.linalg.norm(w_mean, axis=1)
        st_v, st_n = _stats(res[f"{alg}.v_err_rel"], "v"), _stats(res[f"{alg}.n_err_deg"], "n")
        row["speed_err_rel_mean"] = st_v["v_mean"]
        row["n_err_deg_mean"] = st_n["n_mean"]
        row["n_trials"] = np.full(C, trials, dtype=np.int64)
        row["n_failed"] = np.sum(~np.isfinite(t_err), axis=1).astype(np.int64)
        blocks.append(row)
    # interleave: case 0 planar, case 0 eight_point, case 1 planar, ...
    table: Table = {}
    for key in blocks[0]:
        table[key] = np.stack([b[key] for b in blocks], axis=1).reshape(-1)
    return table


def _nanmean_rows(a: FloatArray) -> FloatArray:
    """Mean over axis 1 of ``(C, T, 3)`` ignoring NaN trials; NaN where all failed."""
    ok = np.all(np.isfinite(a), axis=2)
    n = ok.sum(axis=1)
    s = np.sum(np.where(ok[..., None], a, 0.0), axis=1)
    return np.where((n > 0)[:, None], s / np.maximum(n, 1)[:, None], np.nan)


def _discrete_table(res: dict[str, FloatArray], levels: FloatArray, trials: int) -> Table:
    L = levels.size
    blocks: list[Table] = []
    for method in DISCRETE_METHODS:
        row: Table = {"noise_px": levels.copy(), "method": np.array([method] * L)}
        for metric in ("r_err_deg", "t_err_deg", "p_err_rel", "n_err_deg", "d_err_rel"):
            st = _stats(res[f"{method}.{metric}"], metric)
            row[f"{metric}_mean"] = st[f"{metric}_mean"]
            row[f"{metric}_std"] = st[f"{metric}_std"]
        for metric in ("r_err_deg", "t_err_deg", "n_err_deg"):
            row[f"{metric}_median"] = _stats(res[f"{method}.{metric}"], metric)[f"{metric}_median"]
        row["n_trials"] = np.full(L, trials, dtype=np.int64)
        row["n_failed"] = np.sum(~np.isfinite(res[f"{method}.r_err_deg"]), axis=1).astype(np.int64)
        blocks.append(row)
    return {k: np.stack([b[k] for b in blocks], axis=1).reshape(-1) for k in blocks[0]}


# --------------------------------------------------------------------------------------------
# public experiments


def run_noise(
    trials: int,
    seed: int,
    *,
    setup: EvalSetup | None = None,
    jobs: int = 1,
    progress: ProgressFn | None = None,
) -> EvaluationResult:
    """Fig. 2: error against noise level, planar differential vs differential 8-point.

    Parameters
    ----------
    trials : int
        Monte Carlo trials per noise level (the same trials at every level).
    seed : int
        Root seed; trial ``i`` uses ``SeedSequence(seed).spawn(trials)[i]``.
    setup : EvalSetup, optional
        Protocol parameters (default :class:`EvalSetup()`).
    jobs : int
        Worker processes (1: in this process). Results do not depend on it.
    progress : callable(done, total), optional
        Called after each chunk of trials.

    Returns
    -------
    EvaluationResult
        Table columns ``noise_px, algorithm, t_err_deg_mean, t_err_deg_std, w_err_rel_mean,
        w_err_rel_std, t_err_deg_median, w_err_rel_median, t_bias_deg, w_bias_rel,
        speed_err_rel_mean, n_err_deg_mean, n_trials, n_failed``; one row per (level, algorithm).
    """
    s = setup or EvalSetup()
    res = _run_chunks(_noise_chunk, s, trials, seed, jobs, progress)
    levels = np.asarray(s.noise_levels_px, dtype=np.float64)
    v_axes = np.broadcast_to(AXES[s.noise_translation_axis], (levels.size, 3))
    table = _velocity_table(res, {"noise_px": levels}, v_axes, trials)
    return EvaluationResult("noise", table, s, trials, seed)


def run_motion(
    trials: int,
    seed: int,
    *,
    setup: EvalSetup | None = None,
    jobs: int = 1,
    progress: ProgressFn | None = None,
) -> EvaluationResult:
    """Fig. 3: errors over translation axis × rotation axis at ``setup.motion_noise_px``.

    Same parameters as :func:`run_noise`. Table columns ``translation_axis, rotation_axis,
    algorithm, t_err_deg_mean, t_err_deg_std, w_err_rel_mean, w_err_rel_std, ...`` (then as in
    :func:`run_noise`); rows in grid order (translation x, y, z; rotation x, y, z).
    """
    s = setup or EvalSetup()
    res = _run_chunks(_motion_chunk, s, trials, seed, jobs, progress)
    cells = motion_cells()
    v_axes = np.stack([AXES[a] for a, _ in cells])
    cases: dict[str, Column] = {
        "translation_axis": np.array([a for a, _ in cells]),
        "rotation_axis": np.array([b for _, b in cells]),
    }
    table = _velocity_table(res, cases, v_axes, trials)
    table["noise_px"] = np.full(len(table["algorithm"]), s.motion_noise_px)
    return EvaluationResult("motion", table, s, trials, seed)


def run_discrete(
    trials: int,
    seed: int,
    *,
    setup: EvalSetup | None = None,
    jobs: int = 1,
    progress: ProgressFn | None = None,
) -> EvaluationResult:
    """Discrete (reference-image) pose estimator against noise: linear vs refined.

    Per trial: the reference camera ``c0`` looks straight at the plane (``n_c0 = e3``) at
    ``d0 = setup.reference_distance``; 50 reference image points uniform in the field of view;
    the current camera is rotated by ``U[5°, 20°]`` about a random axis and displaced by
    ``|p| ~ U[0.1, 0.3] d0`` in a random direction (``X0 = R X + p``). Noise ``σ/f`` on both
    ``x`` and ``x0``. Table columns ``noise_px, method, r_err_deg_{mean,std}`` (geodesic),
    ``t_err_deg_{mean,std}`` (direction of ``p``), ``p_err_rel_{mean,std}``
    (``‖p̂ − p‖/‖p‖``), ``n_err_deg_{mean,std}``, ``d_err_rel_{mean,std}``, medians,
    ``n_trials, n_failed``.
    """
    s = setup or EvalSetup()
    res = _run_chunks(_discrete_chunk, s, trials, seed, jobs, progress)
    levels = np.asarray(s.noise_levels_px, dtype=np.float64)
    return EvaluationResult("discrete", _discrete_table(res, levels, trials), s, trials, seed)


EXPERIMENTS: dict[str, Callable[..., EvaluationResult]] = {
    "noise": run_noise,
    "motion": run_motion,
    "discrete": run_discrete,
}
