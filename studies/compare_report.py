"""``shell-adhesion compare``: run the model comparison and write its tables, figures and report.

:func:`run_comparison` computes (:mod:`studies.compare`) and writes into ``out``:

* ``comparison.csv``      one row per model, variant, mapping, rest_on, N, C_s, C_b, branch;
* ``decomposition.csv``   the indentation ladder at the reference points, with the share
  of the gap each cause accounts for;
* ``transitions.csv``     the transition points of every variant at the swept C_s;
* ``critical_points.csv`` the critical point of each model and mapping;
* ``comparison.md``       the report, with the figures ``hysteresis_Cs*.png``,
  ``profiles.png``, ``ladder.png``.

``quick`` keeps N = 812, one C_s and coarse C_b grids (minutes on two cores); the full run
sweeps C_s in {100, 300, 500, 900} on finer grids and the critical point for N = 92 ...
2432. Records are appended to ``progress.jsonl`` as they finish.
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

#: the reference points of the issue's table (C_s, C_b)
REFERENCE_POINTS = ((1000.0, 1000.0), (150.0, 9.0), (900.0, 5.0))


@dataclass(frozen=True)
class ComparisonPlan:
    """What one comparison run computes."""

    N: int = 812
    Cs_sweeps: tuple = (900.0,)
    Cb_down: tuple = (6.0, 5.0, 4.5, 4.0, 3.6, 3.3, 3.0, 2.7, 2.4, 2.0, 1.6, 1.4, 1.2)
    points: tuple = REFERENCE_POINTS
    rest_sites: tuple = ("five-fold", "six-fold")
    ladder_Cs: float = 900.0
    critical_N: tuple = (812,)
    mappings: tuple = ("lattice",)
    cusp_xtol: float = 1e-3
    n_el: int = 100
    fem_Cb_start: float = 8.0
    quick: bool = True

    @property
    def Cb_up(self) -> tuple:
        return tuple(reversed(self.Cb_down))[1:]


QUICK = ComparisonPlan()
FULL = ComparisonPlan(
    Cs_sweeps=(100.0, 300.0, 500.0, 900.0),
    Cb_down=tuple([8.0, 7.0, 6.0, 5.5, 5.0] + [round(v, 2) for v in np.arange(4.8, 0.95, -0.1)]),
    critical_N=(92, 272, 812, 2432), mappings=("lattice", "measured"), cusp_xtol=1e-5, n_el=200, fem_Cb_start=40.0, quick=False)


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


def run_comparison(out: str | Path, plan: ComparisonPlan = QUICK, docs: str | Path | None = None,
                   log=print) -> dict:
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

    Returns
    -------
    dict
        The computed pieces (decompositions, transitions, rows, critical points) and the
        paths written.
    """
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    progress = _Progress(out / "progress.jsonl")
    N = plan.N

    decomps = []
    for Cs, Cb in plan.points:
        for site in plan.rest_sites:
            log(f"indentation ladder N={N} Cs={Cs:g} Cb={Cb:g} {site}")
            decomps.append(C.decompose_indentation(N, Cs, Cb, site, n_el=plan.n_el))
    rows = [r for d in decomps for r in d.records]

    transitions, sweep_fem = [], {}
    for Cs in plan.Cs_sweeps:
        log(f"C_b sweeps at Cs={Cs:g}")
        if Cs == plan.ladder_Cs:
            summ, drows = C.transition_ladder(N, Cs, plan.Cb_down, plan.Cb_up, plan.rest_sites, n_el=plan.n_el,
                                              Cb_start=max(plan.fem_Cb_start, 2 * max(plan.Cb_down)),
                                              on_record=progress)
        else:
            summ, drows = [], []
            for site in plan.rest_sites:
                r, jp = C.discrete_sweep_rows(N, Cs, plan.Cb_down, plan.Cb_up, site, on_record=progress)
                drows += r
                summ.append({"model": "discrete", "variant": "discrete", "rest_on": site, **jp})
        frows, ffolds = C.fem_branch_rows(C.fem_setup(N, Cs, 40.0, n_el=plan.n_el), plan.Cb_down,
                                          Cb_start=max(plan.fem_Cb_start, 2 * max(plan.Cb_down)))
        if Cs != plan.ladder_Cs:
            summ.insert(0, {"model": "fem", "variant": "fem", "rest_on": "", **ffolds})
        for s in summ:
            s["Cs"] = Cs
            s["N"] = N
        transitions += summ
        sweep_fem[Cs] = frows
        rows += drows + frows

    tdec = [row for site in plan.rest_sites for row in
            C.transition_decomposition([t for t in transitions if t["Cs"] == plan.ladder_Cs], site)]
    spheres = [C.sphere_adhesion(N, site, n_el=plan.n_el) for site in plan.rest_sites]

    crit = []
    for n in plan.critical_N:
        for mapping in plan.mappings:
            log(f"FEM critical point N={n} mapping={mapping}")
            try:
                crit.append(C.fem_critical_point(n, n_el=plan.n_el, xtol=plan.cusp_xtol, mapping=mapping))
            except Exception as exc:  # a failed cusp is reported, not hidden
                crit.append({"model": "fem", "variant": "fem", "mapping": mapping, "N": n, "converged": False,
                             "method": f"cusp failed: {exc}"})

    paths = {
        "comparison.csv": write_csv(out / "comparison.csv", rows, C.COMPARISON_COLUMNS),
        "decomposition.csv": write_csv(out / "decomposition.csv", [_decomp_row(d) for d in decomps]),
        "transitions.csv": write_csv(out / "transitions.csv", transitions),
        "transition_decomposition.csv": write_csv(out / "transition_decomposition.csv", tdec),
        "critical_points.csv": write_csv(out / "critical_points.csv", crit, C.CRITICAL_COLUMNS),
    }
    figs = {}
    for Cs in plan.Cs_sweeps:
        figs[f"hysteresis_Cs{Cs:g}.png"] = plot_hysteresis(out / f"hysteresis_Cs{Cs:g}.png", rows, transitions, Cs, N)
    figs["profiles.png"] = plot_profiles(out / "profiles.png", decomps)
    figs["ladder.png"] = plot_ladder(out / "ladder.png", decomps)
    result = {"decompositions": decomps, "transitions": transitions, "transition_decomposition": tdec,
              "spheres": spheres, "rows": rows, "critical": crit,
              "seconds": time.perf_counter() - t0, "plan": plan}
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
    sel = [r for r in rows if r["Cs"] == Cs and r["N"] == N and r.get("branch")]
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
    for branch, ls in (("flattened", "-"), ("unstable", "--"), ("buckled", "-")):
        pts = sorted((r["Cb"], r["H_over_R"]) for r in sel if r["model"] == "fem" and r["branch"] == branch)
        if pts:
            x, y = zip(*pts)
            ax.plot(x, y, ls, color="k", lw=1.4, label=f"FEM {branch}")
    for t in transitions:
        if t.get("Cs") != Cs or t["model"] != "fem":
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
    L.append(f"Generated by `shell-adhesion compare{' --quick' if plan.quick else ''}` "
             f"({res['seconds'] / 60:.1f} min). N = {N} (R = {R:.4f} sigma), lattice mapping "
             "(docs/mapping.md) unless stated, zero-spontaneous bending unless stated, pole-balanced "
             "discrete states (the publication's protocol). Lengths sigma, energies eps.\n")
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
    L.append("## 3. The transition\n")
    L.append("Discrete: chained pole-balanced sweeps down from the sphere and back up; `Cb_low` is where "
             "the flattened branch ends (midpoint of the bracketing grid values, error half the step), "
             "`Cb_high` where the buckled one ends. FEM: the folds of the S-curve and the Maxwell point.\n")
    L.append("| C_s | model | variant | rest on | Cb_low | Cb_high | Maxwell C_b |")
    L.append("|---|---|---|---|---|---|---|")
    for t in res["transitions"]:
        L.append(f"| {t['Cs']:g} | {t['model']} | {t['variant']} | {t.get('rest_on') or ''} | "
                 f"{_pm(t, 'Cb_low', '.3f')} | {_pm(t, 'Cb_high', '.3f')} | {_n(t.get('maxwell_Cb'))} |")
    L.append("")
    if res.get("transition_decomposition"):
        L.append(f"The transition gaps at C_s = {plan.ladder_Cs:g} split like the indentation's "
                 "(contributions in C_b, share of the gap in brackets):\n")
        L.append("| quantity | rest on | FEM | FEM bead-sampled | discrete no prestress | discrete | gap | "
                 "adhesion sampling | reference prestress | residual |")
        L.append("|---|---|---|---|---|---|---|---|---|---|")
        for t in res["transition_decomposition"]:
            def cc(k):
                return f"{t[k]:+.2f} +- {t[k + '_err']:.2f} ({_pct(t[k + ' share'])})"
            L.append(f"| {t['quantity']} | {t['rest_on']} | {t['fem']:.3f} | {t['fem-bead-sampled']:.3f} | "
                     f"{t['discrete-no-prestress']:.2f} | {t['discrete']:.2f} | {t['gap']:+.2f} | "
                     f"{cc('adhesion sampling')} | {cc('reference prestress')} | {cc('residual')} |")
        L.append("")
    for Cs in plan.Cs_sweeps:
        L.append(f"![hysteresis at Cs={Cs:g}](hysteresis_Cs{Cs:g}.png)\n")
    L.append("## 4. Critical points\n")
    L.append("| model | variant | mapping | rest on | N | Cs_c | Cb_c | H/R_c | h/R_c | H/h_c |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    for c in res["critical"]:
        vals = " | ".join(_pm(c, k, ".4g") for k in ("Cs_c", "Cb_c", "H_over_R_c", "h_over_R_c", "H_over_h_c"))
        L.append(f"| {c['model']} | {c['variant']} | {c.get('mapping', '')} | {c.get('rest_on', '')} | {c['N']} | "
                 f"{vals} |")
    L.append("")
    return "\n".join(L) + "\n"


def _pm(row: dict, key: str, fmt: str) -> str:
    """``value +- error`` of ``row[key]`` and ``row[key + '_err']`` ("-" when undefined)."""
    v, e = row.get(key), row.get(key + "_err")
    if v is None:
        return "-"
    return f"{v:{fmt}} +- {e:.2g}" if e else f"{v:{fmt}}"


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.0f} %"
