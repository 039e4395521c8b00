"""Energy minimizers for the discrete shell.

All methods share one stop criterion: the largest gradient component
``max_i |dE/dx_i| <= gtol`` (default 1e-7 eps/sigma), and every run ends with a stated
reason (as LAMMPS and HOOMD-blue do):

* ``"gtol"`` -- converged;
* ``"max_iterations"`` -- the iteration limit was reached first;
* ``"line_search_failure"`` -- no step along the search direction reduced the energy
  or the directional derivative any more;
* ``"bead_below_wall"`` -- a bead reached z <= 0 (the energy is undefined there);
* ``"non_finite"`` -- the energy, the gradient or the slope ``g . p`` along the search
  direction at an iterate is not finite (an overflow, e.g. ``Cs = 1e300``): nothing a
  further step could repair, so the run stops at once instead of spending its iteration
  limit on round-off. A trial point of the line search with an infinite energy is not
  this case: it means "inside the wall" and the line search backs off.

All share the round-off-robust strong-Wolfe line search of
:mod:`discrete.minimizer_base`, which lets CG and L-BFGS reach gtol = 1e-7 and beyond.

Methods (see :data:`METHODS`):

* ``"cg"`` -- Polak-Ribiere+ nonlinear conjugate gradients, the publication's method;
* ``"lbfgs"`` -- limited-memory BFGS (default: same state as CG from the symmetric
  start, several times fewer evaluations);
* ``"scipy-cg"`` -- scipy's CG, the baseline of the benchmarks (usually stops at
  ``line_search_failure`` before gtol);
* ``"lbfgs-jit"``, ``"cg-jit"`` -- the same two algorithms with their whole loop compiled
  (:mod:`discrete.compiled_minimizers`);
* ``"newton"`` -- shifted Newton on the exact Hessian (:mod:`discrete.newton`);
* ``"lbfgs-pre"`` -- L-BFGS with the factorized shifted Hessian as initial inverse
  Hessian, refactorized when stale (:mod:`discrete.precondition`): a few hundred
  iterations where plain L-BFGS needs tens of thousands (soft rolling modes, large N);
* ``"lbfgs-polish"`` -- ``"lbfgs-jit"`` down to max|g| = 1e-2, then ``"lbfgs-pre"``
  (:func:`discrete.precondition.lbfgs_polish`): the same path as ``"lbfgs-jit"`` until the
  hand-over, Newton-like steps in the last basin; for large N;
* further methods can be added with :func:`register_method`.
"""
from __future__ import annotations

import time
from typing import Callable

import numpy as np

from adhesion_common.errors import ParameterError, check_positive_finite

from .minimizer_base import (
    DEFAULT_GTOL,
    STOP_REASONS,
    EvaluationCounter,
    MinimizeResult,
    NonFiniteEnergy,
    finish_result,
    finite_slope,
    lbfgs_direction,
    store_pair,
    initial_step,
    wolfe_line_search,
)
from .newton import newton
from .precondition import lbfgs_polish, lbfgs_preconditioned

__all__ = ["DEFAULT_GTOL", "METHODS", "STOP_REASONS", "MinimizeResult", "cg_jit", "conjugate_gradient",
           "lbfgs", "lbfgs_jit", "minimize", "newton", "register_method", "scipy_cg"]


