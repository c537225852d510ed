"""Monte Carlo evaluation core: tables, determinism, zero-noise truth, the paper's findings."""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from vislog.evaluation import montecarlo as mc
from vislog.evaluation.montecarlo import (
    CHUNK,
    EvalSetup,
    image_flow,
    motion_cells,
    run_discrete,
    run_motion,
    run_noise,
)

FIGURES = Path(__file__).resolve().parents[2] / "docs" / "figures"
SMALL = EvalSetup(noise_levels_px=(0.0, 1.0, 3.0))


def _row(table: dict[str, np.ndarray], **where: object) -> int:
    sel = np.ones(len(table["algorithm" if "algorithm" in table else "method"]), dtype=bool)
    for k, v in where.items():
        sel &= table[k] == v
    (idx,) = np.flatnonzero(sel)
    return int(idx)


def test_image_flow_matches_finite_differences() -> None:
    """The generator's exact flow against a central difference of the paper's motion model."""
    rng = np.random.default_rng(0)
    X = np.concatenate([rng.uniform(-50, 50, (3, 20, 2)), rng.uniform(100, 400, (3, 20, 1))], -1)
    omega = rng.normal(size=(3, 3)) * 0.02
    v = rng.normal(size=(3, 3)) * 3.0
    x, xd = image_flow(X, omega, v)
    h = 1e-4

    def proj(t: float) -> np.ndarray:
        # X(t) = exp(-t ω̂) X0 - t v to second order; Ẋ = -(ω̂X + v)
        Xd = -(np.cross(omega[:, None, :], X) + v[:, None, :])
        Xdd = -np.cross(omega[:, None, :], Xd)
        Xt = X + t * Xd + 0.5 * t * t * Xdd
        return Xt[..., :2] / Xt[..., 2:3]

    fd = (proj(h) - proj(-h)) / (2 * h)
    np.testing.assert_allclose(x, X[..., :2] / X[..., 2:3])
    np.testing.assert_allclose(xd, fd, rtol=1e-6, atol=1e-12)


def test_noise_table_columns_and_rows() -> None:
    res = run_noise(5, 1, setup=SMALL)
    assert res.columns[:6] == [
        "noise_px",
        "algorithm",
        "t_err_deg_mean",
        "t_err_deg_std",
        "w_err_rel_mean",
        "w_err_rel_std",
    ]
    assert res.table["noise_px"].tolist() == [0.0, 0.0, 1.0, 1.0, 3.0, 3.0]
    assert res.table["algorithm"].tolist() == ["planar", "eight_point"] * 3
    assert np.all(res.table["n_trials"] == 5)
    assert len(res.rows()) == 6
    assert res.metadata()["setup"]["focal_px"] == 554.0


def test_motion_table_columns_and_rows() -> None:
    res = run_motion(4, 1)
    assert res.columns[:7] == [
        "translation_axis",
        "rotation_axis",
        "algorithm",
        "t_err_deg_mean",
        "t_err_deg_std",
        "w_err_rel_mean",
        "w_err_rel_std",
    ]
    cells = [c for c in motion_cells() for _ in range(2)]
    assert (
        list(zip(res.table["translation_axis"], res.table["rotation_axis"], strict=True)) == cells
    )
    assert set(res.table["algorithm"]) == {"planar", "eight_point"}
    assert np.all(res.table["noise_px"] == 3.0)


def test_discrete_table_columns() -> None:
    res = run_discrete(4, 1, setup=SMALL)
    assert res.columns[:4] == ["noise_px", "method", "r_err_deg_mean", "r_err_deg_std"]
    assert {"t_err_deg_mean", "p_err_rel_mean", "n_err_deg_mean", "d_err_rel_mean"} <= set(
        res.columns
    )
    assert res.table["method"].tolist() == ["linear", "refined"] * 3


