"""Second-order check of an equilibrium and the two protocols of SPEC 1.3.

A small gradient does not make a minimum: from the perfectly symmetric start, a
gradient method keeps the shell balanced on its five-fold pole, which at many
parameters is a saddle (the discrete sphere is not perfectly round, so the shell can
lower its energy by rolling off the pole). We therefore compute the lowest eigenvalues
of the Hessian at every reported state, excluding the three exact zero modes of E_tot
(translations in x and y, rotation about z: the wall only sees heights).

``pole-balanced`` reports the state the minimizer reached from the symmetric start
(the publication's protocol); ``true-minimum`` steps along each direction of negative
curvature and re-minimizes until no negative eigenvalue is left.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

PROTOCOLS = ("pole-balanced", "true-minimum")
#: eigenvalues above -EIG_TOL (eps/sigma^2) count as non-negative: the accuracy of the
#: finite-difference Hessian and of a state converged to max|g| = 1e-7 eps/sigma
EIG_TOL = 1e-4


def zero_modes(x: np.ndarray) -> np.ndarray:
    """Orthonormal basis (3N, 3) of the exact zero modes: x, y translation and z rotation."""
    x = np.asarray(x).reshape(-1, 3)
    n = len(x)
    U = np.zeros((3 * n, 3))
    U[0::3, 0] = 1.0
    U[1::3, 1] = 1.0
    c = x[:, :2] - x[:, :2].mean(axis=0)
    U[0::3, 2] = -c[:, 1]
    U[1::3, 2] = c[:, 0]
    q, _ = np.linalg.qr(U)
    return q


def _symmetric_lu(A):
    """Sparse LU with symmetric (diagonal) pivoting, so that diag(U) is the D of an
    LDL^T factorization and its signs give the inertia of A (Sylvester's law)."""
    return spla.splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                     options=dict(SymmetricMode=True))


def count_below(H, shift: float) -> tuple[int | None, object]:
    """Number of eigenvalues of ``H`` below ``-shift`` (from the inertia of H + shift I),
    with the factorization; None when the factorization had to pivot off the diagonal."""
    n = H.shape[0]
    lu = _symmetric_lu(H + shift * sp.identity(n, format="csc"))
    if not np.array_equal(lu.perm_r, lu.perm_c):
        return None, lu
    return int(np.sum(lu.U.diagonal() < 0)), lu


def lowest_eigenpairs(H, x: np.ndarray, k: int = 4, eig_tol: float = EIG_TOL
                      ) -> tuple[np.ndarray, np.ndarray, int | None]:
    """The ``k`` lowest eigenvalues (eps/sigma^2) and eigenvectors of the Hessian ``H`` on
    the complement of the zero modes at positions ``x``, and the Morse index (the number
    of eigenvalues below ``-eig_tol``, zero modes excluded; None if unknown).

    The Morse index comes from the inertia of ``H + eig_tol I`` (one sparse symmetric
    factorization; the zero modes sit at +eig_tol there). For the eigenpairs the shift
    ``c`` is raised until ``H + c I`` is positive definite; shift-invert Lanczos about
    ``-c`` then converges to the lowest eigenvalues in a few iterations, where plain
    Lanczos needs thousands (the spectrum spans 1e-2..1e5 eps/sigma^2). The zero modes
    are moved out of the way by ``alpha U U^T``, inverted with the Woodbury identity.
    Falls back to plain Lanczos on the deflated operator if the factorization pivots.
    """
    n = H.shape[0]
    k = min(k, n - 4)
    U = zero_modes(x)
    alpha = float(abs(H).sum(axis=1).max()) + 1.0  # above the whole spectrum (Gershgorin)
    A = spla.LinearOperator(H.shape, matvec=lambda v: H @ v + alpha * (U @ (U.T @ v)), dtype=float)
    v0 = np.random.default_rng(12345).standard_normal(n)  # reproducible start vector
    n_neg, lu = count_below(H, eig_tol)
    c = eig_tol
    count = n_neg
    while count is not None and count > 0 and c < alpha:
        c *= 8.0
        count, lu = count_below(H, c)
    if count == 0:
        BU = lu.solve(U)
        M = np.eye(3) / alpha + U.T @ BU

        def solve(b: np.ndarray) -> np.ndarray:
            y = lu.solve(b)
            return y - BU @ np.linalg.solve(M, U.T @ y)

        opinv = spla.LinearOperator(H.shape, matvec=solve, dtype=float)
        kk = min(max(k, (n_neg or 0) + 1), n - 4)
        w, v = spla.eigsh(A, k=kk, sigma=-c, OPinv=opinv, which="LM", v0=v0, tol=1e-10)
    else:
        w, v = spla.eigsh(A, k=k, which="SA", tol=1e-9, v0=v0, maxiter=50 * n)
    order = np.argsort(w)
    return w[order], v[:, order], n_neg


@dataclass(frozen=True)
class StabilityReport:
    """Lowest Hessian eigenvalues at a state (zero modes excluded).

    Attributes
    ----------
    eigenvalues : tuple of float
        The lowest few eigenvalues, ascending (eps/sigma^2).
    min_eigenvalue : float
    stable : bool
        ``min_eigenvalue > -eig_tol``: the state is a local minimum.
    n_negative : int
        Morse index: number of eigenvalues below ``-eig_tol`` (from the inertia of the
        shifted Hessian; zero modes excluded).
    eig_tol : float
    """

    eigenvalues: tuple
    min_eigenvalue: float
    stable: bool
    n_negative: int
    eig_tol: float


def check_stability(energy, xf: np.ndarray, k: int = 4, eig_tol: float = EIG_TOL) -> tuple[StabilityReport, np.ndarray]:
    """Stability report at flat positions ``xf`` and the eigenvectors (3N, k)."""
    H = energy.hessian(np.asarray(xf).ravel())
    w, v, morse = lowest_eigenpairs(H, xf, k=k, eig_tol=eig_tol)
    neg = morse if morse is not None else int(np.sum(w < -eig_tol))
    rep = StabilityReport(eigenvalues=tuple(float(a) for a in w), min_eigenvalue=float(w[0]),
                          stable=bool(w[0] > -eig_tol), n_negative=neg, eig_tol=eig_tol)
    return rep, v


def escape_step(energy, xf: np.ndarray, direction: np.ndarray, L0: float) -> np.ndarray:
    """Displace along a negative-curvature ``direction`` by a tenth of a bond at most,
    choosing the sign and size that lower the energy most."""
    d = direction.reshape(-1, 3)
    d = (d / np.linalg.norm(d, axis=1).max()).ravel()
    e0, _ = energy.value_and_gradient(xf)
    best = (e0, xf)
    for amp in (0.1 * L0, 0.03 * L0, 0.01 * L0):
        for s in (1.0, -1.0):
            y = xf + s * amp * d
            ey, _ = energy.value_and_gradient(y)
            if ey < best[0]:
                best = (ey, y)
    if best[1] is xf:  # the quadratic model promises a decrease; take the largest step anyway
        return xf + 0.1 * L0 * d
    return best[1]
