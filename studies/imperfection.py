"""Imperfection sensitivity of the continuum shell, and the five-fold vertex as an imperfection.

The discrete shell resting on a five-fold vertex carries a built-in imperfection: the
bending prestress of the reference lattice (:mod:`discrete.prestress`) sinks every
disclination into a shallow dimple. This study asks whether the continuum shell with a
stress-free dimple of the same size at its poles (:mod:`fem_shell.imperfection`)
behaves like the lattice on its five-fold vertex.

* :func:`free_dimple` measures the dimple of the free lattice (no wall) around a rest
  site: the radial displacement of the beads against their reference arclength from the
  site, fitted by ``-delta exp(-(s / ell)^2)`` plus a uniform shift.
* :func:`imperfection_study` traces the FEM's transition at one C_s (folds, Maxwell
  point, steepest point) and its cusp against the dimple depth, and solves the FEM with
  the measured five-fold dimple (smeared and bead-sampled adhesion) at the reference
  points and on the transition, beside the lattice.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from adhesion_common.errors import ConvergenceError
from adhesion_common.mapping import effective_thickness

from . import compare as C


def free_dimple(N: int, Cs: float, Cb: float, rest_on: str = "five-fold", L0: float = 0.1,
                fit_angle: float = math.radians(30.0)) -> dict:
    """The prestress dimple of the free lattice around ``rest_on``.

    Parameters
    ----------
    N, Cs, Cb : int, float, float
    rest_on : str
        Rest site (``discrete.sites``); by symmetry its antipode has the same dimple.
    fit_angle : float
        Beads within this polar angle of the site enter the fit (rad); beyond it the
        median displacement is the uniform shift.

    Returns
    -------
    dict
        ``delta`` (inward depth at the site, sigma), ``ell`` (width, sigma), their
        standard errors, ``u_pole`` (the site bead's inward displacement relative to the
        shift), ``shift`` (the median radial displacement far from both poles: the
        baseline of the fit), ``rms_residual`` of the fit (sigma), ``H_free`` (the free shell's H),
        and the minimization's ``converged`` and ``grad_norm``.
    """
    from scipy.optimize import curve_fit

    from discrete.mesh import geodesic_shell
    from discrete.sites import resting_positions

    rec, x = C.discrete_state(N, Cs, Cb, rest_on, adhesion=False, check=False, L0=L0)
    if not rec["converged"]:
        raise ConvergenceError(f"free lattice not converged at N={N}, Cs={Cs:g}, Cb={Cb:g} ({rec['stop_reason']})")
    mesh = geodesic_shell(N, L0)
    x0 = resting_positions(mesh, rest_on)
    c0, c = x0.mean(axis=0), x.mean(axis=0)
    d0, d = x0 - c0, x - c
    rho0, rho = np.linalg.norm(d0, axis=1), np.linalg.norm(d, axis=1)
    theta = np.arctan2(np.hypot(d0[:, 0], d0[:, 1]), -d0[:, 2])   # from the site (at the bottom)
    u = rho - rho0
    far = (theta > 2 * fit_angle) & (theta < math.pi - 2 * fit_angle)
    shift = float(np.median(u[far]))
    s = mesh.R * theta
    near = theta < fit_angle
    ipole = int(np.argmin(theta))
    g0 = max(-(u[ipole] - shift), 1e-9)

    def model(s_, delta, ell):
        # the baseline is the far field's: two parameters, well posed on the few rings near the site
        return -delta * np.exp(-(s_ / ell) ** 2) + shift

    p, cov = curve_fit(model, s[near], u[near], p0=(g0, 2 * L0), maxfev=20000)
    res = u[near] - model(s[near], *p)
    err = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return {"N": N, "Cs": Cs, "Cb": Cb, "rest_on": rest_on, "delta": float(p[0]), "ell": abs(float(p[1])),
            "delta_err": float(err[0]), "ell_err": float(err[1]), "shift": shift,
            "u_pole": float(-(u[ipole] - shift)), "rms_residual": float(np.sqrt(np.mean(res ** 2))),
            "H_free": rec["H"], "h": effective_thickness(Cs, Cb, L0), "converged": rec["converged"],
            "grad_norm": rec["grad_norm"]}


def imperfect_setup(N: int, Cs: float, Cb: float, delta: float, ell: float, *, adhesion: str = "smeared",
                    rest_on: str = "five-fold", n_el: int = 200, mapping: str = "lattice", poles: str = "both"):
    """FEM setup with the pole dimple (delta, ell) and smeared or bead-sampled adhesion."""
    from fem_shell.imperfection import ImperfectBeadSampledSetup, ImperfectSetup

    base = C.fem_setup(N, Cs, Cb, adhesion=adhesion, rest_on=rest_on, n_el=n_el, mapping=mapping)
    kw = {f: getattr(base, f) for f in ("N", "Cs", "Cb", "L0", "eps", "bending", "n_el", "grading",
                                         "shear_penalty", "mapping")}
    if adhesion == "bead-sampled":
        return ImperfectBeadSampledSetup(**kw, bead_s=base.bead_s, site=base.site, delta=delta, ell=ell, poles=poles)
    return ImperfectSetup(**kw, delta=delta, ell=ell, poles=poles)


def _transition_row(setup, label: str, **extra) -> dict:
    t = C.fem_transition(setup)
    t.update(kind="transition", label=label, delta=getattr(setup, "delta", 0.0), ell=getattr(setup, "ell", None),
             **extra)
    return t


def imperfection_study(N: int = 812, Cs: float = 900.0, Cb_dimple: float = 3.3,
                       delta_over_h: Sequence[float] = (0.0, 0.05, 0.2, 0.5, 1.0),
                       cusp_delta_factors: Sequence[float] = (1.0, 3.0),
                       cusp_dimple: tuple = (275.0, 5.7),
                       points: Sequence[tuple] = ((1000.0, 1000.0), (150.0, 9.0), (900.0, 5.0)),
                       n_el: int = 200, cusp_n_el: int = 100, cusp_xtol: float = 1e-3, Cb_start: float = 40.0,
                       log=None) -> dict:
    """The FEM's transition and cusp against the depth of a pole dimple, and the FEM with
    the five-fold vertex's own dimple.

    Parameters
    ----------
    N, Cs : int, float
        Shell and the C_s of the transition scan.
    Cb_dimple : float
        C_b at which the five-fold dimple of the scan is measured (near the lattice's jump
        from the sphere at this C_s: the dimple grows like C_b / C_s).
    delta_over_h : floats
        Dimple depths of the scan, in units of h at (Cs, Cb_dimple); the width is the
        measured five-fold width.
    cusp_delta_factors : floats
        Dimple depths of the cusp scan in units of the five-fold dimple measured at
        ``cusp_dimple`` (C_s, C_b near the lattice's critical point); the perfect shell's
        cusp is the comparison's (critical_points.csv). The bead-sampled cusp is computed
        with the five-fold dimple itself (factor 1).
    cusp_n_el, cusp_xtol : int, float
        Mesh and ln C_s root tolerance of the cusps.
    points : (C_s, C_b) pairs
        Where the indentation H of the FEM with the five-fold dimple of that point is
        compared with the lattice's.

    Returns
    -------
    dict
        ``dimples`` (the measured five-fold dimples), ``rows`` (one per computation: kind
        ``transition``, ``cusp`` or ``indentation``, with delta, ell and the results).
    """
    from fem_shell import api

    say = log or (lambda m: None)
    rows, dimples = [], []
    say(f"five-fold dimple of the free lattice at Cs={Cs:g} Cb={Cb_dimple:g}")
    dim = free_dimple(N, Cs, Cb_dimple)
    dimples.append(dim)
    h = dim["h"]
    ell = dim["ell"]
    for a in delta_over_h:
        say(f"  FEM transition with a dimple delta/h={a:g}")
        rows.append(_transition_row(imperfect_setup(N, Cs, Cb_start, a * h, ell, n_el=n_el),
                                    "smeared", delta_over_h=a, Cs=Cs))
    for label, delta in (("bead-sampled five-fold", 0.0), ("bead-sampled five-fold + five-fold dimple", dim["delta"]),
                         ("five-fold dimple", dim["delta"])):
        adh = "bead-sampled" if label.startswith("bead") else "smeared"
        say(f"  FEM transition: {label}")
        rows.append(_transition_row(imperfect_setup(N, Cs, Cb_start, delta, ell, adhesion=adh, n_el=n_el), label,
                                    delta_over_h=delta / h, Cs=Cs, five_fold_dimple=delta > 0))
    # the cusp against the dimple depth
    say(f"five-fold dimple at the critical point's Cs={cusp_dimple[0]:g} Cb={cusp_dimple[1]:g}")
    dimc = free_dimple(N, *cusp_dimple)
    dimples.append(dimc)
    for fct in cusp_delta_factors:
        for adh in ("smeared", "bead-sampled"):
            if adh == "bead-sampled" and fct != 1.0:
                continue
            S = imperfect_setup(N, 900.0, 40.0, fct * dimc["delta"], dimc["ell"], adhesion=adh, n_el=cusp_n_el)
            say(f"  FEM cusp with {fct:g} x the five-fold dimple ({adh})")
            try:
                c = api.locate_cusp(S, Cs_bracket=(0.35 * 162.4 * N / 812, 3.0 * 162.4 * N / 812), xtol=cusp_xtol)
                rows.append({"kind": "cusp", "label": adh, "delta": S.delta, "ell": S.ell, "dimple_factor": fct,
                             "delta_over_h": S.delta / effective_thickness(c.Cs_c, c.Cb_c, S.L0),
                             "Cs_c": c.Cs_c, "Cb_c": c.Cb_c, "H_over_R_c": c.H_over_R_c, "h_over_R_c": c.h_over_R_c,
                             "H_over_h_c": c.H_over_h_c, "converged": c.converged})
            except ConvergenceError as exc:
                rows.append({"kind": "cusp", "label": adh, "delta": S.delta, "ell": S.ell, "dimple_factor": fct,
                             "converged": False, "stop_reason": str(exc)})
    # the indentation at the reference points with each point's own five-fold dimple
    for Cs_p, Cb_p in points:
        say(f"five-fold dimple and FEM indentation at ({Cs_p:g}, {Cb_p:g})")
        dp = free_dimple(N, Cs_p, Cb_p)
        dimples.append(dp)
        for label, adh, delta in (("smeared", "smeared", 0.0), ("five-fold dimple", "smeared", dp["delta"]),
                                  ("bead-sampled five-fold", "bead-sampled", 0.0),
                                  ("bead-sampled five-fold + five-fold dimple", "bead-sampled", dp["delta"])):
            eq = api.solve_equilibrium(imperfect_setup(N, Cs_p, Cb_p, delta, dp["ell"], adhesion=adh, n_el=n_el))
            rows.append({"kind": "indentation", "label": label, "Cs": Cs_p, "Cb": Cb_p, "delta": delta,
                         "ell": dp["ell"], "delta_over_h": delta / dp["h"], "H": eq.observables["H"],
                         "H_over_R": eq.observables["H"] / C._radius(N), "converged": eq.converged,
                         "grad_norm": eq.residual_norm})
    return {"dimples": dimples, "rows": rows}
