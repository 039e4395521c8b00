"""Why the local-moduli FEM misses the lattice's critical point at N = 812: the lattice's
energies on the FEM's own critical states, and the lattice's own S-curve.

The FEM with the lattice's ring-averaged local moduli and bead-sampled adhesion
(:mod:`fem_shell.lattice_image`) finds its cusp where the S-curve C_b(H) of its equilibria at
prescribed pole distance (:func:`fem_shell.height_control.pole_distance_sweep`) stops having a
fold pair. Two computations put the lattice on the same footing:

* **The lattice's energies on the FEM's path** (:func:`path_energies`, :func:`reduced_cusp`).
  Every state of the FEM's sweep is mapped onto the lattice
  (:func:`studies.compare.lattice_from_meridian`) and its springs', hinges' and wall's
  energies are evaluated without minimization. Along the one-parameter family of shapes u(H)
  the energy ``C_s e_s(H) + C_b e_b(H) + W(H)`` is stationary where
  ``C_b(H) = -(C_s e_s' + W') / e_b'`` (a one-mode Ritz reduction). With the FEM's own
  energies this returns the FEM's S-curve exactly (each u(H) is a free equilibrium at its
  C_b, so the derivative along the family vanishes only there); with the lattice's it is the
  S-curve the lattice's functionals give the continuum's shapes: the cusp moves by what the
  lattice's exact energies (curvature varying on the bond scale, the rim resolved by a few
  bead rings) add to the local forms the FEM carries, and by nothing else.
* **The lattice's own S-curve** (:func:`lattice_scurve`): at each pole distance of the FEM's
  path the lattice is minimized from the mapped FEM state with the pole distance held and C_b
  released (:func:`discrete.pole_control.released_state`), free to relax on the bond scale and
  off the axisymmetric shape. Its fold pair, and the C_s where it vanishes, are the lattice's
  critical point by the FEM's own criterion, independent of the jump and loop extrapolations of
  the reproduction (:func:`studies.transitions.critical_point`).
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from adhesion_common.errors import ParameterError

#: the S-curve's steepest point is looked for in this window of H/R: below it the pole only
#: starts to touch (C_b falls steeply from the sphere's), above it the cap is deep and C_b
#: falls again; the critical states of every N lie at H/R = 0.1-0.25
SLOPE_WINDOW = (0.05, 0.33)
#: the energy parts of :func:`path_energies`, per model
PARTS = ("e_s", "e_b", "W")


def fem_family(N: int, rest_on: str, Cs: float, *, n_el: int = 100, ring_bonds: float = 2.0,
               stretching_moduli: str = "uniform", H_end_over_R: float = 0.35, n_steps: int = 70):
    """The local-moduli FEM's S-curve at ``Cs``: (setup, :class:`~fem_shell.height_control.PoleSweep`).

    The FEM of :func:`studies.compare.fem_critical_point` with ``bending_moduli="lattice-local"``
    and bead-sampled adhesion about ``rest_on``; C_b starts at 40 N/812 as there.
    """
    from fem_shell.height_control import pole_distance_sweep

    from . import compare as C

    Cb_start = 40.0 * N / 812.0
    setup = C.fem_setup(N, Cs, Cb_start, adhesion="bead-sampled", rest_on=rest_on, n_el=n_el,
                        bending_moduli="lattice-local", ring_bonds=ring_bonds, stretching_moduli=stretching_moduli)
    return setup, pole_distance_sweep(setup, H_end_over_R, n_steps, Cb_start=Cb_start)


def path_energies(setup, sweep, rest_on: str, L0: float = 0.1) -> dict:
    """Both models' energies on the FEM's sweep states, per unit constant.

    Returns
    -------
    dict
        ``H`` (sigma), ``Cb`` (the FEM's released C_b), ``R``, ``Cs``; ``lattice`` and ``fem``,
        each with ``e_s`` (E_s / C_s), ``e_b`` (E_b / C_b above the model's own sphere) and
        ``W`` (eps), arrays along the sweep. The lattice's are
        those of the mapped shape (:func:`studies.compare.lattice_from_meridian`), not minimized.
    """
    from discrete.energy import ElasticConstants, energy_terms
    from discrete.mesh import geodesic_shell
    from discrete.sites import resting_positions

    from . import compare as C

    mesh = geodesic_shell(setup.N, L0)
    unit = ElasticConstants(1.0, 1.0)
    e0 = energy_terms(resting_positions(mesh, rest_on), mesh, unit).E_b
    model = setup.model()
    fem_e0 = C.fem_sphere_bending(setup) / setup.Cb
    lat, fem = {k: [] for k in PARTS}, {k: [] for k in PARTS}
    for Cb, u in zip(sweep.Cb, sweep.states):
        t = energy_terms(C.lattice_from_meridian(setup, u, rest_on, L0=L0), mesh, unit)
        for k, v in zip(PARTS, (t.E_s, t.E_b - e0, t.W)):
            lat[k].append(v)
        p = model.assemble(u, setup.coefficients(Cb=float(Cb)), order=0).parts
        for k, v in zip(PARTS, (p["E_s"] / setup.Cs, p["E_b"] / float(Cb) - fem_e0, p["W"])):
            fem[k].append(v)
    return {"N": setup.N, "rest_on": rest_on, "Cs": setup.Cs, "R": setup.R, "H": np.asarray(sweep.H),
            "Cb": np.asarray(sweep.Cb), "lattice": {k: np.asarray(v) for k, v in lat.items()},
            "fem": {k: np.asarray(v) for k, v in fem.items()}}


def reduced_cb(H: np.ndarray, e_s: np.ndarray, e_b: np.ndarray, W: np.ndarray, Cs: float) -> np.ndarray:
    """C_b(H) where ``C_s e_s + C_b e_b + W`` is stationary along the family (derivatives by
    :func:`numpy.gradient` on the sweep's H)."""
    d = lambda y: np.gradient(np.asarray(y, dtype=float), H)  # noqa: E731
    return -(Cs * d(e_s) + d(W)) / d(e_b)


def max_slope(H: np.ndarray, Cb: np.ndarray, R: float, window: tuple[float, float] = SLOPE_WINDOW
              ) -> tuple[float, float, float]:
    """The S-curve's largest d ln C_b / dH (1/sigma) in the ``window`` of H/R, with its H/R and
    C_b: positive iff C_b(H) has a fold pair there (the criterion of
    :func:`fem_shell.bifurcation.locate_cusp`, here by finite differences on the points)."""
    H, Cb = np.asarray(H, dtype=float), np.asarray(Cb, dtype=float)
    m = (H / R >= window[0]) & (H / R <= window[1]) & (Cb > 0)
    if m.sum() < 3:
        raise ParameterError(f"window needs >= 3 S-curve points with H/R in {window}; got {int(m.sum())}")
    slope = np.gradient(np.log(Cb[m]), H[m])
    i = int(np.argmax(slope))
    return float(slope[i]), float(H[m][i] / R), float(Cb[m][i])


def s_curve_folds(H: np.ndarray, Cb: np.ndarray, R: float, window: tuple[float, float] = SLOPE_WINDOW
                  ) -> tuple[float | None, float | None]:
    """The fold pair of an S-curve C_b(H) given on points: the first interior local minimum of
    C_b in the ``window`` of H/R (the flattened branch's end, ``Cb_low``) and the first local
    maximum after it (the buckled branch's end, ``Cb_high``), each refined by the parabola
    through its three points; (None, None) without a fold pair."""
    H, Cb = np.asarray(H, dtype=float), np.asarray(Cb, dtype=float)
    m = np.nonzero((H / R >= window[0]) & (H / R <= window[1]))[0]
    d = np.diff(Cb[m])
    lo = next((k for k in range(1, len(d)) if d[k - 1] < 0 <= d[k]), None)
    hi = None if lo is None else next((k for k in range(lo + 1, len(d)) if d[k - 1] > 0 >= d[k]), None)
    if lo is None or hi is None:
        return None, None

    def vertex(k: int) -> float:
        i = m[k]
        a, b, c = np.polyfit(H[i - 1:i + 2], Cb[i - 1:i + 2], 2)
        return float(c - b * b / (4 * a)) if a != 0 else float(Cb[i])

    return vertex(lo), vertex(hi)


def reduced_cusp(pe: dict, stretching: str = "lattice", bending: str = "lattice", adhesion: str = "lattice",
                 Cs_bracket: tuple[float, float] | None = None,
                 window: tuple[float, float] = SLOPE_WINDOW) -> dict:
    """The C_s where the reduced S-curve (:func:`reduced_cb`) on the FEM's family of
    :func:`path_energies` loses its fold pair, with each energy part taken from ``"lattice"``
    or ``"fem"``.

    With every part the FEM's, this is the family's own cusp to first order in C_s - C_s(family)
    (exact at the family's C_s when that is the FEM's cusp); the parts swapped one by one say
    which of the lattice's energies moves it. Brent's method on the largest slope in ln C_s over
    ``Cs_bracket`` (default 0.5 to 2 times the family's C_s), the slope read in ``window``
    (:func:`max_slope`).

    Returns
    -------
    dict
        ``Cs_c``, ``Cb_c``, ``H_over_R_c`` (None where the slope does not change sign on the
        bracket), and the parts used.
    """
    from scipy.optimize import brentq

    src = {"stretching": stretching, "bending": bending, "adhesion": adhesion}
    for k, v in src.items():
        if v not in ("lattice", "fem"):
            raise ParameterError(f"{k} must be 'lattice' or 'fem'; got {v!r}")
    e_s, e_b, W = pe[stretching]["e_s"], pe[bending]["e_b"], pe[adhesion]["W"]
    H, R = pe["H"], pe["R"]
    lo, hi = Cs_bracket or (0.5 * pe["Cs"], 2.0 * pe["Cs"])

    def phi(lnCs: float) -> float:
        return max_slope(H, reduced_cb(H, e_s, e_b, W, math.exp(lnCs)), R, window)[0]

    out = {"N": pe["N"], "rest_on": pe["rest_on"], "family_Cs": pe["Cs"], **src,
           "Cs_c": None, "Cb_c": None, "H_over_R_c": None}
    if phi(math.log(lo)) * phi(math.log(hi)) > 0:
        return out
    Cs_c = math.exp(brentq(phi, math.log(lo), math.log(hi), xtol=1e-6))
    _, hr, cb = max_slope(H, reduced_cb(H, e_s, e_b, W, Cs_c), R, window)
    out.update(Cs_c=Cs_c, Cb_c=cb, H_over_R_c=hr)
    return out


def reduced_folds(pe: dict, stretching: str = "lattice", bending: str = "lattice", adhesion: str = "lattice",
                  window: tuple[float, float] = (0.0, 1.0)) -> dict:
    """The fold pair (:func:`s_curve_folds`) of the reduced S-curve of :func:`path_energies` at
    the family's own C_s, each energy part from ``"lattice"`` or ``"fem"`` (as :func:`reduced_cusp`)."""
    C_b = reduced_cb(pe["H"], pe[stretching]["e_s"], pe[bending]["e_b"], pe[adhesion]["W"], pe["Cs"])
    lo, hi = s_curve_folds(pe["H"], C_b, pe["R"], window)
    return {"N": pe["N"], "rest_on": pe["rest_on"], "Cs": pe["Cs"], "stretching": stretching, "bending": bending,
            "adhesion": adhesion, "Cb_low": lo, "Cb_high": hi}


def lattice_scurve(setup, sweep, rest_on: str, *, H_over_R: tuple[float, float] = (0.06, 0.3), stride: int = 2,
                   L0: float = 0.1, log=None) -> dict:
    """The lattice's own S-curve at the FEM family's C_s, at the family's pole distances.

    Each point: the FEM state at that pole distance mapped onto the lattice, minimized with the
    pole distance held and C_b released (:func:`discrete.pole_control.released_state`, the FEM's
    C_b as first guess). Every ``stride``-th sweep state with H/R in ``H_over_R``.

    Returns
    -------
    dict
        ``N``, ``rest_on``, ``Cs``, ``R``; arrays ``H`` (sigma, the lattice's 2R - D), ``Cb``,
        ``fem_Cb``, ``force`` (remaining pinching force, eps/sigma), ``grad_norm``,
        ``converged``, ``pole_offset`` (horizontal distance of the bottom bead from the beads'
        centroid, sigma: the state stays on its site and axisymmetric in the mean);
        ``max_slope``, ``H_over_R_max_slope``, ``Cb_max_slope`` (:func:`max_slope`).
    """
    from discrete.mesh import geodesic_shell
    from discrete.pole_control import pole_beads, released_state
    from discrete.sites import resting_positions

    from . import compare as C

    say = log or (lambda m: None)
    mesh = geodesic_shell(setup.N, L0)
    bottom, top = pole_beads(resting_positions(mesh, rest_on))
    R = setup.R
    rows = []
    idx = [i for i in range(0, len(sweep.H), stride) if H_over_R[0] <= sweep.H[i] / R <= H_over_R[1]]
    for i in idx:
        x0 = C.lattice_from_meridian(setup, sweep.states[i], rest_on, L0=L0)
        r = released_state(mesh, setup.Cs, x0, float(sweep.Cb[i]), bottom, top)
        off = float(np.hypot(*(r.x[bottom, :2] - r.x[:, :2].mean(axis=0))))
        rows.append((2.0 * mesh.R - r.D, r.Cb, float(sweep.Cb[i]), r.force, r.grad_norm, r.converged, off))
        say(f"lattice S-curve N={setup.N} {rest_on} Cs={setup.Cs:.4g}: H/R {rows[-1][0] / R:.4f} C_b {r.Cb:.5f} "
            f"(FEM {sweep.Cb[i]:.5f}) |F| {abs(r.force):.1e} {r.stop_reason}")
    A = list(zip(*rows))
    out = {"N": setup.N, "rest_on": rest_on, "Cs": setup.Cs, "R": R}
    for k, v in zip(("H", "Cb", "fem_Cb", "force", "grad_norm", "converged", "pole_offset"), A):
        out[k] = np.asarray(v)
    out["max_slope"], out["H_over_R_max_slope"], out["Cb_max_slope"] = max_slope(out["H"], out["Cb"], R)
    return out


def energy_ratios(pe: dict, H_over_R: Sequence[float]) -> list[dict]:
    """The lattice's bending (above its sphere) and stretching energies over the FEM's on the
    same states of :func:`path_energies`, interpolated to each ``H_over_R``: the part of the
    lattice's energy beyond the local forms the FEM carries (curvature and strain varying on
    the bond scale; for the stretching also the lattice's local stretching moduli when the FEM
    has uniform ones)."""
    h = pe["H"] / pe["R"]
    out = []
    for x in H_over_R:
        lat = {k: float(np.interp(x, h, pe["lattice"][k])) for k in ("e_s", "e_b")}
        fem = {k: float(np.interp(x, h, pe["fem"][k])) for k in ("e_s", "e_b")}
        out.append({"N": pe["N"], "rest_on": pe["rest_on"], "Cs": pe["Cs"], "H_over_R": float(x),
                    "bending_ratio": lat["e_b"] / fem["e_b"], "stretching_ratio": lat["e_s"] / fem["e_s"]})
    return out


#: the reduced cusps of :func:`cusp_resolution_record`: (name, stretching, bending, adhesion)
REDUCTIONS = (("fem", "fem", "fem", "fem"), ("lattice", "lattice", "lattice", "lattice"),
              ("lattice bending", "fem", "lattice", "fem"), ("lattice stretching", "lattice", "fem", "fem"))
#: where :func:`cusp_resolution_record` reads the energy ratios, in units of the critical H:
#: the flattened and the buckled flank of the S-curve about the cusp
FLANKS = (("flattened", 0.6), ("critical", 1.0), ("buckled", 1.6))


def cusp_resolution_record(N: int, rest_on: str, Cs_fem: float, *, lattice_Cs: Sequence[float] = (),
                           n_el: int = 100, ring_bonds: float = 2.0, log=None) -> dict:
    """Everything :mod:`studies.cusp_resolution` says about one local-moduli FEM cusp, as plain data.

    Parameters
    ----------
    N, rest_on
        The lattice and its rest site.
    Cs_fem : float
        The local-moduli FEM's critical C_s (:func:`studies.compare.fem_critical_point` with
        ``bending_moduli="lattice-local"``); the family of :func:`path_energies` is its S-curve there.
    lattice_Cs : sequence of float
        C_s at which the lattice's own S-curve is computed (:func:`lattice_scurve`; 2-5 min each at
        N = 812); their largest slopes bracket the lattice's cusp.
    n_el, ring_bonds
        FEM meridian elements and the moduli's ring width (bond lengths).

    Returns
    -------
    dict
        ``reduced``: one :func:`reduced_cusp` row per :data:`REDUCTIONS` (with ``name``);
        ``ratios``: :func:`energy_ratios` at the :data:`FLANKS` (with ``flank``);
        ``lattice``: per lattice C_s, the largest slope of the lattice's and of the FEM's S-curve,
        their H/R and C_b, the number of points, all converged, the largest remaining force and
        pole offset; ``lattice_Cs_c``: where the lattice's largest slope changes sign
        (interpolated linearly in ln C_s between the bracketing C_s; None without a bracket).
    """
    setup, sweep = fem_family(N, rest_on, Cs_fem, n_el=n_el, ring_bonds=ring_bonds)
    pe = path_energies(setup, sweep, rest_on)
    reduced = [{"name": name, **reduced_cusp(pe, st, be, ad)} for name, st, be, ad in REDUCTIONS]
    Hc = max_slope(sweep.H, sweep.Cb, setup.R)[1]
    ratios = [{"flank": f, **r} for (f, _), r in zip(FLANKS, energy_ratios(pe, [k * Hc for _, k in FLANKS]))]
    lattice = []
    for Cs in lattice_Cs:
        S, sw = fem_family(N, rest_on, float(Cs), n_el=n_el, ring_bonds=ring_bonds)
        lc = lattice_scurve(S, sw, rest_on, log=log)
        fs, fh, fc = max_slope(sw.H, sw.Cb, S.R)
        lattice.append({"Cs": float(Cs), "max_slope": lc["max_slope"], "H_over_R": lc["H_over_R_max_slope"],
                        "Cb": lc["Cb_max_slope"], "fem_max_slope": fs, "fem_H_over_R": fh, "fem_Cb": fc,
                        "points": int(len(lc["H"])), "converged": bool(np.all(lc["converged"])),
                        "max_force": float(np.max(np.abs(lc["force"]))),
                        "max_pole_offset": float(np.max(lc["pole_offset"]))})
    lattice.sort(key=lambda r: r["Cs"])
    Cs_c = None
    for a, b in zip(lattice, lattice[1:]):
        if a["max_slope"] < 0 <= b["max_slope"]:
            t = -a["max_slope"] / (b["max_slope"] - a["max_slope"])
            Cs_c = float(math.exp(math.log(a["Cs"]) + t * (math.log(b["Cs"]) - math.log(a["Cs"]))))
            break
    return {"N": N, "rest_on": rest_on, "Cs_fem": float(Cs_fem), "n_el": n_el, "ring_bonds": ring_bonds,
            "reduced": reduced, "ratios": ratios, "lattice": lattice, "lattice_Cs_c": Cs_c}
