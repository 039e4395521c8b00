"""Continuum-limit rescaling of the discrete shell: refine the mesh at FIXED radius.

Refining the geodesic mesh at fixed L0 grows the shell (R ~ L0 N^(1/2)). The continuum
limit instead keeps the shell (R, Yh, kappa, adhesion energy per reference area) fixed
and shrinks the lattice:

* ``L0 ~ N^(-1/2)``: ``L0 = R / R_unit(N)`` with R_unit the radius of the N-bead
  geodesic sphere of unit mean bond length;
* ``C_s ~ L0^2`` so that ``Yh = yh_factor C_s / L0^2`` stays fixed;
* ``C_b`` fixed so that ``kappa = kappa_factor C_b`` stays fixed;
* ``eps_bead ~ 1/N`` so that the bead density times the well depth,
  ``N eps_bead / (4 pi R^2)``, stays fixed (the wall's range sigma is not rescaled:
  the potential's shape in z is the same, only its depth per bead).

Under the ``lattice`` mapping these are exact power laws; under ``measured`` the
coefficients depend weakly on N and :func:`rescaled_spec` inverts the mapping at each N,
so that the continuum constants stay fixed exactly.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path

from adhesion_common.errors import ConvergenceError, ParameterError, check_positive_finite
from adhesion_common.mapping import DEFAULT_MAPPING, continuum_to_discrete, discrete_to_continuum
from adhesion_common.geodesic import DEFAULT_L0, geodesic_radius


@dataclass(frozen=True)
class RescaledSpec:
    """Discrete parameters of the N-bead shell that has the reference shell's continuum
    constants: ``N``, ``L0`` (sigma), ``Cs``, ``Cb`` (eps), ``eps`` (well depth per bead,
    in units of the reference well depth), ``R`` (sigma), ``mapping``."""

    N: int
    L0: float
    Cs: float
    Cb: float
    eps: float
    R: float
    mapping: str

    def as_dict(self) -> dict:
        return asdict(self)


def rescaled_spec(N: int, Cs_ref: float, Cb_ref: float, N_ref: int = 812, L0_ref: float = DEFAULT_L0,
                  eps_ref: float = 1.0, mapping: str = DEFAULT_MAPPING) -> RescaledSpec:
    """The N-bead discrete shell with the same R, Yh, kappa and adhesion per area as the
    reference shell (N_ref, L0_ref, Cs_ref, Cb_ref, eps_ref).

    Parameters
    ----------
    N, N_ref : int
        Bead numbers 10 * 3**k + 2.
    Cs_ref, Cb_ref : float
        Discrete constants of the reference shell (eps).
    L0_ref : float
        Mean bond length of the reference shell (sigma).
    eps_ref : float
        Well-depth scale per bead of the reference shell.
    mapping : str
        Mapping whose continuum constants are held fixed.
    """
    eps_ref = check_positive_finite("eps_ref", eps_ref)
    R = geodesic_radius(N_ref, L0_ref)
    ref = discrete_to_continuum(Cs_ref, Cb_ref, L0_ref, N=N_ref, R=R, mapping=mapping)
    L0 = R / geodesic_radius(N, 1.0)
    Cs, Cb = continuum_to_discrete(ref.Yh, ref.kappa, L0, N=N, mapping=mapping)
    return RescaledSpec(N=int(N), L0=L0, Cs=Cs, Cb=Cb, eps=eps_ref * N_ref / N, R=geodesic_radius(N, L0),
                        mapping=ref.mapping)


def rescaling_exponents() -> dict:
    """The power laws of the rescaling in N (lattice mapping): L0, Cs, Cb, eps."""
    return {"L0": -0.5, "Cs": -1.0, "Cb": 0.0, "eps": -1.0}


def sphere_energies_per_area(spec: RescaledSpec, strain: float = 1e-3) -> dict:
    """Energies per reference area (eps/sigma^2) of the undeformed discrete sphere of
    ``spec``: its bending energy, the stretching energy of a uniform inflation by
    ``strain``, and the wall energy of the sphere resting on its bottom vertex at the
    potential minimum (per-bead depth ``spec.eps``)."""
    import numpy as np

    from discrete.energy import adhesion_energy, bending_energy, stretching_energy
    from discrete.mesh import geodesic_shell, initial_positions

    m = geodesic_shell(spec.N, spec.L0)
    A = 4.0 * math.pi * m.R**2
    x = np.asarray(m.positions)
    return {
        "E_b": bending_energy(x, m.faces, m.hinges, spec.Cb) / A,
        "E_s_inflated": stretching_energy(x * (1.0 + strain), m.edges, m.rest_lengths, spec.Cs) / A,
        "W": spec.eps * adhesion_energy(initial_positions(m)) / A,
    }


#: columns of continuum_limit.csv
CONTINUUM_COLUMNS = ("N", "L0", "R", "Cs_ref", "Cb_ref", "Cs", "Cb", "rest_on", "model", "variant", "mapping",
                     "H", "H_over_R", "d", "E_s", "E_b", "W", "converged", "stop_reason", "grad_norm",
                     "pole_offset", "on_site", "local_bond_over_L0", "local_density_ratio", "iterations", "seconds")
#: what the full comparison computes: the FEM at every N, the lattice where affordable
CONTINUUM_DEFAULTS = {
    "N_values": (812, 2432, 7292, 21872),
    "rest_sites": ("six-fold", "five-fold"),
    "points": ((900.0, 5.0), (150.0, 9.0), (1000.0, 1000.0)),
    "discrete_max_N": 812,
    # the lattice at every point on both sites at N = 812 and 2432 (but the five-fold
    # (1000, 1000) at 2432, whose prestress-free relaxation takes longer than the rest
    # together), and at (900, 5) and (150, 9) at N = 7292 and 21872 (minutes per state at
    # 21872; None: every point up to discrete_max_N); the prestress-free lattice up to
    # no_prestress_max_N
    "discrete": [(N, s, Cs, Cb) for N in (812, 2432) for s in ("six-fold", "five-fold")
                 for Cs, Cb in ((900.0, 5.0), (150.0, 9.0), (1000.0, 1000.0))
                 if (N, s, Cs) != (2432, "five-fold", 1000.0)]
    + [(N, s, Cs, Cb) for N in (7292, 21872) for s in ("six-fold", "five-fold")
       for Cs, Cb in ((900.0, 5.0), (150.0, 9.0))],
    "no_prestress_max_N": 2432,
    "n_el": 200,
    # the lattice's stretching of the FEM's flattened shape (stretched_image_indentation), by
    # refinement parity, at the points of discrete rows and to an N beyond the minimizer's reach
    "parity_N_values": (812, 2432, 7292, 21872, 65612),
    "parity_points": ((900.0, 5.0), (150.0, 9.0)),
    # the lattice itself minimized with C_s divided by that ratio (parity_scaled_lattice), at the
    # parity points on both sites, and without its prestress up to no_prestress_max_N
    "parity_lattice_N_values": (812, 2432, 7292, 21872),
    # the bead-sampled FEM built up one local modulus at a time (local_moduli_shares) at the
    # parity points, rings this many bonds wide, d also at these contact tolerances (sigma:
    # 0.1 L0 at N = 812 and at 21872)
    "share_N_values": (812, 2432, 7292, 21872),
    "share_ring_bonds": (1.0, 2.0, 4.0),
    "share_tols": (0.01, 0.00193),
}

#: the transition at fixed R (:func:`continuum_transition`): the lattice's chained sweeps on
#: a 0.2 grid in the reference C_b (0.4 at N >= coarse_from_N, where a state costs minutes),
#: at the (N, rest site) pairs of ``discrete``; the FEM at every N and site
TRANSITION_DEFAULTS = {
    "Cs_ref": (900.0,),
    "N_values": (812, 2432, 7292, 21872),
    "rest_sites": ("five-fold", "six-fold"),
    "Cb_down": (6.0, 5.0, 4.6, 4.2, 3.8, 3.6, 3.4, 3.2, 3.0, 2.8, 2.6, 2.4, 2.2, 2.0, 1.8, 1.6, 1.4, 1.2),
    "Cb_up": tuple(round(1.4 + 0.2 * k, 2) for k in range(21)),
    "coarse_from_N": 7292,
    # per rest site: around each site's jump (five-fold near 3.1-3.3, six-fold near 1.5)
    "Cb_down_coarse": {"five-fold": (6.0, 4.6, 4.0, 3.6, 3.4, 3.2, 3.0, 2.8, 2.4, 2.0),
                       "six-fold": (6.0, 4.0, 3.0, 2.4, 2.0, 1.8, 1.6, 1.4, 1.2)},
    "Cb_up_coarse": {"five-fold": (2.4, 2.8, 3.2, 3.6, 3.8, 4.0, 4.2, 4.4, 4.6, 4.8, 5.0),
                     "six-fold": (1.4, 2.0, 2.4, 2.8, 3.2, 3.4, 3.6, 3.8, 4.0, 4.2, 4.4, 4.6, 4.8)},
    "discrete": ((812, "five-fold"), (812, "six-fold"), (2432, "five-fold"), (2432, "six-fold"),
                 (7292, "five-fold"), (7292, "six-fold"), (21872, "five-fold"), (21872, "six-fold")),
    # the lattice's minimizer where it is not the default: at fixed R the preconditioned
    # L-BFGS reaches the default's states about ten times faster from N = 7292 on
    # (docs/performance.md, seventh round)
    "lattice_methods": {21872: "lbfgs-pre"},
    "n_el": 200,
    # one deformation under both functionals (continuum_shape_energies) at (C_s, C_b) on the
    # FEM's buckled branch near its end, at these N, and the transition they predict
    "shape_points": ((900.0, 3.7, (812, 2432, 7292)), (500.0, 4.4, (812,)), (300.0, 4.9, (812,))),
    # the same deformation under the lattice's local curvature forms (local_form_energies), at
    # the first shape point, to an N beyond the minimizer's reach; and the rings of
    # polar angle (degrees) in which the local moduli are tabulated
    "form_N_values": (812, 2432, 7292, 21872),
    # the FEM with the lattice's local moduli (local_moduli_transition) at those N, with the
    # moduli averaged over rings this many bond lengths wide
    "local_moduli_ring_bonds": (1.0, 2.0, 4.0),
    "ring_edges_deg": (0.0, 8.0, 16.0, 24.0, 32.0, 40.0),
    # how the flattened branch ends (flattened_branch_end): chains of reference C_b down to
    # past each site's fold, fine near it, at these N, and the FEM with the local bending and
    # stretching moduli (rings of the second width above) beside it
    "flattened_end_N_values": (812, 2432, 7292, 21872),
    # (each chain starts from the sphere above the hysteresis loop, where the sphere can only
    # flatten: from inside the loop it may reach either branch)
    "flattened_end_Cb": {"five-fold": (6.0, 4.6, 4.0, 3.6, 3.4, 3.3, 3.28, 3.26, 3.2, 3.15, 3.1, 3.05, 3.03, 3.0,
                                       2.95, 2.9),
                         "six-fold": (6.0, 4.0, 3.0, 2.4, 1.8, 1.7, 1.65, 1.62, 1.6, 1.59, 1.58, 1.55, 1.5, 1.45,
                                      1.44, 1.43, 1.425, 1.42, 1.415, 1.41, 1.4)},
    # how the buckled branch ends going back up (buckled_branch_end), at these N and sites:
    # the chain down to the buckled branch (the transition's coarse down-sweep) and the chain up,
    # fine near the end (the six-fold vertex's buckled state rolls onto a five-fold vertex)
    "buckled_end_N_values": (812, 2432, 7292, 21872),
    "buckled_end_sites": ("five-fold",),
    "buckled_end_Cb": {"five-fold": ((6.0, 4.6, 4.0, 3.6, 3.4, 3.2, 3.0, 2.8, 2.4),
                                     (2.8, 3.2, 3.6, 3.8, 4.0, 4.2, 4.3, 4.4, 4.44, 4.48, 4.5, 4.52, 4.54, 4.56,
                                      4.58, 4.6, 4.62, 4.64, 4.66, 4.68, 4.7, 4.72, 4.75, 4.8, 4.9, 5.0))},
}
TRANSITION_COLUMNS = ("N", "L0", "R", "rest_on", "Cs_ref", "model", "variant", "Cb_low", "Cb_low_err", "Cb_high",
                      "Cb_high_err", "maxwell_Cb", "Cb_inflection", "Cb_inflection_err", "left_site_down",
                      "left_site_up", "all_converged", "method")


def code_units(spec: RescaledSpec) -> tuple[float, float]:
    """(C_s, C_b) of ``spec`` in units of its own per-bead well depth, the discrete model's
    energy unit: C_s unchanged from the reference, C_b times N / N_ref."""
    return spec.Cs / spec.eps, spec.Cb / spec.eps


def local_lattice(N: int, L0: float, rest_on: str, radius_in_R: float = 0.4) -> dict:
    """The lattice around a rest site: mean bond length of the bonds within
    ``radius_in_R`` R (arclength) of the site over the mean bond length, and the number of
    beads there over the smeared count N A_cap / (4 pi R^2) (1 = the continuum's density)."""
    import numpy as np

    from discrete.mesh import geodesic_shell
    from discrete.sites import resting_positions
    from fem_shell.bead_adhesion import bead_arclengths

    m = geodesic_shell(N, L0)
    x = resting_positions(m, rest_on)
    theta = bead_arclengths(x, 1.0)
    t0 = radius_in_R
    edges = np.asarray(m.edges)
    mid = 0.5 * (theta[edges[:, 0]] + theta[edges[:, 1]])
    bl = np.asarray(m.rest_lengths)
    near = mid < t0
    n_in = int(np.sum(theta < t0))
    expected = N * (1.0 - math.cos(t0)) / 2.0
    return {"local_bond_over_L0": float(bl[near].mean() / bl.mean()), "local_density_ratio": n_in / expected}


def continuum_limit_rows(N: int, rest_on: str, Cs_ref: float, Cb_ref: float, *, N_ref: int = 812,
                         discrete: bool = True, prestress_free: bool = True, n_el: int = 200,
                         log=None) -> list[dict]:
    """One continuum-limit point: the N-bead shell with the reference shell's R, Yh,
    kappa and adhesion per area (:func:`rescaled_spec`, lattice mapping), resting on
    ``rest_on``, from the FEM (smeared adhesion under the ``lattice`` and ``measured``
    mappings, and bead-sampled on the rest site) and, with ``discrete``, from the lattice
    (as published and, with ``prestress_free``, without its reference prestress: that
    diagnostic energy runs the uncompiled minimizer, minutes per state from N = 2432).

    The FEM at fixed continuum constants is the same shell for every N (its H is
    invariant); the ``measured`` FEM carries the N-bead lattice's actual constants, and the
    bead-sampled FEM its adhesion at the beads' positions, the two ways the lattice
    differs from its continuum image before its elasticity is involved.
    """
    import time

    from . import compare as C

    say = log or (lambda m: None)
    spec = rescaled_spec(N, Cs_ref, Cb_ref, N_ref=N_ref)
    Cs, Cb = code_units(spec)
    base = {"N": N, "L0": spec.L0, "R": spec.R, "Cs_ref": Cs_ref, "Cb_ref": Cb_ref, "Cs": Cs, "Cb": Cb,
            "rest_on": rest_on, **local_lattice(N, spec.L0, rest_on)}
    rows = []
    for variant, adhesion, mapping in (("fem", "smeared", "lattice"), ("fem", "smeared", "measured"),
                                       ("fem-bead-sampled", "bead-sampled", "lattice")):
        t0 = time.perf_counter()
        say(f"continuum limit N={N} {rest_on} ({Cs_ref:g}, {Cb_ref:g}): {variant} {mapping}")
        eq = C.fem_state(C.fem_setup(N, Cs, Cb, adhesion=adhesion, rest_on=rest_on, n_el=n_el, L0=spec.L0,
                                     mapping=mapping))
        o = eq.observables
        rows.append({**base, "model": "fem", "variant": variant, "mapping": mapping, "H": o["H"],
                     "H_over_R": o["H"] / spec.R, "d": o.get("d"), "E_s": o["E_s"], "E_b": o["E_b"], "W": o["W"],
                     "converged": eq.converged, "stop_reason": eq.reason, "grad_norm": eq.residual_norm,
                     "seconds": time.perf_counter() - t0})
    if discrete:
        for prestress in ((True, False) if prestress_free else (True,)):
            t0 = time.perf_counter()
            variant = "discrete" if prestress else "discrete-no-prestress"
            say(f"continuum limit N={N} {rest_on} ({Cs_ref:g}, {Cb_ref:g}): {variant}")
            rec, _ = C.discrete_state(N, Cs, Cb, rest_on, L0=spec.L0, prestress=prestress, check=False)
            rows.append({**base, "model": "discrete", "variant": variant, "mapping": "", "H": rec["H"],
                         "H_over_R": rec["H"] / spec.R, "d": rec.get("d"), "E_s": rec.get("E_s"),
                         "E_b": rec.get("E_b"), "W": rec.get("W"), "converged": rec["converged"],
                         "stop_reason": rec["stop_reason"], "grad_norm": rec["grad_norm"],
                         "pole_offset": rec.get("pole_offset"), "on_site": rec.get("on_site"),
                         "iterations": rec.get("iterations"), "seconds": time.perf_counter() - t0})
    return rows


def guard_rest_site(row: dict, Cb_down: Sequence[float], on_site_down: Sequence[bool | None],
                    Cb_up: Sequence[float], on_site_up: Sequence[bool | None]) -> dict:
    """Drop a branch end that the lattice reached only after rolling off its rest site.

    ``row`` holds ``Cb_low`` (end of the sweep down ``Cb_down``) and ``Cb_high`` (end of
    the sweep up ``Cb_up``); ``on_site_*`` say whether each state still rests on the start
    site. Sets ``left_site_down`` / ``left_site_up`` to the first C_b off the site (None:
    it stayed) and the end, with its error, to None when the branch left the site before
    it ended: that end belongs to another site. Returns ``row``.
    """
    for key, cbs, on, end in (("down", Cb_down, on_site_down, "Cb_low"), ("up", Cb_up, on_site_up, "Cb_high")):
        off = next((c for c, o in zip(cbs, on) if o is False), None)
        row[f"left_site_{key}"] = off
        v = row.get(end)
        if off is not None and v is not None and (off < v if key == "up" else off > v):
            row[end] = row[f"{end}_err"] = None
    return row


def continuum_transition(N: int, rest_on: str, Cs_ref: float, Cb_down_ref: Sequence[float],
                         Cb_up_ref: Sequence[float], *, N_ref: int = 812, n_el: int = 200,
                         Cb_start_ref: float = 40.0, discrete: bool = True, log=None,
                         method: str = "lbfgs-jit") -> tuple[list[dict], list[dict]]:
    """The buckling transition of the N-bead shell with the reference shell's R, Yh, kappa
    and adhesion per area (:func:`rescaled_spec`), from both models, in the reference
    shell's C_b.

    The lattice: chained pole-balanced sweeps down ``Cb_down_ref`` from the sphere resting
    on ``rest_on`` and back up ``Cb_up_ref`` (:func:`studies.compare.chained_sweep`), the
    branch ends by :func:`studies.compare.jump_points`. The FEM: the folds, Maxwell point
    and steepest point (:func:`studies.compare.fem_transition`) with smeared adhesion (the
    same continuum shell at every N: its folds in reference units must not move with N)
    and with the adhesion sampled at the N-bead lattice's beads around ``rest_on``.

    Parameters
    ----------
    N, N_ref : int
        Bead numbers 10 * 3**k + 2 of the shell and of the reference shell.
    rest_on : {"five-fold", "six-fold", "face"}
        The site under the pole.
    Cs_ref : float
        Reference spring constant (eps_ref).
    Cb_down_ref, Cb_up_ref : sequences of float
        The sweeps' C_b values in reference units (eps_ref).
    n_el : int
        FEM meridian elements.
    Cb_start_ref : float
        Where the FEM's continuation starts (reference units).
    discrete : bool
        False computes the FEM only.
    method : str
        Minimizer of the lattice's chained states (:func:`studies.compare.discrete_state`);
        ``"lbfgs-pre"`` is about nine times faster than the default at N = 7292 from the
        sphere at fixed R, with the same state (docs/performance.md, seventh round).

    Returns
    -------
    summary : list of dict
        One row per variant (``fem``, ``fem-bead-sampled``, ``discrete``) with N, L0,
        rest_on, Cs_ref and ``Cb_low``, ``Cb_high``, ``maxwell_Cb``, ``Cb_inflection`` (and
        the lattice's ``*_err``) in reference units, plus ``all_converged``; for the lattice
        also ``left_site_down`` / ``left_site_up``, the first C_b at which that sweep's state
        no longer rests on ``rest_on`` (None: it stayed), and a branch end reached only after
        its branch left the site is None.
    states : list of dict
        Every lattice state of the sweeps: N, rest_on, branch (down | up), Cb_ref, H_over_R,
        r, w, regime, E_tot (code units), converged, grad_norm, pole_offset, on_site and
        ``method``, the minimizer that ran; the lattice's summary row lists them (comma-separated).
    """
    from . import compare as C

    say = log or (lambda m: None)
    spec = rescaled_spec(N, Cs_ref, 1.0, N_ref=N_ref)
    Cs, per_ref = code_units(spec)   # per_ref: C_b in code units per unit of reference C_b
    base = {"N": N, "L0": spec.L0, "R": spec.R, "rest_on": rest_on, "Cs_ref": Cs_ref}
    ref_keys = ("Cb_low", "Cb_high", "maxwell_Cb", "Cb_inflection")
    summary = []
    for adhesion in ("smeared", "bead-sampled"):
        say(f"continuum transition N={N} {rest_on} Cs_ref={Cs_ref:g}: FEM {adhesion}")
        ft = C.fem_transition(C.fem_setup(N, Cs, Cb_start_ref * per_ref, adhesion=adhesion, rest_on=rest_on,
                                          n_el=n_el, L0=spec.L0), Cb_start=Cb_start_ref * per_ref)
        row = {**base, "model": "fem", "variant": ft["variant"], "all_converged": True,
               "max_residual_norm": ft.get("max_residual_norm")}
        for k in ref_keys:
            row[k] = None if ft.get(k) is None else ft[k] / per_ref
        summary.append(row)
    states: list[dict] = []
    if discrete:
        say(f"continuum transition N={N} {rest_on} Cs_ref={Cs_ref:g}: lattice, {len(Cb_down_ref)} + "
            f"{len(Cb_up_ref)} states")
        down, x = C.chained_sweep(N, Cs, [c * per_ref for c in Cb_down_ref], rest_on, L0=spec.L0, method=method)
        up, _ = C.chained_sweep(N, Cs, [c * per_ref for c in Cb_up_ref], rest_on, L0=spec.L0, init=x,
                                method=method)
        for branch, recs in (("down", down), ("up", up)):
            for r in recs:
                states.append({**base, "branch": branch, "Cb_ref": r["Cb"] / per_ref, "H_over_R": r["H"] / spec.R,
                               "r": r.get("r"), "w": r.get("w"), "regime": r.get("regime"), "E_tot": r.get("E_tot"),
                               "converged": r["converged"], "grad_norm": r["grad_norm"],
                               "pole_offset": r.get("pole_offset"), "on_site": r.get("on_site"),
                               "method": r.get("method")})
        jp = C.jump_points(down, up)
        ci, ci_err = C.inflection_point(down)
        ran = sorted({str(r.get("method")) for r in down + up})
        row = {**base, "model": "discrete", "variant": "discrete", "maxwell_Cb": None,
               "all_converged": all(r["converged"] for r in down + up), "method": ",".join(ran)}
        for k, v in (*jp.items(), ("Cb_inflection", ci), ("Cb_inflection_err", ci_err)):
            row[k] = None if v is None else v / per_ref
        summary.append(guard_rest_site(row, [r["Cb"] / per_ref for r in down], [r.get("on_site") for r in down],
                                       [r["Cb"] / per_ref for r in up], [r.get("on_site") for r in up]))
    return summary, states


#: arclengths from the rest site (units of R) at which :func:`continuum_shape_energies`
#: reports the lattice's cumulative bending energy: pole, inverted cap, ridge, beyond
PROFILE_S_OVER_R = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0, 1.5, math.pi)


