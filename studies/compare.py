"""The two models side by side, and the discrepancies between them taken apart.

Rows of one schema for both models (:data:`COMPARISON_COLUMNS`): the discrete shell
(:func:`discrete_row`) and the axisymmetric FEM (:func:`fem_row`) at the same (N, C_s,
C_b), with the indentation lengths, the energies (the bending energy also as the
difference from the undeformed sphere's, ``dE_b``: the two models' sphere energies differ
by a constant, see docs/fem.md) and the convergence measures.

The discrepancy analysis switches one difference between the models off at a time, each
an independent computation:

* ``fem / smeared``        the FEM as it is (adhesion smeared with the bead density);
* ``fem / bead-sampled``   the same continuum shell, adhesion summed over the lattice's
  beads at their reference arclengths from the resting site
  (:mod:`fem_shell.bead_adhesion`): the discreteness of the adhesion alone;
* ``discrete / no prestress`` the lattice with the bending force of its reference sphere
  cancelled (:mod:`discrete.prestress`): the lattice's elasticity with the continuum's
  stress-free reference;
* ``discrete``             the lattice as published;
* ``discrete / free``      the lattice without the wall: the dimple that the reference
  prestress leaves at a five-fold pole, measured by the same H.

:func:`decompose_indentation` returns the ladder and the share of the gap
``H(discrete) - H(fem)`` that each step accounts for; :func:`transition_ladder` does the
same for the flattened -> buckled transition at fixed C_s (discrete jump points from
chained sweeps, FEM folds and Maxwell point from :func:`fem_shell.api.fold_pair`);
:func:`sweep_comparison` runs both models and every variant along C_b at one C_s and
:func:`gap_decomposition` splits each transition gap; :func:`fem_critical_series` is the
FEM's critical point with its mesh-refinement error.
"""
from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

from adhesion_common.errors import ConvergenceError, ParameterError
from adhesion_common.mapping import DEFAULT_MAPPING, canonical_mapping, discrete_to_continuum

#: columns of comparison.csv, one row per model, mapping, rest_on, N, C_s, C_b and branch
COMPARISON_COLUMNS = (
    "model", "variant", "mapping", "bending", "adhesion", "rest_on", "protocol", "branch", "N", "R", "Cs", "Cb",
    "h", "H1", "H2", "H", "H_over_R", "d", "r", "w", "E_s", "E_b", "E_b_sphere", "dE_b", "W", "E_tot",
    "regime", "converged", "stop_reason", "grad_norm", "stable", "min_eigenvalue", "morse_index",
)
#: the variants of the discrepancy ladder, in order from the FEM to the discrete model
LADDER = ("fem", "fem-bead-sampled", "discrete-no-prestress", "discrete")


# ------------------------------------------------------------------ discrete side
def discrete_sphere_bending(N: int, Cb: float, L0: float = 0.1) -> float:
    """E_b (eps) of the undeformed geodesic sphere: ``C_b sum (1 - n.n)`` (7.32 C_b at N = 812)."""
    return Cb * _sphere_bending_per_cb(int(N), float(L0))


@functools.lru_cache(maxsize=32)
def _sphere_bending_per_cb(N: int, L0: float) -> float:
    from discrete.energy import bending_energy
    from discrete.mesh import geodesic_shell

    m = geodesic_shell(N, L0)
    return bending_energy(np.asarray(m.positions), m.faces, m.hinges, 1.0)


def discrete_state(N: int, Cs: float, Cb: float, rest_on: str = "five-fold", *,
                   init: np.ndarray | None = None, prestress: bool = True, adhesion: bool = True,
                   protocol: str = "pole-balanced", gtol: float = 1e-7, check: bool = True,
                   L0: float = 0.1, method: str = "lbfgs-jit") -> tuple[dict, np.ndarray]:
    """One minimized state of the lattice and its record (plain data).

    Parameters
    ----------
    N, Cs, Cb : int, float, float
    rest_on : {"five-fold", "six-fold", "face"}
        The site under the pole of the start sphere (``discrete.sites``).
    init : (N, 3) array, optional
        Start positions (default: the sphere resting on ``rest_on``).
    prestress : bool
        False cancels the bending force of the reference sphere
        (:class:`discrete.prestress.ModifiedShellEnergy`, a diagnostic).
    adhesion : bool
        False removes the wall (the free shell; the start sphere keeps its height).
    protocol, gtol, check
        As :func:`discrete.relax.relax` (only the unmodified model takes ``true-minimum``).
    method : str
        The minimizer of the unmodified model (:func:`discrete.relax.relax`; the
        diagnostic energies run ``lbfgs``). ``"lbfgs-polish"`` is the fast one at
        N >= 7292 (docs/performance.md, seventh round).

    Returns
    -------
    record : dict
        Observables (docs/observables.md with the rest site as the pole), energies and convergence
        (``converged``, ``stop_reason``, ``grad_norm``; ``stable`` and ``min_eigenvalue``
        when checked).
    x : (N, 3) array
        Final positions (sigma).
    """
    from discrete.mesh import geodesic_shell
    from discrete.relax import relax, site_observables
    from discrete.sites import resting_positions

    mesh = geodesic_shell(N, L0)
    x_ref = resting_positions(mesh, rest_on)
    start = x_ref if init is None else np.asarray(init, dtype=float).reshape(-1, 3)
    if prestress and adhesion:
        res = relax(N=N, Cs=Cs, Cb=Cb, L0=L0, init=start, protocol=protocol, gtol=gtol, check=check,
                    rest_on=rest_on, method=method)
        rec = res.as_dict()
        rec.update(variant="discrete", rest_on=rest_on)
        return rec, res.x
    if protocol != "pole-balanced":
        raise ParameterError("the modified (diagnostic) energies run only the pole-balanced protocol")
    from discrete.energy import ElasticConstants, ShellEnergy
    from discrete.minimize import minimize
    from discrete.prestress import ModifiedShellEnergy
    from discrete.stability import check_stability

    base = ShellEnergy(mesh, ElasticConstants(Cs, Cb))
    energy = ModifiedShellEnergy(base, x_ref, adhesion=adhesion, cancel_prestress=not prestress)
    res = minimize(energy, start, method="lbfgs", gtol=gtol)
    x = res.x.copy()
    if not adhesion:  # the free shell floats: put its lowest bead back where the sphere's was
        x[:, 2] += float(x_ref[:, 2].min() - x[:, 2].min())
    rec = site_observables(x, mesh, Cs, Cb, rest_on)
    stab = None
    if check and res.converged and adhesion:
        stab, _ = check_stability(energy, x.ravel())
    rec.update(N=N, R=mesh.R, L0=L0, Cs=Cs, Cb=Cb, rest_on=rest_on, protocol="pole-balanced",
               converged=res.converged, stop_reason=res.reason, grad_norm=res.grad_max, iterations=res.iterations,
               stable=None if stab is None else stab.stable,
               min_eigenvalue=None if stab is None else stab.min_eigenvalue,
               variant="discrete-no-prestress" if adhesion else "discrete-free")
    return rec, x


