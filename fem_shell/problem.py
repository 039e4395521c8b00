"""The shell as a one-parameter problem R(u, lam) = 0 for Newton and continuation."""
from __future__ import annotations

from typing import Callable

import numpy as np

from adhesion_common.jit import njit

from .energy import Coefficients, ShellModel
from .banded import band_solve, lowest_eigenpair, lowest_eigenvalue, morse_index


@njit(cache=True)
def _fraction_to_boundary(phi: np.ndarray, u: np.ndarray, du: np.ndarray) -> float:
    """min(1, 0.8 z / -dz) over the quadrature points (``phi``: shape functions) and the
    nodes where z decreases; 1 when none does or one is already at z <= 0. The heights
    are interpolated as :func:`fem_shell.meridian.interpolate_fields` does (same sums)."""
    n_el, n_q, n_node = phi.shape
    frac = np.inf
    down = False
    at_wall = False
    for e in range(n_el):
        for q in range(n_q):
            z = 0.0
            dz = 0.0
            for a in range(n_node):
                z += phi[e, q, a] * u[6 * e + 3 * a + 1]
                dz += phi[e, q, a] * du[6 * e + 3 * a + 1]
            if dz < 0.0:
                down = True
                if z <= 0.0:
                    at_wall = True
                else:
                    frac = min(frac, 0.8 * z / -dz)
    for i in range(1, u.shape[0], 3):
        if du[i] < 0.0:
            down = True
            if u[i] <= 0.0:
                at_wall = True
            else:
                frac = min(frac, 0.8 * u[i] / -du[i])
    if not down or at_wall:
        return 1.0
    return min(1.0, frac)


def _remember_last(f: Callable[[float], Coefficients], size: int = 4) -> Callable[[float], Coefficients]:
    """``f`` with its results for the last ``size`` arguments remembered (f is pure in lam;
    Coefficients are frozen, so a shared result cannot be changed by a caller)."""
    memo: dict[float, Coefficients] = {}

    def g(lam: float) -> Coefficients:
        key = float(lam)
        c = memo.get(key)
        if c is None:
            c = f(lam)
            if len(memo) >= size:
                memo.pop(next(iter(memo)))
            memo[key] = c
        return c

    g.__wrapped__ = f
    g.__doc__ = f.__doc__
    return g


