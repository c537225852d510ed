"""The compiled recursions (vislog.fusion._compiled) against the batched numpy ones (vislog.fusion.rts).

The numpy RTS smoother is an independent implementation of the same equations (dense
transitions from :func:`vislog.fusion.motion.integrator_chain_3d`, LAPACK inverses, the whole
batch at once); the compiled kernels build the transitions per step from the compact form, skip
the zeros and invert by Gauss-Jordan. They must agree to rounding on random problems with
everything the smoother meets: both angular models (9 and 6 states, the latter padded), uneven
and zero steps, missing blocks, known offsets and a process noise that varies per step.
"""

from __future__ import annotations

import numpy as np
import pytest

from vislog.fusion import SmoothConfig, smooth_trajectory
from vislog.fusion._compiled import filter_loglik, rts_sequence
from vislog.fusion.problem import Pieces, _filter_loglik_numpy, full_transitions
from vislog.fusion.rts import rts_smooth
from vislog.geometry.so3 import exp_so3
from vislog.testing import manoeuvring_flight


def _problem(rng: np.random.Generator, F: int, order: int) -> dict[str, np.ndarray]:
    n = 3 * order
    dt = rng.choice([1 / 30, 1 / 30, 1 / 30, 2 / 30, 0.0, 0.5], size=F)
    E = np.swapaxes(exp_so3(rng.normal(0.0, 0.05, (F, 3))), -1, -2)
    J = np.eye(3) + rng.normal(0.0, 0.02, (F, 3, 3))
    c = np.zeros((F, n))
    c[:, :3] = rng.normal(0.0, 0.01, (F, 3))
    q = 10.0 ** rng.uniform(-3, 1, F)
    z = rng.normal(0.0, 1.0, (F, 2, 3))
    G = rng.normal(0.0, 0.3, (F, 2, 3, 3))
    R = G @ np.swapaxes(G, -1, -2) + 0.05 * np.eye(3)
    valid = rng.random((F, 2)) > 0.25
    valid[F // 2 : F // 2 + 20] = False  # a gap
    P0 = np.diag([4.0] * 3 + [25.0] * (n - 3))
    return {"E": E, "J": J, "dt": dt, "c": c, "q": q, "z": z, "R": R, "valid": valid, "P0": P0}


@pytest.mark.parametrize("order", [3, 2])
def test_rts_sequence_equals_numpy_rts(order: int) -> None:
    rng = np.random.default_rng(order)
    F, n = 700, 3 * order
    p = _problem(rng, F, order)
    x, P = rts_sequence(p["E"], p["J"], p["dt"], order, p["c"], p["q"], p["P0"], p["z"],
                        p["R"], p["valid"])  # fmt: skip
    A, Q0 = full_transitions(p["E"], p["J"], p["dt"], order)
    ref = rts_smooth(A[:, None], p["c"][:, None], (Q0 * p["q"][:, None, None])[:, None],
                     np.zeros((1, n)), p["P0"][None], p["z"][:, None], p["R"][:, None],
                     p["valid"][:, None])  # fmt: skip
    assert x.shape == (F, n) and P.shape == (F, 6, 6)
    np.testing.assert_allclose(x, ref.x[:, 0], rtol=0, atol=1e-9 * np.abs(ref.x).max())
    Pref = ref.P[:, 0, :6, :6]
    np.testing.assert_allclose(P, Pref, rtol=0, atol=1e-9 * np.abs(Pref).max())


def test_work_arrays_reused_give_the_same_result() -> None:
    rng = np.random.default_rng(7)
    p = _problem(rng, 300, 3)
    args = (p["E"], p["J"], p["dt"], 3, p["c"], p["q"], p["P0"], p["z"], p["R"], p["valid"])
    work: dict[str, np.ndarray] = {}
    x1, P1 = rts_sequence(*args, work=work)
    x2, P2 = rts_sequence(*args, work=work)
    assert work and np.array_equal(x1, x2) and np.array_equal(P1, P2)


@pytest.mark.parametrize("order", [3, 2])
def test_filter_loglik_equals_numpy_filter(order: int) -> None:
    rng = np.random.default_rng(10 + order)
    C, L, G = 3, 128, 4
    probs = [_problem(rng, L, order) for _ in range(C)]
    stack = {k: np.stack([p[k] for p in probs]) for k in ("E", "J", "dt", "c", "z", "R", "valid")}
    q = 10.0 ** rng.uniform(-3, 1, (C, G))
    fac = 10.0 ** rng.uniform(-1, 1, (C, G, 2))
    args = (stack["E"], stack["J"], stack["dt"], order, stack["c"], probs[0]["P0"], stack["z"],
            stack["R"], stack["valid"], q, fac)  # fmt: skip
    ll, nis = filter_loglik(*args, loglik_from=16, block_nis=True)
    ll_ref, nis_ref = _filter_loglik_numpy(*args, loglik_from=16, block_nis=True)
    assert nis is not None and nis_ref is not None
    np.testing.assert_allclose(ll, ll_ref, rtol=1e-10)
    assert np.array_equal(np.isnan(nis), np.isnan(nis_ref))
    np.testing.assert_allclose(nis[~np.isnan(nis)], nis_ref[~np.isnan(nis_ref)], rtol=1e-8)


def test_pieces_cover_every_frame_once() -> None:
    for F in (1, 100, 16384 + 512, 16384 + 513, 100_000):
        ranges = Pieces(16384, 256).ranges(F)
        kept = np.concatenate([np.arange(k0, k1) for _, _, k0, k1 in ranges])
        assert np.array_equal(kept, np.arange(F))
        assert all(lo <= k0 and k1 <= hi and hi - lo <= 16384 + 512 for lo, hi, k0, k1 in ranges)


@pytest.fixture(scope="module")
def flight() -> tuple[object, object]:
    from vislog.estimation.pipeline import estimate_tracks

    f = manoeuvring_flight(noise_px=1.0, flow_noise_pxps=1.0, rng=np.random.default_rng(2))
    est = estimate_tracks(f.tracks, f.camera, f.reference, workers=1)
    return f, est


def _smooth(est, drop: np.ndarray, **cfg):  # type: ignore[no-untyped-def]
    t = (est.t_ns - est.t_ns[0]) * 1e-9
    ok = est.pose_ok & ~drop
    return smooth_trajectory(t, est.R_w_b, est.p_w_b, est.v_b, est.omega_b, ok,
                             est.velocity_ok & ~drop, pose_cov=est.pose_cov,
                             velocity_cov=est.velocity_cov, config=SmoothConfig(**cfg))  # fmt: skip


@pytest.mark.parametrize("given", [False, True])
def test_engines_agree_on_a_flight(flight: tuple[object, object], given: bool) -> None:
    """The whole smoother (fit, gating, relinearization) by either engine, one chunk each."""
    _, est = flight
    drop = np.zeros(len(est.t_ns), bool)  # type: ignore[attr-defined]
    drop[200:215] = True  # frames without a usable estimate: bridged
    q = {"accel_std_mps2": 0.3, "gyro_std_radps2": 2.0} if given else {}
    a = _smooth(est, drop, engine="compiled", **q)
    b = _smooth(est, drop, engine="numpy", chunk_frames=10_000, **q)
    assert a.status.tolist() == b.status.tolist() and a.gyro_order == b.gyro_order
    assert a.accel_std_range == pytest.approx(b.accel_std_range, rel=1e-9)
    for name in ("p_w_b", "v_b", "omega_b", "R_w_b"):
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-8 * np.abs(y).max())
    np.testing.assert_allclose(a.pose_cov, b.pose_cov, rtol=0, atol=1e-8 * np.abs(b.pose_cov).max())