def _same_tables(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert list(a) == list(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.parametrize("runner", [run_noise, run_motion, run_discrete])
def test_deterministic_and_independent_of_jobs(runner: Callable[..., mc.EvaluationResult]) -> None:
    trials = 2 * CHUNK + 5  # three chunks of unequal size
    a = runner(trials, 7, setup=SMALL)
    b = runner(trials, 7, setup=SMALL)
    c = runner(trials, 7, setup=SMALL, jobs=2)
    _same_tables(a.table, b.table)
    _same_tables(a.table, c.table)
    d = runner(trials, 8, setup=SMALL)
    assert not np.array_equal(a.table["t_err_deg_mean"], d.table["t_err_deg_mean"])


def test_trial_streams_do_not_depend_on_trial_count() -> None:
    """Trial i uses SeedSequence(seed).spawn(...)[i]: its errors are the same in any run."""
    few = mc._run_chunks(mc._noise_chunk, SMALL, 10, 3, 1, None)
    many = mc._run_chunks(mc._noise_chunk, SMALL, CHUNK + 10, 3, 1, None)
    for k in few:
        np.testing.assert_array_equal(few[k], many[k][:, :10], err_msg=k)


def test_progress_callback_and_argument_checks() -> None:
    calls: list[tuple[int, int]] = []
    run_noise(CHUNK + 1, 0, setup=SMALL, progress=lambda d, t: calls.append((d, t)))
    assert calls == [(CHUNK, CHUNK + 1), (CHUNK + 1, CHUNK + 1)]
    with pytest.raises(ValueError, match="trials"):
        run_noise(0, 0)
    with pytest.raises(ValueError, match="jobs"):
        run_noise(1, 0, jobs=0)
    with pytest.raises(ValueError, match="n_points"):
        EvalSetup(n_points=7)


def test_zero_noise_errors_vanish() -> None:
    nz = run_noise(20, 2, setup=SMALL).table
    for alg in ("planar", "eight_point"):
        i = _row(nz, noise_px=0.0, algorithm=alg)
        assert nz["t_err_deg_mean"][i] < 1e-9
        assert nz["w_err_rel_mean"][i] < 1e-9
        assert nz["t_bias_deg"][i] < 1e-9
        assert nz["n_failed"][i] == 0
    i = _row(nz, noise_px=0.0, algorithm="planar")
    assert nz["speed_err_rel_mean"][i] < 1e-9
    assert nz["n_err_deg_mean"][i] < 1e-9
    ds = run_discrete(20, 2, setup=SMALL).table
    for method in ("linear", "refined"):
        i = _row(ds, noise_px=0.0, method=method)
        for metric in ("r_err_deg", "t_err_deg", "n_err_deg"):
            assert ds[f"{metric}_mean"][i] < 1e-8, (method, metric)
        assert ds["p_err_rel_mean"][i] < 1e-10
        assert ds["d_err_rel_mean"][i] < 1e-10


def test_errors_grow_with_noise() -> None:
    nz = run_noise(60, 4, setup=SMALL).table
    for alg in ("planar", "eight_point"):
        t = [nz["t_err_deg_mean"][_row(nz, noise_px=s, algorithm=alg)] for s in (0.0, 1.0, 3.0)]
        assert t[0] < t[1] < t[2]


def test_paper_findings_at_3px() -> None:
    """Paper §4: planar better for lateral translation, 8-point better along the optical axis."""
    mo = run_motion(150, 5).table
    for ta, ra in (("x", "y"), ("x", "z"), ("y", "x"), ("y", "z")):
        p = _row(mo, translation_axis=ta, rotation_axis=ra, algorithm="planar")
        e = _row(mo, translation_axis=ta, rotation_axis=ra, algorithm="eight_point")
        assert mo["t_err_deg_mean"][p] < mo["t_err_deg_mean"][e], (ta, ra)
        assert mo["w_err_rel_mean"][p] < mo["w_err_rel_mean"][e], (ta, ra)
    for ra in "xyz":
        p = _row(mo, translation_axis="z", rotation_axis=ra, algorithm="planar")
        e = _row(mo, translation_axis="z", rotation_axis=ra, algorithm="eight_point")
        assert mo["t_err_deg_mean"][e] < mo["t_err_deg_mean"][p], ra
    nz = run_noise(150, 5, setup=SMALL).table
    for s in (1.0, 3.0):
        p = _row(nz, noise_px=s, algorithm="planar")
        e = _row(nz, noise_px=s, algorithm="eight_point")
        assert nz["t_err_deg_mean"][p] < nz["t_err_deg_mean"][e]
        assert nz["w_err_rel_mean"][p] < nz["w_err_rel_mean"][e]


def test_small_motion_breaks_the_eight_point_algorithm() -> None:
    """At ~6 px flow and 3 px noise the lateral 8-point estimate collapses to ~90° (biased
    toward the optical axis) while the planar one stays near 25° (docs/evaluation.md).

    The planar error is checked against an independent Monte Carlo sample, the committed
    500-trial table ``docs/figures/eval_small_motion.csv`` (root seed 0; it is regenerated from
    its documented command in ``test_cli_evaluate.py``), with a bound from the sampling noise:
    two means of n = 500 independent trials each differ by ``N(0, s² (1/n + 1/n))`` with ``s``
    the per-trial standard deviation (22° in the table), so 4 standard errors, ±5.6°, fail by
    chance with probability 6e-5 (before: a hand-set band of 10-35°).
    """
    setup = EvalSetup(speed_range=(2.5, 5.0), rate_range_deg=(0.5, 1.0))
    n = 500
    mo = run_motion(n, 6, setup=setup).table
    p = _row(mo, translation_axis="x", rotation_axis="y", algorithm="planar")
    e = _row(mo, translation_axis="x", rotation_axis="y", algorithm="eight_point")
    # Uniformly random directions would give 90° on average; the 8-point estimate is no better.
    assert mo["t_err_deg_mean"][e] > 75.0
    with FIGURES.joinpath("eval_small_motion.csv").open(newline="") as fh:
        (ref,) = [
            r for r in csv.DictReader(fh)
            if (r["translation_axis"], r["rotation_axis"], r["algorithm"]) == ("x", "y", "planar")
        ]  # fmt: skip
    assert int(ref["n_trials"]) == n
    mean0, std0 = float(ref["t_err_deg_mean"]), float(ref["t_err_deg_std"])
    assert abs(mo["t_err_deg_mean"][p] - mean0) < 4.0 * std0 * np.sqrt(2.0 / n)
    assert mo["t_err_deg_mean"][p] < 0.5 * mo["t_err_deg_mean"][e]


def test_discrete_refinement_helps() -> None:
    ds = run_discrete(100, 9, setup=SMALL).table
    lin = _row(ds, noise_px=3.0, method="linear")
    ref = _row(ds, noise_px=3.0, method="refined")
    for metric in ("r_err_deg", "p_err_rel", "n_err_deg"):
        assert ds[f"{metric}_mean"][ref] < ds[f"{metric}_mean"][lin], metric
