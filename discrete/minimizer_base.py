"""Pieces shared by every minimizer of the discrete shell: the result type, the stop
reasons, the evaluation counter and the round-off-robust strong-Wolfe line search.

Near a minimum at gtol = 1e-7 the energy changes per step fall below its round-off
(|E| ~ 1e2..1e3 eps), which stalls line searches that test only the energy (scipy's
CG and L-BFGS-B stop at max|g| ~ 1e-5 for N = 812). :func:`wolfe_line_search`
therefore accepts a step on the directional derivative alone once the energy difference
is within round-off (the "approximate Wolfe" idea of Hager and Zhang, SIAM J. Optim. 16,
170 (2005)), which lets CG and L-BFGS reach 1e-7 and beyond.

Units: positions sigma, energies eps, gradients eps/sigma.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

STOP_REASONS = ("gtol", "max_iterations", "line_search_failure", "bead_below_wall", "non_finite")
DEFAULT_GTOL = 1e-7


@dataclass
class MinimizeResult:
    """Outcome of one minimization.

    Attributes
    ----------
    x : (N, 3) array
        Final positions (sigma).
    energy : float
        Final E_tot (eps).
    grad_max : float
        max |dE/dx| over all coordinates at ``x`` (eps/sigma).
    converged : bool
        ``grad_max <= gtol``.
    reason : str
        One of :data:`STOP_REASONS`.
    iterations, evaluations : int
        Iterations of the method and energy+gradient evaluations.
    method : str
    gtol : float
    seconds : float
        Wall time of the minimization (s).
    """

    x: np.ndarray
    energy: float
    grad_max: float
    converged: bool
    reason: str
    iterations: int
    evaluations: int
    method: str
    gtol: float
    seconds: float
    history: list = field(default_factory=list, repr=False)

    def summary(self) -> str:
        state = "converged" if self.converged else "NOT CONVERGED"
        return (f"{self.method}: {state} ({self.reason}) after {self.iterations} iterations, "
                f"{self.evaluations} evaluations, {self.seconds:.3g} s: E = {self.energy:.12g} eps, "
                f"max|g| = {self.grad_max:.3g} eps/sigma (gtol {self.gtol:g})")


class NonFiniteEnergy(ArithmeticError):
    """A trial point of the line search has a NaN energy or gradient: not the wall (which
    is +inf and makes the line search back off) but an overflow or invalid arithmetic that
    no step length repairs. The minimizers stop at once with ``"non_finite"``."""


class EvaluationCounter:
    """Wraps ``value_and_gradient`` to count evaluations and flag beads below the wall."""

    def __init__(self, energy) -> None:
        self.energy = energy
        self.n = 0

    def __call__(self, xf: np.ndarray) -> tuple[float, np.ndarray]:
        self.n += 1
        return self.energy.value_and_gradient(xf)


def wolfe_line_search(fg, x, f0, g0, p, alpha0, c1, c2, max_evals=40):
    """Strong-Wolfe line search robust to energy round-off.

    The readable reference of :func:`discrete.compiled_minimizers.wolfe_jit`, which the
    compiled L-BFGS and CG use: the same trial steps, acceptance tests and fallback,
    statement by statement (tests/test_line_search.py holds the two to the same steps).

    Parameters
    ----------
    fg : callable
        ``fg(x) -> (E, g)`` on flat positions (eps, eps/sigma); ``E = inf`` off the domain.
    x, g0, p : (3N,) arrays
        Start point (sigma), its gradient and the descent direction (``g0 . p < 0``).
    f0 : float
        Energy at ``x`` (eps).
    alpha0 : float
        First trial step.
    c1, c2 : float
        Armijo and strong-curvature constants.
    max_evals : int
        Evaluations allowed.

    Returns
    -------
    (alpha, f, g) or None
        The accepted step, its energy and gradient; None when no acceptable step was found.

    Raises
    ------
    NonFiniteEnergy
        At a trial point with a NaN energy, or a finite energy whose slope ``g . p`` is NaN.
    """
    d0 = float(g0 @ p)
    eps_f = 1e-12 * (abs(f0) + 1.0) * max(1.0, np.sqrt(len(x)) / 10)
    lo, flo, glo, dlo = 0.0, f0, g0, d0
    hi, dhi = None, None
    a = alpha0
    best = None
    for _ in range(max_evals):
        f, g = fg(x + a * p)
        with np.errstate(over="ignore", invalid="ignore"):
            d = float(g @ p) if np.isfinite(f) else np.nan
        if np.isnan(f) or (np.isfinite(f) and np.isnan(d)):
            raise NonFiniteEnergy(f"E = {f} eps, g.p = {d} at step {a:g}")
        if not np.isfinite(d):  # inside the wall (f = inf) or an overflow: back off
            hi, dhi = a, None
        else:
            energy_ok = f <= f0 + c1 * a * d0 + eps_f
            if energy_ok and abs(d) <= -c2 * d0:
                return a, f, g
            if not energy_ok:
                hi, dhi = a, d
            elif d > 0:
                hi, dhi = a, d
                if best is None or f < best[1]:
                    best = (a, f, g)
            else:
                lo, flo, glo, dlo = a, f, g, d
                best = (a, f, g) if (best is None or f <= best[1]) else best
        if hi is None:
            a = 4.0 * a
            continue
        width = hi - lo
        if dhi is not None and dhi > 0 and dlo < 0:
            a = lo - dlo * width / (dhi - dlo)      # secant on the directional derivative
            a = min(max(a, lo + 0.05 * width), hi - 0.05 * width)
        else:
            a = lo + 0.25 * width if not np.isfinite(d) else lo + 0.5 * width
        if width <= 1e-16 * max(1.0, hi):
            break
    # no Wolfe point: fall back on the lowest point found, but only on a real decrease; a
    # step within round-off of f0 would let a search along a wrong direction never fail
    if best is not None and best[0] > 0 and best[1] < f0:
        return best
    return None


def finite_slope(f: float, g: np.ndarray, p: np.ndarray) -> bool:
    """True when an iterate's energy ``f`` (eps), gradient ``g`` and slope ``g . p`` along
    the search direction ``p`` are all finite; otherwise the minimizer stops at once with
    ``"non_finite"`` (an overflow, e.g. at ``Cs = 1e300``, that no step can repair)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return bool(np.isfinite(f) and np.isfinite(float(g @ p)) and np.all(np.isfinite(g)))