class ShellProblem:
    """Residual, tangent and parameter derivative of a :class:`ShellModel`.

    Parameters
    ----------
    model : ShellModel
    coefficients : callable
        ``lam -> Coefficients``; the continuation parameter enters only through it.
    name : str
        Name of the parameter (used in tables, e.g. ``"Cb"``).

    Notes
    -----
    The energy is linear in every coefficient, so dR/dlam = R(u; dc/dlam) exactly; the
    coefficient derivative comes from a central difference of ``coefficients``, which
    is exact for the linear maps used here (C_s, C_b, eps, pressure, force) and second
    order accurate otherwise.
    """

    def __init__(self, model: ShellModel, coefficients: Callable[[float], Coefficients],
                 name: str = "lam") -> None:
        self.model = model
        #: lam -> Coefficients, remembered for the last few lam: Newton, its line search and
        #: dR/dlam ask for the same lam many times, and the mapping to continuum constants
        #: costs as much as a third of a residual
        self.coefficients = _remember_last(coefficients)
        self._dcoefficients = _remember_last(self._central_dcoefficients)
        self.name = name
        m = model.m
        U = np.ones(m.ndof)
        U[0::3] = m.R
        U[1::3] = m.R
        #: scaling of the unknowns for inner products (r, z in R, psi in rad)
        self.u_scale = U
        #: conversion of the continuation variable to the named parameter (identity here)
        self.to_param = lambda x: x
        self.from_param = lambda x: x

    def residual(self, u: np.ndarray, lam: float) -> np.ndarray:
        return self.model.assemble(u, self.coefficients(lam), order=1, energy=False).grad

    def residual_jacobian(self, u: np.ndarray, lam: float) -> tuple[np.ndarray, np.ndarray]:
        # dR/dlam is computed in the same pass and cached: Newton on the bordered system
        # asks for it at the same point right after
        a = self.model.assemble(u, self.coefficients(lam), order=2, dc=self.dcoefficients(lam), energy=False)
        self._cache = (u.copy(), lam, a.grad_dc)
        return a.grad, a.band

    def assemble(self, u: np.ndarray, lam: float, order: int = 2):
        return self.model.assemble(u, self.coefficients(lam), order=order)

    def energy(self, u: np.ndarray, lam: float) -> float:
        return self.model.assemble(u, self.coefficients(lam), order=0).energy

    def roundoff_floor(self, J: np.ndarray, u: np.ndarray) -> float:
        """Residual norm that double precision can resolve: eps * max|K| * ||u||."""
        # max|K| from the two extremes (exactly the same number, without an |K| temporary:
        # Newton asks at every iterate); a NaN propagates through both
        hi, lo = J.max(), J.min()
        return float(np.finfo(float).eps * (hi if hi >= -lo else -lo) * np.linalg.norm(u))

    def dcoefficients(self, lam: float) -> Coefficients:
        """dc/dlam (central difference of ``coefficients``, exact for the linear maps)."""
        return self._dcoefficients(lam)

    def _central_dcoefficients(self, lam: float) -> Coefficients:
        h = 1e-4 * max(1.0, abs(lam))
        a = (self.coefficients(lam + h).as_array() - self.coefficients(lam - h).as_array()) / (2 * h)
        return Coefficients.from_array(a)

    def dres_dlam(self, u: np.ndarray, lam: float) -> np.ndarray:
        cu = getattr(self, "_cache", None)
        if cu is not None and cu[1] == lam and np.array_equal(cu[0], u):
            return cu[2]
        return self.model.assemble(u, self.dcoefficients(lam), order=1, energy=False).grad

    def solve(self, J: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        return band_solve(J, rhs)

    def shift(self, J: np.ndarray, mu: float) -> np.ndarray:
        """J + mu I in band storage."""
        Js = J.copy()
        Js[8] += mu
        return Js

    def morse(self, J: np.ndarray) -> int:
        return morse_index(J)

    def lowest_eigenvalue(self, J: np.ndarray) -> float:
        """Lowest eigenvalue of the tangent (its sign is the stability of the state)."""
        return lowest_eigenvalue(J)

    def lowest_eigenpair(self, J: np.ndarray, guess: float | None = None,
                         start: np.ndarray | None = None) -> tuple[float, np.ndarray]:
        """Lowest eigenvalue of the tangent and an eigenvector estimate, warm-started from a
        neighbouring point's pair (:func:`fem_shell.banded.lowest_eigenpair`)."""
        return lowest_eigenpair(J, guess, start)

    def max_step(self, u: np.ndarray, du: np.ndarray) -> float:
        """Largest step fraction keeping every node and quadrature point at z > 0.

        Only active with adhesion: a point may lose at most 80 % of its height per step,
        so no line-search trial ever reaches the wall (z <= 0).
        """
        m = self.model.m
        return float(_fraction_to_boundary(m.full.phi, np.ascontiguousarray(u, dtype=float),
                                           np.ascontiguousarray(du, dtype=float)))

    def residual_scale(self, u: np.ndarray, lam: float) -> float:
        """Largest residual norm of the separate terms at ``u`` (a force scale).

        Falls back to a characteristic force of the constants when all vanish (the
        undeformed sphere without loads), so the relative test stays meaningful.
        """
        c = self.coefficients(lam)
        parts = self.model.part_gradients(u, c)
        R = self.model.R
        char = (abs(c.Yh) * R * R + abs(c.kappa) + abs(c.adhesion) * R * R
                + abs(c.pressure) * R ** 3 + (abs(c.force_top) + abs(c.force_bottom)) * R) / R
        return max(max(parts.values()), 1e-3 * char, 1e-300)