def test_pieces_are_invisible_and_independent_of_threads(flight: tuple[object, object]) -> None:
    """Pieces of 100 frames (200 of overlap) against one piece; 1 and 3 threads bit for bit."""
    f, est = flight
    n = len(est.t_ns)  # type: ignore[attr-defined]
    assert len(Pieces(100, 200).ranges(n)) >= 5  # the log is really cut
    drop = np.zeros(n, bool)
    one = _smooth(est, drop)
    cut1 = _smooth(est, drop, piece_frames=100, chunk_margin=200, workers=1)
    cut3 = _smooth(est, drop, piece_frames=100, chunk_margin=200, workers=3)
    for name in ("p_w_b", "v_b", "omega_b", "R_w_b", "pose_cov", "velocity_cov"):
        assert np.array_equal(getattr(cut1, name), getattr(cut3, name), equal_nan=True)
    assert cut1.status.tolist() == one.status.tolist()
    tr = f.truth  # type: ignore[attr-defined]
    i = np.searchsorted(tr.t_ns, est.t_ns)  # type: ignore[attr-defined]
    err_p = np.sqrt(np.mean(np.sum((est.p_w_b - tr.p_w_b[i]) ** 2, 1)))  # type: ignore[attr-defined]
    err_w = np.sqrt(np.mean(np.sum((est.omega_b - tr.omega_b[i]) ** 2, 1)))  # type: ignore[attr-defined]
    assert np.max(np.abs(cut1.p_w_b - one.p_w_b)) < 1e-3 * err_p
    assert np.max(np.abs(cut1.omega_b - one.omega_b)) < 1e-3 * err_w


