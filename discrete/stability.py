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


def lowest_eigenpairs(H, x: np.ndarray, k: int = 4, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` lowest eigenvalues (eps/sigma^2) and eigenvectors of the Hessian ``H``
    on the complement of the zero modes at positions ``x``.

    The zero modes are pushed to the top of the spectrum by adding ``alpha U U^T``
    (alpha above the largest Gershgorin bound of the diagonal scale), and implicitly
    restarted Lanczos (ARPACK) finds the smallest algebraic eigenvalues.
    """
    U = zero_modes(x)
    alpha = float(abs(H).sum(axis=1).max()) + 1.0
    op = spla.LinearOperator(H.shape, matvec=lambda v: H @ v + alpha * (U @ (U.T @ v)), dtype=float)
    n = H.shape[0]
    k = min(k, n - 2)
    v0 = np.random.default_rng(12345).standard_normal(n)  # reproducible start vector
    w, v = spla.eigsh(op, k=k, which="SA", tol=tol, v0=v0, maxiter=50 * n)
    order = np.argsort(w)
    return w[order], v[:, order]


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
        Number of the computed eigenvalues below ``-eig_tol``.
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
    w, v = lowest_eigenpairs(H, xf, k=k)
    neg = int(np.sum(w < -eig_tol))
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
