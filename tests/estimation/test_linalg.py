"""The closed-form 3×3 symmetric eigen-solver against LAPACK (``np.linalg.eigh``)."""

from __future__ import annotations

import numpy as np
import pytest

from vislog.estimation._linalg import sym3_eigh, sym3_eigvals, sym3_null_vector

EPS = np.finfo(float).eps


def _rotations(rng: np.random.Generator, F: int) -> np.ndarray:
    Q, _ = np.linalg.qr(rng.normal(size=(F, 3, 3)))
    return Q


def _from_spectrum(Q: np.ndarray, lam: np.ndarray) -> np.ndarray:
    return Q @ (lam[:, :, None] * np.swapaxes(Q, 1, 2))


def _check(S: np.ndarray, tol_eps: float = 16.0) -> None:
    """Eigen-pairs are accurate, orthonormal and ascending; eigenvalues agree with LAPACK."""
    ev, V = sym3_eigh(S)
    ev_ref, _ = np.linalg.eigh(S)
    scale = np.abs(S).max(axis=(1, 2))[:, None]
    scale = np.where(scale > 0, scale, 1.0)
    resid = np.abs(S @ V - V * ev[:, None, :]).max(axis=1)
    assert np.all(resid <= tol_eps * EPS * scale)
    orth = np.swapaxes(V, 1, 2) @ V - np.eye(3)
    assert np.abs(orth).max() <= tol_eps * EPS
    assert np.all(np.diff(ev, axis=1) >= -tol_eps * EPS * scale)
    assert np.all(np.abs(ev - ev_ref) <= tol_eps * EPS * scale)


def test_random_symmetric_matrices() -> None:
    rng = np.random.default_rng(7)
    A = rng.normal(size=(20000, 3, 3))
    _check(A + np.swapaxes(A, 1, 2))


@pytest.mark.parametrize("gap", [1e-2, 1e-5, 1e-8, 1e-11, 1e-14, 0.0])
@pytest.mark.parametrize("third", [3.0, -1.0])
def test_nearly_repeated_pairs(gap: float, third: float) -> None:
    """A pair at 1 (gap apart) and one eigenvalue above or below it: both orderings of det."""
    rng = np.random.default_rng(11)
    F = 4000
    lam = np.stack([np.ones(F), np.full(F, 1.0 + gap), np.full(F, third)], axis=1)
    _check(_from_spectrum(_rotations(rng, F), lam))


def test_nearly_triple_and_exactly_scalar() -> None:
    rng = np.random.default_rng(3)
    F = 2000
    lam = 1.0 + np.array([0.0, 1e-7, 2e-7]) * np.ones((F, 1))
    _check(_from_spectrum(_rotations(rng, F), lam))
    ev, V = sym3_eigh(np.broadcast_to(2.5 * np.eye(3), (5, 3, 3)).copy())
    np.testing.assert_array_equal(ev, 2.5)
    np.testing.assert_array_equal(V, np.broadcast_to(np.eye(3), (5, 3, 3)))
    ev, V = sym3_eigh(np.zeros((4, 3, 3)))
    np.testing.assert_array_equal(ev, 0.0)
    np.testing.assert_array_equal(V, np.broadcast_to(np.eye(3), (4, 3, 3)))


@pytest.mark.parametrize("scale", [1e-150, 1e-8, 1e8, 1e150])
def test_scale_invariant(scale: float) -> None:
    rng = np.random.default_rng(5)
    A = rng.normal(size=(3000, 3, 3))
    _check(scale * (A + np.swapaxes(A, 1, 2)))


def test_diagonal_and_rank_deficient() -> None:
    diag = np.array([[1.0, 2.0, 3.0], [3.0, 1.0, 1.0], [0.0, 0.0, 5.0], [-2.0, 0.0, 2.0]])
    S = np.zeros((4, 3, 3))
    S[:, [0, 1, 2], [0, 1, 2]] = diag
    _check(S)
    rng = np.random.default_rng(9)
    u = rng.normal(size=(1000, 3))
    _check(u[:, :, None] * u[:, None, :])  # rank one: eigenvalues 0, 0, |u|²


def test_reads_only_the_upper_triangle_and_propagates_nan() -> None:
    rng = np.random.default_rng(1)
    A = rng.normal(size=(100, 3, 3))
    S = A + np.swapaxes(A, 1, 2)
    T = np.triu(S)
    np.testing.assert_array_equal(sym3_eigh(T)[0], sym3_eigh(S)[0])
    S[0, 0, 1] = S[0, 1, 0] = np.nan
    ev, V = sym3_eigh(S)
    assert np.isnan(ev[0]).all() and not np.isfinite(V[0]).all()
    assert np.isfinite(ev[1:]).all() and np.isfinite(V[1:]).all()