@lru_cache(maxsize=8)
def _smeared_fem_state(N: int, Cs_ref: float, Cb_ref: float, N_ref: int, n_el: int, state: str):
    """The smeared FEM's equilibrium at the reference shell's point in the N-bead shell's
    units: (spec, C_s, C_b, equilibrium). It does not depend on the rest site, so the
    lattice's functionals on both sites (:func:`continuum_shape_energies`,
    :func:`local_form_energies`) share one solve; callers only read it."""
    from . import compare as C

    spec = rescaled_spec(N, Cs_ref, Cb_ref, N_ref=N_ref)
    Cs, Cb = code_units(spec)
    return spec, Cs, Cb, C.fem_state(C.fem_setup(N, Cs, Cb, n_el=n_el, L0=spec.L0), state)


def continuum_shape_energies(N: int, rest_on: str, Cs_ref: float, Cb_ref: float, *, N_ref: int = 812,
                             n_el: int = 200, state: str = "buckled") -> dict:
    """The same shape under both energy functionals: the FEM's equilibrium at the reference
    shell's continuum constants (smeared adhesion), mapped onto the N-bead lattice resting on
    ``rest_on`` (:func:`studies.compare.lattice_from_meridian`: every bead at the meridian
    point of its reference arclength), and its bending and stretching energies evaluated by
    the lattice's springs and hinges and by the FEM.

    No minimization: the difference is that of the two functionals on one deformation, so a
    lattice whose bending energy of the FEM's inverted cap is a fraction f of the
    continuum's behaves, to that extent, as the continuum with kappa times f (its buckled
    branch then ends at the continuum's C_b divided by f).

    Parameters
    ----------
    N, N_ref, rest_on, Cs_ref, Cb_ref
        As :func:`continuum_limit_rows`.
    n_el : int
        FEM meridian elements.
    state : {"buckled", "sphere"}
        The FEM branch: ``"buckled"`` (:func:`fem_shell.api.reach_buckled`) or the state
        reached from the sphere.

    Returns
    -------
    dict
        N, L0, rest_on, Cb_ref, state, H_over_R; ``fem_dE_b`` (E_b - E_b of the sphere),
        ``fem_E_s``, ``lattice_dE_b``, ``lattice_E_s`` and their ratios
        ``bending_ratio``, ``stretching_ratio`` (lattice / FEM); ``profile_s_over_R`` and
        ``lattice_dE_b_within`` and ``fem_dE_b_within``, each model's bending energy above
        the sphere's within each of these arclengths from the pole (the lattice: over the
        hinges whose mean polar angle is below it). Energies in the reference shell's eps.
    """
    import numpy as np

    from discrete.energy import ElasticConstants, energy_terms, hinge_bending_energies
    from discrete.mesh import geodesic_shell
    from discrete.sites import resting_positions
    from fem_shell.bead_adhesion import bead_arclengths

    from . import compare as C

    spec, Cs, Cb, eq = _smeared_fem_state(N, Cs_ref, Cb_ref, N_ref, n_el, state)
    o = eq.observables
    mesh = geodesic_shell(N, spec.L0)
    x_ref = resting_positions(mesh, rest_on)
    x = C.lattice_from_meridian(eq.setup, eq.u, rest_on, L0=spec.L0)
    k = ElasticConstants(Cs, Cb)
    t, t0 = energy_terms(x, mesh, k), energy_terms(x_ref, mesh, k)
    faces, hinges = np.asarray(mesh.faces), np.asarray(mesh.hinges)
    de = hinge_bending_energies(x, faces, hinges, Cb) - hinge_bending_energies(x_ref, faces, hinges, Cb)
    face_polar = bead_arclengths(x_ref, 1.0)[faces].mean(axis=1)
    hinge_polar = 0.5 * (face_polar[hinges[:, 0]] + face_polar[hinges[:, 1]])
    fem_dEb = (o["E_b"] - C.fem_sphere_bending(eq.setup)) * spec.eps
    fem_within = _fem_bending_within(eq.setup, eq.u, np.asarray(PROFILE_S_OVER_R) * spec.R)
    lat_dEb = (t.E_b - t0.E_b) * spec.eps
    return {"N": N, "L0": spec.L0, "rest_on": rest_on, "Cs_ref": Cs_ref, "Cb_ref": Cb_ref, "state": state,
            "H_over_R": o["H"] / spec.R, "converged": eq.converged, "fem_dE_b": fem_dEb,
            "fem_E_s": o["E_s"] * spec.eps, "lattice_dE_b": lat_dEb, "lattice_E_s": t.E_s * spec.eps,
            "bending_ratio": lat_dEb / fem_dEb, "stretching_ratio": t.E_s / o["E_s"],
            "profile_s_over_R": list(PROFILE_S_OVER_R),
            "lattice_dE_b_within": [float(de[hinge_polar < a].sum() * spec.eps) for a in PROFILE_S_OVER_R],
            "fem_dE_b_within": [float(v * spec.eps) for v in fem_within]}


