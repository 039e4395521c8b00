"""Newton's method with a consistent tangent, for the meridian problem and small test problems.

Linear algebra (band solves, Morse index) is the problem's own (:mod:`fem_shell.banded`
for the shell). Every Newton solve ends with a stated reason, the final residual norm,
the norm it was compared with, and a ``converged`` flag; :func:`newton` raises
:class:`~adhesion_common.errors.ConvergenceError` on failure unless asked not to.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from adhesion_common.errors import ConvergenceError


class Problem(Protocol):
    """What Newton and continuation need from a problem R(u, lam) = 0.

    The shell (:class:`fem_shell.problem.ShellProblem`) and small test problems with a
    known bifurcation diagram implement it.
    """

    def residual(self, u: np.ndarray, lam: float) -> np.ndarray: ...
    def residual_jacobian(self, u: np.ndarray, lam: float) -> tuple[np.ndarray, object]: ...
    def dres_dlam(self, u: np.ndarray, lam: float) -> np.ndarray: ...
    def solve(self, J: object, rhs: np.ndarray) -> np.ndarray: ...
    def morse(self, J: object) -> int: ...
    def max_step(self, u: np.ndarray, du: np.ndarray) -> float: ...
    def residual_scale(self, u: np.ndarray, lam: float) -> float: ...


@dataclass
class NewtonResult:
    """Outcome of a Newton solve.

    Attributes
    ----------
    u, lam : ndarray, float
        Final state and parameter.
    converged : bool
    residual_norm : float
        Euclidean norm of the free residual at the end.
    tolerance : float
        The norm it had to fall below (rtol * scale + atol).
    iterations : int
        Newton steps computed: the steps taken, plus the last one when convergence was
        proven by its size without taking it (at the round-off floor; continuation
        step control counts the corrector's work this way).
    reason : str
        Why the iteration stopped, in words, with the numbers.
    stop_reason : str
        The same as a code of the set shared by both models: ``residual_tol`` or
        ``roundoff_floor`` (converged), ``max_iterations``, ``line_search_failure``,
        ``non_finite`` (the residual, tangent, scale or energy of an iterate is not
        finite), ``singular_system`` or ``stagnation``.
    history : list of float
        Residual norm at every iterate (for convergence-order checks).
    J : object
        Tangent at the final state (when available).
    dlam_solve : ndarray or None
        ``J^-1 dR/dlam`` at the final state when the last (constrained) Newton step
        computed it there, else None; continuation reuses it for the branch tangent.
    """

    u: np.ndarray
    lam: float
    converged: bool
    residual_norm: float
    tolerance: float
    iterations: int
    reason: str
    history: list = field(default_factory=list)
    J: object = None
    stop_reason: str = "max_iterations"
    dlam_solve: np.ndarray | None = None


def _all_finite(a: object) -> bool:
    """True unless ``a`` (an array, a sparse matrix, or another tangent) holds a NaN or inf."""
    data = getattr(a, "data", a) if not isinstance(a, np.ndarray) else a
    try:
        return bool(np.all(np.isfinite(np.asarray(data, dtype=float))))
    except (TypeError, ValueError):
        return True  # an operator without readable entries: its solves are checked instead


def newton(problem: Problem, u0: np.ndarray, lam0: float, *, constraint: tuple | None = None,
           rtol: float = 1e-10, maxiter: int = 60, raise_on_failure: bool = True,
           scale: float | None = None, stall_limit: int | None = None) -> NewtonResult:
    """Solve R(u, lam) = 0 by Newton's method with a feasibility-safe line search.

    Parameters
    ----------
    problem : Problem
    u0, lam0 : initial guess; ``lam0`` is fixed unless ``constraint`` is given.
    constraint : (c_u, c_lam, eta), optional
        Solve instead for (u, lam) with the extra linear equation
        ``c_u . u + c_lam * lam = eta`` (pseudo-arclength, height control, natural
        parameter all take this form), by block elimination with two band solves.
    rtol : float
        Relative tolerance on the residual norm; the scale is the largest norm of the
        separate energy terms' residuals at the initial guess (problem.residual_scale).
    maxiter : int
    raise_on_failure : bool
        Raise :class:`ConvergenceError` (default) or return with ``converged=False``.
    stall_limit : int, optional
        Give up after this many consecutive steps that reduce the residual by less than
        10 % (far from round-off).  Continuation correctors use it: a shorter step is
        cheaper than a slow damped Newton.

    Notes
    -----
    Convergence: ``||R|| <= rtol * scale``; or, when that lies below what double
    precision can resolve, ``||R||`` at the round-off floor
    ``eps_machine * max|K| * ||u||`` together with a Newton step below
    ``1e-10 ||u||`` (the reason string says which): the step just taken, or the next
    one, which is then not taken (it would cost an assembly and change nothing
    resolvable).  The floor matters for stiff
    shells (C_s ~ 1000): a nodal displacement known to 1e-16 R already produces a
    force error K * 1e-16 R.

    Line search: the step is first cut to keep every point at z > 0
    (``problem.max_step``, a fraction-to-boundary rule; no trial point ever enters the
    wall).  Without a constraint and with a positive definite tangent the step is a
    descent direction of the energy and is accepted by an Armijo test on the energy
    (robust far from equilibrium); otherwise by an Armijo test on ||R|| (valid at
    saddles too).
    """
    u = np.array(u0, dtype=float)
    lam = float(lam0)
    if scale is None:
        scale = problem.residual_scale(u, lam)
    tol = rtol * scale
    hist: list[float] = []
    has_energy = hasattr(problem, "energy")

    def cres(u: np.ndarray, lam: float) -> float:
        if constraint is None:
            return 0.0
        return float(constraint[0] @ u + constraint[1] * lam - constraint[2])

    abs_cu = np.abs(constraint[0]) if constraint is not None else None

    def ctol_of(u: np.ndarray, lam: float) -> float:
        # round-off level of the (linear) constraint: 1e-12 of the size of its terms
        if constraint is None:
            return 1.0
        return 1e-12 * (abs(constraint[2]) + float(abs_cu @ np.abs(u))
                        + abs(constraint[1] * lam)) + 1e-300

    g, J = problem.residual_jacobian(u, lam)
    gc = cres(u, lam)
    nrm = float(np.linalg.norm(g))
    floor0 = problem.roundoff_floor(J, u) if hasattr(problem, "roundoff_floor") else 0.0

    def merit(nr: float, gcv: float, u: np.ndarray, lam: float) -> float:
        # residual and constraint violation, each in units of its own tolerance
        return math.hypot(nr / max(tol, floor0, 1e-300), gcv / ctol_of(u, lam))

    phi = merit(nrm, gc, u, lam)
    hist.append(nrm)
    reason = "iteration limit"
    code = "max_iterations"
    converged = False
    step_norm = np.inf
    n_small = 0
    final_step_not_taken = False
    dlam_solve = None
    for it in range(maxiter + 1):
        # first: an infinite residual would pass "nrm <= tol" against an infinite tolerance
        if not (np.all(np.isfinite(g)) and math.isfinite(tol) and math.isfinite(gc)):
            reason = f"non-finite residual (norm {nrm:.3e}) or tolerance ({tol:.3e})"
            code = "non_finite"
            break
        if not _all_finite(J):
            reason = "non-finite tangent"
            code = "non_finite"
            break
        floor = floor0 if it == 0 else (problem.roundoff_floor(J, u) if hasattr(problem, "roundoff_floor") else 0.0)
        c_ok = abs(gc) <= ctol_of(u, lam)
        if nrm <= tol and c_ok:
            converged = True
            reason = f"residual norm {nrm:.3e} <= {tol:.3e} (rtol {rtol:g} x scale {scale:.3e})"
            code = "residual_tol"
            break
        if nrm <= floor and c_ok and step_norm <= 1e-10 * max(1e-300, float(np.linalg.norm(u))):
            converged = True
            reason = (f"residual norm {nrm:.3e} at the round-off floor {floor:.3e} "
                      f"(> rtol x scale = {tol:.3e}) with Newton step {step_norm:.1e}")
            code = "roundoff_floor"
            break
        if it == maxiter:
            break
        shifted = False
        if constraint is None:
            Jm = J
            if (has_energy and hasattr(problem, "shift") and nrm > 1e3 * max(tol, floor)
                    and problem.morse(J) > 0):
                # far from equilibrium with an indefinite tangent (e.g. the attractive tail
                # of the wall makes the translation mode unstable at the sphere start): a
                # Newton step would climb towards a saddle, so shift the tangent until it
                # is positive definite (Levenberg-Marquardt) and descend in energy
                mu = 1e-8 * float(np.max(np.abs(J)))
                for _ in range(40):
                    Jm = problem.shift(J, mu)
                    if problem.morse(Jm) == 0:
                        break
                    mu *= 4.0
                shifted = True
            du = problem.solve(Jm, -g)
            dlam = 0.0
        else:
            cu, cl, _ = constraint
            X = problem.solve(J, np.column_stack([-g, problem.dres_dlam(u, lam)]))
            a, b = X[:, 0], X[:, 1]
            denom = cl - cu @ b
            if denom == 0.0:
                reason = "singular bordered system"
                code = "singular_system"
                break
            dlam = (-gc - cu @ a) / denom
            du = a - dlam * b
        if not np.all(np.isfinite(du)):
            reason = "non-finite Newton step (singular tangent)"
            code = "singular_system"
            break
        du_norm = float(np.linalg.norm(du))
        if (nrm <= floor and c_ok and not shifted
                and du_norm <= 1e-10 * max(1e-300, float(np.linalg.norm(u)))):
            # at the round-off floor and the Newton step that would follow is below
            # 1e-10 ||u||: the iterate is the solution to that accuracy; taking the step
            # would cost one more assembly and change nothing resolvable
            converged = True
            reason = (f"residual norm {nrm:.3e} at the round-off floor {floor:.3e} "
                      f"(> rtol x scale = {tol:.3e}) with next Newton step {du_norm:.1e}")
            code = "roundoff_floor"
            final_step_not_taken = True
            if constraint is not None:
                dlam_solve = b
            break
        step_norm = du_norm
        use_energy = (constraint is None and has_energy and nrm > 1e3 * max(tol, floor)
                      and (shifted or problem.morse(J) == 0))
        if use_energy:
            e0 = problem.energy(u, lam)
            slope = float(g @ du)
            if not (math.isfinite(e0) and math.isfinite(slope)):
                reason = f"non-finite energy {e0:.3e} or slope {slope:.3e} at the iterate"
                code = "non_finite"
                break
        alpha = min(1.0, problem.max_step(u, du))
        accepted = False
        for trial in range(20):
            un, ln = u + alpha * du, lam + alpha * dlam
            try:
                if use_energy:
                    en = problem.energy(un, ln)
                    ok = np.isfinite(en) and en <= e0 + 1e-4 * alpha * slope
                elif trial == 0:
                    # assemble the tangent with the first trial's residual: reused if accepted
                    # (the usual case)
                    gn, Jn = problem.residual_jacobian(un, ln)
                    phin = merit(float(np.linalg.norm(gn)), cres(un, ln), un, ln)
                    ok = np.isfinite(phin) and phin <= (1.0 - 1e-4 * alpha) * phi
                else:
                    # backtracking: the residual alone (a fifth of the cost), the tangent
                    # only at the accepted point (the same gradient, bit for bit)
                    gn = problem.residual(un, ln)
                    phin = merit(float(np.linalg.norm(gn)), cres(un, ln), un, ln)
                    ok = np.isfinite(phin) and phin <= (1.0 - 1e-4 * alpha) * phi
                    if ok:
                        gn, Jn = problem.residual_jacobian(un, ln)
            except (ValueError, FloatingPointError, OverflowError):
                ok = False  # e.g. a trial point inside the wall, or exp(ln C) overflowing
            if ok:
                accepted = True
                break
            if nrm <= 10.0 * floor and c_ok:
                break  # at round-off: no decrease to be had, stop trying
            alpha *= 0.5
        if not accepted:
            if nrm <= 10.0 * floor and c_ok:
                converged = True
                reason = (f"residual norm {nrm:.3e} within 10x the round-off floor {floor:.3e}; "
                          "no further decrease possible")
                code = "roundoff_floor"
            else:
                reason = f"line search failed at residual norm {nrm:.3e}"
                code = "line_search_failure"
            break
        u, lam = un, ln
        step_norm = alpha * step_norm
        # stagnation: damped steps that barely reduce the residual do not converge in
        # a useful number of iterations; give up early so the caller can shorten its step
        if not use_energy and nrm > 1e3 * max(tol, floor):
            n_small = n_small + 1 if phin > 0.9 * phi else 0
        if stall_limit is not None and n_small >= stall_limit:
            g, J = gn, Jn
            hist.append(float(np.linalg.norm(g)))
            reason = f"stagnation: {n_small} consecutive steps reduced the residual by less than 10 %"
            code = "stagnation"
            break
        if use_energy:
            g, J = problem.residual_jacobian(u, lam)
        else:
            g, J = gn, Jn
        gc = cres(u, lam)
        nrm = float(np.linalg.norm(g))
        phi = merit(nrm, gc, u, lam)
        hist.append(nrm)
    res = NewtonResult(u=u, lam=lam, converged=converged, residual_norm=hist[-1], tolerance=tol,
                       iterations=len(hist) - 1 + int(final_step_not_taken), reason=reason, history=hist, J=J, stop_reason=code,
                       dlam_solve=dlam_solve)
    if not converged and raise_on_failure:
        raise ConvergenceError(f"Newton did not converge after {res.iterations} iterations: {reason}; "
                               f"residual norm {res.residual_norm:.3e}, tolerance {tol:.3e}")
    return res

