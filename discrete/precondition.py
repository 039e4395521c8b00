"""L-BFGS preconditioned by a factorized Hessian: the minimizer ``"lbfgs-pre"``.

Plain L-BFGS starts every two-loop recursion from a multiple of the identity. On the
shell that is a poor model of the curvature: the Hessian spans 1e-2 .. 1e5 eps/sigma^2
(stiff bonds, soft bending and rolling modes), and the soft end gets softer as N grows,
so the iteration count grows like N^1.2 and more, and near a state with a soft rolling
pair (the true-minimum protocol) L-BFGS crawls for tens of thousands of iterations.

Here the initial inverse Hessian is ``M^{-1}`` with ``M = H(x_ref) + mu I``, the exact
sparse Hessian of :mod:`discrete.kernels` at a reference state, shifted just enough to be
positive definite (the inertia of the factorization says when; the shift also lifts the
three zero modes, which the gradient never excites), factorized once by
:func:`discrete.hessian.factor_shifted` (the supernodal LDL^T of :mod:`discrete.sparse_ldlt`:
its solves, one per iteration, take half the time of SuperLU's at N = 812). Each iteration costs one pair of triangular solves
besides the energy. The quasi-Newton pairs correct M for the change of the Hessian along
the path; when M has gone stale -- max|g| did not fall tenfold over a window of iterations,
the accepted step is far from the trial step, or the line search fails -- the Hessian is
refactorized at the current point (one history entry per factorization). This is the preconditioned L-BFGS of e.g. Nocedal and Wright, *Numerical
Optimization*, 2nd ed., section 7.2 (the initial matrix H_k^0 of eq. 7.19 replaced by M^{-1}).

Stop criterion and line search are those of every method (:mod:`discrete.minimizer_base`):
max|g| <= gtol, the round-off-robust strong-Wolfe search with c1 = 1e-4, c2 = 0.9.
"""
from __future__ import annotations

import time

import numpy as np

from .hessian import FactorizationError, factor_shifted
from .minimizer_base import (DEFAULT_GTOL, EvaluationCounter, MinimizeResult, NonFiniteEnergy, finish_result,
                             finite_slope, lbfgs_direction, store_pair,
                             wolfe_line_search)


class HessianPreconditioner:
    """``M^{-1} b`` with ``M = H(x) + mu I`` positive definite, factorized once.

    Parameters
    ----------
    energy : ShellEnergy
        Must provide ``hessian(xf)`` (sparse, eps/sigma^2).
    xf : (3N,) array
        Reference positions (sigma).
    mu_min : float, optional
        Smallest shift (eps/sigma^2); default ``1e-6 max|H_ii|``. The shift goes up by
        decades until the factorization has no negative pivot.

    Attributes
    ----------
    mu : float
        The shift used (eps/sigma^2).
    mu_floor : float
        ``1e-6 max|H_ii|``: the default first shift (it lifts the zero modes).
    factorizations : int
        Factorizations tried (the inertia test may need more than one).
    """

    def __init__(self, energy, xf: np.ndarray, mu_min: float | None = None) -> None:
        H = energy.hessian(np.asarray(xf, dtype=float).ravel())
        if not np.all(np.isfinite(H.data)):
            raise NonFiniteEnergy("the Hessian is not finite")
        scale = float(np.abs(H.diagonal()).max()) or 1.0
        self.mu_floor = 1e-6 * scale
        mu = self.mu_floor if mu_min is None else float(mu_min)
        self.factorizations = 0
        for _ in range(30):
            try:
                fac = factor_shifted(H, mu, solver="supernodal")
                self.factorizations += 1
                if fac.n_negative == 0:
                    break
            except FactorizationError:
                self.factorizations += 1
            mu *= 10.0
        else:  # pragma: no cover (a Hessian below -1e24 scale)
            raise FactorizationError("no positive-definite shift of the Hessian found")
        self.mu = mu
        self._fac = fac

    def solve(self, b: np.ndarray) -> np.ndarray:
        """M^{-1} b (sigma^2/eps times the units of b)."""
        return self._fac.solve(b)


