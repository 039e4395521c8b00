"""``shell-adhesion compare``: run the model comparison and write its tables, figures and report.

:func:`run_comparison` computes (:mod:`studies.compare`, :mod:`studies.imperfection`,
:mod:`studies.continuum_limit`) and writes into ``out``:

* ``comparison.csv``      one row per model, variant, mapping, rest_on, N, C_s, C_b, branch;
* ``decomposition.csv``   the indentation ladder at the reference points, with the share
  of the gap each cause accounts for;
* ``transitions.csv``     the transition points of every variant at every swept C_s;
* ``transition_decomposition.csv`` each transition gap split into its causes;
* ``critical_points.csv`` the critical point of each model and mapping (FEM cusps with
  their mesh-refinement error; the reproduction's discrete points when present);
* ``imperfection.csv``    the FEM's transition and cusp against a pole dimple's depth;
* ``continuum_limit.csv`` both models at fixed R as the lattice is refined,
  ``continuum_parity.csv`` the lattice's stretching of the FEM's flattened shape by
  refinement parity, ``continuum_parity_lattice.csv`` the lattice minimized with C_s divided
  by that ratio, and ``local_moduli_shares.csv`` the bead-sampled FEM with the lattice's local
  moduli switched on one at a time;
* ``continuum_transition.csv`` (and ``continuum_transition_states.csv``) the transition of
  both models at fixed R as the lattice is refined, with ``continuum_transition.png``;
* ``comparison.md``       the report, with the figures ``hysteresis_Cs*.png``,
  ``profiles.png``, ``ladder.png``, ``imperfection.png``.

Every part is stored in ``out/cache`` as it finishes; ``resume`` reuses them, so an
interrupted run continues and a run can be assembled part by part. ``quick`` (minutes on
two cores): N = 812, the ladder at (900, 5), the transition at C_s = 900 on a coarse grid
(the lattice with its prestress only), the FEM cusp at N = 812 on one mesh. The full run
adds the sweeps at C_s = 500, 300 and 100 with the prestress-free lattice and both
mappings, the cusps at N = 92 ... 2432 on two meshes (n_el = 60, 100), the imperfection study and the
continuum limit. Records are appended to ``progress.jsonl`` as they finish.
"""
from __future__ import annotations

import csv
import json
import math
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import compare as C

#: the reference points of the indentation table (C_s, C_b)
REFERENCE_POINTS = ((1000.0, 1000.0), (150.0, 9.0), (900.0, 5.0))
#: the reproduction's discrete critical points, relative to the repository root
DISCRETE_CRITICAL_CSV = "docs/validation/reproduction/critical_points.csv"
REPO_ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class ComparisonPlan:
    """What one comparison run computes (an empty tuple or None skips a part).

    Attributes
    ----------
    N : int
        Bead number of the comparison (812).
    points : tuple of (C_s, C_b)
        Reference points of the indentation ladder (:func:`studies.compare.decompose_indentation`).
    rest_sites : tuple of str
        Sites the discrete shell rests on.
    ladder_Cs : float or None
        C_s of the transition ladder (:func:`studies.compare.transition_ladder`, four
        discrete sweeps on the grid ``Cb_down``).
    sweeps : tuple of (C_s, Cb_down, Cb_up)
        C_b sweeps of both models and every variant (:func:`studies.compare.sweep_comparison`).
    no_prestress_sites : tuple of str
        Rest sites of the prestress-free lattice in ``sweeps``.
    mappings : tuple of str
        Mappings of the FEM in ``sweeps`` and of the critical points.
    critical_N, critical_n_el : tuple of int
        FEM cusps at these N, each on these meshes (the spread is the mesh error).
    critical_bead_sampled : tuple of str
        Rest sites of the bead-sampled FEM cusps (at the finest mesh of ``critical_n_el``).
    discrete_critical_csv : str or None
        The reproduction's discrete critical points (relative to the repository), read when present.
    imperfection : dict or None
        Keywords of :func:`studies.imperfection.imperfection_study`.
    continuum : dict or None
        Keywords of :func:`studies.continuum_limit.continuum_limit_rows`.
    continuum_transition : dict or None
        Overrides of :data:`studies.continuum_limit.TRANSITION_DEFAULTS`.
    critical_resolution : tuple of (N, rest_on, lattice C_s values)
        Local-moduli FEM cusps (of ``critical_local_moduli``) under the lattice's energies and the
        lattice's own S-curve at those C_s (:func:`studies.cusp_resolution.cusp_resolution_record`).
    """

    N: int = 812
    points: tuple = REFERENCE_POINTS
    rest_sites: tuple = ("five-fold", "six-fold")
    ladder_Cs: float | None = 900.0
    Cb_down: tuple = (6.0, 5.0, 4.5, 4.0, 3.6, 3.3, 3.0, 2.7, 2.4, 2.0, 1.6, 1.4, 1.2)
    sweeps: tuple = ()
    no_prestress_sites: tuple = ("five-fold",)
    mappings: tuple = ("lattice",)
    critical_N: tuple = (812,)
    critical_n_el: tuple = (100,)
    critical_bead_sampled: tuple = ()
    critical_local_moduli: tuple = ()
    discrete_critical_csv: str | None = DISCRETE_CRITICAL_CSV
    cusp_xtol: float = 1e-3
    n_el: int = 100
    fem_Cb_start: float = 8.0
    imperfection: dict | None = None
    continuum: dict | None = None
    continuum_transition: dict | None = None
    critical_resolution: tuple = ()
    quick: bool = True

    @property
    def Cb_up(self) -> tuple:
        return tuple(reversed(self.Cb_down))[1:]


def _grid(*values: float) -> tuple:
    return tuple(float(v) for v in values)


#: the C_b grids of the full run's sweeps: dense where the reproduction and the FEM put
#: the transitions at each C_s, coarse elsewhere
FULL_SWEEPS = (
    (500.0, _grid(8, 7, 6, 5.5, 5.25, 5, 4.75, 4.5, 4.25, 4, 3.75, 3.5, 3.25, 3, 2.75, 2.5, 2),
     _grid(2.5, 3, 3.5, 4, 4.5, 4.75, 5, 5.25, 5.5, 6, 7)),
    (300.0, _grid(8, 7, 6.5, 6, 5.75, 5.5, 5.25, 5, 4.5, 4, 3.5, 3, 2.5, 2),
     _grid(2.5, 3, 4, 5, 5.25, 5.5, 5.75, 6, 6.5, 7)),
    (100.0, _grid(9, 8, 7.5, 7, 6.75, 6.5, 6.25, 6, 5.75, 5.5, 5, 4.5, 4, 3, 2),
     _grid(3, 4, 5, 5.5, 6, 6.5, 7, 8)),
    (900.0, _grid(6, 5, 4.5, 4, 3.7, 3.4, 3.2, 3, 2.8, 2.5, 2.2, 2, 1.8, 1.6, 1.4),
     _grid(1.6, 2, 2.5, 3, 3.4, 3.6, 3.8, 4, 4.2, 4.4, 4.6, 4.8, 5)),
)

QUICK = ComparisonPlan(points=((900.0, 5.0),), Cb_down=(5.0, 4.0, 3.3, 2.7, 2.0, 1.4), no_prestress_sites=(),
                       critical_n_el=(100,))
FULL = ComparisonPlan(
    ladder_Cs=None, sweeps=FULL_SWEEPS, mappings=("lattice", "measured"), critical_N=(92, 272, 812, 2432),
    critical_n_el=(60, 100), critical_bead_sampled=("five-fold",), critical_local_moduli=("five-fold", "six-fold"),
    cusp_xtol=1e-3, n_el=200,
    fem_Cb_start=40.0, imperfection={"n_el": 100}, continuum={},
    continuum_transition={},
    critical_resolution=((812, "five-fold", (250.0, 275.0, 300.0)), (812, "six-fold", (150.0, 175.0, 200.0)),
                         (2432, "five-fold", ()), (2432, "six-fold", ())),
    quick=False)


def _fmt(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (float, np.floating)):
        return "" if not math.isfinite(float(v)) else repr(float(v))
    if isinstance(v, np.integer):
        return int(v)
    return v


def write_csv(path: Path, rows: list[dict], columns: tuple | None = None) -> Path:
    """CSV with the given columns (default: union of the rows' keys), empty cells for None."""
    if columns is None:
        columns = []
        for r in rows:
            columns += [k for k in r if k not in columns]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in rows:
            w.writerow([_fmt(r.get(c)) for c in columns])
    return path


class _Progress:
    def __init__(self, path: Path) -> None:
        self.path = path

    def __call__(self, rec: dict) -> None:
        keep = {k: rec.get(k) for k in ("variant", "rest_on", "N", "Cs", "Cb", "H", "regime", "converged")}
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(keep, default=float) + "\n")


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(float(v)) else None
    return v


def cached(out: Path, key: str, compute, resume: bool = False):
    """``compute()`` once per output directory: its (JSON-able) result is stored in
    ``out/cache/<key>.json``, and with ``resume`` a stored result is read back instead of
    recomputed (an interrupted run continues where it stopped)."""
    path = Path(out) / "cache" / f"{key}.json"
    if resume and path.exists():
        return json.loads(path.read_text(encoding="utf-8"))
    value = _jsonable(compute())
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(value), encoding="utf-8")
    tmp.replace(path)
    return value


def chain_checkpoint(out: Path, key: str, resume: bool = False) -> Path:
    """Where a long chain of the plan (``key``) stores its finished states,
    ``out/cache/<key>.chain.npz``: with ``resume`` an interrupted chain continues from it;
    without, a stale file is removed first, so that the chain is computed afresh."""
    path = Path(out) / "cache" / f"{key}.chain.npz"
    if not resume:
        path.unlink(missing_ok=True)
        path.with_suffix(".buckling.npz").unlink(missing_ok=True)
    return path


def _decomposition_to_dict(d: C.Decomposition) -> dict:
    return {"N": d.N, "Cs": d.Cs, "Cb": d.Cb, "rest_on": d.rest_on, "H": d.H, "contributions": d.contributions,
            "records": d.records, "profiles": {k: [list(a), list(b)] for k, (a, b) in d.profiles.items()}}


def _decomposition_from_dict(x: dict) -> C.Decomposition:
    return C.Decomposition(N=x["N"], Cs=x["Cs"], Cb=x["Cb"], rest_on=x["rest_on"], H=x["H"],
                           contributions=x["contributions"], records=x["records"],
                           profiles={k: (np.asarray(a, dtype=float), np.asarray(b, dtype=float))
                                     for k, (a, b) in x["profiles"].items()})


def discrete_critical_rows(path: str | Path, mappings=("lattice",)) -> list[dict]:
    """The reproduction's discrete critical points as critical_points.csv rows, one per
    rest site and mapping (the mapping changes h, hence h/R and H/h, not the point).

    Returns [] when the file does not exist. Errors: the file's, propagated to h/R and
    H/h under the other mapping by their ratio to the lattice thickness.
    """
    from adhesion_common.mapping import discrete_to_continuum

    path = Path(path)
    if not path.is_absolute():
        path = REPO_ROOT / path
    if not path.exists():
        return []
    rows = []
    with open(path, newline="", encoding="utf-8") as fh:
        for r in csv.DictReader(fh):
            def f(k):
                v = r.get(k, "")
                return float(v) if v not in ("", None) else None

            N, L0 = int(float(r["N"])), f("L0") or 0.1
            if f("Cs_c") is None or f("Cb_c") is None:
                continue
            R = f("R") or C._radius(N, L0)
            h_lat = discrete_to_continuum(f("Cs_c"), f("Cb_c"), L0, N=N, R=R, mapping="lattice").h
            for mp in mappings:
                h = discrete_to_continuum(f("Cs_c"), f("Cb_c"), L0, N=N, R=R, mapping=mp).h
                k = h / h_lat
                row = {"model": "discrete", "variant": "discrete", "mapping": mp, "bending": "normal-normal",
                       "rest_on": r.get("rest_on", ""), "N": N, "converged": True,
                       "method": f"reproduction ({r.get('protocol', '')}, {r.get('n_lines', '?')} lines)"}
                for q in ("Cs_c", "Cb_c", "H_over_R_c"):
                    row[q], row[q + "_err"] = f(q), f(q + "_err")
                hr, hre = f("h_over_R_c"), f("h_over_R_c_err")
                Hh, Hhe = f("H_over_h_c"), f("H_over_h_c_err")
                row["h_over_R_c"] = None if hr is None else hr * k
                row["h_over_R_c_err"] = None if hre is None else hre * k
                row["H_over_h_c"] = None if Hh is None else Hh / k
                row["H_over_h_c_err"] = None if Hhe is None else Hhe / k
                rows.append(row)
    return rows


