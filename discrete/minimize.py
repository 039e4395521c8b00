"""Energy minimizers for the discrete shell.

All methods share one stop criterion: the largest gradient component
``max_i |dE/dx_i| <= gtol`` (default 1e-7 eps/sigma), and every run ends with a stated
reason (as LAMMPS and HOOMD-blue do):

* ``"gtol"`` -- converged;
* ``"max_iterations"`` -- the iteration limit was reached first;
* ``"line_search_failure"`` -- no step along the search direction reduced the energy
  or the directional derivative any more;
* ``"bead_below_wall"`` -- a bead reached z <= 0 (the energy is undefined there).

Near a minimum at gtol = 1e-7 the energy changes per step fall below its round-off
(|E| ~ 1e2..1e3 eps), which stalls line searches that test only the energy (scipy's
CG and L-BFGS-B stop at max|g| ~ 1e-5 for N = 812). Our line search therefore
accepts a step on the directional derivative alone once the energy difference is
within round-off (the "approximate Wolfe" idea of Hager and Zhang, SIAM J. Optim. 16,
170 (2005)), which lets CG and L-BFGS reach 1e-7 and beyond.

Methods (see :data:`METHODS`):

* ``"cg"`` -- Polak-Ribiere+ nonlinear conjugate gradients, the publication's method;
* ``"lbfgs"`` -- limited-memory BFGS (default: same state as CG from the symmetric
  start, several times fewer evaluations);
* ``"scipy-cg"`` -- scipy's CG, the baseline of the benchmarks (usually stops at
  ``line_search_failure`` before gtol);
* further methods (e.g. ``"newton"``) register themselves with :func:`register_method`.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from adhesion_common.errors import ParameterError, check_positive_finite

STOP_REASONS = ("gtol", "max_iterations", "line_search_failure", "bead_below_wall")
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


Minimizer = Callable[..., MinimizeResult]
METHODS: dict[str, Minimizer] = {}


def register_method(name: str) -> Callable[[Minimizer], Minimizer]:
    """Decorator registering a minimizer ``f(energy, x0, gtol, max_iterations, callback)``."""
    def deco(f: Minimizer) -> Minimizer:
        METHODS[name] = f
        return f
    return deco


class _Counter:
    """Wraps ``value_and_gradient`` to count evaluations and flag beads below the wall."""

    def __init__(self, energy) -> None:
        self.energy = energy
        self.n = 0

    def __call__(self, xf: np.ndarray) -> tuple[float, np.ndarray]:
        self.n += 1
        return self.energy.value_and_gradient(xf)


def _line_search(fg, x, f0, g0, p, alpha0, c1, c2, max_evals=40):
    """Strong-Wolfe line search robust to energy round-off.

    Returns (alpha, f, g) or None when no acceptable step was found.
    """
    d0 = float(g0 @ p)
    eps_f = 1e-12 * (abs(f0) + 1.0) * max(1.0, np.sqrt(len(x)) / 10)
    lo, flo, glo, dlo = 0.0, f0, g0, d0
    hi, dhi = None, None
    a = alpha0
    best = None
    for _ in range(max_evals):
        f, g = fg(x + a * p)
        if not np.isfinite(f):
            hi, dhi = a, None
        else:
            d = float(g @ p)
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
            a = lo + 0.25 * width if not np.isfinite(f) else lo + 0.5 * width
        if width <= 1e-16 * max(1.0, hi):
            break
    if best is not None and best[0] > 0 and best[1] < f0:  # a real decrease, not round-off
        return best
    return None


def _finish(name, energy_counter, x, f, g, gtol, reason, it, t0, history) -> MinimizeResult:
    gmax = float(np.abs(g).max()) if np.isfinite(f) else float("inf")
    converged = bool(np.isfinite(f) and gmax <= gtol)
    if converged:
        reason = "gtol"
    elif np.any(x.reshape(-1, 3)[:, 2] <= 0.0) or not np.isfinite(f):
        reason = "bead_below_wall"
    return MinimizeResult(x=x.reshape(-1, 3).copy(), energy=float(f), grad_max=gmax, converged=converged,
                          reason=reason, iterations=it, evaluations=energy_counter.n, method=name,
                          gtol=gtol, seconds=time.perf_counter() - t0, history=history)


def _initial_step(g: np.ndarray, L0: float) -> float:
    """First trial step: move the fastest coordinate by a hundredth of a bond."""
    return 0.01 * L0 / max(float(np.abs(g).max()), 1e-300)


@register_method("cg")
def conjugate_gradient(energy, x0: np.ndarray, gtol: float = DEFAULT_GTOL, max_iterations: int = 200_000,
                       callback=None) -> MinimizeResult:
    """Polak-Ribiere+ nonlinear conjugate gradients (restart on loss of descent)."""
    t0 = time.perf_counter()
    fg = _Counter(energy)
    x = np.array(x0, dtype=float).ravel()
    f, g = fg(x)
    p = -g
    alpha = _initial_step(g, energy.mesh.L0)
    history: list = []
    reason = "max_iterations"
    it = 0
    while it < max_iterations and np.isfinite(f):
        if np.abs(g).max() <= gtol:
            break
        d = float(g @ p)
        if d >= 0:
            p = -g
            d = -float(g @ g)
        ls = _line_search(fg, x, f, g, p, alpha, c1=1e-4, c2=0.1)
        if ls is None:
            if np.array_equal(p, -g):
                reason = "line_search_failure"
                break
            p = -g  # restart along steepest descent once
            ls = _line_search(fg, x, f, g, p, _initial_step(g, energy.mesh.L0), c1=1e-4, c2=0.1)
            if ls is None:
                reason = "line_search_failure"
                break
        a, f_new, g_new = ls
        x = x + a * p
        beta = max(0.0, float(g_new @ (g_new - g)) / float(g @ g))
        d_old = float(g @ p)
        p = -g_new + beta * p
        d_new = float(g_new @ p)
        alpha = a * d_old / d_new if d_new < 0 else _initial_step(g_new, energy.mesh.L0)
        f, g = f_new, g_new
        it += 1
        if callback is not None:
            callback(it, x, f, g)
    return _finish("cg", fg, x, f, g, gtol, reason, it, t0, history)


@register_method("lbfgs")
def lbfgs(energy, x0: np.ndarray, gtol: float = DEFAULT_GTOL, max_iterations: int = 200_000,
          callback=None, memory: int = 20) -> MinimizeResult:
    """Limited-memory BFGS (two-loop recursion, ``memory`` pairs)."""
    t0 = time.perf_counter()
    fg = _Counter(energy)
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
        q = g.copy()
        alphas = []
        for s, y, rho in zip(reversed(S), reversed(Y), reversed(RHO)):
            a_ = rho * float(s @ q)
            alphas.append(a_)
            q -= a_ * y
        # initial Hessian scaling: Shanno's gamma, or a hundredth of a bond on the first step
        q *= float(S[-1] @ Y[-1]) / float(Y[-1] @ Y[-1]) if S else _initial_step(g, energy.mesh.L0)
        for (s, y, rho), a_ in zip(zip(S, Y, RHO), reversed(alphas)):
            b_ = rho * float(y @ q)
            q += (a_ - b_) * s
        p = -q
        if float(g @ p) >= 0:
            S.clear(); Y.clear(); RHO.clear()
            p = -g * _initial_step(g, energy.mesh.L0)
        ls = _line_search(fg, x, f, g, p, 1.0, c1=1e-4, c2=0.9)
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
        y = g_new - g
        sy = float(s @ y)
        if sy > 1e-300:
            S.append(s); Y.append(y); RHO.append(1.0 / sy)
            if len(S) > memory:
                S.pop(0); Y.pop(0); RHO.pop(0)
        x = x + s
        f, g = f_new, g_new
        it += 1
        if callback is not None:
            callback(it, x, f, g)
    return _finish("lbfgs", fg, x, f, g, gtol, reason, it, t0, history)


@register_method("scipy-cg")
def scipy_cg(energy, x0: np.ndarray, gtol: float = DEFAULT_GTOL, max_iterations: int = 200_000,
             callback=None) -> MinimizeResult:
    """scipy.optimize's CG (Polak-Ribiere), the benchmark baseline."""
    from scipy.optimize import minimize as scipy_minimize

    t0 = time.perf_counter()
    fg = _Counter(energy)
    res = scipy_minimize(fg, np.asarray(x0, float).ravel(), jac=True, method="CG",
                         options=dict(gtol=gtol, norm=np.inf, maxiter=max_iterations))
    f, g = energy.value_and_gradient(res.x)
    reason = "max_iterations" if res.status == 1 else "line_search_failure"
    return _finish("scipy-cg", fg, res.x, f, g, gtol, reason, int(res.nit), t0, [])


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
    _load_optional_methods()
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(sorted(METHODS))}; got {method!r}")
    gtol = check_positive_finite("gtol", gtol)
    if int(max_iterations) < 1:
        raise ParameterError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
    return METHODS[method](energy, x0, gtol=gtol, max_iterations=int(max_iterations), callback=callback)


def _load_optional_methods() -> None:
    try:
        from . import newton  # noqa: F401  (registers "newton")
    except ImportError:
        pass
