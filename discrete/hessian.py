"""Sparse symmetric factorizations with inertia, and the lowest Hessian eigenvalues.

The Hessian H of E_tot (eps/sigma^2) is assembled by :mod:`discrete.kernels`. This
module gives the two linear-algebra services built on it:

* :func:`factor_shifted` -- a sparse LDL^T-like factorization of ``H + shift I`` that
  also reports its inertia (number of negative eigenvalues). scipy has no sparse
  Cholesky/LDL^T, but SuperLU in symmetric mode with no row pivoting
  (``diag_pivot_thresh=0``, symmetric ordering) computes ``P A P^T = L U`` with
  ``U = D L^T``, so the signs of ``diag(U)`` are the inertia of A by Sylvester's law.
  We check that SuperLU did not pivot (``perm_r == perm_c``) and refuse otherwise.
  (CHOLMOD via scikit-sparse would be the natural alternative; on this platform it
  needs SuiteSparse from the system and, with the reference BLAS, was not faster than
  SuperLU at N <= 2432, so it is not a dependency.)
* :func:`lowest_eigenvalues` -- the lowest ``k`` eigenvalues on the complement of the
  three exact zero modes (x, y translation, rotation about z), by shift-invert Lanczos
  with a shift proved to lie below the spectrum (inertia), applied to the bordered
  system so that the zero modes are excluded exactly. Shift-invert converges in a few
  dozen solves where plain Lanczos on the smallest eigenvalues needs thousands of
  products, because the spectrum spans ~1e-3 .. 1e5 eps/sigma^2.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


# ---------------------------------------------------------------- zero modes
def zero_mode_basis(x: np.ndarray) -> np.ndarray:
    """Orthonormal basis (3N, 3) of the exact zero modes at positions ``x`` ((N, 3) or (3N,)).

    Columns: x translation, y translation, rotation about the vertical axis through the
    centroid. The wall sees only heights, so these leave E_tot unchanged; H annihilates
    the translations exactly everywhere and the rotation at equilibria.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    n = len(x)
    U = np.zeros((3 * n, 3))
    U[0::3, 0] = 1.0
    U[1::3, 1] = 1.0
    c = x[:, :2] - x[:, :2].mean(axis=0)
    U[0::3, 2] = -c[:, 1]
    U[1::3, 2] = c[:, 0]
    q, _ = np.linalg.qr(U)
    return q


# ---------------------------------------------------------------- factorization
class FactorizationError(RuntimeError):
    """The shifted matrix could not be factored without pivoting (near-singular)."""


@dataclass
class ShiftedFactor:
    """Factorization of ``A = H + shift * I`` with its inertia.

    Attributes
    ----------
    shift : float
        eps/sigma^2.
    n_negative : int
        Number of negative eigenvalues of A (exact in exact arithmetic: Sylvester).
    n_zero_pivots : int
        Pivots that are exactly zero (A singular to working precision).
    order : (n,) int array
        The symmetric fill-reducing ordering used: A[order][:, order] was factored. Pass
        it back to :func:`factor_shifted` for a matrix of the same pattern to skip the
        ordering step (about a third of the time at N = 812).
    """

    lu: spla.SuperLU
    shift: float
    n_negative: int
    n_zero_pivots: int
    min_abs_pivot: float
    order: np.ndarray
    prepermuted: bool

    def solve(self, b: np.ndarray) -> np.ndarray:
        """A^{-1} b for a vector (3N,) or a block (3N, m)."""
        b = np.asarray(b, dtype=float)
        if not self.prepermuted:
            return self.lu.solve(b)
        y = self.lu.solve(b[self.order])
        out = np.empty_like(y)
        out[self.order] = y
        return out