def run_comparison(out: str | Path, plan: ComparisonPlan = QUICK, docs: str | Path | None = None,
                   log=print, resume: bool = False) -> dict:
    """Compute everything of ``plan`` and write the files listed in the module docstring.

    Parameters
    ----------
    out : path
        Output directory (created).
    plan : ComparisonPlan
    docs : path, optional
        Directory that also receives the report and its figures (docs/validation).
    log : callable
        Progress messages.
    resume : bool
        Reuse the parts already computed into ``out/cache`` (:func:`cached`).

    Returns
    -------
    dict
        The computed pieces (decompositions, transitions, rows, critical points,
        imperfection, continuum limit) and the paths written.
    """
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    progress = _Progress(out / "progress.jsonl")
    N = plan.N
    start = max(plan.fem_Cb_start, 2 * max(plan.Cb_down))

    decomps = []
    for Cs, Cb in plan.points:
        for site in plan.rest_sites:
            def ladder(Cs=Cs, Cb=Cb, site=site):
                log(f"indentation ladder N={N} Cs={Cs:g} Cb={Cb:g} {site}")
                return _decomposition_to_dict(C.decompose_indentation(N, Cs, Cb, site, n_el=plan.n_el))
            decomps.append(_decomposition_from_dict(cached(out, f"ladder_N{N}_Cs{Cs:g}_Cb{Cb:g}_{site}", ladder,
                                                           resume)))
    rows = [r for d in decomps for r in d.records]

    transitions, tdec = [], []
    if plan.ladder_Cs is not None:
        Cs = plan.ladder_Cs

        def tl():
            log(f"transition ladder at Cs={Cs:g}")
            summ, drows = C.transition_ladder(N, Cs, plan.Cb_down, plan.Cb_up, plan.rest_sites, n_el=plan.n_el,
                                              Cb_start=start, on_record=progress,
                                              no_prestress_sites=plan.no_prestress_sites)
            frows, _ = C.fem_branch_rows(C.fem_setup(N, Cs, 40.0, n_el=plan.n_el), plan.Cb_down, Cb_start=start)
            for s_ in summ:
                s_.update(Cs=Cs, N=N, mapping=s_.get("mapping") or ("lattice" if s_["model"] == "fem" else ""))
            return {"summary": summ, "rows": drows + frows}
        part = cached(out, f"transition_ladder_N{N}_Cs{Cs:g}", tl, resume)
        transitions += part["summary"]
        rows += part["rows"]
    for Cs, down, up in plan.sweeps:
        def sw(Cs=Cs, down=down, up=up):
            log(f"C_b sweeps of every variant at Cs={Cs:g}")
            summ, srows = C.sweep_comparison(N, Cs, down, up, rest_sites=plan.rest_sites,
                                             no_prestress_sites=plan.no_prestress_sites, mappings=plan.mappings,
                                             n_el=plan.n_el, Cb_start=max(plan.fem_Cb_start, 2 * max(down)),
                                             on_record=progress, log=log)
            return {"summary": summ, "rows": srows}
        part = cached(out, f"sweep_N{N}_Cs{Cs:g}", sw, resume)
        transitions += part["summary"]
        rows += part["rows"]
    for Cs in sorted({t["Cs"] for t in transitions}):
        for site in plan.rest_sites:
            tdec += C.gap_decomposition([t for t in transitions if t["Cs"] == Cs], site)
    spheres = [cached(out, f"sphere_adhesion_N{N}_{site}", lambda site=site: C.sphere_adhesion(N, site, n_el=plan.n_el),
                      resume) for site in plan.rest_sites] if plan.points else []

    crit = []
    for n in plan.critical_N:
        for k, mapping in enumerate(plan.mappings):
            # the mesh series for the first mapping; the others change the constants, not the
            # discretization, and run on the finest mesh (their error: the first mapping's spread)
            n_els = plan.critical_n_el if k == 0 else plan.critical_n_el[-1:]
            row = cached(out, f"cusp_N{n}_{mapping}",
                         lambda n=n, mapping=mapping, n_els=n_els: C.fem_critical_series(
                             n, mapping=mapping, n_els=n_els, xtol=plan.cusp_xtol, log=log), resume)
            if k == 0:
                first = row
            elif first.get("converged") and row.get("converged"):
                for q in ("Cs_c", "Cb_c", "H_over_R_c", "h_over_R_c", "H_over_h_c"):
                    rel = (first.get(q + "_err") or 0.0) / abs(first[q]) if first.get(q) else 0.0
                    row[q + "_err"] = max(row.get(q + "_err") or 0.0, rel * abs(row[q]))
                row["method"] = row["method"] + f"; mesh error of the {plan.mappings[0]} mapping's series"
            crit.append(row)
        for site in plan.critical_bead_sampled:
            crit.append(cached(out, f"cusp_N{n}_bead-sampled_{site}",
                               lambda n=n, site=site: C.fem_critical_series(
                                   n, adhesion="bead-sampled", rest_on=site, n_els=plan.critical_n_el[-1:],
                                   xtol=plan.cusp_xtol, log=log),
                               resume))
        for site in plan.critical_local_moduli:
            crit.append(cached(out, f"cusp_N{n}_local-moduli_{site}",
                               lambda n=n, site=site: C.fem_critical_series(
                                   n, adhesion="bead-sampled", rest_on=site, n_els=plan.critical_n_el[-1:],
                                   xtol=plan.cusp_xtol, log=log, bending_moduli="lattice-local"),
                               resume))
    cres = []
    for n, site, lattice_Cs in plan.critical_resolution:
        fem_c = next((c for c in crit if c.get("N") == n and c.get("variant") == "fem-local-moduli"
                      and c.get("rest_on") == site and c.get("converged")), None)
        if fem_c is None:
            log(f"cusp resolution N={n} {site}: no converged local-moduli cusp in this run, skipped")
            continue
        from .cusp_resolution import cusp_resolution_record

        cres.append(cached(out, f"cusp_resolution_N{n}_{site}",
                           lambda n=n, site=site, Cs=fem_c["Cs_c"], lc=lattice_Cs: cusp_resolution_record(
                               n, site, Cs, lattice_Cs=lc, n_el=fem_c.get("n_el") or 100, log=log), resume))
    discrete_crit = discrete_critical_rows(plan.discrete_critical_csv, plan.mappings) \
        if plan.discrete_critical_csv else []
    crit_all = sorted(crit + discrete_crit, key=lambda c: (c.get("N") or 0, c.get("mapping") or "",
                                                         c["model"], c.get("variant") or "", c.get("rest_on") or ""))

    imperf = None
    if plan.imperfection is not None:
        from .imperfection import imperfection_study

        kw = dict(plan.imperfection)
        kw.setdefault("n_el", plan.n_el)
        imperf = cached(out, f"imperfection_N{N}", lambda: imperfection_study(N, log=log, **kw), resume)
    climit = cparity = cplat = cshares = None
    if plan.continuum is not None:
        from .continuum_limit import continuum_limit_rows, stretched_image_indentation

        climit = []
        for item in continuum_items(plan.continuum):
            climit += cached(out, "continuum_" + item["key"],
                             lambda item=item: continuum_limit_rows(log=log, **item["kwargs"]), resume)
        cparity = [cached(out, "continuum_parity_" + item["key"],
                          lambda item=item: stretched_image_indentation(**item["kwargs"]), resume)
                   for item in parity_items(plan.continuum)]
        from .continuum_limit import local_moduli_shares, parity_scaled_lattice

        ratio = {(p["N"], p["rest_on"], p["Cs_ref"], p["Cb_ref"]): p["stretching_ratio"] for p in cparity}
        cplat = [cached(out, "continuum_parity_lattice_" + item["key"],
                        lambda item=item: parity_scaled_lattice(stretching_ratio=ratio[item["ratio_key"]],
                                                                **item["kwargs"]), resume)
                 for item in parity_lattice_items(plan.continuum) if item["ratio_key"] in ratio]
        cshares = [cached(out, "local_shares_" + item["key"], lambda item=item: local_moduli_shares(**item["kwargs"]),
                          resume) for item in local_share_items(plan.continuum)]
    ctrans = None
    if plan.continuum_transition is not None:
        from .continuum_limit import continuum_transition, shape_prediction

        ctrans = {"summary": [], "states": []}
        for item in transition_items(plan.continuum_transition):
            part = cached(out, "continuum_transition_" + item["key"],
                          lambda item=item: dict(zip(("summary", "states"),
                                                     continuum_transition(log=log, **item["kwargs"]))), resume)
            # parts cached before the rows recorded their minimizer ran with the item's
            for row in part["summary"] + part["states"]:
                if row.get("model") == "discrete" or "branch" in row:  # summary row, lattice state
                    row.setdefault("method", item["kwargs"]["method"])
            ctrans["summary"] += part["summary"]
            ctrans["states"] += part["states"]
        ctrans["shape"] = [cached(out, "continuum_shape_" + item["key"],
                                  lambda item=item: shape_prediction(**item["kwargs"]), resume)
                           for item in shape_items(plan.continuum_transition)]
        from .continuum_limit import local_form_energies

        ctrans["form"] = [cached(out, "local_form_" + item["key"],
                                 lambda item=item: local_form_energies(**item["kwargs"]), resume)
                          for item in form_items(plan.continuum_transition)]
        ctrans["rings"] = ring_moduli_rows(plan.continuum_transition)
        from .continuum_limit import local_moduli_transition

        ctrans["local_moduli"] = [cached(out, "local_moduli_transition_" + item["key"],
                                         lambda item=item: local_moduli_transition(**item["kwargs"]), resume)
                                  for item in local_moduli_items(plan.continuum_transition)]
        from .continuum_limit import flattened_branch_end

        ctrans["flattened_end"] = [cached(out, "flattened_end_" + item["key"],
                                          lambda item=item: flattened_branch_end(
                                              log=log, checkpoint=chain_checkpoint(out, "flattened_end_" + item["key"],
                                                                                   resume),
                                              **item["kwargs"]), resume)
                                   for item in flattened_end_items(plan.continuum_transition)]
        from .continuum_limit import buckled_branch_end

        ctrans["buckled_end"] = [cached(out, "buckled_end_" + item["key"],
                                        lambda item=item: buckled_branch_end(
                                            log=log, checkpoint=chain_checkpoint(out, "buckled_end_" + item["key"], resume),
                                            **item["kwargs"]), resume)
                                 for item in buckled_end_items(plan.continuum_transition)]
        ctrans["local_moduli"] += [cached(out, "local_moduli_transition_" + item["key"],
                                          lambda item=item: local_moduli_transition(**item["kwargs"]), resume)
                                   for item in flattened_end_items(plan.continuum_transition, fem=True)]
        if plan.continuum is not None:
            from .continuum_limit import local_moduli_indentation

            ctrans["local_moduli_H"] = [
                cached(out, "local_moduli_H_" + item["key"],
                       lambda item=item: local_moduli_indentation(**item["kwargs"]), resume)
                for item in local_moduli_point_items(plan.continuum, plan.continuum_transition)]

    paths = {
        "comparison.csv": write_csv(out / "comparison.csv", rows, C.COMPARISON_COLUMNS),
        "decomposition.csv": write_csv(out / "decomposition.csv", [_decomp_row(d) for d in decomps]),
        "transitions.csv": write_csv(out / "transitions.csv", transitions),
        "transition_decomposition.csv": write_csv(out / "transition_decomposition.csv", tdec),
        "critical_points.csv": write_csv(out / "critical_points.csv", crit_all, C.CRITICAL_COLUMNS),
    }
    if cres:
        paths["cusp_resolution.csv"] = write_csv(out / "cusp_resolution.csv", [
            {"N": r["N"], "rest_on": r["rest_on"], "Cs_fem": r["Cs_fem"], **{k: v for k, v in q.items() if k not in
                                                                            ("N", "rest_on")}}
            for r in cres for q in r["reduced"]])
    if imperf is not None:
        paths["imperfection.csv"] = write_csv(out / "imperfection.csv", imperf["rows"])
    if climit is not None:
        from .continuum_limit import CONTINUUM_COLUMNS

        paths["continuum_limit.csv"] = write_csv(out / "continuum_limit.csv", climit, CONTINUUM_COLUMNS)
        paths["continuum_parity.csv"] = write_csv(out / "continuum_parity.csv", cparity)
        paths["continuum_parity_lattice.csv"] = write_csv(out / "continuum_parity_lattice.csv", cplat)
        paths["local_moduli_shares.csv"] = write_csv(out / "local_moduli_shares.csv", [
            {**{k: v for k, v in r.items() if not isinstance(v, (dict, list))},
             **{f"{q}_{name}": r[q][name] for q in ("H_over_R", "d", "converged") for name in r[q]}}
            for r in cshares])
    if ctrans is not None:
        from .continuum_limit import TRANSITION_COLUMNS

        paths["continuum_transition.csv"] = write_csv(out / "continuum_transition.csv", ctrans["summary"],
                                                      TRANSITION_COLUMNS)
        paths["continuum_transition_states.csv"] = write_csv(out / "continuum_transition_states.csv",
                                                             ctrans["states"])
        paths["continuum_shape.csv"] = write_csv(out / "continuum_shape.csv", [
            {k: v for k, v in r.items() if not isinstance(v, list)} for r in ctrans["shape"]])
        paths["local_form_energies.csv"] = write_csv(out / "local_form_energies.csv", ctrans["form"])
        paths["lattice_bending_moduli.csv"] = write_csv(out / "lattice_bending_moduli.csv", ctrans["rings"])
        paths["local_moduli_transition.csv"] = write_csv(out / "local_moduli_transition.csv", ctrans["local_moduli"])
        paths["flattened_branch_end.csv"] = write_csv(out / "flattened_branch_end.csv", [
            {k: v for k, v in r.items() if k not in ("states", "soft_harmonics")} for r in ctrans["flattened_end"]])
        if ctrans["buckled_end"]:
            paths["buckled_branch_end.csv"] = write_csv(out / "buckled_branch_end.csv", [
                {k: v for k, v in r.items() if k not in ("states", "soft_harmonics", "buckling")}
                for r in ctrans["buckled_end"]])
        if ctrans.get("local_moduli_H"):
            paths["local_moduli_indentation.csv"] = write_csv(out / "local_moduli_indentation.csv",
                                                              ctrans["local_moduli_H"])
    figs = {}
    for Cs in sorted({t["Cs"] for t in transitions}):
        figs[f"hysteresis_Cs{Cs:g}.png"] = plot_hysteresis(out / f"hysteresis_Cs{Cs:g}.png", rows, transitions, Cs, N)
    if decomps:
        figs["profiles.png"] = plot_profiles(out / "profiles.png", decomps)
        figs["ladder.png"] = plot_ladder(out / "ladder.png", decomps)
    if imperf is not None and imperf.get("rows"):
        perfect = {}
        for c in crit:
            if c.get("N") == N and c.get("mapping") == "lattice" and c.get("converged"):
                key = "bead-sampled" if c.get("variant") == "fem-bead-sampled" else "smeared"
                if key == "smeared" or c.get("rest_on") == "five-fold":
                    perfect[key] = c.get("Cs_c")
        figs["imperfection.png"] = plot_imperfection(out / "imperfection.png", imperf, perfect)
    if ctrans is not None and ctrans["states"]:
        figs["continuum_transition.png"] = plot_continuum_transition(out / "continuum_transition.png", ctrans)
    if ctrans is not None and ctrans.get("rings"):
        figs["lattice_moduli.png"] = plot_lattice_moduli(out / "lattice_moduli.png", plan.rest_sites)
    result = {"decompositions": decomps, "transitions": transitions, "transition_decomposition": tdec,
              "spheres": spheres, "rows": rows, "critical": crit_all, "cusp_resolution": cres, "imperfection": imperf,
              "continuum": climit, "continuum_parity": cparity,
              "continuum_parity_lattice": cplat, "local_shares": cshares, "continuum_transition": ctrans, "seconds": time.perf_counter() - t0, "plan": plan, "resumed": resume}
    report = render_report(result)
    paths["comparison.md"] = out / "comparison.md"
    paths["comparison.md"].write_text(report, encoding="utf-8")
    if docs is not None:
        docs = Path(docs)
        docs.mkdir(parents=True, exist_ok=True)
        (docs / "comparison.md").write_text(report, encoding="utf-8")
        for name, p in figs.items():
            shutil.copy(p, docs / name)
    result["paths"] = {**paths, **figs}
    return result


