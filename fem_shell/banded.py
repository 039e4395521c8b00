"""Band linear algebra of the meridian problem: solves, inertia (Morse index), lowest eigenvalues.

The tangent of the meridian problem is a symmetric band matrix (half-bandwidth 8,
see :mod:`fem_shell.meridian`), stored in LAPACK general band form
``band[8 + i - j, j] = K[i, j]``.  Solves use LAPACK's band LU; the Morse index (the
number of negative eigenvalues, Sylvester's law of inertia) comes from an O(n)
band LDL^T factorization compiled with numba, which is ~100x cheaper than band
eigenvalues and so affordable at every continuation point.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import eigvals_banded, solve_banded

from adhesion_common.jit import njit

from .meridian import HALF_BANDWIDTH

KU = HALF_BANDWIDTH


def band_solve(band: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve K x = rhs for a (17, n) general band matrix; rhs (n,) or (n, k)."""
    return solve_banded((KU, KU), band, rhs, overwrite_ab=False, check_finite=False)


@njit(cache=True)
def _lower_columns(band: np.ndarray, ku: int, W: np.ndarray) -> None:
    """W[j, a] = K[j + a, j] (the lower triangle by columns, zero past the end) from the
    general band storage ``band[ku + i - j, j] = K[i, j]``."""
    n = band.shape[1]
    for j in range(n):
        for a in range(ku + 1):
            W[j, a] = band[ku + a, j] if j + a < n else 0.0


@njit(cache=True)
def _eliminate_column(W: np.ndarray, j: int, ku: int, d: float) -> None:
    """One step of band LDL^T without pivoting: subtract column j (pivot ``d``, entries
    W[j, a] = L[j + a, j] d) from the trailing block, in place."""
    n = W.shape[0]
    for a in range(1, ku + 1):
        if j + a >= n:
            break
        lij = W[j, a] / d
        if lij != 0.0:
            for b in range(1, a + 1):
                W[j + b, a - b] -= lij * W[j, b]


@njit(cache=True)
def _band_ldlt_inertia(band: np.ndarray, ku: int) -> tuple[int, int, float]:
    """Inertia of a symmetric band matrix by LDL^T without pivoting.

    Returns (negatives, zero-or-tiny pivots, smallest |pivot| / largest |pivot|).
    """
    n = band.shape[1]
    W = np.empty((n, ku + 1))
    _lower_columns(band, ku, W)
    neg = 0
    tiny = 0
    dmax = 0.0
    dmin = np.inf
    for j in range(n):
        d = W[j, 0]
        ad = abs(d)
        if ad > dmax:
            dmax = ad
        if ad < dmin:
            dmin = ad
        if d < 0.0:
            neg += 1
        if ad == 0.0:
            tiny += 1
            continue
        _eliminate_column(W, j, ku, d)
    ratio = dmin / dmax if dmax > 0 else 0.0
    return neg, tiny, ratio


def morse_index(band: np.ndarray) -> int:
    """Number of negative eigenvalues of the symmetric band matrix (Sylvester inertia).

    Falls back to band eigenvalues when a pivot is too small to trust the
    unpivoted factorization.
    """
    neg, tiny, ratio = _band_ldlt_inertia(np.ascontiguousarray(band), KU)
    if tiny == 0 and ratio > 1e-13:
        return int(neg)
    scale = float(np.max(np.abs(band)))
    w = eigvals_banded(band[: KU + 1], lower=False, select="v", select_range=(-2 * (2 * KU + 1) * scale, 0.0))
    return int(np.sum(w < -1e-12 * scale))


def lowest_eigenvalues(band: np.ndarray, k: int = 3) -> np.ndarray:
    """The ``k`` lowest eigenvalues of the symmetric band matrix (ascending)."""
    if k == 1:
        return np.array([lowest_eigenvalue(band)])
    return eigvals_banded(band[: KU + 1], lower=False, select="i", select_range=(0, k - 1), check_finite=False)


@njit(cache=True)
def _positive_definite_after_shift(band: np.ndarray, ku: int, sigma: float, W: np.ndarray) -> bool:
    """Is K - sigma I positive definite? LDL^T without pivoting, stopped at the first
    pivot <= 0: for a positive definite matrix the factorization is backward stable, so
    the answer is reliable where an inertia count of an indefinite matrix is not."""
    n = band.shape[1]
    _lower_columns(band, ku, W)
    for j in range(n):
        W[j, 0] -= sigma
    for j in range(n):
        d = W[j, 0]
        if not d > 0.0:
            return False
        _eliminate_column(W, j, ku, d)
    return True


