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