def _fem_curvatures(setup, u, stretches: bool = False):
    """The FEM state's meridional and circumferential curvatures per reference length,
    ``k_s = psi'`` and ``k_p = sin(psi) / r0`` (1/sigma), at the quadrature points, with their
    reference arclengths s (sigma) and area weights ``2 pi r0 w`` (sigma^2), flat arrays;
    with ``stretches`` also the principal stretches ``lambda_s = |(r', z')|`` and
    ``lambda_p = r / r0``."""
    import numpy as np

    m = setup.model().m
    Q = m.full
    q = Q.fields(np.asarray(u)[m.elem_dofs])
    out = (np.ravel(Q.s), np.ravel(q[5]), np.ravel(np.sin(q[4]) / Q.r0), np.ravel(2.0 * np.pi * Q.r0 * Q.w))
    if stretches:
        out += (np.ravel(np.hypot(q[1], q[3])), np.ravel(q[0] / Q.r0))
    return out


def _fem_bending_within(setup, u, s_max) -> list[float]:
    """The FEM's bending energy above the sphere's, integrated from the bottom pole up to
    each reference arclength of ``s_max`` (sigma), from the LOCAL density: for the
    zero-spontaneous measure ``kappa/2 (k_s + k_p)^2`` of the current curvatures per
    reference length (the assembled density carries the linear term integrated by parts,
    exact in total but not point by point); for the classical one the assembled density,
    which is local."""
    import numpy as np

    from fem_shell.equilibrium import sphere_start

    model, c = setup.model(), setup.coefficients()
    Q = model.m.full

    def density(v):
        if setup.bending != "zero-spontaneous":
            q = Q.fields(np.asarray(v)[model.m.elem_dofs])
            return np.ravel(model.pointwise_full(q, c, order=0)[0]["E_b"] * Q.w)
        _, ks, kp, dA = _fem_curvatures(setup, v)
        return 0.5 * c.kappa * (ks + kp) ** 2 * dA

    d = density(u) - density(sphere_start(setup))
    s = np.ravel(Q.s)
    return [float(d[s < a].sum()) for a in s_max]