def _hard_matrices(rng: np.random.Generator) -> np.ndarray:
    """Random, repeated, nearly repeated, scalar, zero, rank-1, integer, tiny, huge, NaN, inf."""
    F = 60
    A = rng.normal(size=(F, 3, 3))
    Q = _rotations(rng, F)
    d = rng.choice([0.0, 1e-12, 1e-8], F)
    lam = np.stack([np.ones(F), 1.0 + d, rng.normal(size=F)], axis=1)
    v = rng.normal(size=(F, 3))
    nonfinite = A + np.swapaxes(A, 1, 2)
    nonfinite[::3, 0, 1] = np.nan
    nonfinite[1::3, 2, 2] = np.inf
    sets = [
        A + np.swapaxes(A, 1, 2),
        _from_spectrum(Q, lam),
        rng.normal(size=(F, 1, 1)) * np.eye(3),
        np.zeros((F, 3, 3)),
        v[:, :, None] * v[:, None, :],
        np.round(3.0 * (A + np.swapaxes(A, 1, 2))),
        1e-300 * (A + np.swapaxes(A, 1, 2)),
        1e300 * (A + np.swapaxes(A, 1, 2)),
        np.full((F, 3, 3), np.inf),
        nonfinite,
    ]
    return np.concatenate([np.broadcast_to(s, (F, 3, 3)) for s in sets])


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_one_matrix_gives_the_batched_numbers_bit_for_bit() -> None:
    """The one-matrix path (plain floats) equals the batched path exactly, NaN and inf included.

    The lockstep ensemble estimates many flights' frames in one batch and must reproduce each
    flight's single run, which estimates one frame at a time.
    """
    S = _hard_matrices(np.random.default_rng(7))
    ev, V = sym3_eigh(S)
    for i in range(S.shape[0]):
        ev1, V1 = sym3_eigh(S[i : i + 1].copy())
        assert ev1.shape == (1, 3) and V1.shape == (1, 3, 3)
        np.testing.assert_array_equal(ev1, ev[i : i + 1])
        np.testing.assert_array_equal(V1, V[i : i + 1])


def test_one_matrix_against_lapack() -> None:
    rng = np.random.default_rng(8)
    for _ in range(50):
        A = rng.normal(size=(1, 3, 3))
        _check(A + np.swapaxes(A, 1, 2))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_one_matrix_eigenvalues_and_null_vectors_equal_the_batch() -> None:
    """``sym3_eigvals`` (reads the full matrix) and ``sym3_null_vector``: one matrix == batch."""
    rng = np.random.default_rng(9)
    A = rng.normal(size=(60, 3, 3))
    S = np.concatenate([_hard_matrices(rng), A])  # A: not symmetric
    ev = sym3_eigvals(S)
    nv, nv0 = sym3_null_vector(S, ev[:, 0]), sym3_null_vector(S)
    for i in range(S.shape[0]):
        T = S[i : i + 1].copy()
        np.testing.assert_array_equal(sym3_eigvals(T), ev[i : i + 1])
        np.testing.assert_array_equal(sym3_null_vector(T, ev[i : i + 1, 0]), nv[i : i + 1])
        np.testing.assert_array_equal(sym3_null_vector(T), nv0[i : i + 1])


@pytest.mark.parametrize("k", [6, 8])
def test_spd_inverse_matches_lapack_and_flags_what_is_not_positive_definite(k: int) -> None:
    """The elementwise Cholesky inverse (safe_inv's) against LAPACK's on random positive definite
    stacks, badly conditioned ones (cond 1e10: residual at cond * eps), and the matrices it must
    refuse (semi-definite, indefinite, NaN), which safe_inv then inverts by LU as before."""
    from vislog.estimation._linalg import safe_inv, spd_inverse

    rng = np.random.default_rng(11)
    B = rng.normal(size=(500, k, 3 * k))
    A = B @ np.swapaxes(B, 1, 2)
    inv, ok = spd_inverse(A)
    ref = np.linalg.inv(A)
    assert ok.all()
    scale = np.abs(ref).max(axis=(1, 2))[:, None, None]
    assert np.abs((inv - ref) / scale).max() < 1e-12
    np.testing.assert_array_equal(inv, np.swapaxes(inv, 1, 2))
    # Condition number 1e10: eigenvalues 1 .. 1e-10 in a random basis.
    Q, _ = np.linalg.qr(rng.normal(size=(50, k, k)))
    lam = np.logspace(0, -10, k)
    C = (Q * lam[None, None, :]) @ np.swapaxes(Q, 1, 2)
    Ci, okc = spd_inverse(C)
    assert okc.all()
    res = np.abs(Ci @ C - np.eye(k)).max()
    assert res < 1e-4, res  # cond * eps = 2e-6, with room for k
    # Not positive definite: refused, and safe_inv falls back to LU.
    bad = np.stack([np.eye(k), -np.eye(k), np.full((k, k), 1.0), np.full((k, k), np.nan)])
    bad[0, 0, 0] = -1.0  # indefinite
    _, okb = spd_inverse(bad)
    assert not okb.any()
    H = np.concatenate([A[:3], bad[:1]])
    Hi, fine = safe_inv(H)
    assert fine.all()
    np.testing.assert_allclose(
        Hi[3], np.linalg.inv(bad[0] / np.trace(bad[0]) + 1e-15 * np.eye(k)) / np.trace(bad[0])
    )