def discrete_row(rec: dict, branch: str = "", mapping: str = DEFAULT_MAPPING) -> dict:
    """A comparison row from a discrete record (adds h under ``mapping``, H/R, E_b(sphere), dE_b).

    The lattice's state does not depend on the mapping; only its thickness h does.
    """
    N, Cs, Cb = int(rec["N"]), float(rec["Cs"]), float(rec["Cb"])
    L0 = float(rec.get("L0", 0.1))
    R = float(rec.get("R") or _radius(N, L0))
    Eb0 = discrete_sphere_bending(N, Cb, L0)
    row = {k: rec.get(k) for k in COMPARISON_COLUMNS}
    row.update(model="discrete", variant=rec.get("variant", "discrete"), mapping=canonical_mapping(mapping),
               bending="normal-normal", adhesion="beads", rest_on=rec.get("rest_on", "five-fold"),
               protocol=rec.get("protocol", "pole-balanced"), branch=branch, R=R,
               h=discrete_to_continuum(Cs, Cb, L0, N=N, R=R, mapping=mapping).h,
               H_over_R=None if rec.get("H") is None else rec["H"] / R, E_b_sphere=Eb0,
               dE_b=None if rec.get("E_b") is None else rec["E_b"] - Eb0,
               morse_index=rec.get("morse_index", rec.get("n_negative_eigenvalues")))
    return row


def _radius(N: int, L0: float = 0.1) -> float:
    from discrete.mesh import geodesic_radius

    return geodesic_radius(N, L0)


# ------------------------------------------------------------------ FEM side
def fem_setup(N: int, Cs: float, Cb: float, *, adhesion: str = "smeared", rest_on: str = "five-fold",
              bending: str = "zero-spontaneous", n_el: int = 200, L0: float = 0.1,
              mapping: str = DEFAULT_MAPPING, bending_moduli: str = "uniform", ring_bonds: float = 2.0,
              stretching_moduli: str = "uniform"):
    """The FEM setup of a comparison point (:func:`fem_shell.lattice_image.lattice_image_setup`).

    ``adhesion="smeared"`` is the reference FEM (``rest_on`` is not used); ``"bead-sampled"``
    sums the wall over the beads of the lattice resting on ``rest_on``, and
    ``bending_moduli``/``stretching_moduli`` = ``"lattice-local"`` give it the lattice's local
    moduli about that site, averaged over rings ``ring_bonds`` bond lengths wide.
    """
    from fem_shell.lattice_image import lattice_image_setup

    return lattice_image_setup(adhesion=adhesion, rest_on=rest_on if adhesion != "smeared" else "",
                               bending_moduli=bending_moduli, stretching_moduli=stretching_moduli,
                               ring_bonds=ring_bonds, N=N, Cs=Cs, Cb=Cb, L0=L0, bending=bending, n_el=n_el,
                               mapping=mapping)


def fem_sphere_bending(setup) -> float:
    """E_b (eps) of the FEM's undeformed sphere (8 pi kappa zero-spontaneous, 0 classical)."""
    from fem_shell.api import sphere_start

    return float(setup.model().assemble(sphere_start(setup), setup.coefficients(), order=0).parts["E_b"])


def fem_row(eq, branch: str = "", variant: str | None = None) -> dict:
    """A comparison row from a FEM :class:`~fem_shell.api.Equilibrium`."""
    S = eq.setup
    o = eq.observables
    Eb0 = fem_sphere_bending(S)
    sampled = hasattr(S, "bead_s")
    row = {k: None for k in COMPARISON_COLUMNS}
    row.update(model="fem", variant=variant or _setup_variant(S), mapping=S.mapping,
               bending=S.bending, adhesion="bead-sampled" if sampled else "smeared",
               rest_on=S.site if sampled else "", protocol="", branch=branch, N=S.N, R=S.R, Cs=S.Cs, Cb=S.Cb,
               h=S.continuum().h, E_b_sphere=Eb0, dE_b=o["E_b"] - Eb0, converged=eq.converged,
               stop_reason=eq.reason, grad_norm=eq.residual_norm, stable=eq.morse_index == 0,
               min_eigenvalue=float(eq.lowest_eigenvalues[0]) if len(eq.lowest_eigenvalues) else None,
               morse_index=eq.morse_index)
    for k in ("H1", "H2", "H", "d", "r", "w", "E_s", "E_b", "W", "E_tot"):
        v = o.get(k)
        row[k] = None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)
    row["H_over_R"] = row["H"] / S.R
    row["regime"] = "buckled" if o.get("buckled") else "flattened"
    return row


