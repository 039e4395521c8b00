"""Newton's method on the exact sparse Hessian: the minimizer ``"newton"`` of
:func:`discrete.minimize.minimize`.

Each iteration solves ``(H + lam I) p = -g`` with a sparse factorization that also
gives the inertia of ``H + lam I`` (:func:`discrete.hessian.factor_shifted`):

* ``lam`` is the smallest shift (from a geometric ladder, remembered between
  iterations as in Levenberg-Marquardt) for which ``H + lam I`` is positive definite, so
  ``p`` is always a descent direction, also where H is indefinite: on the way from the
  sphere to a buckled state the shell passes regions of negative curvature, where plain
  Newton would head for a saddle or a maximum;
* ``lam`` never drops below ``lam_floor = 1e-10 max|H_ii|``: H has three exact zero
  modes (x, y translation, rotation about z); the gradient is orthogonal to them, so
  the tiny floor only keeps the factorization regular and leaves the step unchanged;
* the step is scaled so that no bead moves more than ``max_step`` (default L0/2), then
  the same round-off-robust Wolfe line search as CG/L-BFGS is applied; after a full
  step ``lam`` is divided by 10, after a shortened one multiplied by 4.

Near a minimum lam reaches its floor and the iteration converges quadratically.

It stops with the shared criterion max|g| <= gtol of :mod:`discrete.minimize`, and at
once with ``"non_finite"`` when the energy, gradient or Hessian of an iterate is not
finite.

Which state it finds: in exact arithmetic Newton keeps the symmetry of the symmetric
start just as CG and L-BFGS do (the shifted Newton step of a symmetric gradient is
symmetric), and the symmetric state may be a saddle (the pole-balanced state of docs/model.md).
Newton does not try to escape it: the protocol of :mod:`discrete.stability` does that
explicitly. In floating point, however, its long steps near saddles can amplify round-off:
at N = 812 it reached the CG state at all benchmark points, at N = 2432 it ended in
other states than CG at (150, 2) and (900, 3), once rolled by 33 degrees (see
docs/performance.md). It is therefore not a drop-in replacement for the default. The
final inertia count is recorded in ``result.history`` (``"n_negative"``), so a saddle is
visible without a separate eigenvalue computation (the inertia only bounds the
negative eigenvalues by the shift ladder; use :func:`discrete.hessian.lowest_eigenvalues`
for their values).
"""
from __future__ import annotations

import time

import numpy as np

from .hessian import FactorizationError, factor_shifted
from .minimizer_base import (DEFAULT_GTOL, EvaluationCounter, MinimizeResult, NonFiniteEnergy, finish_result,
                             finite_slope, wolfe_line_search)


def newton(energy, x0: np.ndarray, gtol: float = DEFAULT_GTOL, max_iterations: int = 500,
           callback=None, max_step: float | None = None, lam0: float | None = None) -> MinimizeResult:
    """Inertia-controlled shifted Newton with a Wolfe line search.

    Parameters
    ----------
    energy : ShellEnergy
        Must provide ``value_and_gradient(xf)`` and ``hessian(xf)`` (sparse, eps/sigma^2).
    x0 : (N, 3) or (3N,) array
        Start positions (sigma).
    gtol : float
        Stop when max |dE/dx| <= gtol (eps/sigma).
    max_iterations : int
        Newton iterations (each one Hessian and usually one factorization).
    callback : callable, optional
        ``callback(iteration, x_flat, E, g_flat)``.
    max_step : float, optional
        Largest displacement of any bead per iteration (sigma), default L0/2.
    lam0 : float, optional
        Initial shift (eps/sigma^2); default 1e-6 max|H_ii|.

    Returns
    -------
    MinimizeResult
        ``history`` holds one dict per accepted iteration: ``lam`` (the shift used),
        ``lam_tried`` and ``n_negative`` (the smallest shift tried and the number of
        negative eigenvalues of ``H + lam_tried I``: > 0 proves H has eigenvalues below
        ``-lam_tried``), ``alpha``, ``factorizations`` (cumulative), ``grad_max``.
    """
    t0 = time.perf_counter()
    fg = EvaluationCounter(energy)
    L0 = float(energy.mesh.L0)
    max_step = 0.5 * L0 if max_step is None else float(max_step)
    x = np.array(x0, dtype=float).ravel()
    f, g = fg(x)
    history: list[dict] = []
    reason = "max_iterations"
    it = 0
    lam = None
    n_fact = 0
    order = None
    while it < max_iterations and np.isfinite(f):
        gmax = float(np.abs(g).max())
        if gmax <= gtol:
            break
        if not finite_slope(f, g, g):
            reason = "non_finite"
            break
        H = energy.hessian(x)
        if not np.all(np.isfinite(H.data)):
            reason = "non_finite"
            break
        scale = float(np.abs(H.diagonal()).max())
        lam_floor = 1e-10 * scale
        if lam is None:
            lam = max(lam_floor, 1e-6 * scale if lam0 is None else float(lam0))
        lam = max(lam, lam_floor)
        # ladder: the first shift tried is the remembered one; indefinite -> x 10
        fac = None
        # inertia at the smallest shift tried this iteration: n_neg > 0 proves that H has
        # eigenvalues below -lam_tried (a saddle if it persists at convergence)
        lowest_tried = (None, 0)
        for _ in range(60):
            try:
                # the pattern is fixed: reuse the first fill-reducing ordering
                fac = factor_shifted(H, lam, order=order)
                n_fact += 1
                order = fac.order
            except FactorizationError:
                fac = None
            if lowest_tried[0] is None and fac is not None:
                lowest_tried = (lam, fac.n_negative)
            if fac is not None and fac.n_negative == 0:
                break
            lam *= 10.0
        if fac is None or fac.n_negative:
            reason = "line_search_failure"  # no positive-definite shift: should not happen
            break
        p = -fac.solve(g)
        if not np.all(np.isfinite(p)) or float(g @ p) >= 0.0:
            lam *= 10.0
            it += 1
            continue
        # cap the largest bead displacement; the line search starts at the capped step
        disp = float(np.sqrt((p.reshape(-1, 3) ** 2).sum(axis=1)).max())
        alpha0 = min(1.0, max_step / disp) if disp > 0 else 1.0
        try:
            ls = wolfe_line_search(fg, x, f, g, p, alpha0, c1=1e-4, c2=0.9)
        except NonFiniteEnergy:
            reason = "non_finite"
            break
        if ls is None:
            if lam > 1e3 * scale:
                reason = "line_search_failure"
                break
            lam *= 10.0
            it += 1
            continue
        a, f_new, g_new = ls
        x = x + a * p
        f, g = f_new, g_new
        history.append(dict(lam=lam, lam_tried=lowest_tried[0], n_negative=int(lowest_tried[1]), alpha=float(a),
                            factorizations=n_fact, grad_max=float(np.abs(g).max()) if np.isfinite(f) else np.inf))
        # full Newton steps mean the quadratic model is trusted: lower the shift
        lam = lam / 10.0 if a >= 0.999999 else lam * 4.0
        it += 1
        if callback is not None:
            callback(it, x, f, g)
    res = finish_result("newton", fg, x, f, g, gtol, reason, it, t0, history)
    return res