def local_form_energies(N: int, rest_on: str, Cs_ref: float, Cb_ref: float, *, N_ref: int = 812,
                        n_el: int = 200, state: str = "buckled") -> dict:
    """The FEM's buckled shape (``state``, as :func:`continuum_shape_energies`) under the
    N-bead lattice's local curvature forms and local affine stretching.

    Every hinge of the lattice resting on ``rest_on``
    (:func:`discrete.elastic_constants.hinge_curvature_forms`) is given the FEM's curvatures
    at its reference arclength, and its leading-order energy ``C_b k . M k`` is summed, less
    the same at the sphere's curvature. Against the FEM's bending energy above the sphere
    this is the part of :func:`continuum_shape_energies`' bending ratio that the lattice's
    local, direction-dependent moduli account for, without the lattice's resolution of the
    shape (higher orders in curvature times bond length): it needs no minimization, so it
    reaches N the minimizer does not.

    The stretching counterpart strains every bond affinely by the FEM's principal stretches
    at its midpoint (:func:`discrete.elastic_constants.bond_meridian_directions`): the
    lattice's local, direction-dependent stretching moduli on the FEM's strain field.

    Returns
    -------
    dict
        N, L0, rest_on, Cs_ref, Cb_ref, H_over_R, converged; ``form_bending_ratio`` (the
        lattice's local forms / FEM) and ``uniform_form_ratio`` (the same with the forms
        averaged over the whole sphere, a uniform lattice with kappa_G = -4 kappa/3: what
        the Gaussian term's difference alone does); ``affine_stretching_ratio`` (the affinely
        strained bonds' energy / the FEM's stretching energy).
    """
    import numpy as np

    from discrete.elastic_constants import bond_meridian_directions, hinge_curvature_forms
    from discrete.mesh import geodesic_shell

    from . import compare as C

    spec, Cs, Cb, eq = _smeared_fem_state(N, Cs_ref, Cb_ref, N_ref, n_el, state)
    s, ks, kp, dA, ls, lp = _fem_curvatures(eq.setup, eq.u, stretches=True)
    order = np.argsort(s)
    mesh = geodesic_shell(N, spec.L0)
    theta_b, t_s, t_p = bond_meridian_directions(mesh, rest_on)
    s_b = theta_b * mesh.R
    strain = np.sqrt((t_s * np.interp(s_b, s[order], ls[order])) ** 2
                     + (t_p * np.interp(s_b, s[order], lp[order])) ** 2) - 1.0
    affine_E_s = 0.5 * Cs * float(strain @ strain)
    forms = hinge_curvature_forms(mesh, rest_on)
    s_h = forms.polar_angle * forms.R
    k_s, k_p = np.interp(s_h, s[order], ks[order]), np.interp(s_h, s[order], kp[order])
    k0 = 1.0 / forms.R
    lattice = Cb * float(forms.energy(k_s, k_p).sum() - forms.energy(k0, k0).sum())
    M = forms.forms.sum(axis=0) / (4.0 * np.pi * forms.R**2)

    def uniform(a, b):
        return np.einsum("qi,ij,qj->q", np.stack([a, b, 0 * a], -1), M, np.stack([a, b, 0 * a], -1))

    uniform_dE = Cb * float((dA * (uniform(ks, kp) - uniform(0 * ks + k0, 0 * kp + k0))).sum())
    fem_dE = eq.observables["E_b"] - C.fem_sphere_bending(eq.setup)
    return {"N": N, "L0": spec.L0, "rest_on": rest_on, "Cs_ref": Cs_ref, "Cb_ref": Cb_ref,
            "H_over_R": eq.observables["H"] / spec.R, "converged": eq.converged,
            "form_bending_ratio": lattice / fem_dE, "uniform_form_ratio": uniform_dE / fem_dE,
            "affine_stretching_ratio": affine_E_s / eq.observables["E_s"]}


def scaled_continuum_transition(N: int, rest_on: str, Cs_ref: float, bending_ratio: float,
                                stretching_ratio: float = 1.0, *, N_ref: int = 812, n_el: int = 200,
                                Cb_start_ref: float = 40.0) -> dict:
    """The transition that a lattice with ``bending_ratio`` times the continuum's bending
    energy and ``stretching_ratio`` times its stretching energy would have: the bead-sampled
    FEM of :func:`continuum_transition` with kappa and Yh scaled by these ratios, its folds,
    Maxwell and steepest point read back in the unscaled C_b of the reference shell (a
    prediction from :func:`continuum_shape_energies`, to hold against the lattice's own
    branch ends).

    Returns
    -------
    dict
        N, rest_on, Cs_ref, bending_ratio, stretching_ratio and ``Cb_low``, ``Cb_high``,
        ``maxwell_Cb``, ``Cb_inflection`` in the reference shell's C_b.
    """
    from . import compare as C

    f_b = check_positive_finite("bending_ratio", bending_ratio)
    f_s = check_positive_finite("stretching_ratio", stretching_ratio)
    spec = rescaled_spec(N, Cs_ref, 1.0, N_ref=N_ref)
    Cs, per_ref = code_units(spec)
    start = Cb_start_ref * per_ref * f_b
    ft = C.fem_transition(C.fem_setup(N, Cs * f_s, start, adhesion="bead-sampled", rest_on=rest_on, n_el=n_el,
                                      L0=spec.L0), Cb_start=start)
    out = {"N": N, "rest_on": rest_on, "Cs_ref": Cs_ref, "bending_ratio": f_b, "stretching_ratio": f_s}
    for k in ("Cb_low", "Cb_high", "maxwell_Cb", "Cb_inflection"):
        out[k] = None if ft.get(k) is None else ft[k] / (f_b * per_ref)
    return out


def local_moduli_transition(N: int, rest_on: str, Cs_ref: float, *, N_ref: int = 812, n_el: int = 200,
                            Cb_start_ref: float = 40.0, ring_bonds: float = 2.0,
                            stretching_moduli: str = "uniform") -> dict:
    """The transition of the FEM that carries the N-bead lattice's local bending moduli
    (:func:`fem_shell.lattice_image.lattice_moduli_profile`) and its bead-sampled adhesion, at the
    reference shell's continuum constants: the lattice's axisymmetric image in elasticity and
    adhesion, without its resolution of the shape; with ``stretching_moduli = "lattice-local"``
    also its local membrane moduli. Folds, Maxwell and steepest point in the reference shell's
    C_b.

    Returns
    -------
    dict
        N, rest_on, Cs_ref, ring_bonds, stretching_moduli, ``Cb_low``, ``Cb_high``, ``maxwell_Cb``,
        ``Cb_inflection`` and ``max_residual_norm``.
    """
    from . import compare as C

    spec = rescaled_spec(N, Cs_ref, 1.0, N_ref=N_ref)
    Cs, per_ref = code_units(spec)
    start = Cb_start_ref * per_ref
    setup = C.fem_setup(N, Cs, start, adhesion="bead-sampled", rest_on=rest_on, n_el=n_el, L0=spec.L0,
                        bending_moduli="lattice-local", ring_bonds=ring_bonds, stretching_moduli=stretching_moduli)
    ft = C.fem_transition(setup, Cb_start=start)
    out = {"N": N, "rest_on": rest_on, "Cs_ref": Cs_ref, "ring_bonds": ring_bonds,
           "stretching_moduli": stretching_moduli,
           "max_residual_norm": ft.get("max_residual_norm")}
    for k in ("Cb_low", "Cb_high", "maxwell_Cb", "Cb_inflection"):
        out[k] = None if ft.get(k) is None else ft[k] / per_ref
    return out


def local_moduli_indentation(N: int, rest_on: str, Cs_ref: float, Cb_ref: float, *, N_ref: int = 812,
                             n_el: int = 200, ring_bonds: float = 2.0, stretching_moduli: str = "uniform") -> dict:
    """The equilibrium reached from the sphere by the FEM with the N-bead lattice's local
    bending moduli and bead-sampled adhesion (:func:`local_moduli_transition`'s model; with
    ``stretching_moduli = "lattice-local"`` also its local membrane moduli) at one point of
    the reference shell: H/R, the contact radius d (sigma, contact tolerance 0.1 L0) and the
    convergence measure."""
    from . import compare as C

    spec = rescaled_spec(N, Cs_ref, Cb_ref, N_ref=N_ref)
    Cs, Cb = code_units(spec)
    eq = C.fem_state(C.fem_setup(N, Cs, Cb, adhesion="bead-sampled", rest_on=rest_on, n_el=n_el, L0=spec.L0,
                                 bending_moduli="lattice-local", ring_bonds=ring_bonds,
                                 stretching_moduli=stretching_moduli))
    return {"N": N, "rest_on": rest_on, "Cs_ref": Cs_ref, "Cb_ref": Cb_ref, "ring_bonds": ring_bonds,
            "stretching_moduli": stretching_moduli, "H_over_R": eq.observables["H"] / spec.R,
            "d": eq.observables.get("d"), "converged": eq.converged, "stop_reason": eq.reason,
            "grad_norm": eq.residual_norm}