def conjugate_gradient(energy, x0: np.ndarray, gtol: float = DEFAULT_GTOL, max_iterations: int = 200_000,
                       callback=None) -> MinimizeResult:
    """Polak-Ribiere+ nonlinear conjugate gradients (restart on loss of descent)."""
    t0 = time.perf_counter()
    fg = EvaluationCounter(energy)
    x = np.array(x0, dtype=float).ravel()
    f, g = fg(x)
    p = -g
    alpha = initial_step(g, energy.mesh.L0)
    history: list = []
    reason = "max_iterations"
    it = 0
    while it < max_iterations and np.isfinite(f):
        if np.abs(g).max() <= gtol:
            break
        if not (finite_slope(f, g, g) and finite_slope(f, g, p)):
            reason = "non_finite"
            break
        if float(g @ p) >= 0:
            p = -g
        try:
            ls = wolfe_line_search(fg, x, f, g, p, alpha, c1=1e-4, c2=0.1)
            if ls is None and not np.array_equal(p, -g):
                p = -g  # restart along steepest descent once
                ls = wolfe_line_search(fg, x, f, g, p, initial_step(g, energy.mesh.L0), c1=1e-4, c2=0.1)
        except NonFiniteEnergy:
            reason = "non_finite"
            break
        if ls is None:
            reason = "line_search_failure"
            break
        a, f_new, g_new = ls
        x = x + a * p
        beta = max(0.0, float(g_new @ (g_new - g)) / float(g @ g))
        d_old = float(g @ p)
        p = -g_new + beta * p
        d_new = float(g_new @ p)
        alpha = a * d_old / d_new if d_new < 0 else initial_step(g_new, energy.mesh.L0)
        f, g = f_new, g_new
        it += 1
        if callback is not None:
            callback(it, x, f, g)
    return finish_result("cg", fg, x, f, g, gtol, reason, it, t0, history)


def lbfgs(energy, x0: np.ndarray, gtol: float = DEFAULT_GTOL, max_iterations: int = 200_000,
          callback=None, memory: int = 20) -> MinimizeResult:
    """Limited-memory BFGS (two-loop recursion, ``memory`` pairs)."""
    t0 = time.perf_counter()
    fg = EvaluationCounter(energy)
    x = np.array(x0, dtype=float).ravel()
    f, g = fg(x)
    S: list[np.ndarray] = []
    Y: list[np.ndarray] = []
    RHO: list[float] = []
    reason = "max_iterations"
    it = 0
    history: list = []
    failures = 0
    while it < max_iterations and np.isfinite(f):
        if np.abs(g).max() <= gtol:
            break
        if not finite_slope(f, g, g):
            reason = "non_finite"
            break
        # initial Hessian scaling: Shanno's gamma, or a hundredth of a bond on the first step
        gamma = float(S[-1] @ Y[-1]) / float(Y[-1] @ Y[-1]) if S else initial_step(g, energy.mesh.L0)
        p = lbfgs_direction(g, S, Y, RHO, lambda q: q * gamma)  # an overflow is caught just below
        if not finite_slope(f, g, p):
            reason = "non_finite"
            break
        if float(g @ p) >= 0:
            S.clear(); Y.clear(); RHO.clear()
            p = -g * initial_step(g, energy.mesh.L0)
        try:
            ls = wolfe_line_search(fg, x, f, g, p, 1.0, c1=1e-4, c2=0.9)
        except NonFiniteEnergy:
            reason = "non_finite"
            break
        if ls is None:
            failures += 1
            if failures > 2 or not S:
                reason = "line_search_failure"
                break
            S.clear(); Y.clear(); RHO.clear()
            continue
        failures = 0
        a, f_new, g_new = ls
        s = a * p
        store_pair(S, Y, RHO, s, g_new - g, memory)
        x = x + s
        f, g = f_new, g_new
        it += 1
        if callback is not None:
            callback(it, x, f, g)
    return finish_result("lbfgs", fg, x, f, g, gtol, reason, it, t0, history)


def scipy_cg(energy, x0: np.ndarray, gtol: float = DEFAULT_GTOL, max_iterations: int = 200_000,
             callback=None) -> MinimizeResult:
    """scipy.optimize's CG (Polak-Ribiere), the benchmark baseline."""
    from scipy.optimize import minimize as scipy_minimize

    t0 = time.perf_counter()
    fg = EvaluationCounter(energy)
    res = scipy_minimize(fg, np.asarray(x0, float).ravel(), jac=True, method="CG",
                         options=dict(gtol=gtol, norm=np.inf, maxiter=max_iterations))
    f, g = energy.value_and_gradient(res.x)
    reason = "max_iterations" if res.status == 1 else "line_search_failure"
    if not finite_slope(f, g, g):
        reason = "non_finite"
    return finish_result("scipy-cg", fg, res.x, f, g, gtol, reason, int(res.nit), t0, [])