def transition_items(spec: dict) -> list[dict]:
    """The continuum-limit transitions of a plan, one cache entry per (N, site, C_s)."""
    from .continuum_limit import TRANSITION_DEFAULTS

    cfg = {**TRANSITION_DEFAULTS, **spec}
    lattice = set(map(tuple, cfg["discrete"]))
    items = []
    for Cs in cfg["Cs_ref"]:
        for N in cfg["N_values"]:
            coarse = N >= cfg["coarse_from_N"]
            for site in cfg["rest_sites"]:
                discrete = (N, site) in lattice
                items.append({"key": f"N{N}_{site}_Cs{Cs:g}" + ("" if discrete else "_fem"),
                              "kwargs": {"N": N, "rest_on": site, "Cs_ref": Cs, "discrete": discrete,
                                         "Cb_down_ref": cfg["Cb_down_coarse"][site] if coarse else cfg["Cb_down"],
                                         "Cb_up_ref": cfg["Cb_up_coarse"][site] if coarse else cfg["Cb_up"],
                                         "n_el": cfg["n_el"],
                                         "method": cfg["lattice_methods"].get(N, "lbfgs-jit")}})
    return items


def shape_items(spec: dict) -> list[dict]:
    """The one-deformation-two-functionals points of a plan, one cache entry per (N, site, C_s)."""
    from .continuum_limit import TRANSITION_DEFAULTS

    cfg = {**TRANSITION_DEFAULTS, **spec}
    return [{"key": f"N{N}_{site}_Cs{Cs:g}_Cb{Cb:g}",
             "kwargs": {"N": N, "rest_on": site, "Cs_ref": Cs, "Cb_ref": Cb, "n_el": cfg["n_el"]}}
            for Cs, Cb, Ns in cfg["shape_points"] for N in Ns for site in cfg["rest_sites"]]


def form_items(spec: dict) -> list[dict]:
    """The local-curvature-form points of a plan: the first shape point at every N of
    ``form_N_values``, both rest sites."""
    from .continuum_limit import TRANSITION_DEFAULTS

    cfg = {**TRANSITION_DEFAULTS, **spec}
    if not cfg["shape_points"]:
        return []
    Cs, Cb, _ = cfg["shape_points"][0]
    return [{"key": f"N{N}_{site}_Cs{Cs:g}_Cb{Cb:g}",
             "kwargs": {"N": N, "rest_on": site, "Cs_ref": Cs, "Cb_ref": Cb, "n_el": cfg["n_el"]}}
            for N in cfg["form_N_values"] for site in cfg["rest_sites"]]


def local_moduli_items(spec: dict) -> list[dict]:
    """The transitions of the FEM with the lattice's local moduli: every C_s of the plan, N of
    ``form_N_values``, rest site and ring width of ``local_moduli_ring_bonds``."""
    from .continuum_limit import TRANSITION_DEFAULTS

    cfg = {**TRANSITION_DEFAULTS, **spec}
    return [{"key": f"N{N}_{site}_Cs{Cs:g}_rings{rb:g}",
             "kwargs": {"N": N, "rest_on": site, "Cs_ref": Cs, "n_el": cfg["n_el"], "ring_bonds": rb}}
            for Cs in cfg["Cs_ref"] for N in cfg["form_N_values"] for site in cfg["rest_sites"]
            for rb in cfg["local_moduli_ring_bonds"]]


def flattened_end_items(spec: dict, fem: bool = False) -> list[dict]:
    """How the flattened branch ends (:func:`studies.continuum_limit.flattened_branch_end`) at
    every N of ``flattened_end_N_values``, rest site and C_s of the plan; with ``fem`` the
    transitions of the FEM with the lattice's local bending and stretching moduli there (rings
    of the second width of ``local_moduli_ring_bonds``)."""
    from .continuum_limit import TRANSITION_DEFAULTS

    cfg = {**TRANSITION_DEFAULTS, **spec}
    rb = cfg["local_moduli_ring_bonds"][min(1, len(cfg["local_moduli_ring_bonds"]) - 1)]
    items = []
    for Cs in cfg["Cs_ref"]:
        for N in cfg["flattened_end_N_values"]:
            for site in cfg["rest_sites"]:
                if fem:
                    items.append({"key": f"N{N}_{site}_Cs{Cs:g}_rings{rb:g}_stretching",
                                  "kwargs": {"N": N, "rest_on": site, "Cs_ref": Cs, "n_el": cfg["n_el"],
                                             "ring_bonds": rb, "stretching_moduli": "lattice-local"}})
                else:
                    items.append({"key": f"N{N}_{site}_Cs{Cs:g}",
                                  "kwargs": {"N": N, "rest_on": site, "Cs_ref": Cs,
                                             "Cb_down_ref": tuple(cfg["flattened_end_Cb"][site])}})
    return items


def buckled_end_items(spec: dict) -> list[dict]:
    """How the buckled branch ends going up (:func:`studies.continuum_limit.buckled_branch_end`)
    at every N of ``buckled_end_N_values``, site of ``buckled_end_sites`` and C_s of the plan,
    with the lattice's minimizer of ``lattice_methods``."""
    from .continuum_limit import TRANSITION_DEFAULTS

    cfg = {**TRANSITION_DEFAULTS, **spec}
    return [{"key": f"N{N}_{site}_Cs{Cs:g}",
             "kwargs": {"N": N, "rest_on": site, "Cs_ref": Cs, "Cb_buckle_ref": tuple(cfg["buckled_end_Cb"][site][0]),
                        "Cb_up_ref": tuple(cfg["buckled_end_Cb"][site][1]),
                        "method": cfg["lattice_methods"].get(N, "lbfgs-jit")}}
            for Cs in cfg["Cs_ref"] for N in cfg["buckled_end_N_values"] for site in cfg["buckled_end_sites"]]


def local_moduli_point_items(continuum: dict, transition: dict) -> list[dict]:
    """The continuum-limit points (N, site, C_s, C_b) of the plan, and the same points at the
    transition plan's larger ``form_N_values``, for the FEM with the lattice's local moduli
    at every ring width."""
    from .continuum_limit import CONTINUUM_DEFAULTS, TRANSITION_DEFAULTS

    cc, ct = {**CONTINUUM_DEFAULTS, **continuum}, {**TRANSITION_DEFAULTS, **transition}
    Ns = sorted(set(cc["N_values"]) | set(ct["form_N_values"]))
    return [{"key": f"N{N}_{site}_Cs{Cs:g}_Cb{Cb:g}_rings{rb:g}",
             "kwargs": {"N": N, "rest_on": site, "Cs_ref": Cs, "Cb_ref": Cb, "n_el": cc["n_el"], "ring_bonds": rb}}
            for N in Ns for site in cc["rest_sites"] for Cs, Cb in cc["points"]
            for rb in ct["local_moduli_ring_bonds"]]