def shape_prediction(N: int, rest_on: str, Cs_ref: float, Cb_ref: float, n_el: int = 200) -> dict:
    """:func:`continuum_shape_energies` on the FEM's buckled state and the transition its
    two energy ratios predict (:func:`scaled_continuum_transition`), as one record: the
    energies' keys plus ``predicted_Cb_low``, ``predicted_Cb_high``, ``predicted_maxwell_Cb``."""
    e = continuum_shape_energies(N, rest_on, Cs_ref, Cb_ref, n_el=n_el)
    p = scaled_continuum_transition(N, rest_on, Cs_ref, e["bending_ratio"], e["stretching_ratio"], n_el=n_el)
    return {**e, **{f"predicted_{k}": p[k] for k in ("Cb_low", "Cb_high", "maxwell_Cb")}}


#: a chained state whose H differs from the previous state's by more than this factor has left
#: the branch (along a branch H changes by a few per cent per step; the jump between the
#: flattened and the buckled branch changes it tenfold or more)
FLATTENED_JUMP = 1.5
#: two Hessian eigenvalues closer than this relative distance are one degenerate pair (the
#: eigensolver resolves them to about 1e-7; a lattice's accidental near-degeneracy is wider)
DEGENERATE_RTOL = 1e-4


def _chain_meta(kind: str, N: int, rest_on: str, Cs_ref: float, N_ref: int, method: str, k: int) -> dict:
    return {"kind": kind, "N": N, "rest_on": rest_on, "Cs_ref": Cs_ref, "N_ref": N_ref, "method": method, "k": k}


def _save_chain(path, meta: dict, states: list, x, vecs: list, left) -> None:
    """Store a chain's finished states (records, last positions, eigenvectors) in one .npz,
    written beside and renamed into place, so an interrupted write leaves the previous one."""
    import json

    import numpy as np

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, meta=json.dumps({**meta, "states": states, "left": left}),
             x=np.zeros((0, 3)) if x is None else np.asarray(x), vecs=np.array(vecs) if vecs else np.zeros((0, 0, 0)))
    tmp.replace(path)


def _load_chain(path, meta: dict, path_ref: Sequence[float]):
    """The finished part of a chain stored by :func:`_save_chain`: (states, x, vecs, left), or
    None without a file. A file of another chain (meta) or of a C_b path that is not the
    start of ``path_ref`` is refused."""
    import json

    import numpy as np

    path = Path(path)
    if not path.exists():
        return None
    with np.load(path) as z:
        stored = json.loads(str(z["meta"]))
        x, vecs = z["x"], z["vecs"]
    states, left = stored.pop("states"), stored.pop("left")
    if stored != meta:
        raise ParameterError(f"checkpoint {path} holds another chain ({stored}); expected {meta}")
    done = [s["Cb_ref"] for s in states] + ([left] if left is not None else [])
    if list(path_ref[:len(done)]) != done:
        raise ParameterError(f"checkpoint {path} holds the C_b path {done}, which does not start the path "
                             f"{list(path_ref)}")
    return states, (x if x.size else None), list(vecs), left


def flattened_branch_end(N: int, rest_on: str, Cs_ref: float, Cb_down_ref: Sequence[float], *,
                         N_ref: int = 812, k: int = 6, log=None, method: str = "lbfgs-jit",
                         checkpoint: str | Path | None = None) -> dict:
    """How the lattice's flattened branch ends: its softening mode and the fold it runs into.

    The N-bead shell at the reference shell's continuum constants (:func:`rescaled_spec`) is
    chained down the reference C_b values ``Cb_down_ref`` (from the sphere at the first, each
    next state from the previous one, pole-balanced) while it stays flattened, i.e. until H
    jumps by more than :data:`FLATTENED_JUMP`. At every state the ``k`` lowest Hessian
    eigenpairs are computed; the soft mode is the one whose eigenvalue
    falls most, relative to its value at the first state, along the chain (modes matched
    between states by their overlap), and it is described by its angular harmonics about the
    pole (:func:`discrete.observables.mode_harmonics`) and the share of its norm near the pole
    (:func:`discrete.observables.mode_localization`, within 1.5 and 3 bond lengths and within
    ``sqrt(R h)``, the continuum's dimple scale), at the last flattened state. The end is the fold estimated from the soft
    eigenvalue (:func:`studies.transitions.fold_from_soft_eigenvalue`), checked against the
    first state of the chain that has left the flattened branch, if the chain reaches one.

    Returns
    -------
    dict
        ``states`` (every flattened state, per C_b: ``Cb_ref``, ``H_over_R``, ``on_site``, ``grad_norm``,
        ``converged``, ``method`` (the minimizer that ran), ``eigenvalues`` and ``soft_eigenvalue`` (eps/sigma^2), ``sqrtRh``);
        the soft mode at the last flattened state: ``soft_harmonics`` (shares, m = 0..8),
        ``soft_m0``, ``soft_m6``, ``soft_within_1.5L0``, ``soft_within_3L0``,
        ``soft_within_sqrtRh``; ``Cb_fold_ref`` and ``Cb_fold_err`` (None if fewer than two
        flattened states), ``Cb_left_ref`` (the first C_b off the branch, or None),
        ``sqrtRh_over_L0``, and the run's ``N``, ``rest_on``, ``Cs_ref``, ``L0`` and ``method``.

    ``method`` is the lattice's minimizer (:func:`discrete.minimize.minimize`); at fixed R and
    N >= 7292, ``"lbfgs-pre"`` reaches the default's flattened states many times faster.
    ``checkpoint`` (a .npz path) stores every finished state, and a chain started again with
    it continues after the last one (:func:`branch_end`).
    """
    return branch_end(N, rest_on, Cs_ref, Cb_down_ref, N_ref=N_ref, k=k, log=log, method=method,
                      checkpoint=checkpoint)


def branch_end(N: int, rest_on: str, Cs_ref: float, Cb_path_ref: Sequence[float], *, init=None,
               N_ref: int = 812, k: int = 6, log=None, method: str = "lbfgs-jit",
               checkpoint: str | Path | None = None) -> dict:
    """How a branch of the lattice ends: the chain along ``Cb_path_ref`` (reference units) from
    ``init`` ((N, 3) positions in sigma; None: the sphere), each next state from the previous one,
    pole-balanced, while H changes by less than :data:`FLATTENED_JUMP` between neighbours; the
    soft mode and the fold as in :func:`flattened_branch_end`, which is this chain from the
    sphere down the flattened branch. Returns the same record.

    With ``checkpoint`` (a .npz path) every finished state is stored as it is reached, and a
    chain started again with the same file continues after its last stored state (a file of
    another chain, or of a C_b path that does not start this one, is refused).
    """
    import numpy as np

    from discrete.energy import ElasticConstants, ShellEnergy
    from discrete.observables import mode_harmonics, mode_localization
    from discrete.relax import relax
    from discrete.stability import check_stability

    from .transitions import fold_from_soft_eigenvalue

    say = log or (lambda m: None)
    per = rescaled_spec(N, Cs_ref, 1.0, N_ref=N_ref)
    Cs, per_ref = code_units(per)
    L0 = per.L0
    states, vecs, v0 = [], [], None
    x = None if init is None else np.asarray(init, dtype=float).reshape(-1, 3)
    left = None
    meta = _chain_meta("branch", N, rest_on, Cs_ref, N_ref, method, k)
    stored = None if checkpoint is None else _load_chain(checkpoint, meta, list(Cb_path_ref))
    if stored is not None:
        states, x_stored, vecs, left = stored
        if states:
            x, v0 = x_stored, vecs[-1]
        say(f"branch_end N={N} {rest_on}: {len(states)} states from {checkpoint}")
    for cb_ref in ([] if left is not None else Cb_path_ref[len(states):]):
        cb = cb_ref * per_ref
        r = relax(N=N, Cs=Cs, Cb=cb, L0=L0, rest_on=rest_on, init=x if x is not None else "sphere", check=False,
                  method=method)
        if not r.minimization.converged:
            raise ConvergenceError(f"branch_end: the state at Cb_ref = {cb_ref:g} did not converge "
                                   f"({r.minimization.reason})")
        o = r.observables
        # off the branch: H jumps (the regime label alone cannot tell, since the five-fold
        # vertex's prestress dimple inverts the pole at large N)
        ratio = o["H"] / per.R / states[-1]["H_over_R"] if states else 1.0
        if not 1.0 / FLATTENED_JUMP < ratio < FLATTENED_JUMP:
            left = cb_ref
            say(f"branch_end N={N} {rest_on}: left the branch at Cb_ref = {cb_ref:g}")
            if checkpoint is not None:
                _save_chain(checkpoint, meta, states, x, vecs, left)
            break
        x = r.x
        rep, V = check_stability(ShellEnergy(r.mesh, ElasticConstants(Cs, cb)), x.ravel(), k=k, v0=v0)
        v0 = V
        h = discrete_to_continuum(Cs, cb, L0, N=N, R=per.R).h
        states.append({"Cb_ref": cb_ref, "H_over_R": o["H"] / per.R, "on_site": o.get("on_site"),
                       "converged": True, "grad_norm": r.minimization.grad_max, "method": r.minimization.method,
                       "eigenvalues": list(rep.eigenvalues), "sqrtRh": math.sqrt(per.R * h)})
        vecs.append(V)
        if checkpoint is not None:
            _save_chain(checkpoint, meta, states, x, vecs, None)
        say(f"branch_end N={N} {rest_on}: Cb_ref = {cb_ref:g}, H/R = {o['H'] / per.R:.5f}, "
            f"eigenvalues {', '.join(f'{e:.4g}' for e in rep.eigenvalues)}")
    out = {"N": N, "rest_on": rest_on, "Cs_ref": Cs_ref, "L0": L0, "method": method, "states": states,
           "Cb_left_ref": left,
           "Cb_fold_ref": None, "Cb_fold_err": None,
           "sqrtRh_over_L0": states[-1]["sqrtRh"] / L0 if states else None}
    if not states:
        return out
    # follow each mode of the first state through the chain by its overlap
    track_vals = [np.array(states[0]["eigenvalues"])]
    track_idx = [np.arange(len(track_vals[0]))]
    for i in range(1, len(states)):
        overlap = np.abs(vecs[i - 1][:, track_idx[-1]].T @ vecs[i])
        idx = overlap.argmax(axis=1)
        track_idx.append(idx)
        track_vals.append(np.array(states[i]["eigenvalues"])[idx])
    vals = np.array(track_vals)
    # the soft mode comes down from a positive eigenvalue, the most relative to its largest
    # value along the chain (a pole-balanced state may also carry negative rolling modes, which
    # are not the branch's end); and it is simple at the last state: a saddle-node needs a
    # simple eigenvalue, while a pair degenerate by the rest site's rotational symmetry is a
    # symmetry-breaking (rolling or polygonal) mode, whose crossing does not end the branch
    last, spectrum = vals[-1], np.asarray(states[-1]["eigenvalues"])
    simple = np.array([np.sum(np.abs(spectrum - v) <= DEGENERATE_RTOL * abs(v)) == 1 for v in last])
    peak = vals.max(axis=0)
    rel = np.where((vals[0] > 0) & simple, last / np.where(peak > 0, peak, 1.0), np.inf)
    if not np.isfinite(rel).any():   # no simple mode among the k: fall back to every positive one
        rel = np.where(vals[0] > 0, last / np.where(peak > 0, peak, 1.0), np.inf)
    soft = int(np.argmin(rel))
    for i, st in enumerate(states):
        st["soft_eigenvalue"] = float(vals[i, soft])
    # the mode's shape at the last flattened state, where it is softest
    X = x.reshape(-1, 3)
    centre = X[np.argmin(X[:, 2])]
    v_last = vecs[-1][:, int(track_idx[-1][soft])]
    harm = mode_harmonics(X, v_last, centre)
    loc = mode_localization(X, v_last, centre, [1.5 * L0, 3 * L0, states[-1]["sqrtRh"]])
    out.update(soft_harmonics=[float(a) for a in harm], soft_m0=float(harm[0]), soft_m6=float(harm[6]),
               **{"soft_within_1.5L0": float(loc[0]), "soft_within_3L0": float(loc[1]),
                  "soft_within_sqrtRh": float(loc[2])})
    if len(states) >= 2:
        out["Cb_fold_ref"], out["Cb_fold_err"] = fold_from_soft_eigenvalue(
            [s["Cb_ref"] for s in states], [s["soft_eigenvalue"] for s in states])
    return out



