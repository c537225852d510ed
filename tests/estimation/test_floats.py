"""The one-frame path's 3×3 algebra on Python floats (vislog.estimation._floats) against numpy.

The oracles are numpy's products and LAPACK (``np.linalg.eigh``, ``np.linalg.inv``) and the
batched closed-form solvers of ``vislog.estimation._linalg``, whose algorithms the float versions
follow (so their eigenvectors must also have the same signs).
"""

from __future__ import annotations

import numpy as np
import pytest

from vislog.estimation import _floats as fl
from vislog.estimation._linalg import inv3, sym3_eigh, sym3_eigvals, sym3_null_vector


def _symmetric(rng: np.random.Generator, n: int) -> np.ndarray:
    A = rng.normal(size=(n, 3, 3)) * 10.0 ** rng.uniform(-3, 3, (n, 1, 1))
    return (A + A.transpose(0, 2, 1)) / 2


def test_products_inverse_and_cross_equal_numpy() -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
        v, w = rng.normal(size=3), rng.normal(size=3)
        Al, Bl, vl, wl = A.tolist(), B.tolist(), v.tolist(), w.tolist()
        np.testing.assert_allclose(fl.mm(Al, Bl), A @ B, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(fl.mtm(Al, Bl), A.T @ B, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(fl.mv(Al, vl), A @ v, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(fl.mtv(Al, vl), A.T @ v, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(fl.cross(vl, wl), np.cross(v, w), rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(fl.inv3(Al), np.linalg.inv(A), rtol=1e-9, atol=1e-9)
    # A singular matrix divides by ``tiny`` instead of raising, as the batched inverse does.
    M = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]])
    with np.errstate(over="ignore"):
        batched = inv3(M[None])[0][0]
    np.testing.assert_array_equal(fl.inv3(M.tolist()), batched)


def test_symmetric_solvers_agree_with_the_batched_ones_and_lapack() -> None:
    rng = np.random.default_rng(2)
    S = _symmetric(rng, 500)
    ev_b, V_b = sym3_eigh(S)
    ev_l = np.linalg.eigvalsh(S)
    vals_b = sym3_eigvals(S)
    for k in range(S.shape[0]):
        Sl = S[k].tolist()
        scale = float(np.abs(S[k]).max())
        ev, V = fl.sym3_eigh(Sl)
        np.testing.assert_allclose(ev, ev_b[k], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(ev, ev_l[k], rtol=0, atol=1e-12 * scale)
        # The same branches: the same eigenvectors with the same signs (well separated values).
        gaps = np.diff(ev_l[k])
        if gaps.min() > 1e-6 * scale:
            np.testing.assert_allclose(V, V_b[k], rtol=0, atol=1e-7)
        Vn = np.array(V)
        np.testing.assert_allclose(S[k] @ Vn, Vn * np.array(ev), rtol=0, atol=1e-10 * scale)
        np.testing.assert_allclose(fl.sym3_eigvals(Sl), vals_b[k], rtol=0, atol=1e-11 * scale)


@pytest.mark.parametrize("shifted", [False, True])
def test_null_vector_of_a_rank_two_matrix(shifted: bool) -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        lam = np.array([0.0, *rng.uniform(0.5, 5.0, 2)])
        shift = float(rng.uniform(-2, 2)) if shifted else 0.0
        S = (Q * (lam + shift)) @ Q.T
        v = np.array(fl.sym3_null_vector(S.tolist(), shift))
        assert abs(np.linalg.norm(v) - 1.0) < 1e-12
        assert abs(abs(v @ Q[:, 0]) - 1.0) < 1e-9
        batched = sym3_null_vector(S[None], np.array([shift]))[0]
        np.testing.assert_allclose(v, batched, rtol=0, atol=1e-9)


def test_a_zero_matrix_has_the_identity_as_eigenvectors() -> None:
    ev, V = fl.sym3_eigh([[2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 2.0]])
    assert ev == [2.0, 2.0, 2.0]
    assert V == [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]


def test_one_system_solve_is_numpys_bit_for_bit() -> None:
    """The refinement's 6×6 solve (numpy's gesv kernel called directly) equals
    ``np.linalg.solve``: well and badly conditioned systems, a strided right-hand side, NaN
    and inf entries; a singular matrix raises the same LinAlgError."""
    from vislog.estimation._one_refine import solve

    rng = np.random.default_rng(41)
    for _ in range(300):
        J = rng.normal(size=(12, 6)) * 10.0 ** rng.uniform(-6, 6, size=6)
        H = J.T @ J
        G = rng.normal(size=(7, 7))
        g = G[:6, 6]  # a column view, as the refinement's
        want, got = np.linalg.solve(H, g), solve(H, g)
        assert got.dtype == want.dtype and got.shape == want.shape
        assert got.tobytes() == want.tobytes()
    H = np.eye(6)
    H[2, 3] = np.nan
    assert np.array_equal(solve(H, np.ones(6)), np.linalg.solve(H, np.ones(6)), equal_nan=True)
    H[2, 3] = np.inf
    assert np.array_equal(solve(H, np.ones(6)), np.linalg.solve(H, np.ones(6)), equal_nan=True)
    for singular in (np.zeros((6, 6)), np.ones((6, 6))):
        with pytest.raises(np.linalg.LinAlgError) as ours:
            solve(singular, np.ones(6))
        with pytest.raises(np.linalg.LinAlgError) as theirs:
            np.linalg.solve(singular, np.ones(6))
        assert str(ours.value) == str(theirs.value)


def test_refinement_solve_and_trace_on_floats_are_numpys_bit_for_bit() -> None:
    """The refinement's solve without its own error state (under the one-frame path's
    ``errstate(invalid="ignore")``) equals :func:`solve`, raising the same LinAlgError on a
    singular matrix; its damping's trace, summed left to right on floats, equals
    ``float(H.trace())`` on the ``(6, 6)`` view of a ``(7, 7)`` normal matrix."""
    from vislog.estimation._one_refine import _solve_quiet, solve

    rng = np.random.default_rng(43)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for _ in range(300):
            J = rng.normal(size=(14, 7)) * 10.0 ** rng.uniform(-6, 6, size=7)
            G = J.T @ J
            H, g = G[:6, :6], G[:6, 6]
            assert _solve_quiet(H, g) == solve(H, g).tolist()
            h0, h1, h2, h3, h4, h5 = H.diagonal().tolist()
            assert h0 + h1 + h2 + h3 + h4 + h5 == float(H.trace())
        H = np.eye(6)
        H[2, 3] = np.nan
        assert np.array_equal(_solve_quiet(H, np.ones(6)), solve(H, np.ones(6)), equal_nan=True)
        for singular in (np.zeros((6, 6)), np.ones((6, 6))):
            with pytest.raises(np.linalg.LinAlgError) as ours:
                _solve_quiet(singular, np.ones(6))
            with pytest.raises(np.linalg.LinAlgError) as theirs:
                solve(singular, np.ones(6))
            assert str(ours.value) == str(theirs.value)