def ring_moduli_rows(spec: dict) -> list[dict]:
    """:func:`discrete.elastic_constants.ring_bending_moduli` in the plan's rings, for the
    rest sites and the N of ``form_N_values`` (geometry only, seconds)."""
    from discrete.elastic_constants import ring_bending_moduli

    from .continuum_limit import TRANSITION_DEFAULTS

    cfg = {**TRANSITION_DEFAULTS, **spec}
    return [r for N in cfg["form_N_values"] for site in cfg["rest_sites"]
            for r in ring_bending_moduli(N, site, tuple(cfg["ring_edges_deg"]))]


def continuum_items(spec: dict) -> list[dict]:
    """The continuum-limit computations of a plan, one cache entry per (N, site, point)."""
    from .continuum_limit import CONTINUUM_DEFAULTS

    cfg = {**CONTINUUM_DEFAULTS, **spec}
    items = []
    for N in cfg["N_values"]:
        for site in cfg["rest_sites"]:
            for Cs, Cb in cfg["points"]:
                discrete = (N, site, Cs, Cb) in set(map(tuple, cfg["discrete"])) if cfg.get("discrete") is not None \
                    else N <= cfg["discrete_max_N"]
                free = N <= cfg["no_prestress_max_N"]
                items.append({"key": f"N{N}_{site}_Cs{Cs:g}_Cb{Cb:g}" + ("" if discrete else "_fem")
                              + ("" if free or not discrete else "_published"),
                              "kwargs": {"N": N, "rest_on": site, "Cs_ref": Cs, "Cb_ref": Cb,
                                         "discrete": discrete, "prestress_free": free, "n_el": cfg["n_el"]}})
    return items


def parity_items(spec: dict) -> list[dict]:
    """The parity test of the continuum limit (:func:`studies.continuum_limit.stretched_image_indentation`),
    one cache entry per (N, site, point)."""
    from .continuum_limit import CONTINUUM_DEFAULTS

    cfg = {**CONTINUUM_DEFAULTS, **spec}
    return [{"key": f"N{N}_{site}_Cs{Cs:g}_Cb{Cb:g}",
             "kwargs": {"N": N, "rest_on": site, "Cs_ref": Cs, "Cb_ref": Cb, "n_el": cfg["n_el"]}}
            for N in cfg["parity_N_values"] for site in cfg["rest_sites"] for Cs, Cb in cfg["parity_points"]]


def parity_lattice_items(spec: dict) -> list[dict]:
    """The lattice with C_s divided by its parity stretching ratio
    (:func:`studies.continuum_limit.parity_scaled_lattice`), one cache entry per (N, site, point,
    prestress); ``ratio_key`` names the parity item whose ratio it takes."""
    from .continuum_limit import CONTINUUM_DEFAULTS

    cfg = {**CONTINUUM_DEFAULTS, **spec}
    return [{"key": f"N{N}_{site}_Cs{Cs:g}_Cb{Cb:g}" + ("" if pre else "_no_prestress"),
             "ratio_key": (N, site, Cs, Cb),
             "kwargs": {"N": N, "rest_on": site, "Cs_ref": Cs, "Cb_ref": Cb, "prestress": pre}}
            for N in cfg["parity_lattice_N_values"] for site in cfg["rest_sites"] for Cs, Cb in cfg["parity_points"]
            for pre in ((True, False) if N <= cfg["no_prestress_max_N"] else (True,))]


def local_share_items(spec: dict) -> list[dict]:
    """The bead-sampled FEM built up one local modulus at a time
    (:func:`studies.continuum_limit.local_moduli_shares`), one cache entry per (N, site, point,
    ring width)."""
    from .continuum_limit import CONTINUUM_DEFAULTS

    cfg = {**CONTINUUM_DEFAULTS, **spec}
    return [{"key": f"N{N}_{site}_Cs{Cs:g}_Cb{Cb:g}_rings{rb:g}",
             "kwargs": {"N": N, "rest_on": site, "Cs_ref": Cs, "Cb_ref": Cb, "n_el": cfg["n_el"], "ring_bonds": rb,
                        "tols": tuple(cfg["share_tols"])}}
            for N in cfg["share_N_values"] for site in cfg["rest_sites"] for Cs, Cb in cfg["parity_points"]
            for rb in cfg["share_ring_bonds"]]


def _decomp_row(d: C.Decomposition) -> dict:
    row = {"N": d.N, "Cs": d.Cs, "Cb": d.Cb, "rest_on": d.rest_on, "gap": d.gap}
    row.update({f"H[{k}]": v for k, v in d.H.items()})
    sh = d.shares()
    for k, v in d.contributions.items():
        row[k] = v
        row[k + " share"] = sh[k]
    return row


