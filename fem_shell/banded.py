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
from scipy.linalg import eigvals_banded, get_lapack_funcs, solve_banded

from adhesion_common.jit import njit

from .meridian import HALF_BANDWIDTH

KU = HALF_BANDWIDTH


def band_solve(band: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve K x = rhs for a (17, n) general band matrix; rhs (n,) or (n, k).

    LAPACK's ``gbsv`` called directly: what ``scipy.linalg.solve_banded`` calls, the same
    numbers, without its validation layers (a tenth of a solve at n ~ 1200, where Newton
    solves at every iterate). Raises ``numpy.linalg.LinAlgError`` for an exactly singular
    matrix, as solve_banded does.
    """
    band = np.asarray(band, dtype=float)
    rhs = np.asarray(rhs, dtype=float)
    if band.shape != (2 * KU + 1, rhs.shape[0]) or rhs.size == 0 or rhs.shape[0] < 2:
        return solve_banded((KU, KU), band, rhs, overwrite_ab=False, check_finite=False)
    work = np.zeros((3 * KU + 1, band.shape[1]))  # LU storage: KU more rows for the fill-in
    work[KU:] = band
    _, _, x, info = _GBSV(KU, KU, work, rhs, overwrite_ab=True, overwrite_b=False)
    if info > 0:
        raise np.linalg.LinAlgError("singular matrix")
    if info < 0:
        raise ValueError(f"illegal value in argument {-info} of gbsv")
    return x


_GBSV = get_lapack_funcs("gbsv", (np.zeros(1),))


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
def _spectrum_bounds(band: np.ndarray, ku: int) -> tuple[float, float, float]:
    """(Gershgorin lower bound, smallest diagonal entry, smallest nonzero |diagonal entry|).

    No eigenvalue lies below the first; the second is a unit vector's Rayleigh quotient,
    so the lowest eigenvalue lies at or below it.
    """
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
        gershgorin = min(gershgorin, d - off)
        hi = min(hi, d)
        if d != 0.0:
            dmin = min(dmin, abs(d))
    return gershgorin, hi, dmin


@njit(cache=True)
def _bisect(band: np.ndarray, ku: int, lo: float, hi: float, dmin: float, W: np.ndarray) -> float:
    """Bisection on positive definiteness of K - sigma I between ``lo`` (positive definite
    or the Gershgorin bound) and ``hi`` (not, or a Rayleigh quotient), to a few ulps of the
    eigenvalue (absolute floor: eps times the smallest diagonal entry). The test is
    accurate relative to the diagonal scaling of K (Cholesky's backward error), far below
    eps * |K| for the graded tangents of a shell on a stiff wall, so the bracket may
    shrink well below a norm-wise tolerance."""
    eps = 2.220446049250313e-16
    while hi - lo > 2.0 * eps * max(abs(lo), abs(hi)) + eps * dmin:
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if _positive_definite_after_shift(band, ku, mid, W):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@njit(cache=True)
def _lowest_by_bisection(band: np.ndarray, ku: int) -> float:
    gershgorin, hi, dmin = _spectrum_bounds(band, ku)
    n = band.shape[1]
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
    return _bisect(band, ku, lo, hi, dmin, W)


@njit(cache=True)
def _unscaled_ldlt_solve(W: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    """y = A^-1 x with the factors left in W by :func:`_positive_definite_after_shift`
    (W[j, 0] = D_j, W[j, a] = L[j + a, j] D_j)."""
    n, kp = W.shape
    ku = kp - 1
    for i in range(n):
        acc = x[i]
        for a in range(1, ku + 1):
            if i - a < 0:
                break
            acc -= W[i - a, a] / W[i - a, 0] * y[i - a]
        y[i] = acc
    for i in range(n):
        y[i] /= W[i, 0]
    for i in range(n - 1, -1, -1):
        acc = y[i]
        d = W[i, 0]
        for a in range(1, ku + 1):
            if i + a >= n:
                break
            acc -= W[i, a] / d * y[i + a]
        y[i] = acc


@njit(cache=True)
def _lowest_warm(band: np.ndarray, ku: int, guess: float, x: np.ndarray) -> tuple[float, int]:
    """Lowest eigenvalue by inverse iteration below the spectrum, certified by two tests of
    positive definiteness; bisection in the bracket found so far when a test fails.

    ``guess`` (NaN: none) places the first shift; ``x`` (n,) is the start vector and is
    overwritten with the eigenvector estimate. Returns (eigenvalue, factorizations), the
    count raised by 60 when the bisection finished (a rough cost, for diagnostics).
    """
    eps = 2.220446049250313e-16
    n = band.shape[1]
    gershgorin, hi, dmin = _spectrum_bounds(band, ku)
    W = np.empty((n, ku + 1))
    nfac = 0
    # 1. a shift s below the spectrum (K - s I positive definite), from the guess if any;
    #    every failed shift is an upper bound of the lowest eigenvalue
    warm = guess == guess and guess < hi
    if warm:
        step = max(0.05 * abs(guess), 1e-9 * (abs(hi) + dmin))
        s = guess - step
    else:
        step = abs(hi) if hi != 0.0 else dmin
        s = hi - step
    while True:
        at_bound = s <= gershgorin
        if at_bound:
            s = gershgorin  # no eigenvalue below
        nfac += 1
        if _positive_definite_after_shift(band, ku, s, W):
            break
        if at_bound:  # singular at the Gershgorin bound: bisection decides
            return _bisect(band, ku, gershgorin, hi, dmin, W), nfac + 60
        hi = min(hi, s)
        step *= 4.0
        s = hi - step
    lo = s
    if not warm:
        # no guess: bisect until the shift is within a fraction of the eigenvalue's size,
        # so that inverse iteration converges in a few steps
        while hi - lo > 0.5 * max(abs(lo), abs(hi)) + dmin * eps:
            mid = 0.5 * (lo + hi)
            nfac += 1
            if _positive_definite_after_shift(band, ku, mid, W):
                lo = mid
            else:
                hi = mid
        s = lo
        nfac += 1
        _positive_definite_after_shift(band, ku, s, W)
    # 2. inverse iteration on (K - s I)^-1; the Rayleigh quotient of K - s I at y = A^-1 x
    #    is (y.x)/(y.y): no product with K, whose entries reach 1e10 at the wall
    nrm = np.sqrt(np.sum(x * x))
    if not nrm > 0.0:
        for i in range(n):
            x[i] = 1.0 + 0.5 * np.sin(1.0 + i)
        nrm = np.sqrt(np.sum(x * x))
    x /= nrm
    y = np.empty(n)
    theta = np.inf
    d_prev = np.inf
    for it in range(200):
        _unscaled_ldlt_solve(W, x, y)
        yy = np.sum(y * y)
        t = s + np.sum(y * x) / yy
        x[:] = y / np.sqrt(yy)
        d = abs(theta - t)
        theta = t
        if d <= 4.0 * eps * (abs(theta) + abs(s) + dmin):
            break
        if it >= 2 and d >= d_prev:
            break  # the Rayleigh quotient decreases monotonically: this is round-off
        if it >= 3 and d > 0.25 * d_prev and theta - s > 0.0:
            # slow convergence (shift far below a close pair): move the shift halfway up
            s_try = s + 0.5 * (theta - s)
            nfac += 1
            if _positive_definite_after_shift(band, ku, s_try, W):
                s = s_try
                lo = s
            else:
                hi = min(hi, s_try)
                nfac += 1
                _positive_definite_after_shift(band, ku, s, W)  # restore the factors of s
            d = np.inf
        d_prev = d
    # 3. certify: K - (theta - w) I positive definite and K - (theta + w) I not
    w = 1e-7 * abs(theta) + 16.0 * eps * dmin
    nfac += 2
    below = _positive_definite_after_shift(band, ku, theta - w, W)
    above = _positive_definite_after_shift(band, ku, theta + w, W)
    if below and not above:
        return theta, nfac
    if below:
        lo = max(lo, theta + w)
    else:
        hi = min(hi, theta - w)
    return _bisect(band, ku, lo, hi, dmin, W), nfac + 60


def lowest_eigenpair(band: np.ndarray, guess: float | None = None,
                     start: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """Lowest eigenvalue of the symmetric band matrix and an eigenvector estimate.

    Inverse iteration with a shift below the spectrum (where the band LDL^T needs no
    pivoting), the shift placed just below ``guess`` when given (e.g. the previous
    continuation point's eigenvalue), started from ``start`` (its eigenvector); the
    result is certified by two tests of positive definiteness, ``K - (lam - w) I``
    positive definite and ``K - (lam + w) I`` not, with ``w = 1e-12 |lam| + 4 eps
    min|K_ii|``. When a test fails (a poor estimate) the bisection of
    :func:`lowest_eigenvalue` finishes in the bracket found so far. A warm start costs
    ~5 factorizations where the bisection costs ~55.
    """
    b = np.ascontiguousarray(band, dtype=float)
    n = b.shape[1]
    x = (np.array(start, dtype=float) if start is not None and np.shape(start) == (n,) else np.zeros(n))
    g = float("nan") if guess is None or not np.isfinite(guess) else float(guess)
    lam, _ = _lowest_warm(b, KU, g, x)
    return float(lam), x


def lowest_eigenvalue(band: np.ndarray) -> float:
    """The lowest eigenvalue of the symmetric band matrix, to ~1e-12 of itself.

    :func:`lowest_eigenpair` without a warm start. At the size of a meridian mesh this is
    far cheaper than LAPACK's band eigenvalues, which reduce the whole band to tridiagonal
    form, and on the graded tangents of a shell on a stiff wall it is also more accurate:
    LAPACK's error is eps * |K| (|K| ~ 1e10 at N = 812), a relative 1e-5 of the
    eigenvalue. It is paid at every continuation point.
    """
    return lowest_eigenpair(band)[0]


def lowest_eigenvalue_bisection(band: np.ndarray) -> float:
    """The lowest eigenvalue by bisection alone (~55 tests of positive definiteness of
    K - sigma I below the smallest diagonal entry), to a few ulps of the eigenvalue: the
    previous method, kept as an independent check of :func:`lowest_eigenpair`."""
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
    return W, _ldlt_in_place(W, ku)


@njit(cache=True)
def band_ldlt_factor_shifted(Kb: np.ndarray, Mb: np.ndarray, sigma: float, ku: int) -> tuple[np.ndarray, int]:
    """:func:`band_ldlt_factor` of ``K - sigma M`` for two upper band storages whose last
    ``ku + 1`` rows hold the band (``Kb[-(ku + 1):]``): the same factors as forming the
    difference first, without the temporaries."""
    n = Kb.shape[1]
    top = Kb.shape[0] - 1 - ku
    W = np.zeros((n, ku + 1))
    for j in range(n):
        for k in range(ku + 1):
            if j + k < n:
                W[j, k] = Kb[top + ku - k, j + k] - sigma * Mb[top + ku - k, j + k]
    return W, _ldlt_in_place(W, ku)


@njit(cache=True)
def _ldlt_in_place(W: np.ndarray, ku: int) -> int:
    """Band LDL^T without pivoting of the lower columns W (W[j, a] = A[j + a, j]) in place:
    W[j, 0] = D_j, W[j, a] = L[j + a, j]; returns the number of negative pivots.

    The trailing update of column j runs along the rows of W (contiguous), the
    multipliers divided once, down to the column's last nonzero one: every entry receives the same operations in the same order
    as in :func:`_ldlt_in_place_reference` (column order; within a column each entry is
    updated once), so the factors are bitwise the same, except that the reference skips
    zero multipliers (subtracting ``0 * x`` changes at most the sign of a zero)."""
    n = W.shape[0]
    neg = 0
    lj = np.empty(ku + 1)
    for j in range(n):
        d = W[j, 0]
        if d < 0.0:
            neg += 1
        if d == 0.0:
            d = 1e-300
            W[j, 0] = d
        amax = min(ku, n - 1 - j)
        for a in range(1, amax + 1):
            lj[a] = W[j, a] / d
        # the column ends where the envelope does (element by element: 6..17 of the 17
        # subdiagonals of a harmonic block); past it the multipliers are exact zeros
        while amax > 0 and lj[amax] == 0.0:
            amax -= 1
        for b in range(1, amax + 1):
            cb = W[j, b]
            for t in range(amax - b + 1):
                W[j + b, t] -= lj[b + t] * cb
        for a in range(1, amax + 1):
            W[j, a] = lj[a]
    return neg


@njit(cache=True)
def _ldlt_in_place_reference(W: np.ndarray, ku: int) -> int:
    """:func:`_ldlt_in_place` column by column through :func:`_eliminate_column` (the
    previous loop order, kept as the reference of the test)."""
    n = W.shape[0]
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
    return neg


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
def _occupied_diagonals(ab: np.ndarray) -> np.ndarray:
    """Which superdiagonals of an upper band storage hold a nonzero entry."""
    ku = ab.shape[0] - 1
    n = ab.shape[1]
    occ = np.zeros(ku + 1, dtype=np.bool_)
    for a in range(ku + 1):
        row = ab[ku - a]
        for j in range(a, n):
            if row[j] != 0.0:
                occ[a] = True
                break
    return occ


@njit(cache=True)
def _sym_band_matmat4(ab: np.ndarray, X: np.ndarray) -> np.ndarray:
    """:func:`_sym_band_matmat` for four columns, row by row with the four sums in
    registers: every entry receives the same terms in the same order (diagonal by
    diagonal, the lower one before the upper), so the product is bitwise the same."""
    ku = ab.shape[0] - 1
    n = X.shape[0]
    occ = _occupied_diagonals(ab)
    Y = np.zeros((n, 4))
    for i in range(n):
        y0 = y1 = y2 = y3 = 0.0
        for a in range(ku + 1):
            if not occ[a]:
                continue
            r = ku - a
            if a == 0:
                v = ab[r, i]
                y0 += v * X[i, 0]
                y1 += v * X[i, 1]
                y2 += v * X[i, 2]
                y3 += v * X[i, 3]
                continue
            if i >= a:
                v = ab[r, i]
                y0 += v * X[i - a, 0]
                y1 += v * X[i - a, 1]
                y2 += v * X[i - a, 2]
                y3 += v * X[i - a, 3]
            if i + a < n:
                v = ab[r, i + a]
                y0 += v * X[i + a, 0]
                y1 += v * X[i + a, 1]
                y2 += v * X[i + a, 2]
                y3 += v * X[i + a, 3]
        Y[i, 0] = y0
        Y[i, 1] = y1
        Y[i, 2] = y2
        Y[i, 3] = y3
    return Y


@njit(cache=True)
def _sym_band_matmat(ab: np.ndarray, X: np.ndarray) -> np.ndarray:
    """A X for the symmetric matrix of an upper band storage, X (n, k) row-major.

    Diagonals that are zero throughout are skipped (the harmonic metric M couples only
    equal fields: 3 of its 18 diagonals are nonzero); every entry of the product receives
    its terms in the order of the diagonals, so skipping adds nothing but exact zeros.
    Four columns (the subspace iteration's block) go row by row,
    :func:`_sym_band_matmat4`, about twice as fast and bitwise the same."""
    ku = ab.shape[0] - 1
    n, k = X.shape
    if k == 4:
        return _sym_band_matmat4(ab, X)
    Y = np.zeros((n, k))
    for a in range(ku + 1):
        row = ab[ku - a]
        nonzero = False
        for j in range(a, n):
            if row[j] != 0.0:
                nonzero = True
                break
        if not nonzero:
            continue
        if a == 0:
            for j in range(n):
                v = row[j]
                for c in range(k):
                    Y[j, c] += v * X[j, c]
            continue
        for j in range(a, n):
            v = row[j]
            for c in range(k):
                Y[j - a, c] += v * X[j, c]
                Y[j, c] += v * X[j - a, c]
    return Y


def sym_band_matvec(ab: np.ndarray, X: np.ndarray) -> np.ndarray:
    """A X for the symmetric matrix of an upper band storage ``ab[ku + i - j, j] = A[i, j]``
    (i <= j); X of shape (n, k)."""
    return _sym_band_matmat(np.ascontiguousarray(ab), np.ascontiguousarray(np.asarray(X, dtype=float)))


@njit(cache=True)
def _solve_columns4(W: np.ndarray, Y: np.ndarray, c: int) -> None:
    """Forward and diagonal solve and back substitution of columns c .. c + 3 of Y in place,
    the four right-hand sides held in registers."""
    n, kp = W.shape
    ku = kp - 1
    for i in range(n):
        y0, y1, y2, y3 = Y[i, c], Y[i, c + 1], Y[i, c + 2], Y[i, c + 3]
        for a in range(1, min(ku, i) + 1):
            l = W[i - a, a]
            if l != 0.0:
                y0 -= l * Y[i - a, c]
                y1 -= l * Y[i - a, c + 1]
                y2 -= l * Y[i - a, c + 2]
                y3 -= l * Y[i - a, c + 3]
        Y[i, c], Y[i, c + 1], Y[i, c + 2], Y[i, c + 3] = y0, y1, y2, y3
    for i in range(n):
        d = W[i, 0]
        for t in range(4):
            Y[i, c + t] /= d
    for i in range(n - 1, -1, -1):
        y0, y1, y2, y3 = Y[i, c], Y[i, c + 1], Y[i, c + 2], Y[i, c + 3]
        for a in range(1, min(ku, n - 1 - i) + 1):
            l = W[i, a]
            if l != 0.0:
                y0 -= l * Y[i + a, c]
                y1 -= l * Y[i + a, c + 1]
                y2 -= l * Y[i + a, c + 2]
                y3 -= l * Y[i + a, c + 3]
        Y[i, c], Y[i, c + 1], Y[i, c + 2], Y[i, c + 3] = y0, y1, y2, y3


@njit(cache=True)
def _solve_column(W: np.ndarray, Y: np.ndarray, c: int) -> None:
    """:func:`_solve_columns4` for the single column c."""
    n, kp = W.shape
    ku = kp - 1
    for i in range(n):
        y = Y[i, c]
        for a in range(1, min(ku, i) + 1):
            l = W[i - a, a]
            if l != 0.0:
                y -= l * Y[i - a, c]
        Y[i, c] = y
    for i in range(n):
        Y[i, c] /= W[i, 0]
    for i in range(n - 1, -1, -1):
        y = Y[i, c]
        for a in range(1, min(ku, n - 1 - i) + 1):
            l = W[i, a]
            if l != 0.0:
                y -= l * Y[i + a, c]
        Y[i, c] = y


@njit(cache=True)
def band_ldlt_solve_block(W: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Solve A X = B (B of shape (n, k)) with the factors of :func:`band_ldlt_factor`.

    One or four columns (the subspace iteration's block has four) are solved with the
    right-hand sides in registers, about twice as fast as
    :func:`band_ldlt_solve_block_reference` (any other width: that loop, which streams
    the factors once for all columns); every entry receives the same operations in the
    same order, so the solution is bitwise the same."""
    k = B.shape[1]
    if k != 1 and k != 4:
        return band_ldlt_solve_block_reference(W, B)
    Y = B.copy()
    if k == 4:
        _solve_columns4(W, Y, 0)
    else:
        _solve_column(W, Y, 0)
    return Y


@njit(cache=True)
def band_ldlt_solve_block_reference(W: np.ndarray, B: np.ndarray) -> np.ndarray:
    """:func:`band_ldlt_solve_block` one column entry at a time (the previous loops, kept as
    the reference of the test)."""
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


@njit(cache=True)
def quadratic_family_factor(B0: np.ndarray, B1: np.ndarray, B2: np.ndarray, Mb: np.ndarray, m: float,
                            rel_shift: float) -> tuple[np.ndarray, int, float]:
    """Band LDL^T of ``K(m) - sigma M``, ``K(m) = pi ((B0 + m B1) + m^2 B2)``, at the shift
    ``sigma = -rel_shift * max_i |K_ii| / max_i M_ii``.

    Upper symmetric band storages of one shape (``B[ku + i - j, j] = A[i, j]``), ``Mb`` the
    metric.  The band of K(m) is combined straight into the factors' storage, shifted
    and factored by band LDL^T without pivoting on the bandwidth that K(m) and M
    occupy.  Returns (W, negative pivots, sigma): the same numbers as combining the band
    (:func:`fem_shell.fourier_kernels.combine_bands`) and calling
    :func:`band_ldlt_factor_shifted`, the same operations on every entry.
    """
    ku_s = B0.shape[0] - 1
    n = B0.shape[1]
    pi = np.pi
    mm = m * m
    mmax = -np.inf
    kmax = 0.0
    for j in range(n):
        if Mb[ku_s, j] > mmax:
            mmax = Mb[ku_s, j]
        v = abs(pi * ((B0[ku_s, j] + m * B1[ku_s, j]) + mm * B2[ku_s, j]))
        if v > kmax:
            kmax = v
    sigma = -(rel_shift * (kmax / mmax))
    # the occupied bandwidth of the pair (K(m), M)
    ku = 0
    for top in range(ku_s + 1):
        hit = False
        for j in range(n):
            if pi * ((B0[top, j] + m * B1[top, j]) + mm * B2[top, j]) != 0.0 or Mb[top, j] != 0.0:
                hit = True
                break
        if hit:
            ku = ku_s - top
            break
    W = np.zeros((n, ku + 1))
    for k in range(ku + 1):
        r = ku_s - k
        for j in range(n - k):
            c = j + k
            W[j, k] = pi * ((B0[r, c] + m * B1[r, c]) + mm * B2[r, c]) - sigma * Mb[r, c]
    neg = _ldlt_in_place(W, ku)
    return W, neg, sigma


@njit(cache=True)
def quadratic_family_inertias(B0: np.ndarray, B1: np.ndarray, B2: np.ndarray, Mb: np.ndarray,
                              ms: np.ndarray, rel_shift: float) -> np.ndarray:
    """Inertia of ``K(m) - sigma_m M`` for every m of ``ms``, ``K(m) = pi ((B0 + m B1) + m^2 B2)``.

    Per m :func:`quadratic_family_factor`: the shift just below zero on the scale of the
    diagonal, the band combined in the factors' storage, shifted and factored, no band
    per m; returns the number of negative pivots per m.
    """
    out = np.zeros(ms.shape[0], dtype=np.int64)
    for i in range(ms.shape[0]):
        out[i] = quadratic_family_factor(B0, B1, B2, Mb, float(ms[i]), rel_shift)[1]
    return out


def principal_band(ab: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """Upper band storage of the principal submatrix on the unknowns ``lo .. hi - 1``:
    the columns ``lo .. hi - 1``, without the entries of rows before ``lo``."""
    ku = ab.shape[0] - 1
    out = np.ascontiguousarray(ab[:, lo:hi])
    for j in range(min(ku, out.shape[1])):
        out[: ku - j, j] = 0.0
    return out


# ---------------------------------------------------------------------------- lower column storage
# The Fourier verdict keeps its bands as the factors do, ``L[j, k] = A[j + k, j]`` (n, ku + 1):
# the scatter writes along rows and the combination of a family member is elementwise.

@njit(cache=True)
def lower_to_upper(L: np.ndarray) -> np.ndarray:
    """Upper band storage ``U[ku + i - j, j] = A[i, j]`` (i <= j) of a lower column storage
    ``L[j, k] = A[j + k, j]`` of the same symmetric matrix (for the tests and the
    reference paths)."""
    n, w = L.shape
    ku = w - 1
    U = np.zeros((w, n))
    for j in range(n):
        for k in range(w):
            if j + k < n:
                U[ku - k, j + k] = L[j, k]
    return U


@njit(cache=True)
def _ldlt_workspace(buf: np.ndarray, n: int, ku: int) -> np.ndarray:
    """A C-contiguous (n, ku + 1) view of the flat buffer ``buf`` (no fresh pages per call)."""
    return buf[: n * (ku + 1)].reshape((n, ku + 1))


@njit(cache=True)
def lower_shifted_negatives(K: np.ndarray, M: np.ndarray, sigma: float, buf: np.ndarray) -> int:
    """Negative pivots of the band LDL^T of ``K - sigma M`` (lower column storages) on the
    bandwidth the pair occupies, factored in the flat buffer ``buf``: the numbers of
    :func:`band_ldlt_factor_shifted` on the upper storages with their occupied bandwidth,
    the same operations on every entry."""
    n, w = K.shape
    ku = 0
    for k in range(w - 1, -1, -1):
        hit = False
        for j in range(n - k):
            if K[j, k] != 0.0 or M[j, k] != 0.0:
                hit = True
                break
        if hit:
            ku = k
            break
    W = _ldlt_workspace(buf, n, ku)
    for j in range(n):
        for k in range(ku + 1):
            W[j, k] = K[j, k] - sigma * M[j, k] if j + k < n else 0.0
    return _ldlt_in_place(W, ku)


@njit(cache=True)
def lower_family_negatives(B0: np.ndarray, B1: np.ndarray, B2: np.ndarray, Mb: np.ndarray, ms: np.ndarray,
                           lo: int, hi: int, rel_shift: float, buf: np.ndarray) -> np.ndarray:
    """Negative pivots of ``K(m) - sigma_m M`` on the unknowns ``lo .. hi - 1`` for every m
    of ``ms``, ``K(m) = pi ((B0 + m B1) + m^2 B2)`` of lower column storages.

    Per m :func:`quadratic_family_factor` on the principal submatrix (its shift
    ``sigma_m = -rel_shift max_i |K_ii| / max_i M_ii`` over those unknowns, the bandwidth
    the bands occupy there): the combination written straight into one reused factor
    buffer ``buf`` and factored; the same operations on every entry, so the same counts
    and factors.
    """
    n = hi - lo
    w = B0.shape[1]
    out = np.zeros(ms.shape[0], dtype=np.int64)
    pi = np.pi
    # the bandwidth the four bands occupy on the range, found once: a member's own
    # occupied bandwidth is this one (its diagonals are combinations of theirs; an exact
    # cancellation of a whole diagonal would only leave zeros, which the factorization's
    # envelope skips, the same counts)
    ku = 0
    for k in range(w - 1, -1, -1):
        hit = False
        for j in range(lo, hi - k):
            if B0[j, k] != 0.0 or B1[j, k] != 0.0 or B2[j, k] != 0.0 or Mb[j, k] != 0.0:
                hit = True
                break
        if hit:
            ku = k
            break
    for i in range(ms.shape[0]):
        m = float(ms[i])
        mm = m * m
        mmax = -np.inf
        kmax = 0.0
        for j in range(lo, hi):
            if Mb[j, 0] > mmax:
                mmax = Mb[j, 0]
            v = abs(pi * ((B0[j, 0] + m * B1[j, 0]) + mm * B2[j, 0]))
            if v > kmax:
                kmax = v
        sigma = -(rel_shift * (kmax / mmax))
        W = _ldlt_workspace(buf, n, ku)
        for j in range(n):
            g = lo + j
            for k in range(ku + 1):
                if j + k < n:
                    W[j, k] = pi * ((B0[g, k] + m * B1[g, k]) + mm * B2[g, k]) - sigma * Mb[g, k]
                else:
                    W[j, k] = 0.0
        out[i] = _ldlt_in_place(W, ku)
    return out
