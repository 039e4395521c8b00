"""Branches of FEM equilibria in C_b, C_s or eps (pseudo-arclength or natural continuation).

:func:`solve_branch` returns one row of observables per point (columns
:data:`BRANCH_COLUMNS`), with the Morse index and the located folds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from adhesion_common.errors import ParameterError
from adhesion_common.record import RECORD_KEYS

from .continuation import Branch, continuation
from .equilibrium import observe, sphere_start
from .height_control import reach_buckled
from .newton import newton
from .problem import ShellProblem
from .shell_setup import ShellSetup

#: columns of branch.csv after the parameter column: the names of the shared record
#: (adhesion_common.record.RECORD_KEYS) for the state and its convergence, then the
#: continuation's own (fold marker, corrector iterations)
BRANCH_COLUMNS = tuple(k for k in RECORD_KEYS if k not in ("model", "N", "R", "L0", "wall_seconds")) + (
    "fold", "newton_iterations", "contact_ring_width")


@dataclass
class BranchResult:
    """A traced branch: one row of observables per point (in tracing order).

    ``rows`` are dicts with the parameter (by name), BRANCH_COLUMNS and ``lam`` (the
    continuation variable); ``states`` the unknowns; ``folds`` the indices of fold rows.
    """

    setup: ShellSetup
    parameter: str
    rows: list
    states: list
    folds: list
    reason: str
    method: str

    def column(self, name: str) -> np.ndarray:
        return np.array([row[name] for row in self.rows], dtype=float)


def _rows_from_branch(setup: ShellSetup, P: ShellProblem, br: Branch) -> tuple[list, list, list]:
    rows, states, folds = [], [], []
    for i, p in enumerate(br.points):
        value = P.to_param(p.lam)
        const = {"Cs": setup.Cs, "Cb": setup.Cb, "eps": setup.eps}
        const[P.name] = value
        obs = observe(setup, p.u, P.coefficients(p.lam), Cs=const["Cs"], Cb=const["Cb"])
        row = dict(const)
        row["lam"] = p.lam
        row.update({k: obs[k] for k in ("E_s", "E_b", "W", "E_tot", "Gamma1", "Delta", "S", "H1", "H2", "H", "r",
                                        "d", "w", "regime", "polygon_order", "branch", "self_intersecting",
                                        "min_height", "contact_ring_width")})
        row.update(converged=p.converged, stop_reason=p.stop_reason,
                   grad_norm=p.residual_norm, residual_norm=p.residual_norm, stable=p.morse_index == 0,
                   min_eigenvalue=p.min_eigenvalue, morse_index=p.morse_index, fold="fold" if p.fold else "",
                   newton_iterations=p.iterations, tangent_lam=p.tangent_lam)
        if p.fold:
            folds.append(i)
        rows.append(row)
        states.append(p.u)
    return rows, states, folds


def solve_branch(setup: ShellSetup, param: str = "Cb", stop: tuple[float, float] | None = None,
                 start: str | np.ndarray = "sphere", method: str = "arclength", direction: float = -1.0,
                 ds: float = 0.05, ds_max: float = 0.3, max_steps: int = 400, rtol: float = 1e-10,
                 ds_min: float = 1e-5) -> BranchResult:
    """Trace a branch in ``param`` (Cb, Cs or eps) starting at the value in ``setup``.

    Parameters
    ----------
    setup : ShellSetup
        Constants at the start; ``getattr(setup, param)`` is the starting value.
    param : str
        Continuation parameter; the variable is ln(param) (positive constants).
    stop : (lo, hi), optional
        Parameter interval to stay in (default: a factor 100 either side).
    start : ``"sphere"``, ``"buckled"`` or ndarray
        Initial guess: the sphere at the wall minimum, the buckled state reached by
        pole-distance control (:func:`reach_buckled`), or given unknowns.
    method : ``"arclength"`` or ``"natural"``
    direction : float
        Sign of the initial parameter change.
    ds, ds_max, ds_min : float
        Initial, largest and smallest step in the scaled arclength (unknowns in units of
        R, the parameter in ln units); natural continuation stops at a fold once the
        step falls below ds_min.

    Returns
    -------
    BranchResult
    """
    v0 = setup.value(param)
    lo, hi = stop if stop is not None else (v0 / 100.0, v0 * 100.0)
    if not (0 < lo < hi):
        raise ParameterError(f"stop interval must satisfy 0 < lo < hi, got ({lo}, {hi})")
    P = setup.problem(param, log=True)
    if isinstance(start, str):
        if start == "sphere":
            u0 = sphere_start(setup)
        elif start == "buckled":
            u0 = reach_buckled(setup).u
        else:
            raise ParameterError(f"start must be 'sphere', 'buckled' or an array, got {start!r}")
    else:
        u0 = np.asarray(start, dtype=float)
    lam0 = math.log(v0)
    first = newton(P, u0, lam0, rtol=rtol)
    br = continuation(P, None, lam0, start=first, lam_stop=(math.log(lo), math.log(hi)), ds=ds,
                      ds_max=ds_max, ds_min=ds_min, max_steps=max_steps, method=method, direction=direction,
                      lam_scale=1.0, rtol=rtol)
    rows, states, folds = _rows_from_branch(setup, P, br)
    return BranchResult(setup=setup, parameter=param, rows=rows, states=states, folds=folds,
                        reason=br.reason, method=method)
