"""Continuation of equilibria R(u, lam) = 0 in one parameter, through folds.

The driver sees only the :class:`fem_shell.newton.Problem` interface (residual,
tangent, dR/dlam, a linear solve, the Morse index, a feasibility step bound), so the
same code serves the shell and small test problems with a known bifurcation diagram.

* ``natural``: lam is stepped, u predicted by the secant through the last two points.
* ``arclength``: Keller's pseudo-arclength method.  Predictor along the unit tangent
  ``t`` (in the scaled inner product ``<a, b> = sum a_u b_u / (n U^2) + a_lam b_lam / L^2``),
  corrector Newton on ``R = 0, <t, y - y_prev> = ds`` solved by bordering (block
  elimination with two band solves).  Passes folds.
* adaptive step: ds grows when the corrector needs few iterations, halves on failure.
* folds: detected by a sign change of the parameter component of the tangent
  (equivalently of det J along the branch), then located precisely on the extended
  system ``R(u, lam) = 0, <t*, y> = eta`` by Brent's method on
  ``dlam/deta = 0``, where dlam/deta comes from the bordered system
  ``[[J, R_lam], [t*_u^T, t*_lam]] v = e_last``.
* every point carries its Morse index (negative eigenvalues of the tangent), so the
  branch segments are labelled stable (index 0) or unstable.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from adhesion_common.errors import ConvergenceError, ParameterError
from adhesion_common.roots import bracketed_root

from .newton import NewtonResult, Problem, newton


@dataclass
class BranchPoint:
    """One converged equilibrium on a branch.

    Attributes
    ----------
    u, lam : ndarray, float
    residual_norm : float
    converged : bool
    iterations : int
        Newton iterations of its corrector.
    morse_index : int
        Number of negative eigenvalues of the tangent (0: stable).
    tangent_lam : float
        Parameter component of the unit branch tangent (its sign change marks a fold).
    fold : bool
        True for a located fold point.
    reason : str
        The corrector's stopping reason.
    stop_reason : str
        The same as one of :data:`adhesion_common.record.STOP_REASONS`.
    min_eigenvalue : float
        Lowest eigenvalue of the tangent (NaN when the problem does not provide it).
    """

    u: np.ndarray
    lam: float
    residual_norm: float
    converged: bool
    iterations: int
    morse_index: int
    tangent_lam: float = float("nan")
    fold: bool = False
    reason: str = ""
    extra: dict = field(default_factory=dict)
    stop_reason: str = "residual_tol"
    min_eigenvalue: float = float("nan")


def _lowest(problem: Problem, J, warm: dict | None = None) -> float:
    """Lowest eigenvalue of the tangent J (NaN when the problem does not provide it).

    ``warm`` carries the previous point's eigenpair along a branch: a problem with
    ``lowest_eigenpair(J, guess, start)`` starts from it (the answer does not depend on
    the start beyond the eigensolver's certified accuracy, only its cost does).
    """
    if J is None:
        return float("nan")
    pair = getattr(problem, "lowest_eigenpair", None)
    if pair is not None and warm is not None:
        lam, vec = pair(J, warm.get("value"), warm.get("vector"))
        warm["value"], warm["vector"] = lam, vec
        return lam
    f = getattr(problem, "lowest_eigenvalue", None)
    return f(J) if f is not None else float("nan")


@dataclass
class Branch:
    """Points of a branch in the order traced, the located folds, and the stop reason."""

    points: list
    folds: list
    reason: str
    parameter: str = "lam"

    @property
    def lam(self) -> np.ndarray:
        return np.array([p.lam for p in self.points])


class _Scaler:
    """Scaled inner product on y = (u, lam)."""

    def __init__(self, u_scale: np.ndarray, lam_scale: float) -> None:
        self.wu = 1.0 / (np.asarray(u_scale) ** 2 * len(u_scale))
        self.wl = 1.0 / lam_scale ** 2

    def dot(self, au, al, bu, bl) -> float:
        return float(np.sum(self.wu * au * bu) + self.wl * al * bl)

    def normalize(self, tu, tl):
        n = math.sqrt(self.dot(tu, tl, tu, tl))
        return tu / n, tl / n


def tangent(problem: Problem, u: np.ndarray, lam: float, J, sc: _Scaler,
            prev: tuple | None = None, direction: float = 1.0, b: np.ndarray | None = None):
    """Unit tangent (t_u, t_lam) of the branch at a regular point.

    Solves J b = R_lam; the tangent is proportional to (-b, 1).  Orientation: along
    ``prev`` when given, otherwise with sign(t_lam) = sign(direction).
    Near a fold (|t_lam| -> 0) the bordered system is used instead, which stays regular.
    ``b``: the solve J^-1 R_lam when already known (the corrector's last step computed
    it at this point), which saves a band factorization.
    """
    Rl = problem.dres_dlam(u, lam)
    if prev is None:
        b = problem.solve(J, Rl)
        tu, tl = sc.normalize(-b, 1.0)
        if tl * direction < 0:
            tu, tl = -tu, -tl
        return tu, tl
    pu, pl = prev
    # bordered: [J, R_lam; w*p_u, w*p_lam] t = [0; 1]
    if b is None:
        b = problem.solve(J, np.column_stack([np.zeros_like(u), Rl]))[:, 1]
    cu, cl = sc.wu * pu, sc.wl * pl
    tl = 1.0 / (cl - cu @ b)
    tu = -tl * b
    tu, tl = sc.normalize(tu, tl)
    if sc.dot(tu, tl, pu, pl) < 0:
        tu, tl = -tu, -tl
    return tu, tl


def continuation(problem: Problem, u0: np.ndarray, lam0: float, *, lam_stop: tuple[float, float],
                 ds: float = 0.02, ds_min: float = 1e-6, ds_max: float = 0.2, max_steps: int = 400,
                 method: str = "arclength", direction: float = -1.0, lam_scale: float | None = None,
                 target_iterations: int = 4, locate_folds: bool = True, rtol: float = 1e-10,
                 callback: Callable[[BranchPoint], None] | None = None,
                 start: NewtonResult | None = None, prev_tangent: tuple | None = None) -> Branch:
    """Trace a branch from (u0, lam0) until lam leaves ``lam_stop`` or ``max_steps``.

    Parameters
    ----------
    problem : Problem
    u0, lam0 : starting guess (solved at fixed lam0 first unless ``start`` is given).
    lam_stop : (lo, hi)
        Stop once lam leaves this interval.
    ds, ds_min, ds_max : float
        Initial, smallest and largest step in the scaled arclength (or in lam / lam_scale
        for ``natural``).
    method : ``"arclength"`` or ``"natural"``
    direction : float
        Initial direction of lam (sign).
    lam_scale : float, optional
        Scale of lam in the inner product (default max(|lam0|, 1)).
    target_iterations : int
        Corrector iterations aimed at by the step control.
    locate_folds : bool
        Locate every detected fold on the extended system.
    callback : callable, optional
        Called with every new BranchPoint (e.g. to record observables).

    Returns
    -------
    Branch
        Its ``reason`` states why tracing stopped.
    """
    if method not in ("arclength", "natural"):
        raise ParameterError(f"method must be 'arclength' or 'natural', got {method!r}")
    lo, hi = lam_stop
    show = getattr(problem, "to_param", lambda x: x)  # continuation variable -> named parameter
    L = lam_scale if lam_scale is not None else max(abs(lam0), 1.0)
    sc = _Scaler(getattr(problem, "u_scale", np.ones_like(u0)), L)
    res = start if start is not None else newton(problem, u0, lam0, rtol=rtol)
    u, lam = res.u, res.lam
    tu, tl = (tangent(problem, u, lam, res.J, sc, direction=direction) if prev_tangent is None
              else tangent(problem, u, lam, res.J, sc, prev=prev_tangent))
    warm: dict = {}  # the lowest eigenpair of the last point: warm start of the next
    p = BranchPoint(u=u, lam=lam, residual_norm=res.residual_norm, converged=res.converged,
                    iterations=res.iterations, morse_index=problem.morse(res.J), tangent_lam=tl,
                    reason=res.reason, stop_reason=res.stop_reason,
                    min_eigenvalue=_lowest(problem, res.J, warm))
    points = [p]
    folds: list[BranchPoint] = []
    if callback:
        callback(p)
    reason = f"step limit {max_steps}"
    u_prev, lam_prev = None, None
    # force scale of the relative residual test, refreshed every few steps (it costs
    # one assembly per energy term)
    scale = problem.residual_scale(u, lam)
    for step in range(max_steps):
        while True:
            if method == "natural":
                dl = direction * ds * L
                lam_t = lam + dl
                if u_prev is not None and lam != lam_prev:
                    u_pred = u + (u - u_prev) * (dl / (lam - lam_prev))
                else:
                    u_pred = u + dl * tu / tl if tl != 0 else u.copy()  # du/dlam = t_u / t_lam
                cons = (np.zeros_like(u), 1.0, lam_t)
                lam_pred = lam_t
            else:
                u_pred, lam_pred = u + ds * tu, lam + ds * tl
                cu, cl = sc.wu * tu, sc.wl * tl
                cons = (cu, cl, float(cu @ u + cl * lam + ds))
            if getattr(problem, "max_step", None) and problem.max_step(u, u_pred - u) < 1.0:
                ds *= 0.5  # the predictor itself would push the shell into the wall
                if ds < ds_min:
                    break
                continue
            r = newton(problem, u_pred, lam_pred, constraint=cons, rtol=rtol, maxiter=12,
                       raise_on_failure=False, scale=scale, stall_limit=3)
            if r.converged:
                try:
                    tu_n, tl_n = tangent(problem, r.u, r.lam, r.J, sc, prev=(tu, tl), b=r.dlam_solve)
                except (ZeroDivisionError, FloatingPointError):
                    tu_n, tl_n = tu, tl
                mi = problem.morse(r.J)
                dm = mi - points[-1].morse_index
                fold_here = tl * tl_n < 0
                # a step may cross at most one fold, and the Morse index changes by one
                # exactly there: otherwise the step jumped too far (or over a
                # bifurcation), so retry shorter; accept only once the step is tiny
                consistent = abs(dm) <= 1 and ((dm != 0) == fold_here or method == "natural")
                if consistent or ds < 64 * ds_min:
                    break
            ds *= 0.5
            if ds < ds_min:
                break
        if ds < ds_min:
            reason = (f"step size fell below {ds_min:g} at {getattr(problem, 'name', 'lam')} = {show(lam):.6g}"
                      + (" (natural continuation cannot pass a fold)" if method == "natural" else ""))
            break
        q = BranchPoint(u=r.u, lam=r.lam, residual_norm=r.residual_norm, converged=r.converged,
                        iterations=r.iterations, morse_index=mi, tangent_lam=tl_n,
                        reason=r.reason, stop_reason=r.stop_reason, min_eigenvalue=_lowest(problem, r.J, warm))
        if not consistent:
            q.extra["morse_jump"] = int(dm)
        if method == "arclength" and tl * tl_n < 0 and locate_folds:
            try:
                f = locate_fold(problem, points[-1], q, (tu, tl), sc, rtol=rtol, warm=dict(warm), scale=scale)
                folds.append(f)
                points.append(f)
                if callback:
                    callback(f)
            except ConvergenceError:
                # the fold is still flagged on the neighbouring points
                q.extra["fold_unlocated"] = True
        points.append(q)
        if callback:
            callback(q)
        u_prev, lam_prev = u, lam
        u, lam, tu, tl = r.u, r.lam, tu_n, tl_n
        if step % 10 == 9:
            scale = problem.residual_scale(u, lam)
        fac = min(2.0, max(0.5, math.sqrt(target_iterations / max(1, r.iterations))))
        ds = min(ds_max, ds * fac)
        if not (lo <= lam <= hi):
            reason = f"{getattr(problem, 'name', 'lam')} left [{show(lo):.6g}, {show(hi):.6g}]"
            break
    return Branch(points=points, folds=folds, reason=reason, parameter=getattr(problem, "name", "lam"))


def locate_fold(problem: Problem, a: BranchPoint, b: BranchPoint, t: tuple, sc: _Scaler,
                rtol: float = 1e-10, tol: float = 1e-10, maxiter: int = 30,
                warm: dict | None = None, scale: float | None = None) -> BranchPoint:
    """Locate the fold between branch points ``a`` and ``b`` (tangent_lam changes sign).

    Extended system: R(u, lam) = 0 with the linear constraint <t, y> = eta, and the
    fold condition dlam/deta = 0 solved for eta by Brent's method
    (:func:`adhesion_common.roots.bracketed_root`); each evaluation is one Newton solve
    and one bordered solve.

    Raises
    ------
    ConvergenceError
        If the fold cannot be bracketed or located.

    ``warm``: the eigenpair of a neighbouring point for the fold's lowest eigenvalue.
    ``scale``: the force scale of the residual test (``problem.residual_scale``), as the
    continuation's correctors use it; default: measured at each solve's start.
    """
    tu, tl = t
    cu, cl = sc.wu * tu, sc.wl * tl

    def eta_of(p: BranchPoint) -> float:
        return float(cu @ p.u + cl * p.lam)

    e_a = eta_of(a)

    def evaluate(eta: float, guess: BranchPoint | None):
        # predictor: along the tangent at a (<t, t> = 1, so eta moves by the arclength),
        # the same predictor that reached b in the continuation step
        try:
            r = newton(problem, a.u + (eta - e_a) * tu, a.lam + (eta - e_a) * tl,
                       constraint=(cu, cl, eta), rtol=rtol, maxiter=20, scale=scale)
        except ConvergenceError:
            if guess is None:
                raise
            r = newton(problem, guess.u, guess.lam, constraint=(cu, cl, eta), rtol=rtol, maxiter=20, scale=scale)
        X = problem.solve(r.J, np.column_stack([problem.dres_dlam(r.u, r.lam)]))
        bb = X[:, 0]
        dlam = 1.0 / (cl - cu @ bb)  # dlam/deta on the constrained system
        return r, dlam

    e_lo, e_hi = eta_of(a), eta_of(b)
    r_lo, f_lo = evaluate(e_lo, a)
    r_hi, f_hi = evaluate(e_hi, b)
    if f_lo * f_hi > 0:
        raise ConvergenceError("fold not bracketed by the two branch points")
    f_scale = max(abs(f_lo), abs(f_hi))
    evaluated = [(e_lo, r_lo), (e_hi, r_hi)]

    def fold_condition(e: float):
        near = min(evaluated, key=lambda p: abs(p[0] - e))[1]  # warm start from the nearest solve
        r, f = evaluate(e, BranchPoint(u=near.u, lam=near.lam, residual_norm=0.0, converged=True,
                                       iterations=0, morse_index=0))
        evaluated.append((e, r))
        return f, r

    root = bracketed_root(fold_condition, e_lo, e_hi, fa=f_lo, fb=f_hi, info_a=r_lo, info_b=r_hi,
                          xtol=tol, ftol=1e-9 * f_scale, maxiter=maxiter)
    if not root.converged:
        raise ConvergenceError("fold location did not converge")
    r, f = root.info, root.value
    return BranchPoint(u=r.u, lam=r.lam, residual_norm=r.residual_norm, converged=r.converged,
                       iterations=r.iterations, morse_index=problem.morse(r.J), tangent_lam=0.0,
                       fold=True, reason=r.reason, extra={"dlam_deta": f}, stop_reason=r.stop_reason,
                       min_eigenvalue=_lowest(problem, r.J, warm))