def lbfgs_direction(g: np.ndarray, S: list, Y: list, RHO: list,
                    apply_h0: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """L-BFGS search direction -H g by the two-loop recursion (Nocedal and Wright, Alg. 7.4).

    ``S``, ``Y``, ``RHO`` hold the stored pairs (oldest first); ``apply_h0`` applies the
    initial inverse Hessian (a scaling for plain L-BFGS, a factorized Hessian for the
    preconditioned one). Overflow is not raised here: the caller checks the slope.
    """
    q = g.copy()
    alphas = []
    with np.errstate(over="ignore", invalid="ignore"):
        for s, y, rho in zip(reversed(S), reversed(Y), reversed(RHO)):
            a_ = rho * float(s @ q)
            alphas.append(a_)
            q -= a_ * y
        q = apply_h0(q)
        for (s, y, rho), a_ in zip(zip(S, Y, RHO), reversed(alphas)):
            b_ = rho * float(y @ q)
            q += (a_ - b_) * s
    return -q



def store_pair(S: list, Y: list, RHO: list, s: np.ndarray, y: np.ndarray, memory: int) -> None:
    """Keep the step ``s`` and gradient change ``y`` for L-BFGS when the curvature s.y is
    positive (else the model would not stay positive definite), dropping the oldest pair
    beyond ``memory``."""
    sy = float(s @ y)
    if sy > 1e-300:
        S.append(s); Y.append(y); RHO.append(1.0 / sy)
        if len(S) > memory:
            S.pop(0); Y.pop(0); RHO.pop(0)


def finish_result(name, energy_counter, x, f, g, gtol, reason, it, t0, history) -> MinimizeResult:
    """The :class:`MinimizeResult` of a run that stopped at ``x`` (flat) with energy ``f`` and
    gradient ``g``; ``reason`` is replaced by ``"gtol"``, ``"bead_below_wall"`` (an infinite
    energy with a bead at z <= 0) or ``"non_finite"`` (any other non-finite energy or
    gradient) when those apply. ``energy_counter.n`` is the number of evaluations, ``t0``
    the ``perf_counter`` start."""
    with np.errstate(invalid="ignore"):
        gmax = float(np.abs(g).max()) if np.isfinite(f) else float("inf")
    converged = bool(np.isfinite(f) and gmax <= gtol)
    if converged:
        reason = "gtol"
    elif f == np.inf and np.any(x.reshape(-1, 3)[:, 2] <= 0.0):
        reason = "bead_below_wall"
    elif not (np.isfinite(f) and np.isfinite(gmax)):
        reason = "non_finite"
    return MinimizeResult(x=x.reshape(-1, 3).copy(), energy=float(f), grad_max=gmax, converged=converged,
                          reason=reason, iterations=it, evaluations=energy_counter.n, method=name,
                          gtol=gtol, seconds=time.perf_counter() - t0, history=history)


def initial_step(g: np.ndarray, L0: float) -> float:
    """First trial step: move the fastest coordinate by a hundredth of a bond."""
    return 0.01 * L0 / max(float(np.abs(g).max()), 1e-300)