def buckled_branch_end(N: int, rest_on: str, Cs_ref: float, Cb_buckle_ref: Sequence[float],
                       Cb_up_ref: Sequence[float], *, N_ref: int = 812, k: int = 6, log=None,
                       method: str = "lbfgs-jit", checkpoint: str | Path | None = None) -> dict:
    """How the lattice's buckled branch ends, going up in C_b: the other end of the hysteresis
    loop, located as a fold like the flattened branch's (:func:`branch_end`).

    The shell is chained from the sphere down ``Cb_buckle_ref`` (reference units, pole-balanced,
    without eigenpairs) until it has jumped onto the buckled branch, H growing by more than
    :data:`FLATTENED_JUMP` from one state to the next, and on to the last value there; from that
    buckled state :func:`branch_end` follows ``Cb_up_ref`` (increasing) while the shell stays
    buckled. ``checkpoint`` (a .npz path) stores both chains as they go (the first one beside
    it, ``*.buckling.npz``), and a run started again with it continues where it stopped.

    Returns
    -------
    dict
        The record of :func:`branch_end`, plus ``buckling`` (the first chain's states:
        ``Cb_ref``, ``H_over_R``, ``grad_norm``) and ``Cb_buckled_ref``, the first C_b at which
        that chain was buckled.

    Raises
    ------
    ConvergenceError
        A state of the first chain did not converge, or the chain never left the flattened branch
        (the last C_b lies above the flattened branch's end).
    """
    from discrete.relax import relax

    per = rescaled_spec(N, Cs_ref, 1.0, N_ref=N_ref)
    Cs, per_ref = code_units(per)
    chain, x, buckled_at = [], None, None
    first = None if checkpoint is None else Path(checkpoint).with_suffix(".buckling.npz")
    meta = _chain_meta("buckling", N, rest_on, Cs_ref, N_ref, method, k)
    stored = None if first is None else _load_chain(first, meta, list(Cb_buckle_ref))
    if stored is not None:
        chain, x, _, _ = stored
        buckled_at = next((b["Cb_ref"] for a, b in zip(chain, chain[1:])
                           if b["H_over_R"] > FLATTENED_JUMP * a["H_over_R"]), None)
    for cb_ref in Cb_buckle_ref[len(chain):]:
        r = relax(N=N, Cs=Cs, Cb=cb_ref * per_ref, L0=per.L0, rest_on=rest_on,
                  init=x if x is not None else "sphere", check=False, method=method)
        if not r.minimization.converged:
            raise ConvergenceError(f"buckled_branch_end: the state at Cb_ref = {cb_ref:g} did not converge "
                                   f"({r.minimization.reason})")
        h = r.observables["H"] / per.R
        if buckled_at is None and chain and h > FLATTENED_JUMP * chain[-1]["H_over_R"]:
            buckled_at = cb_ref
        chain.append({"Cb_ref": cb_ref, "H_over_R": h, "grad_norm": r.minimization.grad_max})
        x = r.x
        if first is not None:
            _save_chain(first, meta, chain, x, [], None)
    if buckled_at is None:
        raise ConvergenceError(f"buckled_branch_end: the chain down to Cb_ref = {Cb_buckle_ref[-1]:g} never "
                               f"buckled (H/R {chain[-1]['H_over_R']:.4g}); give a Cb_buckle_ref below the "
                               f"flattened branch's end")
    out = branch_end(N, rest_on, Cs_ref, Cb_up_ref, init=x, N_ref=N_ref, k=k, log=log, method=method,
                     checkpoint=checkpoint)
    out.update(buckling=chain, Cb_buckled_ref=buckled_at)
    return out


def refinement_parity(N: int) -> int:
    """The parity of the refinement level k of ``N = 10 * 3**k + 2``: each sqrt(3) step
    rotates the lattice by 30 degrees against the icosahedron's faces, so levels of one
    parity share the lattice's orientation (812 and 7292: 0; 2432 and 21872: 1)."""
    from adhesion_common.spec import level_of_bead_number

    return level_of_bead_number(N) % 2


def _two_point_rate(L0, dev, err) -> tuple[float | None, float | None]:
    """Exponent b of ``|dev| ~ L0^b`` through two points and its standard error from the
    points' errors (None when the deviation changes sign or vanishes between them)."""
    (la, lb), (da, db) = L0, dev
    if da == 0.0 or db == 0.0 or (da > 0) != (db > 0):
        return None, None
    span = math.log(la / lb)
    b = math.log(abs(da) / abs(db)) / span
    if err is None or any(e is None for e in err):
        return b, None
    return b, math.hypot(err[0] / da, err[1] / db) / abs(span)


def _rate(L0, dev, err=None) -> dict:
    """The rate of ``|dev| ~ L0^b`` over these levels: two points give the exponent through
    them (its error from the points' errors), three or more a least-squares fit with a
    Student-t interval (:func:`studies.scaling.fit_power_law`, 95 %)."""
    from .scaling import fit_power_law

    out = {"n": len(L0), "exponent": None, "stderr": None, "ci_low": None, "ci_high": None, "crosses_zero": False}
    signs = {v > 0 for v in dev if v != 0.0}
    if len(signs) > 1 or len(signs) < 1:
        out["crosses_zero"] = len(signs) > 1
        return out
    if len(L0) == 2:
        b, s = _two_point_rate(L0, dev, err)
        out.update(exponent=b, stderr=s)
        if s is not None:
            out.update(ci_low=b - 1.96 * s, ci_high=b + 1.96 * s)
    elif len(L0) > 2:
        f = fit_power_law(L0, [abs(v) for v in dev])
        out.update(exponent=f.exponent, stderr=f.stderr, ci_low=f.ci_low, ci_high=f.ci_high)
    return out


