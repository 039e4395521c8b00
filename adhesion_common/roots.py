"""One root finder for scalar functions on a sign-changing bracket: scipy's brentq.

The functions whose roots the FEM needs (the fold condition, the largest S-curve slope
at the cusp) cost a Newton solve or a whole sweep per evaluation and carry a state the
caller needs at the root. :func:`bracketed_root` therefore reuses the values already
known at the bracket ends, memoizes every evaluation, returns the state computed with the
value at the root, and can stop as soon as |f| falls below a tolerance.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from scipy.optimize import brentq


@dataclass
class RootResult:
    """Outcome of :func:`bracketed_root`.

    Attributes
    ----------
    x : float
        The root estimate (an evaluated point).
    value : float
        f(x).
    info : Any
        What ``f`` returned with its value at ``x`` (e.g. the converged state).
    converged : bool
        True if brentq met ``xtol`` or |f(x)| <= ftol.
    evaluations : int
        Calls of ``f`` (the ends, when given, are not counted).
    """

    x: float
    value: float
    info: Any
    converged: bool
    evaluations: int


class _SmallEnough(Exception):
    def __init__(self, x: float) -> None:
        super().__init__(x)
        self.x = x


def bracketed_root(f: Callable[[float], tuple[float, Any]], a: float, b: float, *, xtol: float,
                   ftol: float = 0.0, maxiter: int = 100, fa: float | None = None, fb: float | None = None,
                   info_a: Any = None, info_b: Any = None) -> RootResult:
    """Root of ``f`` in the bracket [a, b] (f(a) f(b) <= 0) by Brent's method.

    Parameters
    ----------
    f : callable
        ``f(x) -> (value, info)``; ``info`` is kept for the point returned.
    a, b : float
        Bracket ends.
    xtol : float
        Absolute tolerance on x (brentq's ``xtol``).
    ftol : float
        Stop as soon as |f(x)| <= ftol (0: only ``xtol`` and exact zeros stop).
    maxiter : int
        brentq's iteration limit; on reaching it the best point so far is returned
        with ``converged = False``.
    fa, fb, info_a, info_b : optional
        Values (and infos) already known at the ends, so they are not recomputed.

    Raises
    ------
    ValueError
        If f(a) and f(b) have the same sign.
    """
    memo: dict[float, tuple[float, Any]] = {}
    if fa is not None:
        memo[float(a)] = (float(fa), info_a)
    if fb is not None:
        memo[float(b)] = (float(fb), info_b)
    calls = 0

    def value(x: float) -> float:
        nonlocal calls
        x = float(x)
        if x not in memo:
            v, info = f(x)
            calls += 1
            memo[x] = (float(v), info)
        v = memo[x][0]
        if abs(v) <= ftol:
            raise _SmallEnough(x)
        return v

    try:
        va, vb = value(a), value(b)
        if va * vb > 0:
            raise ValueError(f"f does not change sign on [{a!r}, {b!r}]: {va!r}, {vb!r}")
        x, r = brentq(value, a, b, xtol=xtol, maxiter=maxiter, full_output=True, disp=False)
        converged = bool(r.converged)
    except _SmallEnough as hit:
        x, converged = hit.x, True
    x = float(x)
    if x not in memo:  # brentq returns an evaluated point; stay safe if that ever changes
        try:
            value(x)
        except _SmallEnough:
            pass
    v, info = memo[x]
    return RootResult(x=x, value=v, info=info, converged=converged, evaluations=calls)