def factor_shifted(H: sp.spmatrix, shift: float = 0.0, order: np.ndarray | None = None) -> ShiftedFactor:
    """Factor ``H + shift I`` (symmetric) and count its negative eigenvalues.

    Parameters
    ----------
    H : sparse (n, n) symmetric matrix
    shift : float
        Diagonal shift (same units as H).
    order : (n,) int array, optional
        A symmetric ordering from an earlier :class:`ShiftedFactor` of the same pattern.

    Raises
    ------
    FactorizationError
        If SuperLU had to pivot off the diagonal (then the inertia is not available) or
        failed on an exactly singular matrix.
    """
    A = H if shift == 0.0 else H + shift * sp.identity(H.shape[0], format="csr")
    if order is not None:
        A = sp.csr_matrix(A)[order][:, order]
    A = sp.csc_matrix(A)
    try:
        lu = spla.splu(A, permc_spec="NATURAL" if order is not None else "MMD_AT_PLUS_A",
                       diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise FactorizationError(str(exc)) from exc
    if not np.array_equal(lu.perm_r, lu.perm_c):
        raise FactorizationError("SuperLU pivoted off the diagonal; inertia unavailable")
    d = lu.U.diagonal()
    # SuperLU factors Pr A Pc = L U with A Pc = A[:, argsort(perm_c)]
    own = np.argsort(lu.perm_c)
    return ShiftedFactor(lu=lu, shift=float(shift), n_negative=int(np.count_nonzero(d < 0)),
                         n_zero_pivots=int(np.count_nonzero(d == 0)),
                         min_abs_pivot=float(np.min(np.abs(d))) if d.size else 0.0,
                         order=own if order is None else np.asarray(order)[own],
                         prepermuted=order is not None)


# ---------------------------------------------------------------- eigenvalues
@dataclass
class _Bordered:
    """Solves on the complement of span(U): y = (Q^T A Q)^{-1} restricted, via A^{-1}.

    With A = H - sigma I nonsingular, the bordered system [[A, U], [U^T, 0]] [y, mu] =
    [b, 0] gives y = A^{-1} b - Z S^{-1} U^T A^{-1} b, Z = A^{-1} U, S = U^T Z (3x3).
    """

    factor: ShiftedFactor
    U: np.ndarray
    Z: np.ndarray
    S_inv: np.ndarray

    def __call__(self, b: np.ndarray) -> np.ndarray:
        b = b - self.U @ (self.U.T @ b)
        y = self.factor.solve(b)
        y -= self.Z @ (self.S_inv @ (self.U.T @ y))
        return y - self.U @ (self.U.T @ y)


def _complement_negatives(fac: ShiftedFactor, U: np.ndarray) -> tuple[int, _Bordered]:
    """Negative eigenvalues of Q^T A Q (Q spans the complement of U), by Haynsworth:
    inertia([[A, U], [U^T, 0]]) = inertia(A) + inertia(-U^T A^{-1} U)
                                = inertia(Q^T A Q) + (m positive, m negative)."""
    Z = fac.solve(U)
    S = U.T @ Z
    S = 0.5 * (S + S.T)
    ws = np.linalg.eigvalsh(S)
    m = U.shape[1]
    n_neg = fac.n_negative + int(np.count_nonzero(ws > 0)) - m
    return n_neg, _Bordered(fac, U, Z, np.linalg.inv(S))


def lowest_eigenvalues(H: sp.spmatrix, x: np.ndarray, k: int = 6, tol: float = 1e-10,
                       zero_modes: np.ndarray | None = None,
                       seed: int = 12345) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` lowest eigenvalues of the Hessian with the three zero modes excluded.

    Computes the spectrum of ``Q^T H Q`` where Q spans the orthogonal complement of the
    zero modes at ``x`` (the same quantity as Lanczos on ``H + alpha U U^T``), by
    shift-invert Lanczos (ARPACK) with a shift sigma below the lowest eigenvalue. sigma
    is found from inertia counts: start at ``-1e-7 * max|H_ii|`` and go down by decades
    until the shifted complement matrix has no negative eigenvalue.

    Parameters
    ----------
    H : sparse (3N, 3N)
        Hessian (eps/sigma^2), e.g. ``ShellEnergy.hessian(xf)``.
    x : (N, 3) or (3N,) array
        Positions where H was evaluated (sigma): defines the rotation mode.
    k : int
        Number of eigenpairs wanted.
    tol : float
        ARPACK relative tolerance.
    zero_modes : (3N, m) array, optional
        Orthonormal modes to exclude; default :func:`zero_mode_basis` of ``x``.
    seed : int
        Seed of the start vector (reproducible results).

    Returns
    -------
    w : (k,) array
        Eigenvalues ascending (eps/sigma^2).
    v : (3N, k) array
        Orthonormal eigenvectors, orthogonal to the zero modes.
    """
    n = H.shape[0]
    U = zero_mode_basis(x) if zero_modes is None else np.asarray(zero_modes, dtype=float)
    k = int(min(k, n - U.shape[1] - 2))
    scale = float(np.max(np.abs(H.diagonal()))) or 1.0
    sigma = -1e-7 * scale
    op = None
    for _ in range(40):
        try:
            fac = factor_shifted(H, -sigma)
            n_neg, op = _complement_negatives(fac, U)
        except FactorizationError:
            n_neg = 1  # sigma on an eigenvalue: move on
        if n_neg == 0:
            break
        sigma *= 10.0
    else:  # pragma: no cover (spectrum below -1e33 scale)
        raise FactorizationError("no shift below the spectrum was found")
    rng = np.random.default_rng(seed)
    v0 = rng.standard_normal(n)
    v0 -= U @ (U.T @ v0)
    OPinv = spla.LinearOperator((n, n), matvec=op, dtype=float)
    ncv = min(n - 1, max(2 * k + 1, 20))
    w, v = spla.eigsh(H, k=k, sigma=sigma, which="LM", OPinv=OPinv, v0=v0, tol=tol, ncv=ncv)
    # ARPACK's vectors live in the complement up to round-off; clean and re-orthonormalise
    v -= U @ (U.T @ v)
    v, _ = np.linalg.qr(v)
    # Rayleigh-Ritz on the cleaned basis: eigenvalues of v^T H v
    Hv = H @ v
    Hv -= U @ (U.T @ Hv)
    w, c = np.linalg.eigh(v.T @ Hv)
    return w, v @ c