def fem_state(setup, start: str = "sphere"):
    """FEM equilibrium from the sphere (``"sphere"``) or on the buckled branch (``"buckled"``)."""
    from fem_shell import api

    if start == "sphere":
        return api.solve_equilibrium(setup)
    if start == "buckled":
        return api.reach_buckled(setup)
    raise ParameterError(f"start must be 'sphere' or 'buckled'; got {start!r}")


# ------------------------------------------------------------------ indentation ladder
@dataclass
class Decomposition:
    """The gap H(discrete) - H(FEM) at one point split into the contributions of its causes.

    Attributes
    ----------
    N, Cs, Cb, rest_on
    H : dict
        H (sigma) of every ladder variant (:data:`LADDER`), plus ``discrete-free`` (the
        free shell's H: the dimple of the reference prestress) and ``fem-classical``.
    contributions : dict
        ``adhesion sampling`` = H(fem-bead-sampled) - H(fem);
        ``reference prestress`` = H(discrete) - H(discrete-no-prestress);
        ``residual`` = H(discrete-no-prestress) - H(fem-bead-sampled): what neither explains
        (the lattice's elastic response against the continuum's);
        ``bending model`` = H(fem-classical) - H(fem), for reference (not a step of the ladder).
    records : list of dict
        Comparison rows of all variants.
    """

    N: int
    Cs: float
    Cb: float
    rest_on: str
    H: dict
    contributions: dict
    records: list = field(default_factory=list)
    #: variant -> (horizontal distance from the axis, height above the contact plane), sigma
    profiles: dict = field(default_factory=dict)

    @property
    def gap(self) -> float:
        return self.H["discrete"] - self.H["fem"]

    def shares(self) -> dict:
        """Contributions as fractions of the gap (None when the gap vanishes)."""
        g = self.gap
        return {k: (v / g if g != 0 else None) for k, v in self.contributions.items()}

    def as_dict(self) -> dict:
        return {"N": self.N, "Cs": self.Cs, "Cb": self.Cb, "rest_on": self.rest_on, "H": dict(self.H),
                "gap": self.gap, "contributions": dict(self.contributions), "shares": self.shares()}


def decompose_indentation(N: int, Cs: float, Cb: float, rest_on: str = "five-fold",
                          n_el: int = 200) -> Decomposition:
    """The indentation ladder of :data:`LADDER` at one (N, C_s, C_b), from the sphere start.

    Raises
    ------
    ConvergenceError
        If a discrete minimization or a FEM solve does not converge (a ladder of
        unconverged numbers would mean nothing).
    """
    rows, profiles = [], {}
    S = fem_setup(N, Cs, Cb, n_el=n_el)
    for variant, setup in (("fem", S), ("fem-bead-sampled", fem_setup(N, Cs, Cb, adhesion="bead-sampled",
                                                                      rest_on=rest_on, n_el=n_el)),
                           ("fem-classical", S.with_(bending="classical"))):
        eq = fem_state(setup)
        rows.append(fem_row(eq, variant=variant))
        _, X = setup.meridian().sample(eq.u, per_element=8)
        profiles[variant] = (X[:, 0], X[:, 1] - X[:, 1].min())
    for variant, kw in (("discrete-no-prestress", {"prestress": False}), ("discrete", {}),
                        ("discrete-free", {"adhesion": False})):
        rec, x = discrete_state(N, Cs, Cb, rest_on, check=(variant == "discrete"), **kw)
        rec["variant"] = variant
        rows.append(discrete_row(rec))
        profiles[variant] = bead_profile(x, rest_on)
    bad = [r["variant"] for r in rows if not r["converged"]]
    if bad:
        raise ConvergenceError(f"not converged at N={N}, Cs={Cs:g}, Cb={Cb:g}, {rest_on}: {', '.join(bad)}")
    H = {r["variant"]: float(r["H"]) for r in rows}
    contrib = {
        "adhesion sampling": H["fem-bead-sampled"] - H["fem"],
        "reference prestress": H["discrete"] - H["discrete-no-prestress"],
        "residual": H["discrete-no-prestress"] - H["fem-bead-sampled"],
        "bending model": H["fem-classical"] - H["fem"],
    }
    return Decomposition(N=N, Cs=Cs, Cb=Cb, rest_on=rest_on, H=H, contributions=contrib, records=rows,
                         profiles=profiles)