# ------------------------------------------------------------------ figures
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_hysteresis(path: Path, rows: list[dict], transitions: list[dict], Cs: float, N: int) -> Path:
    """H/R against C_b at one C_s: the discrete hysteresis loops (down: filled, up: open;
    the prestress-free lattice dashed) over the FEM branches (stable solid, unstable
    dashed), with the FEM folds, the Maxwell point and the bead-sampled FEM folds."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.6))
    colours = {"five-fold": "C0", "six-fold": "C1", "face": "C2"}
    # discrete rows repeat per mapping (only h differs): draw them once
    sel = [r for r in rows if r["Cs"] == Cs and r["N"] == N and r.get("branch")
           and (r["model"] == "fem" or r.get("mapping") in ("lattice", "", None))]
    for r_on, col in colours.items():
        for variant, ls in (("discrete", "-"), ("discrete-no-prestress", ":")):
            for branch, mk in (("down", "o"), ("up", "s")):
                pts = sorted((r["Cb"], r["H_over_R"]) for r in sel if r["model"] == "discrete"
                             and r["variant"] == variant and r["rest_on"] == r_on and r["branch"] == branch
                             and r["H_over_R"] is not None)
                if not pts:
                    continue
                x, y = zip(*pts)
                ax.plot(x, y, ls, marker=mk, ms=3.5, color=col, lw=1 if variant == "discrete" else 0.8,
                        mfc=col if branch == "down" else "none", alpha=1 if variant == "discrete" else 0.6,
                        label=f"discrete {r_on}{'' if variant == 'discrete' else ', no prestress'} ({branch})")
    for mapping, col, lw in (("lattice", "k", 1.4), ("measured", "0.55", 0.9)):
        for branch, ls in (("flattened", "-"), ("unstable", "--"), ("buckled", "-")):
            pts = sorted((r["Cb"], r["H_over_R"]) for r in sel if r["model"] == "fem" and r["branch"] == branch
                         and r.get("mapping", "lattice") == mapping and r.get("variant", "fem") == "fem")
            if pts:
                x, y = zip(*pts)
                ax.plot(x, y, ls, color=col, lw=lw, label=f"FEM {branch}" + (f" ({mapping})" if mapping != "lattice"
                                                                            else ""))
    for t in transitions:
        if t.get("Cs") != Cs or t["model"] != "fem" or t.get("mapping", "lattice") not in ("lattice", None):
            continue
        col = "k" if t["variant"] == "fem" else colours.get(t["rest_on"], "C3")
        lab = "FEM" if t["variant"] == "fem" else f"FEM bead-sampled {t['rest_on']}"
        for k in ("Cb_low", "Cb_high"):
            if t.get(k) is not None:
                ax.axvline(t[k], color=col, lw=0.8, ls="--" if t["variant"] == "fem" else "-.", alpha=0.7)
        if t.get("maxwell_Cb") is not None:
            ax.axvline(t["maxwell_Cb"], color=col, lw=1.6, ls=":", alpha=0.8, label=f"{lab}: folds (--) / Maxwell (:)")
    ax.set_xlabel("C_b (eps)")
    ax.set_ylabel("H / R")
    ax.set_yscale("log")
    ax.set_title(f"N = {N}, C_s = {Cs:g}: discrete hysteresis loops over the FEM branches", fontsize=9)
    ax.legend(fontsize=6, ncol=2, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot_profiles(path: Path, decomps: list[C.Decomposition]) -> Path:
    """Height above the contact plane against distance from the axis near the bottom: the
    beads of the lattice against the FEM meridian, at every ladder point."""
    plt = _plt()
    pts = sorted({(d.Cs, d.Cb) for d in decomps})
    fig, axes = plt.subplots(1, len(pts), figsize=(4.2 * len(pts), 3.8), squeeze=False)
    for ax, (Cs, Cb) in zip(axes[0], pts):
        for d in decomps:
            if (d.Cs, d.Cb) != (Cs, Cb):
                continue
            mk = "o" if d.rest_on == "five-fold" else "^"
            for variant, col in (("discrete", "C0" if d.rest_on == "five-fold" else "C1"),
                                 ("discrete-no-prestress", "C2" if d.rest_on == "five-fold" else "C4")):
                rho, dz = d.profiles[variant]
                m = rho < 0.45
                ax.plot(rho[m], dz[m], mk, ms=2.5, color=col, ls="none", label=f"{variant} ({d.rest_on})")
            if d.rest_on == "five-fold":
                for variant, ls in (("fem", "-"), ("fem-bead-sampled", "--")):
                    r, z = d.profiles[variant]
                    m = r < 0.45
                    ax.plot(r[m][: np.argmax(r[m]) + 1], z[m][: np.argmax(r[m]) + 1], ls, color="k", lw=1,
                            label=variant + (" (five-fold beads)" if "bead" in variant else ""))
        R = C._radius(decomps[0].N)
        rr = np.linspace(0, 0.45, 100)
        ax.plot(rr, R - np.sqrt(np.maximum(R * R - rr * rr, 0)), color="0.6", lw=0.8, label="undeformed sphere")
        ax.set_title(f"C_s = {Cs:g}, C_b = {Cb:g}", fontsize=9)
        ax.set_xlabel("distance from the axis (sigma)")
        ax.set_ylabel("z - z_c (sigma)")
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot_ladder(path: Path, decomps: list[C.Decomposition]) -> Path:
    """H/R of every ladder variant at every point and rest site."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    variants = ("fem", "fem-bead-sampled", "discrete-no-prestress", "discrete")
    labels = [f"({d.Cs:g},{d.Cb:g})\n{d.rest_on}" for d in decomps]
    x = np.arange(len(decomps))
    w = 0.2
    for k, v in enumerate(variants):
        R = C._radius(decomps[0].N)
        ax.bar(x + (k - 1.5) * w, [d.H[v] / R for d in decomps], w, label=v)
    ax.set_xticks(x)
    ax.set_xticklabels(labels, fontsize=7)
    ax.set_ylabel("H / R")
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    ax.set_title("From the FEM to the lattice, one difference at a time", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


# ------------------------------------------------------------------ report
def _n(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def render_report(res: dict) -> str:
    """The markdown report of one comparison run."""
    plan: ComparisonPlan = res["plan"]
    decomps: list[C.Decomposition] = res["decompositions"]
    N = plan.N
    R = C._radius(N)
    L = []
    L.append("# The discrete shell against the continuum FEM\n")
    how = (f"assembled with `--resume` from the parts stored in `OUT/cache` ({res['seconds'] / 60:.1f} min "
           "for this pass)" if res.get("resumed") else f"{res['seconds'] / 60:.1f} min")
    L.append(f"Generated by `shell-adhesion compare{' --quick' if plan.quick else ''}` "
             f"({how}). N = {N} (R = {R:.4f} sigma), lattice mapping "
             "(docs/mapping.md) unless stated, zero-spontaneous bending unless stated, pole-balanced "
             "discrete states (the publication's protocol). Lengths sigma, energies eps.\n")
    if decomps:
        _render_ladder(L, res, R)
    else:
        L.append("(The indentation ladder at the reference points was not part of this run.)\n")
    _render_transitions(L, res)
    _render_critical(L, res)
    if res.get("cusp_resolution"):
        _render_cusp_resolution(L, res)
    if res.get("imperfection"):
        _render_imperfection(L, res)
    if res.get("continuum"):
        _render_continuum(L, res)
    if res.get("continuum_transition"):
        _render_continuum_transition(L, res)
    return "\n".join(L) + "\n"


def _render_ladder(L: list, res: dict, R: float) -> None:
    decomps = res["decompositions"]
    L.append("## 1. The indentation H at the reference points, one cause at a time\n")
    L.append("Variants, each a separate computation (studies/compare.py): `fem` the FEM as it is; "
             "`fem-bead-sampled` the same continuum shell with the adhesion summed over the lattice's "
             "beads at their reference arclengths from the resting site (fem_shell/bead_adhesion.py); "
             "`discrete-no-prestress` the lattice with the bending force of its reference sphere "
             "cancelled by a dead load (discrete/prestress.py); `discrete` the lattice as published; "
             "`discrete-free` the lattice without the wall (its H is the dimple the prestress leaves at "
             "the poles).\n")
    L.append("| C_s, C_b | rest on | FEM | FEM bead-sampled | discrete no prestress | discrete | free-shell H | "
             "gap | adhesion sampling | reference prestress | residual | bending model (classical - zero-sp.) |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for d in decomps:
        sh = d.shares()
        c = d.contributions

        def cell(k):
            return f"{c[k] / R:+.4f} ({_pct(sh[k])})"

        L.append(f"| {d.Cs:g}, {d.Cb:g} | {d.rest_on} | {d.H['fem'] / R:.4f} | {d.H['fem-bead-sampled'] / R:.4f} | "
                 f"{d.H['discrete-no-prestress'] / R:.4f} | {d.H['discrete'] / R:.4f} | {d.H['discrete-free'] / R:.4f} | "
                 f"{d.gap / R:+.4f} | {cell('adhesion sampling')} | {cell('reference prestress')} | "
                 f"{cell('residual')} | {cell('bending model')} |")
    L.append("\nAll values H/R; the contributions are differences of H/R between neighbouring variants and "
             "their share of the gap H(discrete) - H(FEM) in brackets (they add up to the gap).\n")
    L.append("The undeformed spheres (lowest point at the potential minimum, H = 0 in both models by "
             "construction) differ little in their total wall energy and pull; what differs is how the "
             "contact force is carried near the pole:\n")
    L.append("| rest on | W beads | W bead-sampled FEM | W smeared FEM | net wall force beads | smeared |")
    L.append("|---|---|---|---|---|---|")
    for sp in res.get("spheres", []):
        L.append(f"| {sp['rest_on']} | {sp['W_beads']:.3f} | {sp['W_bead_sampled']:.3f} | {sp['W_smeared']:.3f} | "
                 f"{sp['F_beads']:.2f} | {sp['F_smeared']:.2f} |")
    L.append("")
    L.append("![ladder](ladder.png)\n\n![profiles](profiles.png)\n")
    L.append("## 2. Bending energies as differences from the sphere\n")
    L.append("| C_s, C_b | rest on | variant | E_s | dE_b = E_b - E_b(sphere) | E_b(sphere) | W |")
    L.append("|---|---|---|---|---|---|---|")
    for d in decomps:
        for r in d.records:
            if r["variant"] in ("fem", "discrete", "discrete-no-prestress"):
                L.append(f"| {d.Cs:g}, {d.Cb:g} | {d.rest_on} | {r['variant']} | {_n(r['E_s'])} | {_n(r['dE_b'])} | "
                         f"{_n(r['E_b_sphere'])} | {_n(r['W'])} |")
    L.append("")


def _render_transitions(L: list, res: dict) -> None:
    L.append("## 3. The transition\n")
    L.append("Discrete: chained pole-balanced sweeps down from the sphere and back up; `Cb_low` is where "
             "the flattened branch ends (midpoint of the bracketing grid values, error half the step), "
             "`Cb_high` where the buckled one ends, `Cb_steep` where H changes fastest on the way down "
             "(the transition point also where it is continuous). FEM: the folds of the S-curve, the "
             "Maxwell point and the S-curve's steepest point.\n")
    L.append("| C_s | model | variant | mapping | rest on | Cb_low | Cb_high | Maxwell C_b | Cb_steep |")
    L.append("|---|---|---|---|---|---|---|---|---|")
    for t in res["transitions"]:
        L.append(f"| {t['Cs']:g} | {t['model']} | {t['variant']} | {t.get('mapping') or ''} | {t.get('rest_on') or ''} | "
                 f"{_pm(t, 'Cb_low', '.3f')} | {_pm(t, 'Cb_high', '.3f')} | {_n(t.get('maxwell_Cb'))} | "
                 f"{_pm(t, 'Cb_inflection', '.3f')} |")
    L.append("")
    if res.get("transition_decomposition"):
        L.append("Each gap discrete - FEM split into the ladder's steps (contributions in C_b, share of the gap "
                 "in brackets; `mapping` = FEM measured - FEM lattice, beside the ladder; without the "
                 "prestress-free lattice on a site its residual includes the prestress):\n")
        L.append("| C_s | quantity | rest on | FEM | FEM bead-sampled | discrete no prestress | discrete | gap | "
                 "adhesion sampling | reference prestress | residual | mapping |")
        L.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for t in res["transition_decomposition"]:
            def cc(k):
                if t.get(k) is None:
                    return "-"
                e = t.get(k + "_err")
                return f"{t[k]:+.2f}" + (f" +- {e:.2f}" if e else "") + f" ({_pct(t.get(k + ' share'))})"
            L.append(f"| {t['Cs']:g} | {t['quantity']} | {t['rest_on']} | {_n(t['fem'])} | {_n(t['fem-bead-sampled'])} | "
                     f"{_n(t['discrete-no-prestress'])} | {_n(t['discrete'])} | {t['gap']:+.2f} | "
                     f"{cc('adhesion sampling')} | {cc('reference prestress')} | {cc('residual')} | {cc('mapping')} |")
        L.append("")
    for Cs in sorted({t["Cs"] for t in res["transitions"]}):
        L.append(f"![hysteresis at Cs={Cs:g}](hysteresis_Cs{Cs:g}.png)\n")


def _render_critical(L: list, res: dict) -> None:
    L.append("## 4. Critical points\n")
    L.append("FEM: the cusp (fold merger); value on the finest mesh, error the largest deviation of the "
             "coarser meshes (or the root tolerance). Discrete: the reproduction's critical points "
             "(docs/validation/reproduction.md), when present; under the `measured` mapping only h (so h/R "
             "and H/h) changes.\n")
    L.append("| model | variant | mapping | rest on | N | Cs_c | Cb_c | H/R_c | h/R_c | H/h_c | method |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for c in res["critical"]:
        vals = " | ".join(_pm(c, k, ".4g") for k in ("Cs_c", "Cb_c", "H_over_R_c", "h_over_R_c", "H_over_h_c"))
        L.append(f"| {c['model']} | {c.get('variant', '')} | {c.get('mapping', '')} | {c.get('rest_on') or ''} | "
                 f"{c['N']} | {vals} | {c.get('method', '')} |")
    L.append("")


def _render_cusp_resolution(L: list, res: dict) -> None:
    L.append("**The local-moduli FEM's cusp under the lattice's energies** "
             "(`studies.cusp_resolution.cusp_resolution_record`). The FEM's S-curve at its critical C_s "
             "is mapped onto the lattice, state by state; the one-mode reduction along that family "
             "(`reduced_cusp`) puts the cusp where the largest d ln C_b/dH vanishes, with each energy part "
             "the FEM's or the lattice's exact springs and hinges on the mapped shape (the wall is the same "
             "bead sum in both). Ratios: the lattice's energy over the FEM's on the family's states at "
             "0.6, 1 and 1.6 times the critical H (bending above each model's sphere). Lattice: its own "
             "S-curve at the family's pole distances, minimized with the pole distance held and C_b "
             "released (`lattice_scurve`); its largest slope, > 0 with a fold pair.\n")
    L.append("| N | rest on | FEM cusp Cs_c | reduced, FEM energies | reduced, lattice energies | lattice bending "
             "only | lattice stretching only | bending ratio (flattened / critical / buckled) | stretching "
             "ratio | lattice's S-curve: C_s, largest slope (FEM's) | lattice's cusp |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in res["cusp_resolution"]:
        red = {q["name"]: q for q in r["reduced"]}
        cell = lambda name: _n(red.get(name, {}).get("Cs_c"), 4)  # noqa: E731
        rat = {q["flank"]: q for q in r["ratios"]}
        br = " / ".join(_n(rat[f]["bending_ratio"], 3) for f in ("flattened", "critical", "buckled"))
        sr = " / ".join(_n(rat[f]["stretching_ratio"], 3) for f in ("flattened", "critical", "buckled"))
        lat = "; ".join(f"{q['Cs']:g}: {q['max_slope']:+.3f} ({q['fem_max_slope']:+.3f})"
                        + ("" if q["converged"] else " NOT CONVERGED") for q in r["lattice"]) or "-"
        L.append(f"| {r['N']} | {r['rest_on']} | {_n(r['Cs_fem'], 4)} | {cell('fem')} | {cell('lattice')} | "
                 f"{cell('lattice bending')} | {cell('lattice stretching')} | {br} | {sr} | {lat} | "
                 f"{_n(r.get('lattice_Cs_c'), 3) if r.get('lattice_Cs_c') else '-'} |")
    L.append("")


def _render_imperfection(L: list, res: dict) -> None:
    im = res["imperfection"]
    L.append("## 5. A pole dimple in the continuum, and the five-fold vertex as one\n")
    L.append("The FEM's reference shape with a stress-free dimple `-delta exp(-(s/ell)^2)` at both poles "
             "(fem_shell/imperfection.py). The five-fold dimple is measured on the free lattice (no wall): "
             "radial displacement of the beads against their arclength from the vertex, fitted by the same "
             "Gaussian.\n")
    L.append("| C_s | C_b | delta (sigma) | ell (sigma) | delta / h | free-shell H | fit rms |")
    L.append("|---|---|---|---|---|---|---|")
    for d in im["dimples"]:
        L.append(f"| {d['Cs']:g} | {d['Cb']:g} | {d['delta']:.3g} +- {d['delta_err']:.1g} | {d['ell']:.3g} | "
                 f"{d['delta'] / d['h']:.3f} | {d['H_free']:.3g} | {d['rms_residual']:.1g} |")
    L.append("")
    L.append("| kind | label | delta / h | Cb_low | Cb_high | Maxwell C_b | Cb_steep | Cs_c | Cb_c | H/h_c |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    for r in im["rows"]:
        if r["kind"] == "indentation":
            continue
        L.append(f"| {r['kind']} | {r['label']} | {_n(r.get('delta_over_h'), 3)} | {_n(r.get('Cb_low'))} | "
                 f"{_n(r.get('Cb_high'))} | {_n(r.get('maxwell_Cb'))} | {_n(r.get('Cb_inflection'))} | "
                 f"{_n(r.get('Cs_c'))} | {_n(r.get('Cb_c'))} | {_n(r.get('H_over_h_c'))} |")
    L.append("")
    L.append("| C_s, C_b | label | delta / h | H/R |")
    L.append("|---|---|---|---|")
    for r in im["rows"]:
        if r["kind"] == "indentation":
            L.append(f"| {r['Cs']:g}, {r['Cb']:g} | {r['label']} | {r['delta_over_h']:.3f} | {r['H_over_R']:.5f} |")
    L.append("")
    L.append("![imperfection](imperfection.png)\n")


def _render_continuum(L: list, res: dict) -> None:
    L.append("## 6. Continuum limit at fixed R\n")
    L.append("The N-bead shell with the N = 812 shell's R, Yh, kappa and adhesion per area "
             "(studies/continuum_limit.py; in the model's units C_s fixed, C_b times N/812, L0 ~ N^(-1/2)). "
             "`local bond` is the mean rest length of the bonds within 0.4 R of the rest site over the mean, "
             "`local density` the number of beads there over the smeared count.\n")
    L.append("| C_s, C_b (N = 812) | rest on | N | local bond | local density | FEM | FEM measured | "
             "FEM bead-sampled | discrete | discrete no prestress |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    keyed: dict = {}
    for r in res["continuum"]:
        k = (r["Cs_ref"], r["Cb_ref"], r["rest_on"], r["N"])
        keyed.setdefault(k, {"row": r})[(r["variant"], r.get("mapping") or "")] = r
    for (Cs, Cb, site, N), d in sorted(keyed.items(), key=lambda kv: (kv[0][2], kv[0][0], kv[0][1], kv[0][3])):
        def v(key):
            r = d.get(key)
            return "-" if r is None else f"{r['H_over_R']:.5f}" + ("" if r.get("converged") else " (not converged)")
        base = d["row"]
        L.append(f"| {Cs:g}, {Cb:g} | {site} | {N} | {base['local_bond_over_L0']:.4f} | "
                 f"{base['local_density_ratio']:.3f} | {v(('fem', 'lattice'))} | {v(('fem', 'measured'))} | "
                 f"{v(('fem-bead-sampled', 'lattice'))} | {v(('discrete', ''))} | {v(('discrete-no-prestress', ''))} |")
    L.append("\nAll values H/R.\n")
    _render_convergence(L, res["continuum"])
    if res.get("continuum_parity"):
        _render_parity(L, res["continuum_parity"], res["continuum"])
    if res.get("continuum_parity_lattice"):
        _render_parity_lattice(L, res["continuum_parity_lattice"], res["continuum"])
    if res.get("local_shares"):
        _render_local_shares(L, res["local_shares"], res["continuum"])


def _rate_cell(rate: dict) -> str:
    if rate.get("crosses_zero"):
        return "changes sign"
    if rate.get("exponent") is None:
        return "-"
    if rate.get("ci_low") is None:
        return f"{rate['exponent']:.2f}"
    return f"{rate['exponent']:.2f} [{rate['ci_low']:.2f}, {rate['ci_high']:.2f}]"


def _render_convergence(L: list, rows: list) -> None:
    from .continuum_limit import continuum_convergence

    conv = continuum_convergence(rows)
    if not conv:
        return
    L.append("The lattice against its continuum image (the bead-sampled FEM), by refinement parity "
             "(`studies.continuum_limit.continuum_convergence`): the deviation value / image - 1 at each N "
             "(converged states on their site), the rate b of |deviation| ~ L0^b through the two levels of each "
             "parity (812, 7292: even; 2432, 21872: odd), and the even-minus-odd alternation and the mean of "
             "consecutive levels with their rates (least squares over the three pairs, 95 % interval; the pairs "
             "share levels). A rate near 0 does not converge over these levels. `limit` is the range of each "
             "parity's limiting deviation for any rate >= 1 in L0 (from its two finest levels).\n")
    L.append("| C_s, C_b (N = 812) | rest on | quantity | N | deviation | rate even | rate odd | limit even | "
             "limit odd | alternation | rate of alternation | rate of mean |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for c in conv:
        dev = ", ".join(f"{100 * v:+.2f} %" for v in c["deviation"])
        alt = ", ".join(f"{100 * v:+.2f} %" for v in c["alternation"]["value"])
        par = c["parity"]
        lim = ["-" if p not in par else f"{100 * par[p]['limit_low']:+.2f} to {100 * par[p]['limit_high']:+.2f} %"
               for p in (0, 1)]
        L.append(f"| {c['Cs_ref']:g}, {c['Cb_ref']:g} | {c['rest_on']} | {c['key']} | "
                 f"{', '.join(map(str, c['N']))} | {dev} | {_rate_cell(par.get(0, {}))} | {_rate_cell(par.get(1, {}))} | "
                 f"{lim[0]} | {lim[1]} | {alt} | {_rate_cell(c['alternation'])} | {_rate_cell(c['mean'])} |")
    L.append("")


def _render_parity(L: list, parity: list, rows: list) -> None:
    lattice = _continuum_by_variant(rows, "discrete")
    L.append("The parity test (`studies.continuum_limit.stretched_image_indentation`): the smeared FEM's "
             "flattened equilibrium mapped onto the N-bead lattice without minimizing; `stretching` is the "
             "lattice's springs' energy of that shape over the FEM's, `image` the bead-sampled FEM's H/R, "
             "`image, Yh scaled` the same with Yh times that ratio, beside the lattice's own H/R.\n")
    L.append("| C_s, C_b (N = 812) | rest on | N | parity | stretching | image | image, Yh scaled | lattice |")
    L.append("|---|---|---|---|---|---|---|---|")
    for p in sorted(parity, key=lambda p: (p["rest_on"], -p["Cs_ref"], p["N"])):
        lat = lattice.get((p["rest_on"], p["Cs_ref"], p["Cb_ref"], p["N"]))
        L.append(f"| {p['Cs_ref']:g}, {p['Cb_ref']:g} | {p['rest_on']} | {p['N']} | "
                 f"{'even' if p['parity'] == 0 else 'odd'} | {p['stretching_ratio']:.4f} | {p['H_over_R_image']:.5f} | "
                 f"{p['H_over_R_scaled']:.5f}{'' if p.get('converged') else ' (not converged)'} | "
                 f"{'-' if lat is None else format(lat['H_over_R'], '.5f')} |")
    L.append("")


def _continuum_by_variant(rows: list, variant: str) -> dict:
    return {(r["rest_on"], r["Cs_ref"], r["Cb_ref"], r["N"]): r for r in rows or ()
            if r.get("variant") == variant and r.get("converged") and r.get("mapping") in (None, "", "lattice")}


def _signed_pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:+.2f} %"


def _render_parity_lattice(L: list, plat: list, rows: list) -> None:
    from .continuum_limit import parity_convergence

    lattice, image = _continuum_by_variant(rows, "discrete"), _continuum_by_variant(rows, "fem-bead-sampled")
    L.append("The direct test (`studies.continuum_limit.parity_scaled_lattice`): the lattice itself minimized "
             "with C_s divided by its stretching ratio above, so that its stretching stiffness on the continuum's "
             "flattened shape is the continuum's; deviations from the (unscaled) bead-sampled FEM, and the "
             "even-minus-odd alternation of consecutive levels.\n")
    L.append("| C_s, C_b (N = 812) | rest on | variant | N | deviation | alternation | limit even | limit odd |")
    L.append("|---|---|---|---|---|---|---|---|")
    groups: dict = {}
    for p in plat:
        k = (p["rest_on"], p["Cs_ref"], p["Cb_ref"])
        if p.get("converged") and p.get("on_site") is not False:
            groups.setdefault(k, {}).setdefault("scaled" if p.get("prestress", True) else "scaled, no prestress",
                                                {})[p["N"]] = p["H_over_R"]
    for k in sorted(groups, key=lambda k: (k[0], -k[1])):
        series = {"as published": {N: r["H_over_R"] for (s, a, b, N), r in lattice.items() if (s, a, b) == k},
                  **groups[k]}
        for name, by_N in series.items():
            Ns = [N for N in sorted(by_N) if (*k, N) in image]
            if len(Ns) < 2:
                continue
            c = parity_convergence(Ns, [image[(*k, N)]["L0"] for N in Ns], [by_N[N] for N in Ns],
                                   [image[(*k, N)]["H_over_R"] for N in Ns])
            lim = ["-" if q not in c["parity"] else
                   f"{100 * c['parity'][q]['limit_low']:+.2f} to {100 * c['parity'][q]['limit_high']:+.2f} %"
                   for q in (0, 1)]
            L.append(f"| {k[1]:g}, {k[2]:g} | {k[0]} | {name} | {', '.join(map(str, Ns))} | "
                     f"{', '.join(_signed_pct(lv['deviation']) for lv in c['levels'])} | "
                     f"{', '.join(_signed_pct(v) for v in c['alternation']['value'])} | {lim[0]} | {lim[1]} |")
    L.append("")


def _render_local_shares(L: list, shares: list, rows: list) -> None:
    lattice = _continuum_by_variant(rows, "discrete")
    L.append("The lattice's continuum image built up one local modulus at a time "
             "(`studies.continuum_limit.local_moduli_shares`): H/R of the bead-sampled FEM with uniform moduli "
             "(`image`), with the lattice's ring-averaged bending moduli (`bending`; `cross uniform`: the same with "
             "the cross coefficient, which carries the Gaussian modulus, kept uniform), with its local stretching "
             "moduli (`stretching`) and with both, rings 2 bonds wide; the lattice against `both` over ring widths "
             "1, 2 and 4 bonds, and the contact radius d (tolerance 0.1 L0) of the lattice against the image and "
             "against `both`.\n")
    L.append("| C_s, C_b (N = 812) | rest on | N | lattice | image | bending | cross uniform | stretching | both | "
             "lattice / both - 1 | d: lattice / image - 1 | d: lattice / both - 1 |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    by = {}
    for r in shares:
        by.setdefault((r["rest_on"], r["Cs_ref"], r["Cb_ref"], r["N"]), {})[r["ring_bonds"]] = r
    for k in sorted(by, key=lambda k: (k[0], -k[1], k[3])):
        rings = by[k]
        r = rings.get(2.0) or next(iter(rings.values()))
        h = r["H_over_R"]
        lat = lattice.get(k)

        def spread(q, ref):
            if lat is None or lat.get(q) is None:
                return "-"
            v = sorted(lat[q] / x[q][ref] - 1.0 for x in rings.values() if x[q].get(ref))
            return _signed_pct(v[0]) if len(v) == 1 else f"{_signed_pct(v[0])} to {_signed_pct(v[-1])}"

        L.append(f"| {k[1]:g}, {k[2]:g} | {k[0]} | {k[3]} | {'-' if lat is None else format(lat['H_over_R'], '.5f')} | "
                 + " | ".join(f"{h[n]:.5f}" for n in ("uniform", "bending", "bending-uniform-cross", "stretching", "both"))
                 + f" | {spread('H_over_R', 'both')} | "
                 f"{'-' if lat is None or lat.get('d') is None else _signed_pct(lat['d'] / r['d']['uniform'] - 1.0)} | "
                 f"{spread('d', 'both')} |")
    L.append("")


def _render_continuum_transition(L: list, res: dict) -> None:
    ct = res["continuum_transition"]
    L.append("### 6b. The transition at fixed R\n")
    L.append("Both models at the N = 812 shell's continuum constants as the lattice is refined "
             "(`studies.continuum_limit.continuum_transition`): the lattice's chained pole-balanced sweeps "
             "down from the sphere and back up (branch ends: midpoints of the bracketing grid values, "
             "error half the step), the FEM's folds with smeared adhesion (the same shell at every N) and "
             "with the adhesion sampled at the N-bead lattice's beads. All C_b in the N = 812 shell's "
             "units (the model's own C_b is N/812 times larger).\n")
    L.append("| C_s | rest on | N | L0 (sigma) | variant | Cb_low | Cb_high | Maxwell C_b | Cb_steep | "
             "left the site at C_b (down, up) |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    order = {"fem": 0, "fem-bead-sampled": 1, "discrete": 2}
    rows = sorted(ct["summary"], key=lambda r: (r["Cs_ref"], r["rest_on"], r["N"], order.get(r["variant"], 9)))
    seen = set()
    for r in rows:
        key = (r["Cs_ref"], r["variant"], r["N"]) if r["variant"] == "fem" else None
        if key is not None and key in seen:
            continue
        seen.add(key)
        site = "" if r["variant"] == "fem" else r["rest_on"]
        flag = "" if r.get("all_converged") else " (not all converged)"
        L.append(f"| {r['Cs_ref']:g} | {site} | {r['N']} | {r['L0']:.4f} | {r['variant']}{flag} | "
                 f"{_pm(r, 'Cb_low', '.3f')} | {_pm(r, 'Cb_high', '.3f')} | {_pm(r, 'maxwell_Cb', '.3f')} | "
                 f"{_pm(r, 'Cb_inflection', '.3f')} | {_site_left(r)} |")
    L.append("")
    L.append("A branch end reached only after the lattice rolled off its rest site is not that site's and is "
             "left out (`-`); the last column gives where each sweep left the site.\n")
    ran: dict = {}
    for r in ct["summary"]:
        if r.get("model") == "discrete" and r.get("method"):
            ran.setdefault(r["method"], set()).add(r["N"])
    if ran:
        L.append("The lattice's minimizer (`discrete.minimize.minimize`): " + "; ".join(
            f"`{m}` at N = {', '.join(str(n) for n in sorted(ns))}" for m, ns in sorted(ran.items())) + ".\n")
    L.append("![continuum transition](continuum_transition.png)\n")
    if ct.get("shape"):
        _render_shape_energies(L, ct, res.get("transitions") or ())
    if ct.get("form"):
        _render_local_forms(L, ct)
    if ct.get("local_moduli"):
        _render_local_moduli(L, ct, res.get("continuum") or ())


def _site_left(row: dict) -> str:
    if row.get("model") != "discrete":
        return ""
    return ", ".join("stayed" if row.get(k) is None else f"{row[k]:.2f}" for k in ("left_site_down", "left_site_up"))


def _render_shape_energies(L: list, ct: dict, transitions=()) -> None:
    """Section 6c; the lattice's branch ends from the fixed-R transitions (section 6b) and,
    at the C_s those do not cover, from the N = 812 sweeps (``transitions``, section 3)."""
    lattice = {(r["N"], r["rest_on"], r["Cs_ref"]): r for r in ct["summary"] if r["model"] == "discrete"}
    for t in transitions:
        if t.get("model") == "discrete" and t.get("variant") == "discrete":
            lattice.setdefault((t.get("N", 812), t["rest_on"], t["Cs"]), t)
    L.append("### 6c. One deformation, two functionals\n")
    L.append("The FEM's buckled equilibrium (smeared adhesion) mapped onto the N-bead lattice, every bead at the "
             "meridian point of its reference arclength from the rest site, and its energies evaluated by both "
             "models without minimizing (`studies.continuum_limit.continuum_shape_energies`): the lattice's "
             "bending (above its sphere's) and stretching of the continuum's own shape against the FEM's. The "
             "bead-sampled FEM with kappa and Yh scaled by these two ratios predicts the lattice's transition "
             "(`scaled_continuum_transition`, C_b read back unscaled), beside the lattice's own branch ends "
             "(section 6b).\n")
    L.append("| C_s, C_b | rest on | N | FEM H/R | bending lattice / FEM | stretching lattice / FEM | "
             "predicted Cb_low | lattice Cb_low | predicted Cb_high | lattice Cb_high |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    for r in sorted(ct["shape"], key=lambda r: (r["Cs_ref"], r["rest_on"], r["N"])):
        lat = lattice.get((r["N"], r["rest_on"], r["Cs_ref"]), {})
        L.append(f"| {r['Cs_ref']:g}, {r['Cb_ref']:g} | {r['rest_on']} | {r['N']} | {r['H_over_R']:.4f} | "
                 f"{r['bending_ratio']:.3f} | {r['stretching_ratio']:.3f} | {_pm(r, 'predicted_Cb_low', '.2f')} | "
                 f"{_pm(lat, 'Cb_low', '.2f')} | {_pm(r, 'predicted_Cb_high', '.2f')} | {_pm(lat, 'Cb_high', '.2f')} |")
    L.append("")
    Ns = sorted({r["N"] for r in ct["shape"]})
    prof = [r for r in ct["shape"] if r["N"] == Ns[len(Ns) // 2] and r["Cs_ref"] == ct["shape"][0]["Cs_ref"]]
    if prof:
        s_over_R = prof[0]["profile_s_over_R"]
        L.append(f"Where the bending energy sits (N = {prof[0]['N']}): each model's bending energy above the "
                 "sphere's within an arclength s of the pole (eps; the lattice's hinges by their mean "
                 "reference polar angle).\n")
        L.append("| s/R | " + " | ".join(f"{v:.2g}" for v in s_over_R) + " |")
        L.append("|---|" + "---|" * len(s_over_R))
        fem = prof[0]
        L.append("| FEM | " + " | ".join(f"{v:.2f}" for v in fem["fem_dE_b_within"]) + " |")
        for r in prof:
            L.append(f"| lattice, {r['rest_on']} | " + " | ".join(f"{v:.2f}" for v in r["lattice_dE_b_within"]) + " |")
        L.append("")


def _render_local_forms(L: list, ct: dict) -> None:
    """Section 6d: the lattice's local bending moduli and what they make of the FEM's shape."""
    L.append("### 6d. The lattice's local bending moduli\n")
    L.append("Each hinge's bending energy, to leading order in the curvature, is a quadratic form of the "
             "local curvature tensor (`discrete.elastic_constants.hinge_curvature_forms`: the hinge unfolded "
             "and lifted onto a surface of constant curvature). Summed over a ring of polar angle about the "
             "rest site and divided by its area, the forms give the lattice's local moduli in the meridian "
             "frame, relative to the uniform lattice's kappa = sqrt(3) C_b / 2 "
             "(`ring_bending_moduli`; `lattice_bending_moduli.csv`). kappa_ss is what a circular rim about "
             "the site costs, kappa_pp the bending around it.\n")
    L.append("![local moduli](lattice_moduli.png)\n")
    rings = ct.get("rings") or []
    bands = sorted({(r["theta_lo_deg"], r["theta_hi_deg"]) for r in rings})
    if rings:
        L.append("| rest on | N | " + " | ".join(f"{lo:g}-{hi:g} deg: kappa_ss, kappa_pp" for lo, hi in bands) + " |")
        L.append("|---|---|" + "---|" * len(bands))
        by = {(r["rest_on"], r["N"], r["theta_lo_deg"]): r for r in rings}
        for site, N in sorted({(r["rest_on"], r["N"]) for r in rings}):
            cells = [by.get((site, N, lo)) for lo, _ in bands]
            L.append(f"| {site} | {N} | " + " | ".join(
                "" if c is None else f"{c['kappa_ss']:.3f}, {c['kappa_pp']:.3f}" for c in cells) + " |")
        L.append("")
    L.append("The FEM's buckled shape of section 6c under these forms (`local_form_energies`: every hinge given "
             "the FEM's curvatures at its reference arclength), against the FEM's bending energy above the "
             "sphere. The local forms carry the lattice's direction-dependent moduli but not its resolution of "
             "the shape; the uniform forms (averaged over the sphere) carry only the Gaussian modulus's "
             "difference; the rest is the lattice's resolution of the rim. The same for stretching: every bond "
             "strained affinely by the FEM's principal stretches at its midpoint, against the FEM's "
             "stretching energy.\n")
    shape = {(r["N"], r["rest_on"], r["Cs_ref"], r["Cb_ref"]): r for r in ct.get("shape") or ()}
    L.append("| C_s, C_b | rest on | N | bending: lattice / FEM (6c) | local forms / FEM | uniform forms / FEM | "
             "lattice - local forms | stretching: lattice / FEM (6c) | affine bonds / FEM | lattice - affine |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")

    def cell(v, fmt):
        return "" if v is None else format(v, fmt)

    for r in sorted(ct["form"], key=lambda r: (r["rest_on"], r["N"])):
        e = shape.get((r["N"], r["rest_on"], r["Cs_ref"], r["Cb_ref"]), {})
        b, st = e.get("bending_ratio"), e.get("stretching_ratio")
        fb, fs = r["form_bending_ratio"], r.get("affine_stretching_ratio")
        L.append(f"| {r['Cs_ref']:g}, {r['Cb_ref']:g} | {r['rest_on']} | {r['N']} | {cell(b, '.3f')} | {fb:.3f} | "
                 f"{r['uniform_form_ratio']:.3f} | {cell(None if b is None else b - fb, '+.3f')} | "
                 f"{cell(st, '.3f')} | {cell(fs, '.3f')} | "
                 f"{cell(None if st is None or fs is None else st - fs, '+.3f')} |")
    L.append("")


def _render_local_moduli(L: list, ct: dict, climit=()) -> None:
    """Section 6e: the transition and the indentation of the FEM that carries the lattice's
    local moduli, against the lattice (sections 6b and 6)."""
    L.append("### 6e. The FEM with the lattice's local bending moduli\n")
    L.append("The bead-sampled FEM whose bending carries the N-bead lattice's local moduli about the rest site "
             "(`fem_shell.local_moduli`, profiles from section 6d's rings, a given number of bond lengths wide; "
             "`studies.continuum_limit.local_moduli_transition`), against the lattice's chained sweeps and the "
             "bead-sampled FEM with uniform moduli (section 6b). Folds as Cb_low, Cb_high, in the N = 812 "
             "shell's C_b.\n")
    lattice = {(r["N"], r["rest_on"], r["Cs_ref"]): r for r in ct["summary"] if r["model"] == "discrete"}
    sampled = {(r["N"], r["rest_on"], r["Cs_ref"]): r for r in ct["summary"]
               if r.get("variant") == "fem-bead-sampled"}
    bending_only = [r for r in ct["local_moduli"] if r.get("stretching_moduli", "uniform") == "uniform"]
    widths = sorted({r["ring_bonds"] for r in bending_only})
    L.append("| C_s | rest on | N | lattice | bead-sampled FEM | " +
             " | ".join(f"local moduli, rings {w:g} L0" for w in widths) + " |")
    L.append("|---|---|---|---|---|" + "---|" * len(widths))
    by = {(r["N"], r["rest_on"], r["Cs_ref"], r["ring_bonds"]): r for r in bending_only}

    def ends(r):
        return f"{_pm(r, 'Cb_low', '.2f')}, {_pm(r, 'Cb_high', '.2f')}" if r else ""

    for Cs, site, N in sorted({(r["Cs_ref"], r["rest_on"], r["N"]) for r in bending_only}):
        L.append(f"| {Cs:g} | {site} | {N} | {ends(lattice.get((N, site, Cs)))} | "
                 f"{ends(sampled.get((N, site, Cs)))} | "
                 + " | ".join(ends(by.get((N, site, Cs, w))) for w in widths) + " |")
    L.append("")
    _render_flattened_end(L, ct, bending_only)
    _render_buckled_end(L, ct)
    points = ct.get("local_moduli_H") or []
    if not points:
        return
    L.append("H/R from the sphere at the continuum-limit points (section 6), the same FEM against the lattice "
             "(pole-balanced, as published) and the bead-sampled FEM with uniform moduli:\n")
    rows = {(r["N"], r["rest_on"], r["Cs_ref"], r["Cb_ref"], r["variant"]): r for r in climit
            if r.get("variant") in ("discrete", "fem-bead-sampled")}
    widths = sorted({r["ring_bonds"] for r in points})
    by = {(r["N"], r["rest_on"], r["Cs_ref"], r["Cb_ref"], r["ring_bonds"]): r for r in points}
    L.append("| C_s, C_b | rest on | N | lattice | bead-sampled FEM | " +
             " | ".join(f"local moduli, rings {w:g} L0" for w in widths) + " |")
    L.append("|---|---|---|---|---|" + "---|" * len(widths))

    def h(r):
        if not r:
            return ""
        return f"{r['H_over_R']:.4f}" + ("" if r.get("converged", True) else " (not converged)")

    for Cs, Cb, site, N in sorted({(r["Cs_ref"], r["Cb_ref"], r["rest_on"], r["N"]) for r in points},
                                  key=lambda k: (-k[0], k[1], k[2], k[3])):
        L.append(f"| {Cs:g}, {Cb:g} | {site} | {N} | {h(rows.get((N, site, Cs, Cb, 'discrete')))} | "
                 f"{h(rows.get((N, site, Cs, Cb, 'fem-bead-sampled')))} | "
                 + " | ".join(h(by.get((N, site, Cs, Cb, w))) for w in widths) + " |")
    L.append("")


def _num(v, fmt: str) -> str:
    """``v`` formatted by ``fmt``, "-" when undefined."""
    return "-" if v is None else format(v, fmt)


def _fold_cell(end: dict) -> str:
    """A lattice branch end's fold (:func:`studies.continuum_limit.branch_end`) and its error."""
    if end.get("Cb_fold_ref") is None:
        return "-"
    return f"{end['Cb_fold_ref']:.4f} +- {end['Cb_fold_err']:.1g}"


def _full_local_images(ct: dict) -> dict:
    """The FEM images with the lattice's local bending and stretching moduli, by (N, site, C_s)."""
    return {(r["N"], r["rest_on"], r["Cs_ref"]): r for r in ct.get("local_moduli") or []
            if r.get("stretching_moduli") == "lattice-local"}


def _render_flattened_end(L: list, ct: dict, bending_only: list) -> None:
    """How the lattice's flattened branch ends (the fold of its soft Hessian mode), against the
    flattened-branch folds of the FEM with the lattice's local moduli."""
    ends = ct.get("flattened_end") or []
    if not ends:
        return
    L.append("How the lattice's flattened branch ends (`studies.continuum_limit.flattened_branch_end`): the "
             "fold extrapolated from the Hessian eigenvalue that softens along the chained flattened states "
             "(lambda^2 linear in C_b), the first C_b of the chain off the branch, and the soft mode at the last "
             "flattened state: its m = 0 and m = 6 shares about the pole and the share of its norm within "
             "1.5 L0, 3 L0 and sqrt(R h) of the axis. Beside it the flattened-branch fold (Cb_low) of the FEM "
             "with the local bending moduli, and with the local bending and stretching moduli (rings "
             "2 L0 wide where computed).\n")
    L.append("| C_s | rest on | N | sqrt(R h)/L0 | lattice: fold | left at | m = 0 | m = 6 | within 1.5 L0 | "
             "within 3 L0 | within sqrt(R h) | FEM local bending | FEM local bending and stretching |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    bend = {(r["N"], r["rest_on"], r["Cs_ref"], r["ring_bonds"]): r for r in bending_only}
    # the plan runs the stretching variant at one ring width; the bending-only column uses the same
    full = _full_local_images(ct)
    for r in sorted(ends, key=lambda r: (r["Cs_ref"], r["rest_on"], r["N"])):
        key = (r["N"], r["rest_on"], r["Cs_ref"])
        f = full.get(key)
        b = bend.get(key + (f["ring_bonds"] if f else 2.0,))
        L.append(f"| {r['Cs_ref']:g} | {r['rest_on']} | {r['N']} | {_num(r.get('sqrtRh_over_L0'), '.2f')} | "
                 f"{_fold_cell(r)} | "
                 f"{_num(r.get('Cb_left_ref'), 'g')} | {_num(r.get('soft_m0'), '.2f')} | {_num(r.get('soft_m6'), '.2f')} | "
                 f"{_num(r.get('soft_within_1.5L0'), '.2f')} | {_num(r.get('soft_within_3L0'), '.2f')} | "
                 f"{_num(r.get('soft_within_sqrtRh'), '.2f')} | {_num(b and b.get('Cb_low'), '.3f')} | "
                 f"{_num(f and f.get('Cb_low'), '.3f')} |")
    L.append("")


def _render_buckled_end(L: list, ct: dict) -> None:
    """How the lattice's buckled branch ends going up (the fold of its simple soft mode), against
    the buckled-branch fold (Cb_high) of the FEM with the lattice's local bending and stretching
    moduli."""
    ends = ct.get("buckled_end") or []
    if not ends:
        return
    L.append("How the lattice's buckled branch ends going back up "
             "(`studies.continuum_limit.buckled_branch_end`): from the buckled state at the end of a chain down "
             "(buckled at the C_b given), the chain up the buckled branch; the fold extrapolated from its simple "
             "softening eigenvalue (a pair degenerate by the vertex's symmetry, the rolling mode, softens too and "
             "is not a fold), and the first C_b off the branch. Beside it the buckled-branch fold of the FEM with "
             "the local bending and stretching moduli (rings 2 L0 wide where computed).\n")
    L.append("| C_s | rest on | N | minimizer | buckled at | lattice: fold | left at | m = 0 | "
             "FEM local bending and stretching | lattice / FEM - 1 |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    full = _full_local_images(ct)
    for r in sorted(ends, key=lambda r: (r["Cs_ref"], r["rest_on"], r["N"])):
        f = full.get((r["N"], r["rest_on"], r["Cs_ref"]))
        fold = r.get("Cb_fold_ref")
        image = f.get("Cb_high") if f else None
        rel = f"{fold / image - 1:+.1%}" if fold is not None and image else "-"
        L.append(f"| {r['Cs_ref']:g} | {r['rest_on']} | {r['N']} | {r.get('method', '-')} | "
                 f"{r.get('Cb_buckled_ref', '-')} | {_fold_cell(r)} | {_num(r.get('Cb_left_ref'), 'g')} | "
                 f"{_num(r.get('soft_m0'), '.2f')} | {_num(image, '.3f')} | {rel} |")
    L.append("")


def plot_continuum_transition(path: Path, ct: dict) -> Path:
    """H/R of the lattice's chained sweeps (down and back up) against the reference C_b, one
    panel per rest site and one line per N, with the FEM's folds (smeared: dashed; sampled at
    each N's beads: dotted) marked."""
    plt = _plt()
    sites = sorted({s["rest_on"] for s in ct["states"]})
    fig, axes = plt.subplots(1, len(sites), figsize=(4.6 * len(sites), 3.8), squeeze=False)
    Ns = sorted({s["N"] for s in ct["states"]})
    for ax, site in zip(axes[0], sites):
        for k, N in enumerate(Ns):
            for branch, mk in (("down", "v"), ("up", "^")):
                pts = sorted((s["Cb_ref"], s["H_over_R"]) for s in ct["states"]
                             if s["rest_on"] == site and s["N"] == N and s["branch"] == branch)
                if pts:
                    ax.plot(*zip(*pts), marker=mk, ms=3, lw=0.8, color=f"C{k}",
                            label=f"lattice N = {N}" if branch == "down" else None)
        for r in ct["summary"]:
            if r["model"] != "fem" or r["rest_on"] != site:
                continue
            ls = "--" if r["variant"] == "fem" else ":"
            col = "k" if r["variant"] == "fem" else f"C{Ns.index(r['N'])}" if r["N"] in Ns else "0.5"
            for key in ("Cb_low", "Cb_high"):
                if r.get(key) is not None:
                    ax.axvline(r[key], color=col, ls=ls, lw=0.8)
        ax.set_xlabel("C_b (N = 812 units, eps)")
        ax.set_ylabel("H / R")
        ax.set_title(f"{site}: FEM folds dashed (smeared), dotted (bead-sampled)", fontsize=8)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def _pm(row: dict, key: str, fmt: str) -> str:
    """``value +- error`` of ``row[key]`` and ``row[key + '_err']`` ("-" when undefined)."""
    v, e = row.get(key), row.get(key + "_err")
    if v is None:
        return "-"
    return f"{v:{fmt}} +- {e:.2g}" if e else f"{v:{fmt}}"


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.0f} %"


def plot_lattice_moduli(path: Path, sites=("five-fold", "six-fold"), Ns=(2432, 7292, 21872),
                        ring_bonds: float = 3.0, max_deg: float = 60.0) -> Path:
    """The lattice's local moduli about each rest site against the polar angle: bending
    (kappa_ss, kappa_pp; :func:`discrete.elastic_constants.ring_bending_moduli`) and
    stretching (:func:`discrete.elastic_constants.ring_stretching_moduli`), relative to
    the uniform lattice, one line per N, over rings ``ring_bonds`` bond lengths wide (a
    narrower ring samples too few hinges to average the lattice's pattern)."""
    import math

    import numpy as np

    from discrete.elastic_constants import ring_bending_moduli, ring_stretching_moduli
    from discrete.mesh import geodesic_shell

    plt = _plt()
    fig, axes = plt.subplots(2, len(sites), figsize=(4.6 * len(sites), 6.4), sharex=True, squeeze=False)
    for j, site in enumerate(sites):
        for k, N in enumerate(Ns):
            m = geodesic_shell(N)
            width = math.degrees(ring_bonds * m.L0 / m.R)
            edges = tuple(np.arange(0.0, max_deg + 0.5 * width, width))
            bend = ring_bending_moduli(N, site, edges)
            st = ring_stretching_moduli(N, site, edges)
            th = [0.5 * (r["theta_lo_deg"] + r["theta_hi_deg"]) for r in bend]
            for ax, rows, keys in ((axes[0, j], bend, ("kappa_ss", "kappa_pp")),
                                   (axes[1, j], st, ("stretch_ss", "stretch_pp"))):
                for key, ls, mk in zip(keys, ("-", "--"), ("o", "s")):
                    ax.plot(th, [r[key] for r in rows], ls, marker=mk, ms=2.5, color=f"C{k}", lw=1,
                            label=f"N = {N}, {key.split('_')[1]}")
        axes[0, j].set_title(f"rest on {site}")
        axes[0, j].set_ylabel("bending modulus / uniform lattice")
        axes[1, j].set_ylabel("stretching modulus / uniform lattice")
        axes[1, j].set_xlabel(f"polar angle from the site (degrees; rings {ring_bonds:g} L0 wide)")
        for ax in axes[:, j]:
            ax.axhline(1.0, color="0.6", lw=0.6)
            ax.set_ylim(0.7, 1.35)
    axes[0, 0].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_imperfection(path: Path, imperf: dict, perfect: dict | None = None) -> Path:
    """Folds, Maxwell point and steepest point of the FEM against the dimple depth (smeared
    adhesion), with the five-fold dimple's depth marked; the critical C_s against the depth
    beside (``perfect``: the undimpled cusps, ``{"smeared": Cs_c, "bead-sampled": Cs_c}``)."""
    plt = _plt()
    scan = sorted((r for r in imperf["rows"] if r["kind"] == "transition" and r["label"] == "smeared"),
                  key=lambda r: r["delta_over_h"])
    cusps = sorted((r for r in imperf["rows"] if r["kind"] == "cusp" and r.get("converged")),
                   key=lambda r: (r["label"], r["delta"]))
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
    ax = axes[0]
    x = [r["delta_over_h"] for r in scan]
    for key, mk, lab in (("Cb_low", "v", "flattened branch ends"), ("Cb_high", "^", "buckled branch ends"),
                         ("maxwell_Cb", "o", "Maxwell"), ("Cb_inflection", "x", "steepest point")):
        pts = [(a, r.get(key)) for a, r in zip(x, scan) if r.get(key) is not None]
        if pts:
            ax.plot(*zip(*pts), marker=mk, ls="-", lw=0.8, label=lab)
    d5 = imperf["dimples"][0]
    ax.axvline(d5["delta"] / d5["h"], color="C3", ls=":", label="five-fold dimple")
    ax.set_xscale("symlog", linthresh=0.02)
    ax.set_xlim(left=0.0)
    ax.set_xlabel("dimple depth delta / h")
    ax.set_ylabel("C_b (eps)")
    ax.set_title(f"FEM transition at C_s = {scan[0]['Cs']:g}" if scan else "", fontsize=9)
    ax.legend(fontsize=7)
    ax = axes[1]
    for label, mk in (("smeared", "o"), ("bead-sampled", "s")):
        pts = [(r["delta"], r["Cs_c"]) for r in cusps if r["label"] == label]
        if perfect and perfect.get(label) is not None:
            pts = [(0.0, perfect[label])] + pts
        if pts:
            ax.plot(*zip(*pts), marker=mk, label=f"Cs_c ({label})")
    ax.set_xlabel("dimple depth delta (sigma)")
    ax.set_ylabel("critical C_s")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