@njit(cache=True)
def _lowest_by_bisection(band: np.ndarray, ku: int) -> float:
    eps = 2.220446049250313e-16
    n = band.shape[1]
    gershgorin = np.inf
    hi = np.inf
    dmin = np.inf
    for i in range(n):
        d = band[ku, i]
        off = 0.0
        for j in range(max(0, i - ku), min(n, i + ku + 1)):
            if j != i:
                off += abs(band[ku + i - j, j])
        gershgorin = min(gershgorin, d - off)   # no eigenvalue below
        hi = min(hi, d)                         # a unit vector's Rayleigh quotient: one at or below
        if d != 0.0:
            dmin = min(dmin, abs(d))
    W = np.empty((n, ku + 1))
    # bracket from above in steps growing fourfold: the Gershgorin bound of a tangent with a
    # stiff wall lies ~10 orders below its lowest eigenvalue
    step = abs(hi) if hi != 0.0 else dmin
    lo = hi - step
    while lo > gershgorin and not _positive_definite_after_shift(band, ku, lo, W):
        hi = lo
        step *= 4.0
        lo = hi - step
    lo = max(lo, gershgorin)
    # to a few ulps of the eigenvalue (absolute floor: eps times the smallest diagonal
    # entry). The test is accurate relative to the diagonal scaling of K (Cholesky's
    # backward error), far below eps * |K| for the graded tangents of a shell on a stiff
    # wall, so the bracket may shrink well below a norm-wise tolerance
    while hi - lo > 2.0 * eps * max(abs(lo), abs(hi)) + eps * dmin:
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if _positive_definite_after_shift(band, ku, mid, W):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def lowest_eigenvalue(band: np.ndarray) -> float:
    """The lowest eigenvalue of the symmetric band matrix, to a few ulps of its norm.

    Bisection below the smallest diagonal entry, deciding each shift sigma by whether
    K - sigma I is positive definite (an O(n) band LDL^T, about 55 of them). At the size
    of a meridian mesh this is several times cheaper than LAPACK's band eigenvalues, which
    reduce the whole band to tridiagonal form, and on the graded tangents of a shell on a
    stiff wall it is also more accurate: LAPACK's error is eps * |K| (|K| ~ 1e10 at
    N = 812), the bisection's a few ulps of the eigenvalue. It is paid at every
    continuation point.
    """
    return float(_lowest_by_bisection(np.ascontiguousarray(band, dtype=float), KU))


@njit(cache=True)
def band_ldlt_factor(ab: np.ndarray, ku: int) -> tuple[np.ndarray, int]:
    """LDL^T of a symmetric band matrix (upper storage) without pivoting.

    ``ab[ku + i - j, j] = A[i, j]`` for i <= j (LAPACK upper symmetric band storage).
    Returns W with W[j, 0] = D_j and W[j, a] = L[j + a, j], and the number of negative
    pivots (the inertia, Sylvester's law).  Used with a shift below the spectrum (then
    SPD, where no pivoting is needed).  Compiled: LAPACK's band Cholesky goes through
    threaded BLAS, which on a shared, oversubscribed machine can cost seconds.
    """
    n = ab.shape[1]
    W = np.zeros((n, ku + 1))
    for j in range(n):
        for k in range(ku + 1):
            if j + k < n:
                W[j, k] = ab[ku - k, j + k]
    neg = 0
    for j in range(n):
        d = W[j, 0]
        if d < 0.0:
            neg += 1
        if d == 0.0:
            d = 1e-300
            W[j, 0] = d
        _eliminate_column(W, j, ku, d)
        for a in range(1, ku + 1):
            if j + a < n:
                W[j, a] /= d
    return W, neg


@njit(cache=True)
def band_ldlt_solve(W: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve A x = b with the factors of :func:`band_ldlt_factor`."""
    n, kp = W.shape
    ku = kp - 1
    y = b.copy()
    for i in range(n):
        acc = y[i]
        for a in range(1, ku + 1):
            if i - a < 0:
                break
            acc -= W[i - a, a] * y[i - a]
        y[i] = acc
    for i in range(n):
        y[i] /= W[i, 0]
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for a in range(1, ku + 1):
            if i + a >= n:
                break
            acc -= W[i, a] * y[i + a]
        y[i] = acc
    return y


@njit(cache=True)
def _sym_band_matvec_t(ab: np.ndarray, Xt: np.ndarray) -> np.ndarray:
    ku = ab.shape[0] - 1
    k, n = Xt.shape
    Yt = np.zeros((k, n))
    for c in range(k):
        x = Xt[c]
        y = Yt[c]
        d = ab[ku]
        for j in range(n):
            y[j] += d[j] * x[j]
        for a in range(1, ku + 1):
            v = ab[ku - a]
            for j in range(a, n):
                y[j - a] += v[j] * x[j]
                y[j] += v[j] * x[j - a]
    return Yt


def sym_band_matvec(ab: np.ndarray, X: np.ndarray) -> np.ndarray:
    """A X for the symmetric matrix of an upper band storage ``ab[ku + i - j, j] = A[i, j]``
    (i <= j); X of shape (n, k)."""
    return _sym_band_matvec_t(np.ascontiguousarray(ab), np.ascontiguousarray(np.asarray(X, dtype=float).T)).T


@njit(cache=True)
def band_ldlt_solve_block(W: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Solve A X = B (B of shape (n, k)) with the factors of :func:`band_ldlt_factor`."""
    n, kp = W.shape
    ku = kp - 1
    k = B.shape[1]
    Y = B.copy()
    for i in range(n):
        for a in range(1, ku + 1):
            if i - a < 0:
                break
            l = W[i - a, a]
            if l != 0.0:
                for c in range(k):
                    Y[i, c] -= l * Y[i - a, c]
    for i in range(n):
        for c in range(k):
            Y[i, c] /= W[i, 0]
    for i in range(n - 1, -1, -1):
        for a in range(1, ku + 1):
            if i + a >= n:
                break
            l = W[i, a]
            if l != 0.0:
                for c in range(k):
                    Y[i, c] -= l * Y[i + a, c]
    return Y
