"""Python API of the continuum shell FEM (mirrors the ``fem`` and ``fem-cusp`` CLI).

* :func:`solve_equilibrium` one equilibrium (sphere start by default);
* :func:`solve_branch` a branch in C_b, C_s or eps (pseudo-arclength or natural), with
  observables, Morse index and located folds at every point;
* :func:`reach_buckled` the way onto the buckled branch: pole-distance (height) control
  at fixed constants, released where the reaction force vanishes;
* :func:`pole_distance_sweep` the equilibria at prescribed pole distance with C_b free
  (the S-curve as a graph C_b(H)), the base of fold and cusp location;
* :func:`fold_pair`, :func:`locate_cusp`, :func:`maxwell_cb` the two folds of the
  hysteresis loop, the cusp (critical point) in (C_s, C_b), and the equal-energy C_b.

Every equilibrium carries its residual norm, tolerance, ``converged`` flag and the
Newton stopping reason; non-convergence raises ConvergenceError.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from adhesion_common.errors import ConvergenceError, ParameterError
from adhesion_common.mapping import MAPPING_NAME
from adhesion_common.potential import Z_MIN

from .continuation import Branch, continuation
from .energy import Coefficients
from .newton import lowest_eigenvalues, newton
from .observables import energies, indentation, meridian_self_intersects
from .problem import ShellProblem
from .setup import ShellSetup

#: columns of branch.csv after the parameter column
BRANCH_COLUMNS = ("H1", "H2", "H", "d", "r", "w", "E_s", "E_b", "W", "E_tot", "morse_index", "fold",
                  "newton_iterations", "residual_norm", "converged", "self_intersecting", "min_height")


@dataclass
class Equilibrium:
    """A converged state with its observables.

    Attributes
    ----------
    u : ndarray
        Unknowns (see fem_shell.meridian).
    setup : ShellSetup
    observables : dict
        H1, H2, H, d, r, w, z_c (sigma) and the energies E_s, E_b, W, E_tot (eps).
    morse_index : int
    lowest_eigenvalues : ndarray
    residual_norm, tolerance : float
    converged : bool
    reason : str
    """

    u: np.ndarray
    setup: ShellSetup
    observables: dict
    morse_index: int
    lowest_eigenvalues: np.ndarray
    residual_norm: float
    tolerance: float
    converged: bool
    reason: str
    iterations: int = 0


def sphere_start(setup: ShellSetup) -> np.ndarray:
    """Undeformed sphere with its bottom pole at the potential minimum 2^(2/9) sigma."""
    return setup.meridian().reference_state(Z_MIN)


def observe(setup: ShellSetup, u: np.ndarray, coefficients: Coefficients) -> dict:
    """Observables of SPEC 1.4 and the energies of the state ``u``."""
    model = setup.model()
    obs = indentation(setup.meridian(), u, L0=setup.L0, kappa=coefficients.kappa, bending=setup.bending)
    obs.update(energies(model.assemble(u, coefficients, order=0)))
    obs["self_intersecting"] = meridian_self_intersects(setup.meridian(), u)
    obs["min_height"] = model.min_height(u)
    return obs


def solve_equilibrium(setup: ShellSetup, u0: np.ndarray | None = None, rtol: float = 1e-10) -> Equilibrium:
    """Newton equilibrium of ``setup`` from ``u0`` (default: the sphere at the wall minimum).

    Raises
    ------
    ConvergenceError
        If Newton does not converge.
    """
    P = setup.problem("Cb", log=False)
    u0 = sphere_start(setup) if u0 is None else u0
    r = newton(P, u0, setup.Cb, rtol=rtol)
    eq = _equilibrium(setup, P, r.u, setup.Cb, r)
    _check_attached(eq)
    return eq


def _check_attached(eq: "Equilibrium") -> None:
    """A shell that drifted far from the wall is a spurious 'equilibrium' (forces ~ z^-4)."""
    if eq.observables["z_c"] > 5.0 * Z_MIN:
        raise ConvergenceError(f"the shell detached from the substrate (lowest point at z = "
                               f"{eq.observables['z_c']:.3g} sigma); no adhering equilibrium reached")


def _equilibrium(setup: ShellSetup, P: ShellProblem, u: np.ndarray, lam: float, r) -> Equilibrium:
    g, J = P.residual_jacobian(u, lam)
    return Equilibrium(u=u, setup=setup, observables=observe(setup, u, P.coefficients(lam)),
                       morse_index=P.morse(J), lowest_eigenvalues=lowest_eigenvalues(J, 3),
                       residual_norm=r.residual_norm, tolerance=r.tolerance, converged=r.converged,
                       reason=r.reason, iterations=r.iterations)


# ---------------------------------------------------------------------------- branches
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
        obs = observe(setup, p.u, P.coefficients(p.lam))
        row = {P.name: value, "lam": p.lam}
        row.update({k: obs[k] for k in ("H1", "H2", "H", "d", "r", "w", "E_s", "E_b", "W", "E_tot")})
        row.update(morse_index=p.morse_index, fold="fold" if p.fold else "",
                   newton_iterations=p.iterations, residual_norm=p.residual_norm,
                   converged=p.converged, tangent_lam=p.tangent_lam,
                   self_intersecting=obs["self_intersecting"], min_height=obs["min_height"])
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


# ---------------------------------------------------------------------------- pole-distance control
def _pole_vector(setup: ShellSetup) -> np.ndarray:
    """c with c . u = z_top - z_bottom (the pole-to-pole distance, 2R - H)."""
    m = setup.meridian()
    c = np.zeros(m.ndof)
    c[m.dof(-1, 1)] = 1.0
    c[m.dof(0, 1)] = -1.0
    return c


def force_problem(setup: ShellSetup) -> ShellProblem:
    """Problem whose parameter is a pinching force pair F at the poles (eps/sigma).

    E_ext = F (z_top - z_bottom): F > 0 pushes the poles together.  With the pole
    distance prescribed, F is the reaction of the height control.
    """
    base = setup.coefficients()

    def f(F: float) -> Coefficients:
        a = base.as_array().copy()
        a[5] = F  # force_top
        a[6] = F  # force_bottom
        return Coefficients.from_array(a)

    P = ShellProblem(setup.model(), f, name="force")
    return P


def reach_buckled(setup: ShellSetup, H_max_over_R: float = 0.6, n_steps: int = 120,
                  rtol: float = 1e-10) -> Equilibrium:
    """Reach the buckled (inverted-cap) branch by pole-distance control.

    At fixed constants, the pole distance is prescribed and lowered step by step from
    the flattened equilibrium (a pinching force pair F at the poles is the Lagrange
    multiplier of the constraint); the released (F = 0) equilibria are where F changes
    sign.  The stable one with the largest H is refined as a free equilibrium.

    Raises
    ------
    ConvergenceError
        If no buckled equilibrium is found up to H = H_max_over_R * R.
    """
    flat = solve_equilibrium(setup, rtol=rtol)
    if flat.observables["buckled"] and flat.morse_index == 0:
        return flat  # below the lower fold the sphere start buckles by itself
    P = force_problem(setup)
    c = _pole_vector(setup)
    D0 = float(c @ flat.u)
    R = setup.R
    Ds = D0 - np.linspace(0.0, H_max_over_R * R, n_steps + 1)[1:]
    u, F = flat.u, 0.0
    prev = (u, F)
    found = []
    scale = P.residual_scale(u, 0.0)
    hist = [(D0, 0.0, u)]
    for D in Ds:
        if len(hist) >= 2:
            (D1, F1, u1), (D2, F2, u2) = hist[-2], hist[-1]
            t = (D - D2) / (D2 - D1)
            guess_u, guess_F = u2 + t * (u2 - u1), F2 + t * (F2 - F1)
        else:
            guess_u, guess_F = u, F
        if P.max_step(hist[-1][2], guess_u - hist[-1][2]) < 1.0:
            guess_u, guess_F = hist[-1][2], hist[-1][1]
        r = newton(P, guess_u, guess_F, constraint=(c, 0.0, D), rtol=rtol, raise_on_failure=False, scale=scale)
        if not r.converged:
            break
        hist.append((D, r.lam, r.u))
        if hist[-2][1] < 0 <= r.lam and len(hist) > 2:
            # the reaction crosses zero from below: a stable released equilibrium
            # (pushing further needs a compressive force); the crossing from above
            # before it is the unstable (saddle) equilibrium between the two states
            found.append((hist[-2], hist[-1]))
            break
    if not found:
        raise ConvergenceError(f"no buckled equilibrium found by pole-distance control up to H = {H_max_over_R} R")
    (Da, Fa, ua), (Db, Fb, ub) = found[0]
    t = Fa / (Fa - Fb)
    guess = ua + t * (ub - ua)
    Pb = setup.problem("Cb", log=False)
    r = newton(Pb, guess, setup.Cb, rtol=rtol)
    eq = _equilibrium(setup, Pb, r.u, setup.Cb, r)
    if not eq.observables["buckled"]:
        raise ConvergenceError("pole-distance control released onto an unbuckled state")
    return eq


@dataclass
class PoleSweep:
    """Equilibria at prescribed pole distance with C_b free (the S-curve C_b(H)).

    Arrays along the sweep: ``H`` (sigma), ``Cb``, ``dlnCb_dH`` (1/sigma; zero at folds),
    ``E_tot`` (eps), ``morse_index`` of the free problem, ``states``.
    """

    setup: ShellSetup
    H: np.ndarray
    Cb: np.ndarray
    dlnCb_dH: np.ndarray
    E_tot: np.ndarray
    morse_index: np.ndarray
    states: list
    residual_norms: np.ndarray
    E_b: np.ndarray = None
    reason: str = ""


def _solve_at_distance(P: ShellProblem, c: np.ndarray, D: float, u: np.ndarray, lam: float,
                       scale: float, rtol: float = 1e-10):
    """Newton on R(u, ln Cb) = 0, c.u = D; returns (result, d lnCb / dD)."""
    r = newton(P, u, lam, constraint=(c, 0.0, D), rtol=rtol, scale=scale, maxiter=30)
    b = P.solve(r.J, P.dres_dlam(r.u, r.lam))
    return r, -1.0 / float(c @ b)


def pole_distance_sweep(setup: ShellSetup, H_end_over_R: float = 0.35, n_steps: int = 70,
                        Cb_start: float | None = None, rtol: float = 1e-10) -> PoleSweep:
    """Trace the equilibria as a graph ln C_b(H) at fixed C_s by prescribing H.

    Starts from the free equilibrium at ``Cb_start`` (default ``setup.Cb``) and lowers
    the pole distance in ``n_steps`` equal steps up to H = H_end_over_R * R.  Because H
    grows monotonically along the S-shaped equilibrium curve, this parameterization
    passes both folds without turning: the folds are the zeros of d lnC_b / dH, the
    bordered-system derivative at every point (an extended system for the folds).
    """
    s0 = setup if Cb_start is None else setup.with_(Cb=Cb_start)
    flat = solve_equilibrium(s0, rtol=rtol)
    P = setup.problem("Cb", log=True)
    c = _pole_vector(setup)
    R = setup.R
    D0 = float(c @ flat.u)
    H0 = 2 * R - D0
    # a soft shell may start deeply indented: always sweep at least 0.25 R beyond the start
    H_end = max(H_end_over_R * R, H0 + 0.25 * R)
    dH_max = (H_end - H0) / n_steps
    dH = dH_max / 8.0  # the flattened branch is steep in ln C_b: start gently
    u, lam = flat.u, math.log(s0.Cb)
    scale = P.residual_scale(u, lam)
    out_H, out_l, out_d, out_E, out_m, states, res = [], [], [], [], [], [], []
    out_Eb = []
    H = H0
    k = 0
    lam_floor = math.log(1e-4 * s0.Cb)
    stop_reason = f"reached H = {H_end_over_R} R"
    while True:
        if len(states) >= 2:
            t = (H - out_H[-1]) / (out_H[-1] - out_H[-2])
            gu, gl = states[-1] + t * (states[-1] - states[-2]), out_l[-1] + t * (out_l[-1] - out_l[-2])
            if P.max_step(states[-1], gu - states[-1]) < 1.0:
                gu, gl = states[-1], out_l[-1]
            gl = max(gl, lam_floor - 1.0)
        elif states:
            gu, gl = states[-1], out_l[-1]
        else:
            gu, gl = u, lam
        try:
            r, dl = _solve_at_distance(P, c, 2 * R - H, gu, gl, scale, rtol)
        except (ConvergenceError, ParameterError):
            if not states:
                # the free equilibrium is the constrained solution at H0 (to the free
                # solver's tolerance); use it as the first point of the sweep
                r = newton(P, flat.u, lam, constraint=(c, 0.0, D0), rtol=rtol, scale=scale,
                           maxiter=0, raise_on_failure=False)
                r.converged, r.reason = flat.converged, flat.reason
                r.residual_norm = flat.residual_norm
                b = P.solve(r.J, P.dres_dlam(r.u, r.lam))
                dl = -1.0 / float(c @ b)
            elif dH < 1e-6 * dH_max:
                stop_reason = f"step in H fell below 1e-6 of the nominal step at H = {out_H[-1]:.6g}"
                break
            else:
                H = out_H[-1] + 0.5 * (H - out_H[-1])
                dH *= 0.5
                continue
        g, J = P.residual_jacobian(r.u, r.lam)
        out_H.append(H)
        out_l.append(r.lam)
        out_d.append(-dl)  # d lnCb/dH = - d lnCb/dD
        ob = observe(setup, r.u, P.coefficients(r.lam))
        out_E.append(ob["E_tot"])
        out_Eb.append(ob["E_b"])
        out_m.append(P.morse(J))
        states.append(r.u)
        res.append(r.residual_norm)
        k += 1
        if k % 10 == 9:
            scale = P.residual_scale(r.u, r.lam)
        if H >= H_end - 1e-12 * R:
            break
        if r.lam < lam_floor:
            # C_b -> 0 with H bounded: the membrane alone holds the shell (small N, stiff
            # C_s); the S-curve has left the range of physical C_b
            stop_reason = f"C_b fell below {math.exp(lam_floor):.3g} at H = {H:.6g}"
            break
        # step control: at most ~0.15 change of ln C_b per step, at most dH_max
        if len(out_l) >= 2:
            slope = abs(out_l[-1] - out_l[-2]) / max(out_H[-1] - out_H[-2], 1e-300)
            dH = min(dH_max, 2 * dH, 0.15 / max(slope, 1e-300))
        H = min(H + dH, H_end)
    return PoleSweep(setup=setup, H=np.array(out_H), Cb=np.exp(out_l), dlnCb_dH=np.array(out_d),
                     E_tot=np.array(out_E), morse_index=np.array(out_m), states=states,
                     residual_norms=np.array(res), E_b=np.array(out_Eb), reason=stop_reason)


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

    The zeros of d lnC_b/dH are bracketed on the sweep and refined by the secant method
    on the extended system (R = 0, prescribed H, C_b free), one Newton solve per step.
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
    c = _pole_vector(setup)
    R = setup.R
    scale = P.residual_scale(sw.states[0], math.log(sw.Cb[0]))
    for i in idx:
        Ha, Hb, fa, fb = H[i], H[i + 1], f[i], f[i + 1]
        ua, la = sw.states[i], lnCb[i]
        Hf, lf = Ha - fa * (Hb - Ha) / (fb - fa), float(np.interp(Ha - fa * (Hb - Ha) / (fb - fa), H, lnCb))
        if refine:
            H_lin, l_lin = Hf, lf
            try:
                H_i, H_j = H[i], H[i + 1]
                for _ in range(20):
                    t = (Hf - H_i) / (H_j - H_i)  # guess: interpolation between the sweep points
                    r, dl = _solve_at_distance(P, c, 2 * R - Hf, ua + t * (sw.states[i + 1] - ua),
                                               la + t * (lnCb[i + 1] - la), scale, rtol)
                    fn = -dl
                    lf = r.lam
                    if abs(fn) < 1e-9 * max(abs(fa), abs(fb)) or abs(Hb - Ha) < 1e-12 * R:
                        break
                    # keep the bracket (regula falsi with Illinois halving)
                    if fn * fa > 0:
                        Ha, fa = Hf, fn
                        fb *= 0.5
                    else:
                        Hb, fb = Hf, fn
                        fa *= 0.5
                    Hn = Ha - fa * (Hb - Ha) / (fb - fa)
                    if abs(Hn - Hf) < 1e-13 * R:
                        break
                    Hf = Hn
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
    solved for phi = 0 by the Illinois method in ln C_s.  The inflection point gives
    Cb_c and H_c; h follows from the mapping (SPEC 2.2).

    Raises
    ------
    ConvergenceError
        If phi does not change sign on ``Cs_bracket``.
    """
    curve = []

    def phi(lnCs: float) -> float:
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
    last = 0
    fp = pa if abs(fa) < abs(fb) else pb
    x = a if fp is pa else b
    converged = False
    for _ in range(40):
        x = (a * fb - b * fa) / (fb - fa)
        fx, fp = phi(x)
        if abs(b - a) < xtol or fx == 0.0:
            converged = True
            break
        if fx * fb > 0:
            b, fb = x, fx
            if last == +1:
                fa *= 0.5
            last = +1
        else:
            a, fa = x, fx
            if last == -1:
                fb *= 0.5
            last = -1
        if abs(b - a) < xtol:
            converged = True
            break
    Cs_c = math.exp(x)
    sc = setup.with_(Cs=Cs_c, Cb=fp.Cb_inflection)
    cc = sc.continuum()
    R = sc.R
    H_c = fp.H_inflection
    curve.sort(key=lambda d: d["Cs"])
    return CuspResult(N=setup.N, Cs_c=Cs_c, Cb_c=fp.Cb_inflection, H_over_R_c=H_c / R, h_over_R_c=cc.h / R,
                      H_over_h_c=H_c / cc.h, bending=setup.bending, mapping=MAPPING_NAME, fold_curve=curve,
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


def plot_fold_curve(path, cusp: CuspResult, curve: list[dict]) -> None:
    """C_b of both folds and of the Maxwell point against C_s, with the cusp."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in sorted(curve, key=lambda r: r["Cs"]) if r["Cb_low"] is not None]
    fig, ax = plt.subplots(figsize=(5.5, 4))
    if rows:
        cs = [r["Cs"] for r in rows]
        ax.plot(cs, [r["Cb_low"] for r in rows], "-o", ms=3, label="fold: flattened branch ends")
        ax.plot(cs, [r["Cb_high"] for r in rows], "-o", ms=3, label="fold: buckled branch ends")
        mx = [(r["Cs"], r["maxwell_Cb"]) for r in rows if r["maxwell_Cb"] is not None]
        if mx:
            ax.plot(*zip(*mx), "--", color="k", lw=1, label="Maxwell (equal E_tot)")
    ax.plot([cusp.Cs_c], [cusp.Cb_c], "r*", ms=12, label="cusp (critical point)")
    ax.set_xscale("log")
    ax.set_xlabel("C_s")
    ax.set_ylabel("C_b")
    ax.set_title(f"N={cusp.N}, {cusp.bending}: H/h at the cusp = {cusp.H_over_h_c:.3g}", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
