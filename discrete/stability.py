"""Second-order check of an equilibrium and the two protocols of docs/model.md.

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
from .hessian import (
    FactorizationError,
    _complement_negatives,
    bottom_spectrum,
    factor_shifted,
    zero_mode_basis,
)

PROTOCOLS = ("pole-balanced", "true-minimum")
#: eigenvalues above -EIG_TOL (eps/sigma^2) count as non-negative: a state converged to
#: max|g| = 1e-7 eps/sigma has eigenvalues uncertain to ~|g|/L0 = 1e-6, the
#: finite-difference Hessian (numpy backend) to ~1e-5; the softest physical modes
#: (rolling) are ~1e-2
EIG_TOL = 1e-4


def zero_modes(x: np.ndarray) -> np.ndarray:
    """Orthonormal basis (3N, 3) of the exact zero modes: x, y translation and z rotation."""
    return zero_mode_basis(x)


def morse_index(H, x: np.ndarray, eig_tol: float = EIG_TOL) -> int | None:
    """Number of eigenvalues of ``H`` below ``-eig_tol`` on the complement of the zero
    modes, from the inertia of ``H + eig_tol I`` (one sparse symmetric factorization,
    Sylvester; the complement by Haynsworth); None when the factorization had to pivot."""
    try:
        fac = factor_shifted(H, eig_tol)
        n_neg, _ = _complement_negatives(fac, zero_mode_basis(x))
    except FactorizationError:
        return None
    return int(n_neg)


def lowest_eigenpairs(H, x: np.ndarray, k: int = 4, eig_tol: float = EIG_TOL,
                      v0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, int | None]:
    """The ``k`` lowest eigenvalues (eps/sigma^2) and eigenvectors of the Hessian ``H`` on
    the complement of the zero modes at positions ``x``, and the Morse index (eigenvalues
    below ``-eig_tol``; None if unknown).

    One sparse factorization of ``H + eig_tol I`` serves both: its inertia is the Morse
    index, and it is the shift-invert operator of the Lanczos iteration
    (:func:`discrete.hessian.bottom_spectrum`, which checks with the inertia that the
    eigenvalues found are the lowest). Plain Lanczos would need thousands of products,
    since the spectrum spans 1e-2..1e5 eps/sigma^2. ``v0``: optional warm start (the
    lowest eigenvectors at a neighbouring state).
    """
    n = H.shape[0]
    b = bottom_spectrum(H, x, k=min(k, n - 5), eig_tol=eig_tol, v0=v0)
    return b.eigenvalues, b.eigenvectors, b.n_negative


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


def check_stability(energy, xf: np.ndarray, k: int = 4, eig_tol: float = EIG_TOL,
                    v0: np.ndarray | None = None) -> tuple[StabilityReport, np.ndarray]:
    """Stability report at flat positions ``xf`` and the eigenvectors (3N, k); ``v0`` an
    optional warm start for the Lanczos iteration (eigenvectors of a neighbouring state)."""
    H = energy.hessian(np.asarray(xf).ravel())
    w, v, morse = lowest_eigenpairs(H, xf, k=k, eig_tol=eig_tol, v0=v0)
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