def test_loo_gate_statistics_equal_numpy() -> None:
    """The compiled two-sided gate flags exactly the frames the numpy one does."""
    from vislog.fusion.gating import loo_outliers
    from vislog.fusion.problem import _Problem

    rng = np.random.default_rng(4)
    F = 500
    p = _problem(rng, F, 3)
    prob = _Problem(p["E"], p["J"], p["dt"], 3, p["c"], p["z"], p["R"], p["valid"], p["P0"])
    x = rng.normal(0.0, 1.0, (F, 9))
    G = rng.normal(0.0, 0.2, (F, 6, 6))
    P = G @ np.swapaxes(G, -1, -2)
    exclude = rng.random((F, 2)) > 0.8
    for gate in (1.0, 4.0, 16.27):
        a = loo_outliers(prob, x, P, exclude, gate, compiled=True)
        b = loo_outliers(prob, x, P, exclude, gate, compiled=False)
        assert np.array_equal(a, b) and 0 < a.sum() < a.size
    # The statistic itself against LAPACK (independent of both cofactor paths).
    from vislog.fusion._compiled_frames import loo_nis

    nis, pd = loo_nis(prob.z, x, P, prob.R, exclude)
    for b in range(2):
        s = slice(3 * b, 3 * b + 3)
        sign = np.where(exclude[:, b], 1.0, -1.0)[:, None, None]
        C = prob.R[:, b] + sign * P[:, s, s]
        C = C + np.eye(3) * 1e-12 * np.trace(prob.R[:, b], axis1=1, axis2=2)[:, None, None]
        r = prob.z[:, b] - x[:, s]
        ok = np.linalg.det(C) > 0
        assert np.array_equal(pd[:, b], ok)
        ref = np.einsum("fi,fi->f", r[ok], np.linalg.solve(C[ok], r[ok][..., None])[..., 0])
        np.testing.assert_allclose(nis[ok, b], ref, rtol=1e-8)