def lbfgs_preconditioned(energy, x0: np.ndarray, gtol: float = DEFAULT_GTOL, max_iterations: int = 20_000,
                         callback=None, memory: int = 20, preconditioner: HessianPreconditioner | None = None,
                         refresh_after: int = 50, stale_step: float = 0.3) -> MinimizeResult:
    """L-BFGS with the factorized, shifted Hessian as initial inverse Hessian.

    Parameters
    ----------
    energy : ShellEnergy
        Compiled backend: ``value_and_gradient`` and ``hessian``.
    x0 : (N, 3) or (3N,) array
        Start positions (sigma).
    gtol : float
        Stop when max |dE/dx| <= gtol (eps/sigma).
    max_iterations : int
    callback : callable, optional
        ``callback(iteration, x_flat, E, g_flat)``.
    memory : int
        Stored (s, y) pairs.
    preconditioner : HessianPreconditioner, optional
        Reuse a factorization (e.g. made at a saddle before an escape); default: the
        Hessian at ``x0``.
    refresh_after : int
        Window length (iterations). At the end of a window the Hessian is refactorized at
        the current point unless max|g| fell tenfold during the window and the last
        accepted step was within [stale_step, 1 / stale_step] of the trial step (signs
        that M still models the curvature); also whenever the line search fails.
    stale_step : float

    Returns
    -------
    MinimizeResult
        ``history``: one dict per refactorization (iteration, shift ``mu``, factorizations).
        ``reason`` ``"non_finite"`` when an energy, gradient, slope or Hessian is not finite.
    """
    t0 = time.perf_counter()
    fg = EvaluationCounter(energy)
    x = np.array(x0, dtype=float).ravel()
    f, g = fg(x)
    history: list[dict] = []
    if np.isfinite(f) and np.abs(g).max() > gtol:
        if not finite_slope(f, g, g):
            return finish_result("lbfgs-pre", fg, x, f, g, gtol, "non_finite", 0, t0, history)
        try:
            M = preconditioner if preconditioner is not None else HessianPreconditioner(energy, x)
        except NonFiniteEnergy:
            return finish_result("lbfgs-pre", fg, x, f, g, gtol, "non_finite", 0, t0, history)
        history.append(dict(iteration=0, mu=M.mu, factorizations=M.factorizations))
    S: list[np.ndarray] = []
    Y: list[np.ndarray] = []
    RHO: list[float] = []
    reason = "max_iterations"
    it = 0
    since = 0
    failures = 0

    g_window = float(np.abs(g).max())  # max|g| at the start of the current window

    def refresh() -> None:
        nonlocal M, since, g_window
        # start the shift ladder a decade below the last shift that worked (as Levenberg-
        # Marquardt does): close to a saddle the first shifts are indefinite, further
        # down the path a smaller shift models the soft modes better
        M = HessianPreconditioner(energy, x, mu_min=max(M.mu / 10.0, M.mu_floor))
        S.clear(); Y.clear(); RHO.clear()
        since = 0
        g_window = float(np.abs(g).max())
        history.append(dict(iteration=it, mu=M.mu, factorizations=M.factorizations))

    while it < max_iterations and np.isfinite(f):
        if np.abs(g).max() <= gtol:
            break
        if not finite_slope(f, g, g):
            reason = "non_finite"
            break
        p = lbfgs_direction(g, S, Y, RHO, M.solve)  # an overflow is caught just below
        if not finite_slope(f, g, p) or float(g @ p) >= 0:
            S.clear(); Y.clear(); RHO.clear()
            p = -M.solve(g)
            if not finite_slope(f, g, p):
                reason = "non_finite"
                break
        # never move a bead by more than half a bond in one trial step
        disp = float(np.sqrt((p.reshape(-1, 3) ** 2).sum(axis=1)).max())
        alpha0 = min(1.0, 0.5 * energy.mesh.L0 / disp) if disp > 0 else 1.0
        try:
            ls = wolfe_line_search(fg, x, f, g, p, alpha0, c1=1e-4, c2=0.9)
            if ls is None:
                failures += 1
                if failures > 2:
                    reason = "line_search_failure"
                    break
                refresh()
                continue
        except NonFiniteEnergy:
            reason = "non_finite"
            break
        failures = 0
        a, f_new, g_new = ls
        s = a * p
        store_pair(S, Y, RHO, s, g_new - g, memory)
        x = x + s
        f, g = f_new, g_new
        it += 1
        since += 1
        if callback is not None:
            callback(it, x, f, g)
        if since >= refresh_after:
            gmax = float(np.abs(g).max())
            if gmax > 0.1 * g_window or not (stale_step <= a / alpha0 <= 1.0 / stale_step):
                try:
                    refresh()
                except NonFiniteEnergy:
                    reason = "non_finite"
                    break
            else:  # a Newton-like rate: keep the factorization for another window
                since, g_window = 0, gmax
    res = finish_result("lbfgs-pre", fg, x, f, g, gtol, reason, it, t0, history)
    return res


