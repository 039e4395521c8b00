"""Bifurcations of the shell FEM in (C_s, C_b): the fold pair of the hysteresis loop, the
Maxwell (equal-energy) point, the cusp where the folds merge, and the fold curve.

All are computed from pole-distance sweeps (:func:`fem_shell.height_control.pole_distance_sweep`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from adhesion_common.errors import ConvergenceError
from adhesion_common.roots import bracketed_root

from .height_control import PoleSweep, pole_distance_sweep, pole_vector, solve_at_distance
from .shell_setup import ShellSetup


@dataclass
class FoldPair:
    """The two folds of the hysteresis loop at one C_s (empty when there is no loop).

    ``Cb_low`` < ``Cb_high``: the flattened branch ends (snaps to the buckled one) at
    Cb_low on lowering C_b; the buckled branch ends at Cb_high on raising it.
    ``H_low``/``H_high`` (sigma) are the indentations at the folds; ``max_slope`` the
    largest d lnC_b/dH on the S-curve (> 0 iff there are folds), with ``H_inflection``.
    """

    Cs: float
    Cb_low: float | None
    Cb_high: float | None
    H_low: float | None
    H_high: float | None
    max_slope: float
    H_inflection: float
    Cb_inflection: float
    sweep: PoleSweep = field(repr=False, default=None)
    max_residual_norm: float = float("nan")


def _parabola_max(x: np.ndarray, y: np.ndarray) -> tuple[float, float, int]:
    i = int(np.argmax(y))
    if len(y) < 3:
        return float(x[i]), float(y[i]), i
    i = min(max(i, 1), len(y) - 2)
    xs, ys = x[i - 1:i + 2], y[i - 1:i + 2]
    A = np.vander(xs, 3)
    try:
        a, b, cc = np.linalg.solve(A, ys)
    except np.linalg.LinAlgError:
        return float(x[int(np.argmax(y))]), float(np.max(y)), i
    if a >= 0:
        return float(x[int(np.argmax(y))]), float(np.max(y)), i
    xm = -b / (2 * a)
    xm = float(np.clip(xm, xs[0], xs[-1]))
    return xm, float(a * xm * xm + b * xm + cc), i


def fold_pair(setup: ShellSetup, H_end_over_R: float = 0.35, n_steps: int = 70, refine: bool = True,
              Cb_start: float | None = None, rtol: float = 1e-10) -> FoldPair:
    """Folds of the hysteresis loop in C_b at ``setup.Cs`` from a pole-distance sweep.

    The zeros of d lnC_b/dH are bracketed on the sweep and refined by Brent's method
    (:func:`adhesion_common.roots.bracketed_root`) on the extended system (R = 0,
    prescribed H, C_b free), one Newton solve per step.
    """
    for _ in range(4):
        sw = pole_distance_sweep(setup, H_end_over_R, n_steps, Cb_start=Cb_start, rtol=rtol)
        # the S-curve's steepest point must lie inside the sweep, not at its end
        if int(np.argmax(sw.dlnCb_dH)) < len(sw.H) - 3 or H_end_over_R >= 1.2 or "C_b fell" in sw.reason:
            break
        H_end_over_R = min(1.2, 1.5 * H_end_over_R)
    H, f = sw.H, sw.dlnCb_dH
    Hm, fm, _ = _parabola_max(H, f)
    lnCb = np.log(sw.Cb)
    Cb_m = float(np.exp(np.interp(Hm, H, lnCb)))
    ok = np.isfinite(f[1:]) & np.isfinite(f[:-1])
    idx = np.nonzero((np.sign(f[1:]) != np.sign(f[:-1])) & ok)[0]
    folds = []
    P = setup.problem("Cb", log=True)
    c = pole_vector(setup)
    R = setup.R
    scale = P.residual_scale(sw.states[0], math.log(sw.Cb[0]))
    for i in idx:
        Ha, Hb, fa, fb = H[i], H[i + 1], f[i], f[i + 1]
        ua, la = sw.states[i], lnCb[i]
        Hf, lf = Ha - fa * (Hb - Ha) / (fb - fa), float(np.interp(Ha - fa * (Hb - Ha) / (fb - fa), H, lnCb))
        if refine:
            H_lin, l_lin = Hf, lf
            H_i, H_j = H[i], H[i + 1]
            u_j, l_j = sw.states[i + 1], lnCb[i + 1]

            def fold_condition(Hx: float):
                t = (Hx - H_i) / (H_j - H_i)  # guess: interpolation between the sweep points
                r, dl = solve_at_distance(P, c, 2 * R - Hx, ua + t * (u_j - ua), la + t * (l_j - la), scale, rtol)
                return -dl, r.lam

            try:
                root = bracketed_root(fold_condition, Ha, Hb, fa=fa, fb=fb, info_a=la, info_b=l_j,
                                      xtol=1e-12 * R, ftol=1e-9 * max(abs(fa), abs(fb)), maxiter=20)
                Hf, lf = root.x, root.info
            except (ConvergenceError, ZeroDivisionError, ValueError):
                Hf, lf = H_lin, l_lin  # keep the interpolated estimate of the sweep
        lo_l, hi_l = sorted((lnCb[i], lnCb[i + 1]))
        if not (H[i] - 1e-12 <= Hf <= H[i + 1] + 1e-12) or not (lo_l - 0.5 <= lf <= hi_l + 0.5):
            continue  # refinement left the bracket: a spurious sign change, not a fold
        folds.append((Hf, math.exp(lf)))
    if len(folds) >= 2:
        (H1, C1), (H2, C2) = folds[0], folds[1]
        lowfold, highfold = ((H1, C1), (H2, C2)) if C1 < C2 else ((H2, C2), (H1, C1))
        return FoldPair(Cs=setup.Cs, Cb_low=lowfold[1], Cb_high=highfold[1], H_low=lowfold[0],
                        H_high=highfold[0], max_slope=fm, H_inflection=Hm, Cb_inflection=Cb_m, sweep=sw,
                        max_residual_norm=float(np.max(sw.residual_norms)))
    return FoldPair(Cs=setup.Cs, Cb_low=None, Cb_high=None, H_low=None, H_high=None, max_slope=fm,
                    H_inflection=Hm, Cb_inflection=Cb_m, sweep=sw,
                    max_residual_norm=float(np.max(sw.residual_norms)))


def maxwell_cb(fp: FoldPair, refine: bool = True) -> float | None:
    """Equal-energy C_b between the flattened and the buckled stable branches.

    On the sweep, the stable segments below the first and above the second fold give
    E_tot(ln C_b); their crossing is bracketed by interpolation on the sweep points and,
    with ``refine``, located by the secant method on free equilibria of both branches
    (Newton at fixed C_b from the nearest sweep state of each branch).
    """
    if fp.Cb_low is None:
        return None
    sw = fp.sweep
    H, lnC, E = sw.H, np.log(sw.Cb), sw.E_tot
    Hlo, Hhi = sorted([fp.H_low, fp.H_high])
    a = H <= Hlo
    b = H >= Hhi
    if a.sum() < 2 or b.sum() < 2:
        return None
    xa, ea = lnC[a], E[a]
    xb, eb = lnC[b], E[b]
    lo, hi = max(xa.min(), xb.min()), min(xa.max(), xb.max())
    if not lo < hi:
        return None
    x = np.linspace(lo, hi, 400)
    ia, ib = np.argsort(xa), np.argsort(xb)
    d = np.interp(x, xa[ia], ea[ia]) - np.interp(x, xb[ib], eb[ib])
    k = np.nonzero(np.sign(d[1:]) != np.sign(d[:-1]))[0]
    if len(k) == 0:
        return None
    j = k[0]
    x0 = x[j] - d[j] * (x[j + 1] - x[j]) / (d[j + 1] - d[j])
    if not refine:
        return float(math.exp(x0))
    # cubic Hermite interpolation with the exact slope dE_tot/d lnC_b = E_b (envelope
    # theorem: at equilibrium only the explicit C_b dependence counts, and E_b is linear
    # in C_b), then the root of the difference by Brent's method
    from scipy.interpolate import CubicHermiteSpline
    from scipy.optimize import brentq

    Eb = sw.E_b
    sa = CubicHermiteSpline(xa[ia], ea[ia], Eb[a][ia])
    sb = CubicHermiteSpline(xb[ib], eb[ib], Eb[b][ib])
    dh = sa(x) - sb(x)
    kh = np.nonzero(np.sign(dh[1:]) != np.sign(dh[:-1]))[0]
    if len(kh) == 0:
        return float(math.exp(x0))
    jh = kh[int(np.argmin(np.abs(kh - j)))]
    return float(math.exp(brentq(lambda t: sa(t) - sb(t), x[jh], x[jh + 1], xtol=1e-12)))


@dataclass
class CuspResult:
    """The critical point where the two folds merge.

    Attributes: N, Cs_c, Cb_c, H_over_R_c, h_over_R_c, H_over_h_c, bending, mapping,
    plus the fold curves ``fold_curve`` (Cs, Cb_low, Cb_high, H_low, H_high, Maxwell Cb).
    """

    N: int
    Cs_c: float
    Cb_c: float
    H_over_R_c: float
    h_over_R_c: float
    H_over_h_c: float
    bending: str
    mapping: str
    fold_curve: list
    converged: bool
    reason: str

    def as_dict(self) -> dict:
        return {"N": self.N, "Cs_c": self.Cs_c, "Cb_c": self.Cb_c, "H_over_R_c": self.H_over_R_c,
                "h_over_R_c": self.h_over_R_c, "H_over_h_c": self.H_over_h_c, "bending": self.bending,
                "mapping": self.mapping, "converged": self.converged, "reason": self.reason,
                "fold_curve": self.fold_curve}


def locate_cusp(setup: ShellSetup, Cs_bracket: tuple[float, float] = (100.0, 900.0), xtol: float = 1e-5,
                H_end_over_R: float = 0.35, n_steps: int = 70, Cb_start: float = 40.0) -> CuspResult:
    """Locate the cusp in (C_s, C_b): the C_s where the largest slope d lnC_b/dH of the
    S-curve vanishes (both folds merge at an inflection with zero slope).

    Two-parameter fold continuation: along C_s the fold pair is recomputed, and the
    function phi(C_s) = max_H d lnC_b/dH (> 0 with a hysteresis loop, < 0 without) is
    solved for phi = 0 by Brent's method in ln C_s.  The inflection point gives
    Cb_c and H_c; h follows from the mapping (docs/mapping.md).

    Raises
    ------
    ConvergenceError
        If phi does not change sign on ``Cs_bracket``.
    """
    curve = []

    def phi(lnCs: float) -> tuple[float, FoldPair]:
        s = setup.with_(Cs=math.exp(lnCs))
        fp = fold_pair(s, H_end_over_R, n_steps, refine=True, Cb_start=Cb_start)
        curve.append({"Cs": s.Cs, "Cb_low": fp.Cb_low, "Cb_high": fp.Cb_high, "H_low": fp.H_low,
                      "H_high": fp.H_high, "maxwell_Cb": maxwell_cb(fp), "max_slope": fp.max_slope,
                      "H_inflection": fp.H_inflection, "Cb_inflection": fp.Cb_inflection,
                      "max_residual_norm": fp.max_residual_norm})
        return fp.max_slope, fp

    a, b = math.log(Cs_bracket[0]), math.log(Cs_bracket[1])
    fa, pa = phi(a)
    fb, pb = phi(b)
    if fa * fb > 0:
        raise ConvergenceError(f"the largest S-curve slope does not change sign on Cs in {Cs_bracket}: "
                               f"{fa:.3g}, {fb:.3g}")
    root = bracketed_root(phi, a, b, fa=fa, fb=fb, info_a=pa, info_b=pb, xtol=xtol, maxiter=40)
    x, fp, converged = root.x, root.info, root.converged
    Cs_c = math.exp(x)
    sc = setup.with_(Cs=Cs_c, Cb=fp.Cb_inflection)
    cc = sc.continuum()
    R = sc.R
    H_c = fp.H_inflection
    curve.sort(key=lambda d: d["Cs"])
    return CuspResult(N=setup.N, Cs_c=Cs_c, Cb_c=fp.Cb_inflection, H_over_R_c=H_c / R, h_over_R_c=cc.h / R,
                      H_over_h_c=H_c / cc.h, bending=setup.bending, mapping=setup.mapping, fold_curve=curve,
                      converged=converged,
                      reason=("ln Cs bracket below xtol" if converged else "iteration limit"))


def fold_curve(setup: ShellSetup, Cs_values, **kw) -> list[dict]:
    """The two fold lines and the Maxwell line in the (C_s, C_b) plane.

    One :func:`fold_pair` per C_s (keyword arguments are passed on); rows with
    ``Cb_low = None`` have no hysteresis loop (below the cusp).
    """
    out = []
    for Cs in Cs_values:
        fp = fold_pair(setup.with_(Cs=float(Cs)), **kw)
        out.append({"Cs": float(Cs), "Cb_low": fp.Cb_low, "Cb_high": fp.Cb_high, "H_low": fp.H_low,
                    "H_high": fp.H_high, "maxwell_Cb": maxwell_cb(fp), "max_slope": fp.max_slope,
                    "max_residual_norm": fp.max_residual_norm})
    return out
