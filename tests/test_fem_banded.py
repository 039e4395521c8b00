"""Band linear algebra of the meridian problem: the lowest eigenvalue by bisection on
positive definiteness, against two independent methods."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sl

from fem_shell.banded import (KU, lowest_eigenpair, lowest_eigenvalue, lowest_eigenvalue_bisection,
                              lowest_eigenvalues, morse_index)


def _band(A: np.ndarray) -> np.ndarray:
    """General band storage ``band[KU + i - j, j] = A[i, j]`` of a matrix of bandwidth KU."""
    n = A.shape[0]
    b = np.zeros((2 * KU + 1, n))
    for j in range(n):
        for i in range(max(0, j - KU), min(n, j + KU + 1)):
            b[KU + i - j, j] = A[i, j]
    return b


def _random_band(rng, n: int, shift: float, grade: float = 0.0) -> np.ndarray:
    A = np.zeros((n, n))
    for i in range(n):
        for j in range(i, min(n, i + KU + 1)):
            A[i, j] = A[j, i] = rng.normal()
    A += shift * np.eye(n)
    if grade:
        # a stiff block (like the wall's or the shear penalty's rows), congruent: inertia kept
        d = np.ones(n)
        d[rng.choice(n, n // 5, replace=False)] = grade
        A = (A * d[:, None]) * d[None, :]
    return A


@pytest.mark.parametrize("shift", [-3.0, 0.0, 2.5, 8.0])
def test_lowest_eigenvalue_matches_dense_eigvalsh(shift):
    rng = np.random.default_rng(int(10 * shift) + 50)
    for n in (9, 40, 200):
        A = _random_band(rng, n, shift)
        ref = np.linalg.eigvalsh(A)
        scale = np.abs(ref).max()
        assert lowest_eigenvalue(_band(A)) == pytest.approx(ref[0], abs=1e-12 * scale)
        assert lowest_eigenvalues(_band(A), 1)[0] == pytest.approx(ref[0], abs=1e-12 * scale)
        assert morse_index(_band(A)) == int(np.sum(ref < 0))


def test_singular_and_diagonal_matrices():
    assert lowest_eigenvalue(_band(np.diag([3.0, 1.0, 2.0, 5.0]))) == pytest.approx(1.0, rel=1e-14)
    assert lowest_eigenvalue(_band(np.diag([-4.0, 1.0, 0.0]))) == pytest.approx(-4.0, rel=1e-14)
    # a singular Laplacian-like band (constant null vector): lowest eigenvalue 0
    n = 30
    L = 2 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1)
    L[0, 0] = L[-1, -1] = 1.0
    assert abs(lowest_eigenvalue(_band(L))) < 1e-13


def test_graded_matrix_against_inverse_iteration():
    # rows scaled by 1e5 (entries up to 1e10, as the tangent of a shell on a stiff wall):
    # the bisection's answer equals the shift-inverse Rayleigh quotient (an independent
    # method with no norm-wise error) to 1e-9, better than eps * |K| ~ 1e-6
    rng = np.random.default_rng(3)
    A = _random_band(rng, 150, 6.0, grade=1e5)
    lam = lowest_eigenvalue(_band(A))
    lo = lam - 1e-3 * abs(lam)
    lu = sl.lu_factor(A - lo * np.eye(len(A)))
    x = np.ones(len(A))
    for _ in range(200):
        y = sl.lu_solve(lu, x)
        estimate = lo + (x @ x) / (x @ y)    # Rayleigh quotient of the inverse, no product with A
        x = y / np.linalg.norm(y)
    assert lam == pytest.approx(estimate, rel=1e-9)


@pytest.mark.parametrize("shift", [-2.0, 0.5, 6.0])
def test_warm_started_eigenpair_is_certified_whatever_the_start(shift):
    # the warm start only changes the cost: from the neighbour's pair, from a wrong guess
    # above or far below the spectrum, and from no guess, the same eigenvalue as the dense
    # solver and the bisection, and an eigenvector with a small residual
    rng = np.random.default_rng(int(10 * shift) + 27)
    n = 120
    A = _random_band(rng, n, shift)
    B = A + 1e-3 * _random_band(rng, n, 0.0)       # the neighbouring point's tangent
    ref = np.linalg.eigvalsh(A)[0]
    scale = np.abs(np.linalg.eigvalsh(A)).max()
    lam_b, vec_b = lowest_eigenpair(_band(B))
    for guess, start in ((lam_b, vec_b), (ref + 5.0, None), (ref - 1e3, vec_b), (None, None)):
        lam, vec = lowest_eigenpair(_band(A), guess, start)
        assert lam == pytest.approx(ref, abs=1e-12 * scale)
        assert lam == pytest.approx(lowest_eigenvalue_bisection(_band(A)), abs=1e-12 * scale)
        v = vec / np.linalg.norm(vec)
        assert np.linalg.norm(A @ v - lam * v) < 1e-6 * scale


def test_eigenpair_on_graded_matrix_agrees_with_bisection():
    # entries up to 1e10: both methods resolve the eigenvalue to ~1e-8 of itself (the
    # resolution of the positive-definiteness test on such matrices); the warm start is
    # certified within 1e-7
    rng = np.random.default_rng(11)
    A = _random_band(rng, 150, 6.0, grade=1e5)
    lam_b = lowest_eigenvalue_bisection(_band(A))
    lam, vec = lowest_eigenpair(_band(A))
    lam2, _ = lowest_eigenpair(_band(A), 1.01 * lam, vec)
    assert lam == pytest.approx(lam_b, rel=2e-7)
    assert lam2 == pytest.approx(lam_b, rel=2e-7)


def _upper(A: np.ndarray, ku: int) -> np.ndarray:
    """Upper symmetric band storage ``ab[ku + i - j, j] = A[i, j]`` (i <= j)."""
    n = A.shape[0]
    ab = np.zeros((ku + 1, n))
    for j in range(n):
        for i in range(max(0, j - ku), j + 1):
            ab[ku + i - j, j] = A[i, j]
    return ab


def test_shifted_band_kernels_of_the_harmonic_blocks():
    """The kernels of the harmonic blocks: the product with a band whose diagonals are
    partly zero (as the metric's) equals the dense product; the fused factorization of
    K - sigma M equals the factorization of the formed difference bitwise, also on a
    storage wider than the occupied band (as the m = 0 blocks), and its inertia is that of
    the dense pencil; the solve inverts it."""
    from fem_shell.banded import band_ldlt_factor, band_ldlt_factor_shifted, band_ldlt_solve_block, sym_band_matvec
    from fem_shell.fourier_kernels import occupied_bandwidth

    rng = np.random.default_rng(7)
    n, ku, wide = 60, 5, 9
    K = np.zeros((n, n))
    for i in range(n):
        for j in range(i, min(n, i + ku + 1)):
            K[i, j] = K[j, i] = rng.normal()
    K += 4.0 * np.eye(n)
    M = np.diag(1.0 + rng.random(n))
    for i in range(n - 3):   # the metric couples every third unknown only
        M[i, i + 3] = M[i + 3, i] = 0.1
    Kb, Mb = _upper(K, wide), _upper(M, wide)
    X = rng.normal(size=(n, 3))
    assert np.allclose(sym_band_matvec(Mb, X), M @ X, rtol=0, atol=1e-13)
    assert np.allclose(sym_band_matvec(Kb, X), K @ X, rtol=0, atol=1e-13)
    assert occupied_bandwidth(Kb, Mb) == ku
    sigma = 1.7
    W_full, neg_full = band_ldlt_factor(np.ascontiguousarray(Kb - sigma * Mb), wide)
    W, neg = band_ldlt_factor_shifted(Kb, Mb, sigma, ku)
    assert np.array_equal(W, W_full[:, :ku + 1]) and not np.any(W_full[:, ku + 1:])
    assert neg == neg_full == int(np.sum(sl.eigh(K, M, eigvals_only=True) < sigma))
    assert np.allclose((K - sigma * M) @ band_ldlt_solve_block(W, X), X, rtol=0, atol=1e-9)