#: max|g| (eps/sigma) at which ``"lbfgs-polish"`` hands over from plain to preconditioned L-BFGS
POLISH_SWITCH_GTOL = 1e-2


def lbfgs_polish(energy, x0: np.ndarray, gtol: float = DEFAULT_GTOL, max_iterations: int = 200_000,
                 callback=None, switch_gtol: float = POLISH_SWITCH_GTOL) -> MinimizeResult:
    """``"lbfgs-polish"``: compiled L-BFGS down to ``switch_gtol``, then ``"lbfgs-pre"``.

    Far from a minimum the Hessian changes along the path faster than a factorization
    pays for (``"lbfgs-pre"`` refactorizes again and again there); near it plain L-BFGS
    crawls along the soft modes, which is where its iterations go at large N (at N = 2432,
    (150, 9), 1700 of its 2347 iterations are spent below max|g| = 0.1) and where the
    exact Hessian of one factorization gives Newton-like steps. The first stage is
    ``"lbfgs-jit"`` itself with the stop test at ``switch_gtol``: its iterates are those of
    a full ``"lbfgs-jit"`` run up to that point (the tolerance enters only the stop test),
    so the two methods share the path from the start until the hand-over, and differ only
    in how the last basin is descended.

    Parameters
    ----------
    energy : ShellEnergy
        Compiled backend (``value_and_gradient``, ``hessian``); with the numpy backend the
        first stage runs the Python L-BFGS.
    x0 : (N, 3) or (3N,) array
        Start positions (sigma). A start with max|g| <= ``switch_gtol`` (a warm start from
        a neighbouring state) goes to the second stage at once.
    gtol : float
        Stop when max |dE/dx| <= gtol (eps/sigma).
    max_iterations : int
        Iterations of both stages together.
    callback : callable, optional
        ``callback(iteration, x_flat, E, g_flat)``, iterations counted over both stages
        (a callback makes the first stage run the Python L-BFGS, as for ``"lbfgs-jit"``).
    switch_gtol : float
        Hand-over tolerance (eps/sigma), > gtol to have a first stage.

    Returns
    -------
    MinimizeResult
        ``method`` ``"lbfgs-polish"``; ``history``: first a dict ``stage="lbfgs-jit"`` (its
        iterations, evaluations, reason, max|g|, seconds), then the refactorizations of the
        second stage as for ``"lbfgs-pre"`` (iterations counted from the start).
    """
    from .minimize import lbfgs_jit

    if not (np.isfinite(switch_gtol) and switch_gtol > 0):
        from adhesion_common.errors import ParameterError
        raise ParameterError(f"switch_gtol must be a finite number > 0 (eps/sigma), got {switch_gtol!r}")
    t0 = time.perf_counter()
    x = np.array(x0, dtype=float).ravel()
    first = lbfgs_jit(energy, x, gtol=max(gtol, float(switch_gtol)), max_iterations=max_iterations,
                      callback=callback)
    history = [dict(stage="lbfgs-jit", iterations=first.iterations, evaluations=first.evaluations,
                    reason=first.reason, grad_max=first.grad_max, seconds=first.seconds)]
    it0, nev0 = first.iterations, first.evaluations
    # a first stage that ends at gtol, at its iteration limit, at the wall or in an overflow
    # is the answer; a line-search failure above switch_gtol is handed over (the
    # preconditioned directions may still descend)
    if first.grad_max <= gtol or first.reason in ("max_iterations", "bead_below_wall", "non_finite") \
            or it0 >= max_iterations:
        first.method, first.history, first.seconds = "lbfgs-polish", history, time.perf_counter() - t0
        first.gtol, first.converged = gtol, bool(first.grad_max <= gtol)
        if not first.converged and first.reason == "gtol":  # reached switch_gtol on the last allowed iteration
            first.reason = "max_iterations"
        return first
    shifted = None
    if callback is not None:
        def shifted(i, xf, E, g):
            callback(it0 + i, xf, E, g)
    second = lbfgs_preconditioned(energy, first.x, gtol=gtol, max_iterations=max(max_iterations - it0, 1),
                                  callback=shifted)
    history += [dict(h, iteration=h["iteration"] + it0) for h in second.history]
    second.method, second.history = "lbfgs-polish", history
    second.iterations += it0
    second.evaluations += nev0
    second.seconds = time.perf_counter() - t0
    return second