def test_rotation_geometry_equals_numpy() -> None:
    """log/exp/J_r frame by frame against vislog.geometry.so3 and motion.right_jacobian_so3,
    including identical frames, tiny steps and rotations within 1e-7 of pi."""
    from vislog.fusion._compiled_frames import rotation_geometry
    from vislog.fusion.motion import right_jacobian_so3
    from vislog.geometry.so3 import log_so3

    rng = np.random.default_rng(8)
    F = 400
    w = rng.normal(0.0, 1.0, (F, 3))
    w[::7] *= 1e-9  # tiny
    axis = w[::11] / np.linalg.norm(w[::11], axis=1, keepdims=True)
    w[::11] = axis * (np.pi - 1e-7)  # near pi
    w[5] = 0.0  # a zero step
    steps = exp_so3(w)
    R_ref = np.empty((F, 3, 3))
    R_ref[0] = steps[0]
    for k in range(1, F):  # R_ref,k-1^T R_ref,k = exp(w_k): the steps include all the cases
        R_ref[k] = R_ref[k - 1] @ steps[k]
    R_meas = R_ref @ exp_so3(w[::-1])
    ok = rng.random(F) > 0.2
    phi, Et, Jr, dz = rotation_geometry(R_ref, R_meas, ok)
    phi_ref = np.zeros((F, 3))
    phi_ref[1:] = log_so3(np.swapaxes(R_ref[:-1], -1, -2) @ R_ref[1:])
    dz_ref = np.zeros((F, 3))
    dz_ref[ok] = log_so3(np.swapaxes(R_ref[ok], -1, -2) @ R_meas[ok])
    np.testing.assert_allclose(phi, phi_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dz, dz_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(Et, np.swapaxes(exp_so3(phi_ref), -1, -2), rtol=0, atol=1e-12)
    np.testing.assert_allclose(Jr, right_jacobian_so3(phi_ref), rtol=0, atol=1e-12)


def test_numba_is_loaded_only_by_a_compiled_pass() -> None:
    """Importing the fusion package (the simulator's Kalman observer shares its motion model)
    and the simulator does not load numba (about 0.3 s a process); a compiled smoothing does."""
    import subprocess
    import sys

    code = (
        "import sys\nimport vislog.fusion, vislog.sim.closed_loop, vislog.sim.observers.kalman\n"
        "print('numba' in sys.modules)\n"
        "import numpy as np\nfrom vislog.fusion import smooth_trajectory\n"
        "t = np.arange(50) / 30.0\nR = np.repeat(np.eye(3)[None], 50, axis=0)\n"
        "z = np.zeros((50, 3))\nok = np.ones(50, bool)\n"
        "smooth_trajectory(t, R, z, z, z, ok, ok)\nprint('numba' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True"]


@pytest.mark.parametrize("n", [2, 3, 4, 5])
@pytest.mark.parametrize("engine", ["compiled", "numpy"])
def test_very_short_logs(n: int, engine: str) -> None:
    """A few frames (shorter than the process weights' 5-step box): smoothed, not an error."""
    t = np.arange(n) / 30.0
    R = np.repeat(np.eye(3)[None], n, axis=0)
    p = np.column_stack([0.5 * t, 0 * t, -2.0 + 0 * t])
    v = np.tile([0.5, 0.0, 0.0], (n, 1))
    ok = np.ones(n, dtype=bool)
    for order in (2, 3):
        res = smooth_trajectory(t, R, p, v, 0 * v, ok, ok,
                                config=SmoothConfig(engine=engine, gyro_order=order))  # fmt: skip
        assert res.status.tolist() == ["measured"] * n
        np.testing.assert_allclose(res.p_w_b, p, atol=1e-4)  # a noise-free line, to 0.1 mm


def test_attitudes_a_little_off_so3_come_out_rotations() -> None:
    """Measured matrices scaled by 1.001 (not rotations): the smoothed ones are, to 1e-12."""
    n = 120
    t = np.arange(n) / 30.0
    R = exp_so3(np.column_stack([0.1 * np.sin(t), 0.05 * t, 0.2 * np.cos(t)])) * 1.001
    p = np.column_stack([0.2 * t, 0 * t, -2.0 + 0 * t])
    ok = np.ones(n, dtype=bool)
    ok[40:45] = False  # some slerped
    for iterations in (0, 1):
        res = smooth_trajectory(t, R, p, 0 * p, 0 * p, ok, ok,
                                config=SmoothConfig(iterations=iterations))  # fmt: skip
        err = np.swapaxes(res.R_w_b, 1, 2) @ res.R_w_b - np.eye(3)
        assert np.abs(err).max() < 1e-12