def parity_convergence(N: Sequence[int], L0: Sequence[float], value: Sequence[float], reference: Sequence[float],
                       value_err: Sequence[float] | None = None,
                       reference_err: Sequence[float] | None = None, min_rate: float = 1.0) -> dict:
    """How a lattice observable approaches its continuum image as the lattice is refined,
    taken apart by the parity of the refinement level.

    The relative deviation ``dev = value / reference - 1`` at each level is split two ways:

    * per parity (:func:`refinement_parity`): the rate b of ``|dev| ~ L0^b`` over the levels
      of that parity (b > 0: the lattice approaches the reference; b near 0: it does not);
    * per parity, the range of the deviation's own limit: if the deviation approaches a
      limit as ``dev_inf + c L0^b`` with any ``b >= min_rate``, the limit lies between the
      finest level's deviation and its extrapolation with ``b = min_rate`` from the two
      finest levels of that parity (``limit_low``, ``limit_high``); disjoint ranges of the
      two parities (``parities_separate``) mean they approach different limits;
    * between consecutive levels (opposite parities): the alternation (the even level's
      deviation minus the odd level's) and the mean ``(dev_i + dev_(i+1)) / 2``, at the
      pair's geometric-mean L0, each with its rate. An alternation whose rate is not above 0
      says the two parities do not approach one limit over these levels. Consecutive pairs
      share a level, so the fit over them overstates the independent data (four levels give
      three pairs, one degree of freedom).

    Parameters
    ----------
    N : sequence of int
        Bead numbers 10 * 3**k + 2, increasing.
    L0 : sequence of float
        Mean bond lengths (sigma) at fixed R.
    value, reference : sequence of float
        The lattice's observable and its continuum image at each N (same units).
    value_err, reference_err : sequence of float, optional
        Absolute errors of the two (e.g. the minimizer's tolerance, the FEM's mesh error);
        they give the two-point rates' standard errors.
    min_rate : float
        The slowest rate in L0 admitted for the limit ranges (> 0).

    Returns
    -------
    dict
        ``levels`` (N, L0, parity, deviation, deviation_err per level), ``parity``
        ({0: rate, 1: rate}, each rate also with ``limit_low``, ``limit_high``),
        ``parities_separate`` (bool, None without two levels of each parity),
        ``alternation`` and ``mean`` (pairs and rate); a rate is a dict with ``n``,
        ``exponent``, ``stderr``, ``ci_low``, ``ci_high`` (95 %; None where not determined)
        and ``crosses_zero``.
    """
    from adhesion_common.errors import ParameterError

    n = len(N)
    if not (len(L0) == len(value) == len(reference) == n) or n < 2:
        raise ParameterError(f"N, L0, value and reference need the same length >= 2; got {len(N)}, {len(L0)}, "
                             f"{len(value)}, {len(reference)}")
    if any(b <= a for a, b in zip(N, N[1:])):
        raise ParameterError(f"N must increase; got {list(N)}")
    if not (math.isfinite(min_rate) and min_rate > 0.0):
        raise ParameterError(f"min_rate must be a finite number > 0; got {min_rate!r}")
    dev = [v / r - 1.0 for v, r in zip(value, reference)]
    if value_err is None and reference_err is None:
        err = None
    else:
        ve = value_err or [0.0] * n
        re = reference_err or [0.0] * n
        err = [abs(v / r) * math.hypot(a / v if v else 0.0, b / r) for v, r, a, b in zip(value, reference, ve, re)]
    levels = [{"N": int(N[i]), "L0": float(L0[i]), "parity": refinement_parity(N[i]), "deviation": dev[i],
               "deviation_err": None if err is None else err[i]} for i in range(n)]
    by_parity = {}
    for p in (0, 1):
        idx = [i for i in range(n) if levels[i]["parity"] == p]
        if len(idx) >= 2:
            a, b = idx[-2], idx[-1]
            far = dev[b] - (dev[a] - dev[b]) / ((L0[a] / L0[b]) ** min_rate - 1.0)
            by_parity[p] = {"N": [levels[i]["N"] for i in idx],
                            **_rate([L0[i] for i in idx], [dev[i] for i in idx],
                                    None if err is None else [err[i] for i in idx]),
                            "limit_low": min(far, dev[b]), "limit_high": max(far, dev[b])}
    pairs = [(i, i + 1) for i in range(n - 1)]
    Lp = [math.sqrt(L0[i] * L0[j]) for i, j in pairs]
    # even-level minus odd-level deviation, so that a steady alternation keeps one sign
    alt = [(dev[i] - dev[j]) * (1 if levels[i]["parity"] == 0 else -1) for i, j in pairs]
    mean = [0.5 * (dev[i] + dev[j]) for i, j in pairs]
    pe = None if err is None else [math.hypot(err[i], err[j]) for i, j in pairs]
    separate = None
    if len(by_parity) == 2:
        e, o = by_parity[0], by_parity[1]
        separate = e["limit_high"] < o["limit_low"] or o["limit_high"] < e["limit_low"]
    out = {"levels": levels, "parity": by_parity, "parities_separate": separate}
    for name, v, e in (("alternation", alt, pe), ("mean", mean, None if pe is None else [0.5 * x for x in pe])):
        # consecutive pairs share a level, so a fit over them overstates the independent data
        out[name] = {"pairs": [[int(N[i]), int(N[j])] for i, j in pairs], "L0": Lp, "value": v, "err": e,
                     **(_rate(Lp, v, e) if len(Lp) >= 2 else _rate([], []))}
    return out


def image_ring_spread(image: Sequence[dict], key: str = "Cb_low", centre_ring: float = 2.0) -> list[dict]:
    """The local-moduli image's spread over the ring widths of its moduli profile.

    ``image`` holds :func:`local_moduli_transition` records; they are grouped by (N,
    rest_on, stretching_moduli). Each group gives ``centre`` (``key`` at ``centre_ring``
    bonds, None if that ring is missing), ``low`` and ``high`` (over all rings), ``rings``
    (the ring widths, ascending), ``half_spread`` ((high - low) / 2) and ``relative_spread``
    ((high - low) / centre).
    """
    groups: dict = {}
    for r in image:
        if r.get(key) is None:
            continue
        g = groups.setdefault((int(r["N"]), r["rest_on"], r.get("stretching_moduli", "uniform")), {})
        g[float(r["ring_bonds"])] = float(r[key])
    out = []
    for (N, site, stretching), by_ring in sorted(groups.items()):
        lo, hi = min(by_ring.values()), max(by_ring.values())
        c = by_ring.get(float(centre_ring))
        out.append({"N": N, "rest_on": site, "stretching_moduli": stretching, "key": key,
                    "rings": sorted(by_ring), "centre": c, "low": lo, "high": hi, "half_spread": 0.5 * (hi - lo),
                    "relative_spread": None if not c else (hi - lo) / c})
    return out


def fold_convergence(lattice: Sequence[dict], image: Sequence[dict], rest_on: str, *,
                     stretching_moduli: str = "lattice-local", centre_ring: float = 2.0, N_ref: int = 812,
                     min_N: int = 2432) -> dict:
    """How the lattice's flattened-branch fold approaches its local-moduli image's, by parity.

    ``lattice`` holds :func:`flattened_branch_end` records (``N``, ``rest_on``,
    ``Cb_fold_ref``, ``Cb_fold_err``), ``image`` :func:`local_moduli_transition` records of
    the same site (``Cb_low`` at several ``ring_bonds``). At every N >= ``min_N`` (below,
    the lattice's soft mode is the pole bead, which no continuum image carries) that both
    have, the lattice's fold is held against the image's at ``centre_ring`` bonds with
    :func:`parity_convergence`: the lattice's error is its fold error, the image's half its
    spread over the ring widths (:func:`image_ring_spread`), which bounds how well the
    profile defines the image.

    Returns
    -------
    dict
        ``rest_on``, ``N``, ``L0`` (sigma), ``lattice``, ``lattice_err``, ``image``,
        ``image_err``, ``difference`` (lattice - image, reference C_b) and the keys of
        :func:`parity_convergence` (``levels``, ``parity``, ``parities_separate``,
        ``alternation``, ``mean``).
    """
    from adhesion_common.errors import ParameterError

    lat = {int(r["N"]): r for r in lattice if r.get("rest_on") == rest_on and r.get("Cb_fold_ref") is not None}
    spread = {s["N"]: s for s in image_ring_spread([r for r in image if r.get("rest_on") == rest_on],
                                               centre_ring=centre_ring)
              if s["stretching_moduli"] == stretching_moduli and s["centre"] is not None}
    Ns = sorted(N for N in lat if N in spread and N >= min_N)
    if len(Ns) < 2:
        raise ParameterError(f"fold_convergence needs the lattice's fold and the image at {centre_ring:g} bonds "
                             f"at two N >= {min_N} for rest_on={rest_on!r}; got N = {Ns}")
    L0 = [rescaled_spec(N, 1.0, 1.0, N_ref=N_ref).L0 for N in Ns]
    val = [float(lat[N]["Cb_fold_ref"]) for N in Ns]
    val_err = [float(lat[N].get("Cb_fold_err") or 0.0) for N in Ns]
    ref = [spread[N]["centre"] for N in Ns]
    ref_err = [spread[N]["half_spread"] for N in Ns]
    res = parity_convergence(Ns, L0, val, ref, value_err=val_err, reference_err=ref_err)
    return {"rest_on": rest_on, "N": Ns, "L0": L0, "lattice": val, "lattice_err": val_err, "image": ref,
            "image_err": ref_err, "difference": [v - r for v, r in zip(val, ref)], **res}


#: the observables whose approach to the bead-sampled FEM :func:`continuum_convergence` takes
#: apart (``d`` is measured with the contact tolerance 0.1 L0 in both models, so it shrinks
#: with L0 in both; their ratio is what converges)
CONVERGENCE_KEYS = ("H_over_R", "d")


def continuum_convergence(rows: Sequence[dict], keys: Sequence[str] = CONVERGENCE_KEYS,
                          reference: str = "fem-bead-sampled", variant: str = "discrete") -> list[dict]:
    """:func:`parity_convergence` of the lattice (``variant``) against its continuum image
    (``reference``, the bead-sampled FEM by default) for every (rest site, point) of
    :func:`continuum_limit_rows`' ``rows`` that has converged lattice states at two levels of
    one parity.

    Returns one dict per (rest_on, Cs_ref, Cb_ref, key): those, ``N`` (the levels used),
    ``deviation`` (value / reference - 1 at each) and the keys of :func:`parity_convergence`
    (``parity``, ``parities_separate``, ``alternation``, ``mean``).
    """
    groups: dict = {}
    for r in rows:
        if r.get("mapping") not in (None, "", "lattice"):
            continue
        g = groups.setdefault((r["rest_on"], float(r["Cs_ref"]), float(r["Cb_ref"])), {})
        g.setdefault(int(r["N"]), {})[r["variant"]] = r
    out = []
    for (site, Cs, Cb), by_N in sorted(groups.items()):
        for key in keys:
            Ns = [N for N in sorted(by_N) if variant in by_N[N] and reference in by_N[N]
                  and by_N[N][variant].get("converged") and by_N[N][variant].get("on_site") is not False
                  and by_N[N][variant].get(key) is not None and by_N[N][reference].get(key) is not None]
            if len(Ns) < 2:
                continue
            if max(sum(refinement_parity(N) == p for N in Ns) for p in (0, 1)) < 2:
                continue  # no parity with two levels: nothing to take apart
            res = parity_convergence(Ns, [by_N[N][variant]["L0"] for N in Ns],
                                     [by_N[N][variant][key] for N in Ns], [by_N[N][reference][key] for N in Ns])
            out.append({"rest_on": site, "Cs_ref": Cs, "Cb_ref": Cb, "key": key, "N": Ns,
                        "deviation": [lv["deviation"] for lv in res["levels"]],
                        **{k: res[k] for k in ("parity", "parities_separate", "alternation", "mean")}})
    return out


