"""Pole-distance control of the lattice: its S-curve C_b(H) at fixed C_s.

The FEM finds its folds and its cusp on equilibria at prescribed pole distance with C_b free
(:func:`fem_shell.height_control.pole_distance_sweep`). This is the lattice's counterpart:

* :class:`PoleDistanceEnergy` holds the distance ``D = z_top - z_bottom`` between the bead at
  the bottom pole (the rest site) and the bead opposite it fixed by projecting the gradient
  onto the constraint's null space. D is linear in the positions, so an L-BFGS run started on
  the constraint stays on it (every step is a combination of projected gradients). The
  multiplier, the pinching force ``F = dE/dD`` along the constrained minima, is what is left
  of the gradient along the constraint;
* :func:`released_state` solves ``F(C_b) = 0`` at one D for C_b (secant,
  :func:`scipy.optimize.root_scalar`): a free equilibrium of the lattice at that pole distance,
  stable under displacement control even where the free shell at that C_b is not (the middle of
  the S-curve).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from adhesion_common.errors import ConvergenceError, check_positive_finite

from .energy import ElasticConstants, ShellEnergy
from .mesh import ShellMesh
from .minimize import minimize


class PoleDistanceEnergy:
    """E_tot of a :class:`~discrete.energy.ShellEnergy` restricted to fixed ``z_top - z_bottom``.

    Parameters
    ----------
    base : ShellEnergy
    bottom, top : int
        The beads whose height difference is held (the rest site's bead and its antipode).

    ``value_and_gradient`` returns the energy and its gradient projected onto the null space of
    the constraint, so a minimizer converges to the constrained minimum and its stop criterion
    (max |projected gradient|) is the constrained problem's. :meth:`pinching_force` is the
    multiplier ``dE/dD`` (eps/sigma; > 0: the energy falls when the poles approach).
    """

    def __init__(self, base: ShellEnergy, bottom: int, top: int) -> None:
        self.base = base
        self.mesh = base.mesh
        self.constants = base.constants
        self.evaluations = 0
        n = 3 * base.mesh.N
        self._c = np.zeros(n)
        self._c[3 * top + 2], self._c[3 * bottom + 2] = 1.0, -1.0
        self._c /= math.sqrt(2.0)
        self.bottom, self.top = int(bottom), int(top)

    def value_and_gradient(self, xf: np.ndarray) -> tuple[float, np.ndarray]:
        """Energy (eps) and projected gradient (3N,) (eps/sigma) at flat positions ``xf``."""
        self.evaluations += 1
        E, g = self.base.value_and_gradient(xf)
        g = np.array(g, dtype=float)
        return E, g - (g @ self._c) * self._c

    def distance(self, xf: np.ndarray) -> float:
        """D = z_top - z_bottom (sigma)."""
        x = np.asarray(xf).reshape(-1, 3)
        return float(x[self.top, 2] - x[self.bottom, 2])

    def pinching_force(self, xf: np.ndarray) -> float:
        """dE/dD at a constrained minimum (eps/sigma): half the difference of the two beads'
        vertical gradients (D grows by dz_top - dz_bottom)."""
        _, g = self.base.value_and_gradient(np.asarray(xf, dtype=float).ravel())
        g = np.asarray(g)
        return 0.5 * float(g[3 * self.top + 2] - g[3 * self.bottom + 2])


@dataclass
class ReleasedState:
    """A lattice equilibrium at prescribed pole distance with C_b free.

    ``x`` (N, 3) positions (sigma), ``D`` pole distance (sigma), ``Cb`` the released C_b,
    ``force`` the remaining pinching force (eps/sigma), ``grad_norm`` the last minimization's
    max |projected gradient|, ``converged`` both the minimizations and the root in C_b,
    ``iterations`` L-BFGS iterations over all C_b tried, ``stop_reason``.
    """

    x: np.ndarray
    D: float
    Cb: float
    force: float
    grad_norm: float
    converged: bool
    iterations: int
    stop_reason: str


def pole_beads(x_ref: np.ndarray) -> tuple[int, int]:
    """The lowest and the highest bead of the resting reference sphere ``x_ref`` (N, 3)."""
    z = np.asarray(x_ref)[:, 2]
    return int(np.argmin(z)), int(np.argmax(z))


def released_state(mesh: ShellMesh, Cs: float, x0: np.ndarray, Cb_guess: float, bottom: int, top: int, *,
                   gtol: float = 1e-7, force_tol: float = 1e-4, maxiter: int = 12) -> ReleasedState:
    """The lattice's equilibrium at the pole distance of ``x0`` with C_b free.

    At each trial C_b the lattice is minimized at fixed D from the previous trial's state
    (:class:`PoleDistanceEnergy`, L-BFGS to ``gtol``); the secant method in ln C_b drives the
    pinching force to zero (converged when |F| <= ``force_tol`` eps/sigma; a 1e-4 force moves
    C_b by about 1e-6 at N = 812).

    Raises
    ------
    ConvergenceError
        When a minimization does not converge (a force that is not released within ``maxiter``
        secant steps is reported by ``converged`` False and ``stop_reason``).
    """
    from scipy.optimize import root_scalar

    check_positive_finite("Cs", Cs)
    check_positive_finite("Cb_guess", Cb_guess)
    state = {"x": np.asarray(x0, dtype=float).ravel(), "it": 0, "res": None, "F": None}

    def force(lnCb: float) -> float:
        en = PoleDistanceEnergy(ShellEnergy(mesh, ElasticConstants(Cs, math.exp(lnCb))), bottom, top)
        res = minimize(en, state["x"], method="lbfgs", gtol=gtol)
        if not res.converged:
            raise ConvergenceError(f"constrained lattice minimization did not converge at C_b = {math.exp(lnCb):.6g}: "
                                   f"{res.reason}, max |grad| {res.grad_max:.2e}")
        state.update(x=np.asarray(res.x, dtype=float).ravel(), it=state["it"] + res.iterations, res=res)
        state["F"] = en.pinching_force(res.x)
        return state["F"]

    sol = root_scalar(force, x0=math.log(Cb_guess), x1=math.log(Cb_guess) + 0.02, method="secant",
                      xtol=1e-8, maxiter=maxiter)
    # the secant returns its next iterate unevaluated: the state is that of the root itself
    F = force(sol.root)
    # the force is known to about the minimizations' gtol, so the secant may stall on a noisy
    # plateau below force_tol: the measure of convergence is the force itself
    ok = abs(F) <= force_tol
    x = state["x"]
    return ReleasedState(x=x.reshape(-1, 3), D=float(x[3 * top + 2] - x[3 * bottom + 2]), Cb=math.exp(sol.root),
                         force=F, grad_norm=state["res"].grad_max, converged=ok, iterations=state["it"],
                         stop_reason="converged" if ok else f"force not released: |F| = {abs(F):.2e} ({sol.flag})")
