"""Height (pole-distance) control of the shell FEM.

* :func:`reach_buckled` the way onto the buckled branch: pole-distance control at fixed
  constants, released where the reaction force vanishes;
* :func:`pole_distance_sweep` the equilibria at prescribed pole distance with C_b free
  (the S-curve as a graph C_b(H)), the base of fold and cusp location
  (:mod:`fem_shell.bifurcation`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from adhesion_common.errors import ConvergenceError, ParameterError

from .energy import Coefficients
from .equilibrium import Equilibrium, make_equilibrium, observe, solve_equilibrium
from .newton import newton
from .problem import ShellProblem
from .shell_setup import ShellSetup


def pole_vector(setup: ShellSetup) -> np.ndarray:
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
                  rtol: float = 1e-10, flat: Equilibrium | None = None) -> Equilibrium:
    """Reach the buckled (inverted-cap) branch by pole-distance control.

    At fixed constants, the pole distance is prescribed and lowered step by step from
    the flattened equilibrium (a pinching force pair F at the poles is the Lagrange
    multiplier of the constraint); the released (F = 0) equilibria are where F changes
    sign.  The stable one with the largest H is refined as a free equilibrium.

    ``flat`` is the flattened equilibrium to start from (default: Newton from the sphere).

    Raises
    ------
    ConvergenceError
        If no buckled equilibrium is found up to H = H_max_over_R * R.
    """
    if flat is None:
        flat = solve_equilibrium(setup, rtol=rtol)
    if flat.observables["buckled"] and flat.morse_index == 0:
        return flat  # below the lower fold the sphere start buckles by itself
    P = force_problem(setup)
    c = pole_vector(setup)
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
    eq = make_equilibrium(setup, Pb, r.u, setup.Cb, r)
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


def solve_at_distance(P: ShellProblem, c: np.ndarray, D: float, u: np.ndarray, lam: float,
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
    c = pole_vector(setup)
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
            r, dl = solve_at_distance(P, c, 2 * R - H, gu, gl, scale, rtol)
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