def stretched_image_indentation(N: int, rest_on: str, Cs_ref: float, Cb_ref: float, *, N_ref: int = 812,
                                n_el: int = 200) -> dict:
    """A direct test of what makes the lattice's H alternate with the refinement parity: the
    lattice's stretching stiffness for the continuum's own flattened shape.

    The smeared FEM's equilibrium from the sphere at the reference point is mapped onto the
    N-bead lattice resting on ``rest_on`` (:func:`continuum_shape_energies`, no
    minimization); the lattice's springs store ``stretching_ratio`` times the FEM's
    stretching energy of that shape. The bead-sampled FEM with Yh times that ratio (C_s
    scaled, kappa kept) is the lattice's continuum image with the lattice's stretching
    stiffness on this deformation; its H/R beside the unscaled one's says how much of the
    lattice's deviation from its image that stiffness accounts for. Cheap at every N (no
    lattice minimization).

    Returns
    -------
    dict
        N, L0, rest_on, Cs_ref, Cb_ref, parity, ``stretching_ratio``, ``H_over_R_image``
        (bead-sampled FEM), ``H_over_R_scaled`` (the same with Yh scaled), ``converged``
        (both FEM solves).
    """
    from . import compare as C

    e = continuum_shape_energies(N, rest_on, Cs_ref, Cb_ref, N_ref=N_ref, n_el=n_el, state="sphere")
    f = check_positive_finite("stretching_ratio", e["stretching_ratio"])
    spec = rescaled_spec(N, Cs_ref, Cb_ref, N_ref=N_ref)
    Cs, Cb = code_units(spec)
    eqs = [C.fem_state(C.fem_setup(N, Cs * g, Cb, adhesion="bead-sampled", rest_on=rest_on, n_el=n_el, L0=spec.L0))
           for g in (1.0, f)]
    return {"N": N, "L0": spec.L0, "rest_on": rest_on, "Cs_ref": Cs_ref, "Cb_ref": Cb_ref,
            "parity": refinement_parity(N), "stretching_ratio": f,
            "H_over_R_image": eqs[0].observables["H"] / spec.R, "H_over_R_scaled": eqs[1].observables["H"] / spec.R,
            "converged": all(q.converged for q in eqs)}


def parity_scaled_lattice(N: int, rest_on: str, Cs_ref: float, Cb_ref: float, stretching_ratio: float, *,
                          N_ref: int = 812, prestress: bool = True, method: str = "lbfgs-jit") -> dict:
    """The direct test of the refinement parity: the lattice itself minimized with C_s divided
    by its stretching ratio on the continuum's flattened shape (``stretching_ratio`` from
    :func:`stretched_image_indentation`), so that its stretching stiffness on that deformation
    is the continuum's.

    If the lattice's H alternates with the parity of the refinement level because of that
    stiffness alone, the rescaled lattice's deviation from the (unscaled) bead-sampled FEM no
    longer alternates; what is left is the lattice's departure from its image at the
    continuum's stretching stiffness (:func:`parity_convergence` of these rows' ``H_over_R``
    against the bead-sampled FEM of :func:`continuum_limit_rows`).

    Parameters
    ----------
    N, rest_on, Cs_ref, Cb_ref, N_ref
        As :func:`continuum_limit_rows`.
    stretching_ratio : float
        The lattice's stretching energy of the continuum's shape over the continuum's (> 0).
    prestress : bool
        False cancels the lattice's reference bending prestress
        (:func:`studies.compare.discrete_state`; the uncompiled minimizer, minutes per state
        from N = 7292).
    method : str
        Minimizer of the lattice (:func:`studies.compare.discrete_state`; ``"lbfgs-pre"`` is
        several times faster at fixed R from N = 7292, docs/performance.md).

    Returns
    -------
    dict
        N, L0, R, rest_on, Cs_ref, Cb_ref, parity, stretching_ratio, prestress, ``Cs`` (the lattice's C_s
        in its own units, already divided by the ratio), ``Cb``, ``H_over_R``, ``d`` (sigma),
        the convergence measure (``converged``, ``stop_reason``, ``grad_norm``), ``on_site``,
        ``iterations`` and ``seconds``.
    """
    import time

    from . import compare as C

    f = check_positive_finite("stretching_ratio", stretching_ratio)
    spec = rescaled_spec(N, Cs_ref, Cb_ref, N_ref=N_ref)
    Cs, Cb = code_units(spec)
    t0 = time.perf_counter()
    rec, _ = C.discrete_state(N, Cs / f, Cb, rest_on, L0=spec.L0, prestress=prestress, check=False, method=method)
    return {"N": N, "L0": spec.L0, "R": spec.R, "rest_on": rest_on, "Cs_ref": Cs_ref, "Cb_ref": Cb_ref,
            "parity": refinement_parity(N), "stretching_ratio": f, "prestress": prestress, "Cs": Cs / f, "Cb": Cb,
            "H_over_R": rec["H"] / spec.R, "d": rec.get("d"), "converged": rec["converged"],
            "stop_reason": rec["stop_reason"], "grad_norm": rec["grad_norm"], "on_site": rec.get("on_site"),
            "iterations": rec.get("iterations"), "seconds": time.perf_counter() - t0}


#: the lattice's continuum image built up one local modulus at a time
#: (:func:`local_moduli_shares`): the bead-sampled FEM with uniform moduli, with the lattice's
#: ring-averaged bending moduli, the same with the cross coefficient (the one that carries the
#: Gaussian modulus) kept uniform, with the local stretching moduli only, and with both
LOCAL_SHARE_VARIANTS = ("uniform", "bending", "bending-uniform-cross", "stretching", "both")


def local_moduli_shares(N: int, rest_on: str, Cs_ref: float, Cb_ref: float, *, N_ref: int = 812,
                        n_el: int = 200, ring_bonds: float = 2.0, tols: Sequence[float] = ()) -> dict:
    """How much of the lattice's departure from its isotropic continuum image each of its
    ring-averaged local moduli accounts for, at one point of the reference shell.

    The bead-sampled FEM at the reference shell's continuum constants is solved from the sphere
    with each variant of :data:`LOCAL_SHARE_VARIANTS`
    (:func:`fem_shell.lattice_image.lattice_moduli_profile`, rings ``ring_bonds`` bond lengths
    wide). ``bending-uniform-cross`` keeps the local ``beta_ss`` and ``beta_pp`` but a uniform
    ``beta_sp``: the cross term ``-beta_sp kappa/3 k_s k_p`` is where the lattice's Gaussian
    modulus (-4 kappa / 3) enters, and on a closed surface a uniform Gaussian modulus does
    not change the equilibrium, so that variant's difference to ``bending`` is the share of the
    Gaussian modulus' local variation. The local-moduli sphere is not stress-free where the
    moduli vary along the meridian: that bending prestress is part of these variants.

    Parameters
    ----------
    N, rest_on, Cs_ref, Cb_ref, N_ref, n_el, ring_bonds
        As :func:`local_moduli_indentation`.
    tols : sequence of float
        Further contact tolerances (sigma) at which to measure d of every variant.

    Returns
    -------
    dict
        N, L0, rest_on, Cs_ref, Cb_ref, ring_bonds; per variant ``H_over_R``, ``d`` (sigma, the
        default tolerance 0.1 L0), ``d_at_tol`` (one per ``tols``), ``converged``,
        ``grad_norm`` (each a dict keyed by variant).
    """
    import dataclasses

    from fem_shell.observables import indentation

    from . import compare as C

    spec = rescaled_spec(N, Cs_ref, Cb_ref, N_ref=N_ref)
    Cs, Cb = code_units(spec)

    def setup(bending, stretching):
        return C.fem_setup(N, Cs, Cb, adhesion="bead-sampled", rest_on=rest_on, n_el=n_el, L0=spec.L0,
                           bending_moduli=bending, stretching_moduli=stretching, ring_bonds=ring_bonds)

    local = setup("lattice-local", "uniform")
    setups = {"uniform": setup("uniform", "uniform"), "bending": local,
              "bending-uniform-cross": dataclasses.replace(local, beta_sp=(1.0,) * len(local.beta_sp)),
              "stretching": setup("uniform", "lattice-local"), "both": setup("lattice-local", "lattice-local")}
    out = {"N": N, "L0": spec.L0, "rest_on": rest_on, "Cs_ref": Cs_ref, "Cb_ref": Cb_ref, "ring_bonds": ring_bonds,
           "tols": list(tols), "H_over_R": {}, "d": {}, "d_at_tol": {}, "converged": {}, "grad_norm": {}}
    for name in LOCAL_SHARE_VARIANTS:
        eq = C.fem_state(setups[name])
        m = eq.setup.model().m
        out["H_over_R"][name] = eq.observables["H"] / spec.R
        out["d"][name] = eq.observables.get("d")
        out["d_at_tol"][name] = [indentation(m, eq.u, L0=spec.L0, tol=t)["d"] for t in tols]
        out["converged"][name] = eq.converged
        out["grad_norm"][name] = eq.residual_norm
    return out