def bead_profile(x: np.ndarray, rest_on: str = "five-fold", L0: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal distance of every bead from the vertical axis through the rest site and
    its height above the lowest bead (sigma): the discrete counterpart of the meridian."""
    from discrete.mesh import geodesic_shell
    from discrete.sites import rest_site

    x = np.asarray(x, dtype=float).reshape(-1, 3)
    site = rest_site(geodesic_shell(len(x), L0), rest_on)
    p = site.point(x)
    return np.hypot(x[:, 0] - p[0], x[:, 1] - p[1]), x[:, 2] - x[:, 2].min()


# ------------------------------------------------------------------ transition ladder
def chained_sweep(N: int, Cs: float, Cb_values: Sequence[float], rest_on: str = "five-fold", *,
                  prestress: bool = True, init: np.ndarray | None = None, check: bool = False,
                  on_record=None, L0: float = 0.1, method: str = "lbfgs-jit") -> tuple[list[dict], np.ndarray]:
    """Quasi-static sweep: each C_b starts from the previous state (pole-balanced).

    Returns the records (in sweep order, with ``Cb``) and the last positions, so that a
    sweep back can start from there (the hysteresis loop). ``L0`` is the mean bond length
    (sigma); ``method`` the minimizer (:func:`discrete_state`).
    """
    recs = []
    x = init
    for Cb in Cb_values:
        rec, x = discrete_state(N, Cs, float(Cb), rest_on, init=x, prestress=prestress, check=check, L0=L0,
                                method=method)
        recs.append(rec)
        if on_record is not None:
            on_record(rec)
    return recs, x


def is_buckled(rec: dict) -> bool:
    """Buckled = the bottom pole has left the contact (the regime label of either model)."""
    return rec.get("regime") in ("isotropic", "anisotropic", "multi", "buckled")


def jump_points(down: list[dict], up: list[dict]) -> dict:
    """Where a chained sweep leaves each branch.

    ``Cb_low``: midpoint of the last flattened and the first buckled C_b on the way down
    (the flattened branch ends); ``Cb_high``: midpoint of the last buckled and the first
    flattened C_b on the way up (the buckled branch ends); ``*_err``: half the step.
    """
    def first_change(recs, from_buckled):
        for a, b in zip(recs[:-1], recs[1:]):
            if is_buckled(a) == from_buckled and is_buckled(b) != from_buckled:
                return 0.5 * (a["Cb"] + b["Cb"]), 0.5 * abs(a["Cb"] - b["Cb"])
        return None, None

    lo, lo_err = first_change(down, False)
    hi, hi_err = first_change(up, True)
    return {"Cb_low": lo, "Cb_low_err": lo_err, "Cb_high": hi, "Cb_high_err": hi_err}


def transition_ladder(N: int, Cs: float, Cb_down: Sequence[float], Cb_up: Sequence[float],
                      rest_sites: Iterable[str] = ("five-fold", "six-fold"), n_el: int = 200,
                      Cb_start: float = 40.0, on_record=None,
                      no_prestress_sites: Iterable[str] | None = None) -> tuple[list[dict], list[dict]]:
    """Transition points of every variant at fixed C_s.

    Discrete variants (each rest site, with and without the reference prestress):
    chained sweeps down ``Cb_down`` from the sphere and back up ``Cb_up`` from the last
    state, jump points by :func:`jump_points` (the prestress-free lattice only on
    ``no_prestress_sites``, default every rest site). FEM variants (smeared, and bead-sampled
    for each rest site): the folds, the Maxwell point and the steepest point of
    :func:`fem_transition`.

    Returns
    -------
    summary : list of dict
        One row per variant: model, variant, rest_on, Cb_low, Cb_high (+ errors), maxwell_Cb.
    sweep_rows : list of dict
        Comparison rows of every discrete sweep point (branch ``down`` or ``up``).
    """
    summary, rows = [], []
    rest_sites = tuple(rest_sites)
    no_prestress = set(rest_sites if no_prestress_sites is None else no_prestress_sites)
    summary.append(fem_transition(fem_setup(N, Cs, Cb_start, n_el=n_el)))
    for site in rest_sites:
        summary.append(fem_transition(fem_setup(N, Cs, Cb_start, adhesion="bead-sampled", rest_on=site, n_el=n_el)))
    for site in rest_sites:
        for prestress in ((True, False) if site in no_prestress else (True,)):
            down, x = chained_sweep(N, Cs, Cb_down, site, prestress=prestress, on_record=on_record)
            up, _ = chained_sweep(N, Cs, Cb_up, site, prestress=prestress, init=x, on_record=on_record)
            variant = "discrete" if prestress else "discrete-no-prestress"
            for branch, recs in (("down", down), ("up", up)):
                for r in recs:
                    r["variant"] = variant
                    rows.append(discrete_row(r, branch=branch))
            jp = jump_points(down, up)
            ci, ci_err = inflection_point(down)
            summary.append({"model": "discrete", "variant": variant, "mapping": "", "rest_on": site, **jp,
                            "maxwell_Cb": None, "Cb_inflection": ci, "Cb_inflection_err": ci_err,
                            "all_converged": all(r["converged"] for r in down + up)})
    return summary, rows


# ------------------------------------------------------------------ C_b sweeps of both models
def fem_branch_rows(setup, Cb_values: Sequence[float], Cb_start: float = 40.0) -> tuple[list[dict], dict]:
    """FEM equilibria at the given C_b on every branch (flattened, unstable, buckled).

    The branch is traced by pseudo-arclength from ``Cb_start`` down past the smallest
    ``Cb_values``; it is cut at its folds into segments, and on every segment that
    spans a requested C_b the equilibrium there is solved by Newton from the nearest
    traced state (so every row is a converged equilibrium, not an interpolation).

    Returns
    -------
    rows : list of dict
        Comparison rows; ``branch`` is ``flattened``, ``unstable`` or ``buckled``.
    folds : dict
        ``Cb_low``, ``Cb_high`` of the traced branch (None without hysteresis).
    """
    from fem_shell import api

    lo = 0.9 * min(Cb_values)
    br = api.solve_branch(setup.with_(Cb=Cb_start), "Cb", stop=(lo, 1.01 * Cb_start), method="arclength",
                          max_steps=800)
    Cb = br.column("Cb")
    cuts = [0] + list(br.folds) + [len(Cb) - 1]
    fold_cb = sorted(float(Cb[i]) for i in br.folds)
    folds = {"Cb_low": fold_cb[0] if len(fold_cb) >= 2 else None,
             "Cb_high": fold_cb[-1] if len(fold_cb) >= 2 else None, "reason": br.reason}
    rows = []
    for k in range(len(cuts) - 1):
        a, b = cuts[k], cuts[k + 1]
        seg = np.arange(a, b + 1)
        cmin, cmax = Cb[seg].min(), Cb[seg].max()
        for c in Cb_values:
            if not (cmin <= c <= cmax):
                continue
            j = seg[int(np.argmin(np.abs(np.log(Cb[seg]) - math.log(c))))]
            eq = _solve_at_cb(setup.with_(Cb=float(c)), br.states[j], float(br.rows[j]["lam"]))
            if eq is None:
                continue
            name = ("flattened" if k == 0 else "buckled" if k == len(cuts) - 2 else "unstable")
            if len(cuts) == 2:
                name = "buckled" if eq.observables.get("buckled") else "flattened"
            rows.append(fem_row(eq, branch=name))
    return rows, folds


def _solve_at_cb(setup, u0: np.ndarray, lam0: float):
    """Equilibrium at ``setup.Cb`` by Newton from a traced state ``u0`` (at ln C_b = lam0).

    The parameter is imposed as the linear constraint ln C_b = const (the continuation
    corrector's form, with the residual-norm line search): the plain fixed-parameter
    Newton of :func:`fem_shell.api.solve_equilibrium` can stall at the round-off floor
    on the buckled branch of stiff shells. None if it does not converge.
    """
    from fem_shell.equilibrium import make_equilibrium
    from fem_shell.newton import newton

    P = setup.problem("Cb", log=True)
    r = newton(P, u0, lam0, constraint=(np.zeros(len(u0)), 1.0, math.log(setup.Cb)), raise_on_failure=False)
    if not r.converged:
        return None
    return make_equilibrium(setup, setup.problem("Cb", log=False), r.u, setup.Cb, r)


# ------------------------------------------------------------------ critical points
CRITICAL_COLUMNS = ("model", "variant", "mapping", "bending", "rest_on", "N", "Cs_c", "Cs_c_err", "Cb_c", "Cb_c_err",
                    "H_over_R_c", "H_over_R_c_err", "h_over_R_c", "h_over_R_c_err", "H_over_h_c", "H_over_h_c_err",
                    "converged", "method", "n_el")


def fem_variant(adhesion: str = "smeared", bending_moduli: str = "uniform", stretching_moduli: str = "uniform") -> str:
    """The FEM's label in comparison tables: ``fem``, ``fem-bead-sampled`` or, with the
    lattice's local bending moduli, ``fem-local-moduli`` (``fem-local-moduli-stretching``
    with its local stretching moduli too)."""
    if bending_moduli == "lattice-local":
        return "fem-local-moduli" + ("-stretching" if stretching_moduli == "lattice-local" else "")
    return "fem-bead-sampled" if adhesion == "bead-sampled" else "fem"


def _setup_variant(setup) -> str:
    return fem_variant("bead-sampled" if hasattr(setup, "bead_s") else "smeared",
                       "lattice-local" if hasattr(setup, "beta_ss") else "uniform",
                       "lattice-local" if len(getattr(setup, "alpha_ss", ())) else "uniform")


def fem_critical_point(N: int, *, adhesion: str = "smeared", rest_on: str = "five-fold",
                       bending: str = "zero-spontaneous", n_el: int = 200, xtol: float = 1e-5,
                       n_steps: int = 70, mapping: str = DEFAULT_MAPPING, bending_moduli: str = "uniform",
                       ring_bonds: float = 2.0, stretching_moduli: str = "uniform") -> dict:
    """The FEM's cusp (:func:`fem_shell.api.locate_cusp`) as a critical_points.csv row.

    Errors: the cusp is converged in the mesh to ~1e-5 relative at n_el = 200
    (docs/fem.md); the C_s root tolerance ``xtol`` (in ln C_s) bounds the error in C_s,
    and we report ``xtol * value`` for every quantity (an upper bound of the
    discretization and root-finding error, not of the model error).
    """
    from fem_shell import api

    R = _radius(N)
    # the cusp scales like C_s ~ N (the shell's area in bonds); bracket generously
    Cs_scale = 162.4 * N / 812.0
    S = fem_setup(N, 900.0, 40.0, adhesion=adhesion, rest_on=rest_on, bending=bending, n_el=n_el, mapping=mapping,
                  bending_moduli=bending_moduli, ring_bonds=ring_bonds, stretching_moduli=stretching_moduli)
    c = api.locate_cusp(S, Cs_bracket=(0.35 * Cs_scale, 3.0 * Cs_scale), xtol=xtol, n_steps=n_steps,
                        Cb_start=40.0 * N / 812.0)
    rel = max(xtol, 1e-5)
    row = {"model": "fem", "variant": fem_variant(adhesion, bending_moduli, stretching_moduli), "mapping": S.mapping, "bending": bending, "rest_on": rest_on if adhesion == "bead-sampled" else "",
           "N": N, "Cs_c": c.Cs_c, "Cb_c": c.Cb_c, "H_over_R_c": c.H_over_R_c, "h_over_R_c": c.h_over_R_c,
           "H_over_h_c": c.H_over_h_c, "converged": c.converged, "method": "cusp (fold merger)"}
    for k in ("Cs_c", "Cb_c", "H_over_R_c", "h_over_R_c", "H_over_h_c"):
        row[k + "_err"] = rel * abs(row[k])
    _ = R
    return row


def fem_critical_series(N: int, *, adhesion: str = "smeared", rest_on: str = "five-fold",
                        bending: str = "zero-spontaneous", mapping: str = DEFAULT_MAPPING,
                        n_els: Sequence[int] = (100, 200, 400), xtol: float = 1e-5, log=None,
                        bending_moduli: str = "uniform", ring_bonds: float = 2.0) -> dict:
    """The FEM cusp on a series of meshes, as one critical_points.csv row.

    The value is the finest mesh's; ``*_err`` is the largest deviation of a coarser mesh
    from it (the mesh-refinement spread, an upper bound of the finest mesh's own
    discretization error when the series converges), or the root tolerance ``xtol``
    (relative) if larger. The per-mesh values are kept in ``meshes``. A cusp that fails on
    one mesh is reported with ``converged`` False and its message in ``method``.
    """
    say = log or (lambda m: None)
    per = []
    for n_el in sorted(n_els):
        say(f"FEM cusp N={N} {adhesion} {rest_on if adhesion != 'smeared' else ''} mapping={mapping} n_el={n_el}")
        t0 = time.perf_counter()
        try:
            r = fem_critical_point(N, adhesion=adhesion, rest_on=rest_on, bending=bending, n_el=n_el, xtol=xtol,
                                   mapping=mapping, bending_moduli=bending_moduli, ring_bonds=ring_bonds)
        except Exception as exc:  # a failed cusp is reported, not hidden
            r = {"model": "fem", "variant": fem_variant(adhesion, bending_moduli),
                 "mapping": canonical_mapping(mapping), "bending": bending,
                 "rest_on": rest_on if adhesion == "bead-sampled" else "", "N": N, "converged": False,
                 "method": f"cusp failed at n_el={n_el}: {exc}"}
        r["n_el"] = n_el
        r["seconds"] = time.perf_counter() - t0
        per.append(r)
    ok = [r for r in per if r.get("converged") and r.get("Cs_c") is not None]
    if not ok:
        out = dict(per[-1])
        out["meshes"] = per
        return out
    best = ok[-1]
    out = {k: best.get(k) for k in CRITICAL_COLUMNS}
    for q in ("Cs_c", "Cb_c", "H_over_R_c", "h_over_R_c", "H_over_h_c"):
        spread = max((abs(r[q] - best[q]) for r in ok[:-1]), default=0.0)
        out[q + "_err"] = max(spread, xtol * abs(best[q]))
    out["converged"] = len(ok) == len(per)
    out["method"] = (f"cusp (fold merger), n_el = {', '.join(str(r['n_el']) for r in per)}; "
                     "error = max(mesh spread, root tolerance)")
    out["n_el"] = best["n_el"]
    out["meshes"] = [{k: r.get(k) for k in ("n_el", "Cs_c", "Cb_c", "H_over_R_c", "h_over_R_c", "H_over_h_c",
                                             "converged", "seconds", "method")} for r in per]
    return out


def sphere_adhesion(N: int, rest_on: str = "five-fold", L0: float = 0.1, n_el: int = 200) -> dict:
    """The wall energy of the undeformed sphere with its lowest point at the potential
    minimum: summed over the lattice's beads, summed over the same beads on the FEM's
    meridian (bead-sampled) and smeared (the FEM), with the net wall force of each (eps/sigma,
    upward positive). The sphere is not deformed, so this isolates the discreteness of the
    adhesion from any elastic response."""
    from adhesion_common.potential import wall_energy_per_bead, wall_force_per_bead
    from discrete.mesh import geodesic_shell
    from discrete.sites import resting_positions
    from fem_shell.api import sphere_start

    mesh = geodesic_shell(N, L0)
    x = resting_positions(mesh, rest_on)
    z = x[:, 2]
    out = {"N": N, "rest_on": rest_on, "W_beads": float(np.sum(wall_energy_per_bead(z))),
           "F_beads": float(-np.sum(wall_force_per_bead(z)))}
    for label, adh in (("smeared", "smeared"), ("bead_sampled", "bead-sampled")):
        S = fem_setup(N, 100.0, 1.0, adhesion=adh, rest_on=rest_on, L0=L0, n_el=n_el)
        model, c = S.model(), S.coefficients()
        u = sphere_start(S)
        a = model.assemble(u, c, order=1, apply_bc=False)
        g = model.assemble(u, type(c)(adhesion=c.adhesion), order=1, apply_bc=False).grad
        out[f"W_{label}"] = float(a.parts["W"])
        out[f"F_{label}"] = float(-np.sum(g[1::3]))
    return out


# ------------------------------------------------------------------ C_b sweeps at one C_s, every variant
def inflection_point(recs: Sequence[dict]) -> tuple[float | None, float | None]:
    """Where a sweep's H changes fastest: the midpoint (in ln C_b) of the pair of
    neighbouring records with the largest ``|dH / d ln C_b|``, and half that interval
    (C_b). Defined for a continuous transition as for a jump (there it brackets the jump)."""
    pts = sorted((float(r["Cb"]), float(r["H"])) for r in recs if r.get("H") is not None)
    if len(pts) < 2:
        return None, None
    best, where = -1.0, None
    for (c1, h1), (c2, h2) in zip(pts[:-1], pts[1:]):
        if c2 <= c1:
            continue
        slope = abs(h2 - h1) / (math.log(c2) - math.log(c1))
        if slope > best:
            best, where = slope, (c1, c2)
    c1, c2 = where
    return math.sqrt(c1 * c2), 0.5 * (c2 - c1)


def fem_transition(setup, Cb_start: float | None = None) -> dict:
    """Both folds of the hysteresis loop (None below the cusp), the Maxwell C_b and the
    steepest point of the S-curve (``Cb_inflection``, ``H_inflection``: the transition
    point also where it is continuous) of a FEM setup at its C_s, with the setup's labels."""
    from fem_shell import api

    fp = api.fold_pair(setup, Cb_start=Cb_start)
    sampled = hasattr(setup, "bead_s")
    return {"model": "fem", "variant": _setup_variant(setup), "mapping": setup.mapping,
            "rest_on": setup.site if sampled else "", "N": setup.N, "Cs": setup.Cs,
            "Cb_low": fp.Cb_low, "Cb_high": fp.Cb_high, "H_low": fp.H_low, "H_high": fp.H_high,
            "maxwell_Cb": api.maxwell_cb(fp) if fp.Cb_low is not None else None,
            "Cb_inflection": fp.Cb_inflection, "H_inflection": fp.H_inflection,
            "max_residual_norm": fp.max_residual_norm}


def sweep_comparison(N: int, Cs: float, Cb_down: Sequence[float], Cb_up: Sequence[float], *,
                     rest_sites: Sequence[str] = ("five-fold", "six-fold"),
                     no_prestress_sites: Sequence[str] = ("five-fold",),
                     mappings: Sequence[str] = ("lattice", "measured"), n_el: int = 200,
                     Cb_start: float = 40.0, on_record=None, log=None) -> tuple[list[dict], list[dict]]:
    """Both models along C_b at one C_s, every variant of the discrepancy ladder.

    Discrete (chained pole-balanced sweeps down from the sphere and back up, no
    stability check): the lattice on every rest site, and the prestress-free lattice on
    ``no_prestress_sites``. FEM: the traced branch under every mapping (rows at the
    sweep's C_b on each of its segments), the folds, Maxwell point and steepest point
    under every mapping, and the bead-sampled FEM's for every rest site (lattice mapping).

    Returns
    -------
    summary : list of dict
        One row per variant: model, variant, mapping, rest_on, Cs, Cb_low, Cb_high (+
        ``*_err`` for the discrete grid), maxwell_Cb, Cb_inflection (+ err), all_converged.
    rows : list of dict
        Comparison rows (:data:`COMPARISON_COLUMNS`); discrete rows once per mapping
        (only h differs).
    """
    say = log or (lambda m: None)
    summary, rows = [], []
    for mp in mappings:
        S = fem_setup(N, Cs, Cb_start, n_el=n_el, mapping=mp)
        say(f"  FEM branch Cs={Cs:g} mapping={mp}")
        frows, _ = fem_branch_rows(S, sorted(set(Cb_down) | set(Cb_up)), Cb_start=Cb_start)
        rows += frows
        t = fem_transition(S.with_(Cb=Cb_start))
        t.update(all_converged=all(r["converged"] for r in frows))
        summary.append(t)
    for site in rest_sites:
        say(f"  FEM bead-sampled folds Cs={Cs:g} {site}")
        t = fem_transition(fem_setup(N, Cs, Cb_start, adhesion="bead-sampled", rest_on=site, n_el=n_el))
        t.update(all_converged=True)
        summary.append(t)
    runs = [(site, True) for site in rest_sites] + [(site, False) for site in no_prestress_sites]
    for site, prestress in runs:
        variant = "discrete" if prestress else "discrete-no-prestress"
        say(f"  discrete sweep Cs={Cs:g} {site} {variant}")
        down, x = chained_sweep(N, Cs, Cb_down, site, prestress=prestress, on_record=on_record)
        up, _ = chained_sweep(N, Cs, Cb_up, site, prestress=prestress, init=x, on_record=on_record)
        for branch, recs in (("down", down), ("up", up)):
            for r in recs:
                r["variant"] = variant
                for mp in mappings:
                    rows.append(discrete_row(r, branch=branch, mapping=mp))
        jp = jump_points(down, up)
        ci, ci_err = inflection_point(down)
        summary.append({"model": "discrete", "variant": variant, "mapping": "", "rest_on": site, "N": N, "Cs": Cs,
                        **jp, "maxwell_Cb": None, "Cb_inflection": ci, "Cb_inflection_err": ci_err,
                        "all_converged": all(r["converged"] for r in down + up)})
    return summary, rows


#: the transition quantities :func:`gap_decomposition` splits
GAP_QUANTITIES = ("Cb_low", "Cb_high", "Cb_inflection")


def gap_decomposition(summary: list[dict], rest_on: str, quantities: Sequence[str] = GAP_QUANTITIES) -> list[dict]:
    """Split the gap discrete - FEM (lattice mapping) of each transition quantity into the
    ladder's steps at one C_s: ``adhesion sampling`` (bead-sampled FEM on ``rest_on`` -
    FEM), ``reference prestress`` (lattice - prestress-free lattice), ``residual`` (the
    rest); and, beside the ladder, ``mapping`` (FEM measured - FEM lattice). Without the
    prestress-free lattice on that site, ``reference prestress`` is empty and the
    residual is everything the sampling does not explain. ``Cb_inflection`` (the steepest
    point) is split only where the FEM has no hysteresis loop (a continuous transition).
    Errors: the discrete half grid steps (the FEM's are far smaller)."""
    def pick(model, variant, site, mapping=None):
        for s in summary:
            if (s["model"] == model and s["variant"] == variant and (s.get("rest_on") or "") == site
                    and (mapping is None or s.get("mapping") == mapping)):
                return s
        return None

    f, fm = pick("fem", "fem", "", "lattice"), pick("fem", "fem", "", "measured")
    fb = pick("fem", "fem-bead-sampled", rest_on)
    dn, d = pick("discrete", "discrete-no-prestress", rest_on), pick("discrete", "discrete", rest_on)
    out = []
    if f is None or d is None:
        return out
    for q in quantities:
        vf, vd = f.get(q), d.get(q)
        if vf is None or vd is None:
            continue
        if q == "Cb_inflection" and f.get("Cb_low") is not None:
            continue  # with a hysteresis loop the transition points are the folds, not the S-curve's steepest point
        e_d = d.get(q + "_err") or 0.0
        row = {"quantity": q, "rest_on": rest_on, "Cs": d.get("Cs"), "N": d.get("N"), "fem": vf,
               "fem-measured": None if fm is None else fm.get(q), "fem-bead-sampled": None if fb is None else fb.get(q),
               "discrete-no-prestress": None if dn is None else dn.get(q), "discrete": vd, "gap": vd - vf,
               "gap_err": e_d}
        vb = row["fem-bead-sampled"]
        vn = row["discrete-no-prestress"]
        e_n = (dn.get(q + "_err") or 0.0) if dn is not None else 0.0
        contrib = {"adhesion sampling": (None if vb is None else vb - vf, 0.0),
                   "reference prestress": (None if vn is None else vd - vn, math.hypot(e_d, e_n)),
                   "residual": ((vn if vn is not None else vd) - (vb if vb is not None else vf),
                                e_n if vn is not None else e_d),
                   "mapping": (None if row["fem-measured"] is None else row["fem-measured"] - vf, 0.0)}
        gap = row["gap"]
        for k, (c, e) in contrib.items():
            row[k] = c
            row[k + "_err"] = e if c is not None else None
            row[k + " share"] = (c / gap) if (c is not None and gap) else None
        out.append(row)
    return out


# ------------------------------------------------------------------ the FEM's shape on the lattice
def lattice_from_meridian(setup, u: np.ndarray, rest_on: str = "five-fold", L0: float = 0.1) -> np.ndarray:
    """Bead positions (N, 3) of the lattice deformed into the axisymmetric FEM state ``u``.

    Every bead keeps its azimuth about the axis through ``rest_on`` and is placed at the
    point of the FEM's meridian at its reference arclength ``R theta`` from the site
    (the map the bead-sampled adhesion uses): the continuum's state, sampled by the
    lattice, as a start for the discrete minimizer.
    """
    from discrete.mesh import geodesic_shell
    from discrete.sites import resting_positions
    from fem_shell.bead_adhesion import bead_arclengths

    mesh = geodesic_shell(setup.N, L0)
    x0 = resting_positions(mesh, rest_on)
    c = x0.mean(axis=0)
    s = bead_arclengths(x0, mesh.R)
    phi = np.arctan2(x0[:, 1] - c[1], x0[:, 0] - c[0])
    ss, X = setup.meridian().sample(u, per_element=8)
    r = np.interp(s, ss, X[:, 0])
    z = np.interp(s, ss, X[:, 1])
    return np.column_stack([c[0] + r * np.cos(phi), c[1] + r * np.sin(phi), z])


def buckled_branch_check(N: int, Cs: float, Cb: float, rest_on: str = "five-fold", *,
                         init: np.ndarray | None = None, n_el: int = 200) -> dict:
    """Is the lattice's buckled state at (C_s, C_b) the FEM's, or a different branch?

    The FEM's buckled equilibrium there (:func:`fem_shell.api.reach_buckled`) is mapped onto
    the lattice (:func:`lattice_from_meridian`) and minimized (pole-balanced); the result is
    compared, in H and E_tot, with the lattice's own buckled state (``init``: e.g. the end
    of a chained sweep; default: also from the FEM's shape, so only the FEM-started state is
    reported).

    Returns
    -------
    dict
        ``fem`` (H/R, E_tot of the FEM state), ``from_fem`` (the lattice minimized from the
        FEM's shape: H/R, E_tot, regime, converged, grad_norm), ``from_init`` (the same
        from ``init``, when given), and ``start_H_over_R`` (the mapped start's H/R).
    """
    from discrete.mesh import geodesic_shell
    from discrete.relax import site_observables

    eq = fem_state(fem_setup(N, Cs, Cb, n_el=n_el), "buckled")
    R = _radius(N)
    x_start = lattice_from_meridian(eq.setup, eq.u, rest_on)
    start_obs = site_observables(x_start, geodesic_shell(N), Cs, Cb, rest_on)
    out = {"N": N, "Cs": Cs, "Cb": Cb, "rest_on": rest_on,
           "fem": {"H_over_R": eq.observables["H"] / R, "E_tot": eq.observables["E_tot"],
                   "E_b": eq.observables["E_b"], "converged": eq.converged},
           "start_H_over_R": start_obs["H"] / R}
    starts = [("from_fem", x_start)] + ([("from_init", init)] if init is not None else [])
    for name, x0 in starts:
        rec, _ = discrete_state(N, Cs, Cb, rest_on, init=x0, check=False)
        out[name] = {k: rec.get(k) for k in ("H", "E_tot", "E_s", "E_b", "W", "regime", "converged", "grad_norm",
                                             "stop_reason")}
        out[name]["H_over_R"] = rec["H"] / R
    return out