def lbfgs_jit(energy, x0: np.ndarray, gtol: float = DEFAULT_GTOL, max_iterations: int = 200_000,
              callback=None, memory: int = 20) -> MinimizeResult:
    """The ``"lbfgs"`` algorithm with its whole loop compiled (:func:`discrete.compiled_minimizers.lbfgs_compiled`).

    Same initial step, memory, line search and stop criterion as
    :func:`discrete.minimize.lbfgs`; only the order of floating-point sums differs, so
    iterates agree to round-off for many steps and the same state is reached (tested).
    Falls back to the Python version when a ``callback`` is given (it cannot be called
    from compiled code) or when ``energy`` has no compiled kernel (numpy backend).
    """
    kernel = getattr(energy, "kernel", None)
    if callback is not None or kernel is None or not hasattr(kernel, "energy_arguments"):
        res = lbfgs(energy, x0, gtol=gtol, max_iterations=max_iterations, callback=callback, memory=memory)
        res.method = "lbfgs-jit"
        return res
    from .compiled_minimizers import REASONS, lbfgs_compiled

    t0 = time.perf_counter()
    x, f, g, it, nev, code = lbfgs_compiled(kernel, x0, gtol, max_iterations, memory=memory)
    energy.evaluations += nev

    class _N:  # finish_result reads the evaluation count from .n
        n = nev

    reason = REASONS[code]
    return finish_result("lbfgs-jit", _N, x, f, g, gtol, reason, it, t0, [])


def cg_jit(energy, x0: np.ndarray, gtol: float = DEFAULT_GTOL, max_iterations: int = 200_000,
           callback=None) -> MinimizeResult:
    """The publication's method, ``"cg"`` (Polak-Ribiere+ with restarts), with its whole loop
    compiled (:func:`discrete.compiled_minimizers.cg_compiled`): same steps, line search and stop
    criterion; falls back to the Python version with a ``callback`` or the numpy backend."""
    kernel = getattr(energy, "kernel", None)
    if callback is not None or kernel is None or not hasattr(kernel, "energy_arguments"):
        res = conjugate_gradient(energy, x0, gtol=gtol, max_iterations=max_iterations, callback=callback)
        res.method = "cg-jit"
        return res
    from .compiled_minimizers import REASONS, cg_compiled

    t0 = time.perf_counter()
    x, f, g, it, nev, code = cg_compiled(kernel, x0, gtol, max_iterations)
    energy.evaluations += nev

    class _N:
        n = nev

    reason = REASONS[code]
    return finish_result("cg-jit", _N, x, f, g, gtol, reason, it, t0, [])


Minimizer = Callable[..., MinimizeResult]
METHODS: dict[str, Minimizer] = {
    "cg": conjugate_gradient,
    "lbfgs": lbfgs,
    "scipy-cg": scipy_cg,
    "lbfgs-jit": lbfgs_jit,
    "cg-jit": cg_jit,
    "newton": newton,
    "lbfgs-pre": lbfgs_preconditioned,
    "lbfgs-polish": lbfgs_polish,
}


def register_method(name: str) -> Callable[[Minimizer], Minimizer]:
    """Decorator adding a minimizer ``f(energy, x0, gtol, max_iterations, callback)`` to :data:`METHODS`."""
    def deco(f: Minimizer) -> Minimizer:
        METHODS[name] = f
        return f
    return deco


def minimize(energy, x0: np.ndarray, method: str = "lbfgs", gtol: float = DEFAULT_GTOL,
             max_iterations: int = 200_000, callback=None) -> MinimizeResult:
    """Minimize ``energy`` (a :class:`discrete.energy.ShellEnergy`) from positions ``x0``.

    Parameters
    ----------
    energy : ShellEnergy
    x0 : (N, 3) or (3N,) array
        Start positions (sigma).
    method : str
        A key of :data:`METHODS`.
    gtol : float
        Stop when max |dE/dx| <= gtol (eps/sigma).
    max_iterations : int
    callback : callable, optional
        ``callback(iteration, x_flat, E, g_flat)`` after every iteration.

    Returns
    -------
    MinimizeResult
        Never raises on non-convergence: ``converged`` is False and ``reason`` says why.
    """
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(sorted(METHODS))}; got {method!r}")
    gtol = check_positive_finite("gtol", gtol)
    if int(max_iterations) < 1:
        raise ParameterError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
    return METHODS[method](energy, x0, gtol=gtol, max_iterations=int(max_iterations), callback=callback)
