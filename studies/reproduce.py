"""Reproduction of the publication's studies with the discrete model (Komura, Tamura and
Kato, Eur. Phys. J. E 18, 343 (2005)), each a function of a :class:`Plan` and an output
directory.

All states come from :func:`studies.transitions.analyse_line`: one resumable sweep
directory per line (N, C_s, rest site, protocol) under ``OUT/lines``. A study first
makes sure its lines exist (computing only missing points), then reads them. The
studies:

1. :func:`study_sweeps` -- N = 812 from the sphere: Gamma1, Delta, |S| and sign S; the
   energies at C_s = 900; E_b and W for all C_s; H1, H2, H against C_b;
2. :func:`study_transitions` -- per C_s: kind, jump from the sphere, spinodals,
   equal-energy C_b (``transitions.csv``);
3. :func:`study_critical_points` -- (C_s, C_b, H/R)_c per N with errors
   (``critical_points.csv``);
4. :func:`study_ring` -- ring radius r against H, fitted exponent;
5. :func:`study_hysteresis` -- C_s = 500 from the sphere and up from the buckled state;
6. :func:`study_regime_map` -- regimes in the (C_s, C_b) plane;
7. :func:`study_gallery` -- rendered states.

:func:`reproduce` runs them all and writes ``report.md``.
"""
from __future__ import annotations

import csv
import json
import math
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from adhesion_common.errors import ParameterError

from .transitions import (CRITICAL_COLUMNS, TRANSITION_COLUMNS, LineResult, has_jump, site_loop, analyse_line,
                          critical_point, is_buckled, line_branches)

#: every study, in run order
STUDIES = ("sweeps", "transitions", "critical-points", "ring", "hysteresis", "regime-map", "gallery")
#: reference size: the publication's N and its C_s values
N_MAIN = 812
CS_MAIN = (100.0, 300.0, 500.0, 700.0, 900.0)


#: (protocol, rest_on, N) of the critical-point study, in the order they are computed
#: (the most needed first, so that an interrupted run has them)
FULL_GROUPS = (
    ("pole-balanced", "five-fold", 812), ("pole-balanced", "six-fold", 812),
    ("pole-balanced", "five-fold", 272), ("pole-balanced", "six-fold", 272),
    ("pole-balanced", "five-fold", 92), ("pole-balanced", "six-fold", 92),
    ("pole-balanced", "five-fold", 2432),
    ("true-minimum", "five-fold", 812), ("true-minimum", "six-fold", 812),
    ("pole-balanced", "six-fold", 2432),
    ("true-minimum", "five-fold", 272), ("true-minimum", "six-fold", 272),
    ("true-minimum", "five-fold", 92), ("true-minimum", "six-fold", 92),
)
QUICK_GROUPS = (
    ("pole-balanced", "five-fold", 812), ("pole-balanced", "six-fold", 812),
    ("pole-balanced", "five-fold", 272), ("pole-balanced", "six-fold", 272),
)


@dataclass(frozen=True)
class Plan:
    """What a reproduction computes.

    Attributes
    ----------
    quick : bool
        The reduced set (coarse grids, N = 812 and one smaller N, three C_s).
    groups : tuple of (protocol, rest_on, N)
        The critical-point lines, in priority order; the transition study uses the groups
        at ``n_main`` (and, in quick mode, all of them).
    cs_factors : tuple of float
        C_s of the critical-point lines, in units of N/812 (C_s scales with R^2 ~ N).
    cs_factors_large : tuple of float
        The same for N > 812 (fewer lines, near the end of the transition).
    cs_factors_large_six_fold : tuple of float or None
        The same for the six-fold start at N > 812, whose transition ends at smaller C_s
        (None: ``cs_factors_large``).
    cs_factors_true_minimum : tuple of float or None
        The same for the ``true-minimum`` groups at N <= 812 (None: ``cs_factors``).
    cs_refine : tuple of (int, str, float)
        Extra factors (N, protocol, factor) for the groups of that N and protocol (refining
        or extending a bracket of the critical point), at N <= 812.
    cb_max, cb_min : float
        C_b range at N = 812 (scaled by (N/812)^1.2 for other N).
    num : int
        Coarse grid points in C_b per line.
    rel_tol : float
        Bisection precision in C_b.
    loop_points : int
        Extra points per branch inside each hysteresis loop.
    multi_cs, multi_cb : tuple
        Extra sphere-started points at small C_s and C_b (multi-buckling), at ``n_main``
        (scaled like the lines).
    workers : int
        Processes running lines in parallel.
    n_main : int
        The publication's size for studies 1, 2, 4-7.
    compute : bool
        False: report from the stored points only; lines with a missing point are left out.
    """

    quick: bool = False
    groups: tuple = FULL_GROUPS
    cs_factors: tuple = (100.0, 300.0, 500.0, 700.0, 900.0, 150.0, 200.0, 250.0, 275.0, 325.0, 350.0, 400.0, 125.0,
                         175.0)
    # 250 and 237.5: bisect the five-fold bracket (225, 275) at N = 2432
    cs_factors_large: tuple = (175.0, 225.0, 275.0, 350.0, 500.0, 250.0, 237.5)
    # the six-fold start ends near 110-175 (times N/812) at N = 92 to 812; 187.5 and 193.75
    # bisect its bracket (175, 200) at N = 2432
    cs_factors_large_six_fold: tuple | None = (125.0, 150.0, 175.0, 200.0, 225.0, 275.0, 187.5, 193.75)
    # the true-minimum lines bracket both starts' ends: the five-fold one near 250-300, the
    # six-fold one (true minima: between 100 and 150) from 100 to 250; every line of the
    # transition study (700 included) enters the critical point, as in the pole-balanced groups
    cs_factors_true_minimum: tuple | None = (100.0, 250.0, 300.0, 350.0, 500.0, 700.0, 900.0, 150.0, 200.0, 175.0,
                                             125.0)
    # N = 92: halve the brackets of both starts' ends (five-fold 125-150, six-fold 100-125);
    # the true minima at N = 92 and 272: below 100, where the six-fold start still jumps
    cs_refine: tuple = ((92, "pole-balanced", 112.5), (92, "pole-balanced", 137.5), (92, "true-minimum", 75.0),
                        (92, "true-minimum", 50.0), (272, "true-minimum", 75.0), (272, "true-minimum", 50.0))
    cb_max: float = 50.0
    cb_min: float = 1.0
    num: int = 10
    rel_tol: float = 0.01
    loop_points: int = 4
    multi_cs: tuple = (20.0, 40.0, 60.0, 80.0)
    multi_cb: tuple = (1.5, 1.0, 0.6, 0.35, 0.2)
    workers: int = 2
    n_main: int = N_MAIN
    compute: bool = True

    @classmethod
    def quick_plan(cls, workers: int = 2) -> "Plan":
        return cls(quick=True, groups=QUICK_GROUPS, cs_factors=(100.0, 500.0, 900.0), num=8, loop_points=3,
                   multi_cs=(40.0,), multi_cb=(0.5, 0.25), workers=workers)

    @property
    def protocols(self) -> list[str]:
        return list(dict.fromkeys(g[0] for g in self.groups))

    @property
    def Ns(self) -> list[int]:
        return sorted({g[2] for g in self.groups})

    def cs_main(self) -> list[float]:
        """The publication's C_s values scaled to ``n_main`` (quick mode: the plan's C_s)."""
        if self.quick:
            return self.cs_values(self.n_main)
        f = self.n_main / N_MAIN
        return [round(c * f, 6) for c in CS_MAIN]

    def cs_near(self, cs: float) -> float:
        """The C_s of :meth:`cs_main` nearest ``cs`` * n_main/812."""
        t = cs * self.n_main / N_MAIN
        return min(self.cs_main(), key=lambda c: abs(math.log(c / t)))

    def cs_values(self, N: int, protocol: str = "pole-balanced", rest_on: str = "five-fold") -> list[float]:
        """C_s (eps) of the lines of one group: the plan's factors times N/812."""
        f = N / N_MAIN
        if N > N_MAIN and rest_on == "six-fold" and self.cs_factors_large_six_fold is not None:
            facs = self.cs_factors_large_six_fold
        elif N > N_MAIN:
            facs = self.cs_factors_large
        elif protocol == "true-minimum" and self.cs_factors_true_minimum is not None:
            facs = self.cs_factors_true_minimum
        else:
            facs = self.cs_factors
        facs = tuple(facs) + tuple(c for n, pr, c in self.cs_refine if n == N and pr == protocol and c not in facs)
        return [round(c * f, 6) for c in facs]

    def cb_range(self, N: int) -> tuple[float, float]:
        f = (N / N_MAIN) ** 1.2
        return self.cb_max * f, self.cb_min * f


def line_dir(out: Path, N: int, Cs: float, rest_on: str, protocol: str) -> Path:
    return Path(out) / "lines" / f"N{N}" / rest_on / protocol / f"Cs{Cs:g}"


def _line_task(out: str, N: int, Cs: float, rest_on: str, protocol: str, plan: Plan) -> dict | None:
    from dataclasses import asdict

    from .transitions import MissingPoint

    cb_max, cb_min = plan.cb_range(N)
    try:
        res = analyse_line(line_dir(Path(out), N, Cs, rest_on, protocol), N, Cs, rest_on=rest_on, protocol=protocol,
                           cb_max=cb_max, cb_min=cb_min, num=plan.num, rel_tol=plan.rel_tol,
                           loop_points=plan.loop_points, readonly=not plan.compute)
    except MissingPoint:
        return None
    return asdict(res)


_LINES: dict = {}


def run_lines(plan: Plan, out: Path, keys: list[tuple], progress: Callable[[str], None] | None = print
              ) -> dict[tuple, LineResult]:
    """Analyse (or load) the lines ``keys`` = [(N, Cs, rest_on, protocol), ...] on a process pool."""
    from .executors import execute as _execute

    results: dict[tuple, LineResult] = {}
    for k in keys:   # analysed before in this process
        if (str(out), k) in _LINES:
            results[k] = _LINES[(str(out), k)]
    tasks = [(_line_task, (str(out), N, Cs, ro, pr, plan)) for (N, Cs, ro, pr) in keys if (N, Cs, ro, pr) not in results]
    t0 = time.perf_counter()
    for d in _execute(tasks, "process" if plan.compute else "serial", plan.workers, None):
        if d is None:
            continue
        lr = LineResult(**d)
        results[(lr.N, lr.Cs, lr.rest_on, lr.protocol)] = lr
        _LINES[(str(out), (lr.N, lr.Cs, lr.rest_on, lr.protocol))] = lr
        if progress:
            progress(f"  line N={lr.N} Cs={lr.Cs:g} {lr.rest_on} {lr.protocol}: {lr.kind} "
                     f"({time.perf_counter() - t0:.0f} s)")
    return results


def _branches(out: Path, lr: LineResult) -> dict[str, list[dict]]:
    return line_branches(line_dir(out, lr.N, lr.Cs, lr.rest_on, lr.protocol), lr)


def _all_records(out: Path, lr: LineResult) -> list[dict]:
    from .sweep import read_results

    return list(read_results(line_dir(out, lr.N, lr.Cs, lr.rest_on, lr.protocol)).values())


# ---------------------------------------------------------------- figures
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out: Path, name: str) -> str:
    fig_dir = Path(out) / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    try:
        fig.tight_layout()
    except ValueError:   # a log axis without positive data (a study with nothing to show yet)
        for ax in fig.axes:
            ax.set_xscale("linear"), ax.set_yscale("linear")
        fig.tight_layout()
    fig.savefig(fig_dir / f"{name}.png", dpi=90)
    fig.savefig(fig_dir / f"{name}.pdf")
    _plt().close(fig)
    return f"figures/{name}.png"


def _mark(ax, recs: list[dict], key: Callable[[dict], float], color: str, label: str | None = None,
          ls: str = "-") -> None:
    """Plot a branch: filled = stable, open = saddle, red x = not converged."""
    recs = sorted(recs, key=lambda r: r["Cb"])
    ok = [r for r in recs if r["converged"]]
    cb = np.array([r["Cb"] for r in ok])
    y = np.array([key(r) for r in ok], dtype=float)
    st = np.array([r.get("stable") is True for r in ok], dtype=bool)
    ax.plot(cb, y, ls, color=color, lw=1, label=label)
    ax.plot(cb[st], y[st], "o", color=color, ms=3)
    ax.plot(cb[~st], y[~st], "o", mfc="none", color=color, ms=3)
    bad = [r for r in recs if not r["converged"]]
    if bad:
        ax.plot([r["Cb"] for r in bad], [key(r) for r in bad], "x", color="red", ms=5)


def _val(k: str) -> Callable[[dict], float]:
    return lambda r: np.nan if r.get(k) is None else float(r[k])


def _over_R(k: str) -> Callable[[dict], float]:
    return lambda r: np.nan if r.get(k) is None else float(r[k]) / r["R"]


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def _write_csv(path: Path, rows: list[dict], columns: tuple) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in rows:
            w.writerow(["" if r.get(c) is None or (isinstance(r.get(c), float) and not math.isfinite(r[c]))
                        else r[c] for c in columns])


@dataclass
class StudyResult:
    """A study's figures and the numbers read off them (for report.md)."""

    name: str
    protocol: str
    figures: list = field(default_factory=list)
    numbers: list = field(default_factory=list)   # (quantity, value, condition)
    text: str = ""
    tables: list = field(default_factory=list)    # markdown strings


# ---------------------------------------------------------------- study 1
def study_sweeps(plan: Plan, out: Path) -> StudyResult:
    """N = 812 from the sphere, C_s in {100, 300, 500, 700, 900}: shape, energies, indentation."""
    keys = [(plan.n_main, cs, "five-fold", "pole-balanced") for cs in plan.cs_main()]
    lines = run_lines(plan, out, keys)
    keys = [k for k in keys if k in lines]
    plt = _plt()
    sr = StudyResult("1. N = 812 sweeps from the sphere", "pole-balanced, rest_on five-fold, every point from the "
                     "sphere (bisection points near each jump included)")
    data = {k[1]: sorted(_branches(out, lines[k])["sphere"], key=lambda r: r["Cb"]) for k in keys}
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    for i, (cs, recs) in enumerate(data.items()):
        c = f"C{i}"
        _mark(ax[0], recs, _val("Gamma1"), c, f"Cs={cs:g}")
        _mark(ax[1], recs, _val("Delta"), c)
        _mark(ax[2], recs, lambda r: abs(r["S"]), c)
        neg = [r for r in recs if r["S"] < 0]
        ax[2].plot([r["Cb"] for r in neg], [abs(r["S"]) for r in neg], "_", color="k", ms=6)
    for a, lab in zip(ax, ("Gamma1", "Delta", "|S|  (bar: S < 0)")):
        a.set_xscale("log"), a.set_xlabel("C_b (eps)"), a.set_ylabel(lab)
    ax[2].set_yscale("log")
    ax[0].legend(fontsize=7)
    sr.figures.append(_save(fig, out, "fig1a_shape"))
    allrecs = [r for recs in data.values() for r in recs if r["converged"]]
    n_pos = sum(1 for r in allrecs if r["S"] > 0)
    sr.numbers.append(("states with S > 0 (of all converged)", f"{n_pos} of {len(allrecs)}", "all C_s"))
    for cs, recs in data.items():
        ok = [r for r in recs if r["converged"]]
        dmax = max(ok, key=lambda r: r["Delta"])
        sr.numbers.append((f"max Delta, Cs={cs:g}", _fmt(dmax["Delta"]), f"at Cb={dmax['Cb']:.3g}"))
        sr.numbers.append((f"Gamma1 at Cb=1, Cs={cs:g}", _fmt(min(ok, key=lambda r: r["Cb"])["Gamma1"]), ""))
    # energies at Cs = 900
    fig, ax = plt.subplots(figsize=(6, 4))
    recs = data.get(plan.cs_main()[-1], [])
    for k, c in (("E_s", "C0"), ("E_b", "C1"), ("W", "C2"), ("E_tot", "k")):
        _mark(ax, recs, _val(k), c, k)
    ax.set_xscale("log"), ax.set_xlabel("C_b (eps)"), ax.set_ylabel("energy (eps)"), ax.legend(fontsize=8)
    ax.set_title("N=812, Cs=900, from the sphere", fontsize=9)
    sr.figures.append(_save(fig, out, "fig1b_energies_cs900"))
    lr = lines.get((plan.n_main, plan.cs_main()[-1], "five-fold", "pole-balanced"))
    if lr is not None and lr.sphere_brackets:
        a, b = (min(recs, key=lambda r: abs(r["Cb"] - c)) for c in lr.sphere_brackets)
        for k in ("E_s", "E_b", "W", "E_tot"):
            sr.numbers.append((f"{k} jump at the transition, Cs=900", _fmt(b[k] - a[k]),
                               f"Cb {a['Cb']:.4g} -> {b['Cb']:.4g}"))
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    for i, (cs, recs) in enumerate(data.items()):
        _mark(ax[0], recs, _val("E_b"), f"C{i}", f"Cs={cs:g}")
        _mark(ax[1], recs, _val("W"), f"C{i}")
    for a, lab in zip(ax, ("E_b (eps)", "W (eps)")):
        a.set_xscale("log"), a.set_xlabel("C_b (eps)"), a.set_ylabel(lab)
    ax[0].legend(fontsize=7)
    sr.figures.append(_save(fig, out, "fig1c_Eb_W"))
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8), sharey=True)
    for i, (cs, recs) in enumerate(data.items()):
        for a, k in zip(ax, ("H1", "H2", "H")):
            _mark(a, recs, _over_R(k), f"C{i}", f"Cs={cs:g}" if k == "H1" else None)
    for a, k in zip(ax, ("H1", "H2", "H")):
        a.set_xscale("log"), a.set_xlabel("C_b (eps)"), a.set_ylabel(f"{k} / R")
    ax[0].legend(fontsize=7)
    sr.figures.append(_save(fig, out, "fig1d_H"))
    iso = [r for r in allrecs if r["regime"] == "isotropic" and r.get("r") and r["H"] <= MIRROR_MAX_H * r["R"]]
    if iso:
        pairs = [mirror_defect(r) for r in iso]
        sr.numbers.append(("max abs(H1 - H2) / H1 in isotropic buckling", _fmt(max(d for d, _ in pairs)),
                           f"{len(iso)} states"))
        sr.numbers.append(("max of (abs(H1 - H2) / H1) / (w / r), w = (h R)^(1/2)", _fmt(max(d / q for d, q in pairs)),
                           f"mirror bound {MIRROR_BOUND:g}; w / r from {min(q for _, q in pairs):.2f} to "
                           f"{max(q for _, q in pairs):.2f}"))
    sr.text = ("Filled markers: stable (lowest Hessian eigenvalue above -1e-4 eps/sigma^2); open: saddle "
               "(the pole-balanced state can roll off its pole); red x: not converged.")
    return sr


#: mirror buckling: the inverted cap is the mirror image of the cap it replaced (H2 = H1)
#: except near the ring, where it meets the outer shell through a bending strip of width
#: w = (h R)^(1/2) and a flattened contact annulus inside it. Both lower the inverted pole
#: below the mirror image: a cap of depth H1 ~ r^2 / (2 R) whose inner rim starts a
#: distance ~ w inside the ring loses ~ 2 w / r of its depth. Over the 912 distinct isotropic
#: states with H <= R (the shallow caps of the ring law) of the full run's lines, N = 92 to
#: 2432, both starts, both protocols, the largest (|H1 - H2| / H1) / (w / r) is 0.84 (just
#: after inversion, where w / r ~ 0.6 and the label itself requires H2 > H1 / 2); the bound
#: below is the round number above it (a deep cap, H = 1.55 R at C_s = 20, reaches 1.05)
MIRROR_BOUND = 1.0
#: the mirror bound applies to shallow caps, H <= MIRROR_MAX_H * R
MIRROR_MAX_H = 1.0


def mirror_defect(rec: dict) -> tuple[float, float]:
    """(|H1 - H2| / H1, w / r) of a buckled state: its departure from mirror buckling and the
    strip width w = (h R)^(1/2) (:func:`studies.scaling.strip_width`, h from the lattice
    mapping) over the ring radius r; both dimensionless."""
    from adhesion_common.mapping import effective_thickness

    from .scaling import strip_width

    w = strip_width(effective_thickness(rec["Cs"], rec["Cb"], rec["L0"]), rec["R"])
    return abs(rec["H1"] - rec["H2"]) / rec["H1"], w / rec["r"]


# ---------------------------------------------------------------- study 2
def transition_keys(plan: Plan) -> list[tuple]:
    """Lines of the transition study: every line of every group (the critical-point lines,
    and at ``n_main`` the publication's C_s values), sorted by C_s within a group."""
    out = []
    for pr, ro, n in plan.groups:
        out += [(n, cs, ro, pr) for cs in sorted(set(plan.cs_values(n, pr, ro)) | (set(plan.cs_main()) if n == plan.n_main
                                                                              and not plan.quick else set()))]
    return out


def study_transitions(plan: Plan, out: Path) -> StudyResult:
    """Per C_s: continuous or discontinuous, jump from the sphere, spinodals, equal energy."""
    keys = transition_keys(plan)
    lines = run_lines(plan, out, keys)
    keys = [k for k in keys if k in lines]
    rows = [lines[k].row() for k in keys]
    _write_csv(Path(out) / "transitions.csv", rows, TRANSITION_COLUMNS)
    plt = _plt()
    sr = StudyResult("2. The buckling transition per C_s", "both protocols where computed; chained branches "
                     "and sphere starts; bisection to 1 % in C_b")
    for (N, ro, pr) in sorted({(k[0], k[2], k[3]) for k in keys}):
        ks = [k for k in keys if k[0] == N and k[2] == ro and k[3] == pr]
        ncol = min(len(ks), 6)
        nrow = -(-len(ks) // ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 3.4 * nrow), squeeze=False)
        for ax in axes.flat[len(ks):]:
            ax.set_visible(False)
        for ax, k in zip(axes.flat, ks):
            lr = lines[k]
            br = _branches(out, lr)
            _mark(ax, br["sphere"], _over_R("H"), "0.6", "from sphere", ls=":")
            _mark(ax, br["unbuckled"], _over_R("H"), "C0", "unbuckled (down)")
            _mark(ax, br["buckled"], _over_R("H"), "C3", "buckled (up)")
            for v, c in ((lr.Cb_spinodal_low, "C0"), (lr.Cb_spinodal_high, "C3"), (lr.Cb_equal_energy, "k")):
                if v and lr.kind == "discontinuous":
                    ax.axvline(v, color=c, lw=0.7, ls="--")
            ax.set_xscale("log"), ax.set_xlabel("C_b (eps)"), ax.set_title(f"Cs={lr.Cs:g}: {lr.kind}", fontsize=9)
        axes[0][0].set_ylabel("H / R"), axes[0][0].legend(fontsize=6)
        fig.suptitle(f"N={N}, rest_on {ro}, {pr}: filled stable, open saddle; dashed: spinodals (colour), "
                     "equal energy (black)", fontsize=8)
        sr.figures.append(_save(fig, out, f"fig2_transitions_N{N}_{ro}_{pr}"))
    head = "| N | Cs | protocol | rest_on | kind | Cb jump (sphere) | dH/R | Cb spinodal low | Cb spinodal high | Cb equal energy | published |\n"
    head += "|---|---|---|---|---|---|---|---|---|---|---|\n"
    for r in rows:
        head += (f"| {r['N']} | {r['Cs']:g} | {r['protocol']} | {r['rest_on']} | {r['kind']} | "
                 f"{_fmt(r['Cb_jump_from_sphere'])} | {_fmt(r['dH_over_R'])} | {_fmt(r['Cb_spinodal_low'])} | "
                 f"{_fmt(r['Cb_spinodal_high'])} | {_fmt(r['Cb_equal_energy'])} |  |\n")
    sr.tables.append(head)
    bad = [r for r in rows if r["kind"] == "discontinuous" and r["Cb_equal_energy"] is not None and not (
        r["Cb_spinodal_low"] < r["Cb_equal_energy"] < r["Cb_spinodal_high"])]
    sr.numbers.append(("discontinuous lines with equal-energy Cb outside the loop", str(len(bad)), "all lines"))
    return sr


# ---------------------------------------------------------------- study 3
def critical_keys(plan: Plan) -> list[tuple]:
    """Lines of the critical-point study, in the plan's priority order (quick: ``n_main`` only)."""
    return [(n, cs, ro, pr) for pr, ro, n in plan.groups if not (plan.quick and n != plan.n_main)
            for cs in plan.cs_values(n, pr, ro)]


def study_critical_points(plan: Plan, out: Path) -> StudyResult:
    """The critical point per (N, rest site, protocol), Table 1 of the publication."""
    keys = critical_keys(plan)
    lines = run_lines(plan, out, keys)
    groups: dict[tuple, list[LineResult]] = {}
    for k, lr in lines.items():
        groups.setdefault((k[0], k[2], k[3]), []).append(lr)
    rows = []
    plt = _plt()
    Ns = sorted({g[0] for g in groups})
    fig, axes = plt.subplots(max(len(Ns), 1), 3, figsize=(13, 3.4 * max(len(Ns), 1)), squeeze=False)
    for i, (g, lrs) in enumerate(sorted(groups.items(), key=lambda t: (t[0][0], t[0][2], t[0][1]))):
        ax = axes[Ns.index(g[0])]
        cp = critical_point(lrs)
        lrs = sorted(lrs, key=lambda l: l.Cs)
        c = {"five-fold": "C0", "six-fold": "C1", "face": "C2"}.get(g[1], "C3")
        ls = "-" if g[2] == "pole-balanced" else "--"
        jumps = [l for l in lrs if has_jump(l)]
        xs = np.array([l.Cs for l in jumps])
        site = np.array([site_loop(l) for l in jumps], dtype=bool)
        views = ([(l.dH_over_R or np.nan) ** 2 if l.jump_persists else np.nan for l in jumps],
                 [math.log(l.Cb_spinodal_high / l.Cb_spinodal_low) ** (2 / 3)
                  if l.Cb_spinodal_high and l.Cb_spinodal_low and l.Cb_spinodal_high > l.Cb_spinodal_low else np.nan
                  for l in jumps],
                 [(l.dH_over_R_equal_energy or np.nan) ** 2 for l in jumps])
        for k, (a, y) in enumerate(zip(ax, views)):
            y = np.array(y, dtype=float)
            a.plot(xs, y, ls, color=c, lw=0.8, label=f"{g[1]} {g[2]}" if k == 0 else None)
            on = site if k else np.ones_like(site)
            a.plot(xs[on], y[on], "o", color=c, ms=3)
            a.plot(xs[~on], y[~on], "o", mfc="none", color=c, ms=4)
        if cp:
            rows.append(cp)
            for a in ax:
                a.axvspan(cp["Cs_c"] - cp["Cs_c_err"], cp["Cs_c"] + cp["Cs_c_err"], color=c, alpha=0.15, lw=0)
                a.axvline(cp["Cs_c"], color=c, lw=0.6, ls=ls)
    for n, ax in zip(Ns, axes):
        for a, lab in zip(ax, ("(dH/R)^2, jump from the sphere", "ln(Cb_high/Cb_low)^(2/3), loop width",
                               "(dH/R)^2 between branches at equal energy")):
            a.set_xlabel("C_s (eps)"), a.set_ylabel(lab, fontsize=8), a.set_ylim(bottom=0), a.set_xlim(left=0)
            a.set_title(f"N={n}", fontsize=9)
        ax[0].legend(fontsize=6)
    fig.suptitle("lines with a jump; open: loop ends off the start site or on another buckled branch (not used); "
                 "band: Cs_c +- error",
                 fontsize=8)
    sr = StudyResult("3. Critical point", "per row")
    sr.figures.append(_save(fig, out, "fig3_critical_point_fits"))
    _write_csv(Path(out) / "critical_points.csv", rows, CRITICAL_COLUMNS)
    t = ("| N | L0 | R | R/L0 | Cs_c | Cb_c | (H/R)_c | (h/R)_c | (H/h)_c | protocol | rest_on | published |\n"
         "|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    for r in rows:
        pm = lambda k: f"{_fmt(r[k])} +- {_fmt(r[k + '_err'], 2)}"  # noqa: E731
        t += (f"| {r['N']} | {r['L0']:g} | {r['R']:.4f} | {r['R_over_L0']:.3f} | {pm('Cs_c')} | {pm('Cb_c')} | "
              f"{pm('H_over_R_c')} | {pm('h_over_R_c')} | {pm('H_over_h_c')} | {r['protocol']} | {r['rest_on']} |  |\n")
    sr.tables.append(t)
    t = ("| N | protocol | rest_on | bracket (continuous, jump) | estimators used | rejected |\n"
         "|---|---|---|---|---|---|\n")
    for r in rows:
        t += (f"| {r['N']} | {r['protocol']} | {r['rest_on']} | {_fmt(r['Cs_bracket_low'])}, "
              f"{_fmt(r['Cs_bracket_high'])} | {r['estimates'].replace(';', '; ')} | "
              f"{r['rejected'].replace(';', '; ')} |\n")
    sr.tables.append(t)
    sr.text = ("Estimators of Cs_c: zeros of linear fits in C_s of (dH/R)^2 of the jump from the sphere "
               "(`jump_sphere`), of (dH/R)^2 between the branches at equal energy (`jump_equal_energy`) and of "
               "(ln Cb_high/Cb_low)^(2/3) (`loop`), over the four lines of smallest C_s of the run of lines with "
               "a jump that comes down from large C_s. An estimator "
               "is rejected (with its reason) when it rests on fewer than three lines, when its form does not grow "
               "with C_s, when its root is negative, below the smallest C_s computed or above the smallest C_s "
               "of that run, or when its error exceeds half that range. The bracket is the smallest C_s of the "
               "run and the largest continuous C_s below it; when the mean of the valid extrapolations falls "
               "outside it, or only one is valid, the bracket (midpoint, half "
               "width) joins the estimators, and without a valid extrapolation it is the result. Cs_c is the mean "
               "of the estimators used, its error half their spread and their rms error in quadrature. Loops "
               "that end off the start site or on another buckled branch than the one the unbuckled shell "
               "snaps into are not used.")
    return sr


# ---------------------------------------------------------------- study 4
#: the ring-radius law r ~ (H R)^(1/2) is the shallow-cap limit: a mirror-inverted cap of depth
#: H1 = H/2 has r^2 = H1 (2R - H1) exactly, whose log-log slope falls below 1/2 as H/R grows
#: (0.41 at H1 = 0.3 R), so the exponent is fitted for H <= RING_FIT_MAX_H * R
RING_FIT_MAX_H = 0.5


def ring_fit(recs: list[dict], H_max: float | None = RING_FIT_MAX_H) -> dict | None:
    """Least-squares slope of ln(r/R) against ln(H/R) over buckled states with a ring and
    H/R <= ``H_max`` (None: all), and its 95 % confidence interval (Student t on the slope's
    standard error)."""
    from scipy import stats

    pts = [(r["H"] / r["R"], r["r"] / r["R"]) for r in recs
           if r["converged"] and is_buckled(r) and r.get("r") and r.get("H") and r["H"] > 0
           and (H_max is None or r["H"] <= H_max * r["R"])]
    if len(pts) < 3:
        return None
    x, y = np.log(np.array(pts)).T
    lr = stats.linregress(x, y)
    t = stats.t.ppf(0.975, len(x) - 2)
    return {"exponent": float(lr.slope), "ci95": float(t * lr.stderr), "prefactor": float(math.exp(lr.intercept)),
            "n": len(x), "H_over_R": np.exp(x).tolist(), "r_over_R": np.exp(y).tolist()}


def study_ring(plan: Plan, out: Path) -> StudyResult:
    """Ring radius r against H in the buckled regime, C_s = 100 ... 500, N = 812."""
    css = [c for c in plan.cs_main() if c <= plan.cs_near(500.0)]
    keys = [(plan.n_main, cs, "five-fold", "pole-balanced") for cs in css]
    lines = run_lines(plan, out, keys)
    keys = [k for k in keys if k in lines]
    css = [k[1] for k in keys]
    recs = {cs: [r for r in _all_records(out, lines[k]) if r["converged"] and r["regime"] == "isotropic"]
            for k, cs in zip(keys, css)}
    allr = [r for v in recs.values() for r in v]
    fit = ring_fit(allr)
    fit_all = ring_fit(allr, H_max=None)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for i, (cs, rr) in enumerate(recs.items()):
        ax.plot([r["H"] / r["R"] for r in rr], [r["r"] / r["R"] for r in rr], "o", color=f"C{i}", ms=3,
                label=f"Cs={cs:g}")
    sr = StudyResult("4. Ring radius against indentation", "pole-balanced, five-fold, N = 812, isotropic states "
                     "(every stored state of the lines: sphere starts and both branches)")
    if fit:
        hh = np.geomspace(min(fit["H_over_R"]), max(fit["H_over_R"]), 20)
        ax.plot(hh, fit["prefactor"] * hh ** fit["exponent"], "k-", lw=1,
                label=f"fit H/R <= {RING_FIT_MAX_H:g}: exponent {fit['exponent']:.3f} +- {fit['ci95']:.3f}")
        ax.plot(hh, fit["prefactor"] * hh**0.5 * (np.median(fit["H_over_R"]) ** (fit["exponent"] - 0.5)), "k:",
                lw=1, label="slope 1/2")
        sr.numbers.append(("exponent of r/R against H/R (95 % CI)", f"{fit['exponent']:.3f} +- {fit['ci95']:.3f}",
                           f"{fit['n']} isotropic states, Cs 100-500"))
        sr.numbers.append(("prefactor r/R at H/R = 1", _fmt(fit["prefactor"]), ""))
    if fit_all:
        sr.numbers.append(("exponent over all isotropic states (95 % CI)",
                           f"{fit_all['exponent']:.3f} +- {fit_all['ci95']:.3f}",
                           f"{fit_all['n']} states, H/R up to {max(fit_all['H_over_R']):.2f} (finite-depth geometry)"))
    if allr:
        ax.set_xscale("log"), ax.set_yscale("log")
        ax.legend(fontsize=7)
    else:
        sr.numbers.append(("isotropic states", "none", ""))
    ax.set_xlabel("H / R"), ax.set_ylabel("r / R")
    sr.figures.append(_save(fig, out, "fig4_ring_radius"))
    (Path(out) / "ring_fit.json").write_text(json.dumps({**(fit or {}), "all_states": fit_all}, indent=1) + "\n")
    return sr


# ---------------------------------------------------------------- study 5
def study_hysteresis(plan: Plan, out: Path) -> StudyResult:
    """C_s = 500 from the sphere and up from the buckled minimum at (500, 1); the loop of study 2."""
    k = (plan.n_main, plan.cs_near(500.0), "five-fold", "pole-balanced")
    lr = run_lines(plan, out, [k]).get(k)
    sr = StudyResult("5. Hysteresis at C_s = 500", "pole-balanced, five-fold, N = 812")
    if lr is None:
        sr.text = "Not computed in this run."
        return sr
    br = _branches(out, lr)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    _mark(ax, br["sphere"], _over_R("H"), "0.5", "from the sphere", ls=":")
    _mark(ax, br["buckled"], _over_R("H"), "C3", "up from the buckled state at Cb=1")
    _mark(ax, br["unbuckled"], _over_R("H"), "C0", "down the unbuckled branch")
    if lr.kind == "discontinuous" and lr.Cb_spinodal_low is not None and lr.Cb_spinodal_high is not None:
        # an open loop (its buckled branch rolled off the start site, or left the grid) has no
        # upper spinodal: no span
        ax.axvspan(lr.Cb_spinodal_low, lr.Cb_spinodal_high, color="0.9", label="hysteresis loop")
        if lr.Cb_equal_energy:
            ax.axvline(lr.Cb_equal_energy, color="k", lw=0.8, ls="--", label="equal energy")
    ax.set_xscale("log"), ax.set_xlabel("C_b (eps)"), ax.set_ylabel("H / R"), ax.legend(fontsize=7)
    ax.set_title("N=812, Cs=500, pole-balanced, five-fold", fontsize=9)
    sr.figures.append(_save(fig, out, "fig5_hysteresis_cs500"))
    for name, v in (("jump from the sphere at Cb", lr.Cb_jump_from_sphere), ("lower spinodal Cb", lr.Cb_spinodal_low),
                    ("upper spinodal Cb (buckled branch snaps back)", lr.Cb_spinodal_high),
                    ("equal-energy Cb", lr.Cb_equal_energy), ("jump dH/R from the sphere", lr.dH_over_R)):
        sr.numbers.append((name, _fmt(v), "Cs=500"))
    return sr


# ---------------------------------------------------------------- study 6
def _sphere_points(out: Path, N: int, cs_list, cb_list, rest_on: str, protocol: str, compute: bool = True
                   ) -> list[dict]:
    """Sphere-started states on a small grid (the multi-buckling corner), resumable; with
    ``compute`` False only those already stored."""
    from .sweep import write_table
    from .transitions import MissingPoint, PointStore

    store = PointStore(Path(out) / "lines" / f"N{N}" / rest_on / protocol / "multi", readonly=not compute)
    recs = []
    for cs in cs_list:
        for cb in cb_list:
            try:
                recs.append(store.relax(N, cs, cb, rest_on, protocol))
            except MissingPoint:
                pass
    if compute:
        write_table(store.out)
    return recs


def study_regime_map(plan: Plan, out: Path) -> StudyResult:
    """Regimes of the sphere-started states in the (C_s, C_b) plane, N = 812, with the transition
    line, the spinodals and the critical point; per protocol."""
    plt = _plt()
    colors = {"small": "C7", "disk": "C0", "isotropic": "C2", "anisotropic": "C1", "multi": "C3"}
    sr = StudyResult("6. Regime map", "per panel")
    by_protocol: dict[str, list[dict]] = {}
    for pr in [g[0] for g in plan.groups if g[1] == "five-fold" and g[2] == plan.n_main]:
        keys = [(plan.n_main, cs, "five-fold", pr) for cs in plan.cs_values(plan.n_main, pr)]
        lines = run_lines(plan, out, keys)
        keys = [k for k in keys if k in lines]
        f = plan.n_main / N_MAIN
        extra = _sphere_points(out, plan.n_main, [c * f for c in plan.multi_cs],
                               [c * f**1.2 for c in plan.multi_cb], "five-fold", pr, plan.compute)
        pts = [r for k in keys for r in _branches(out, lines[k])["sphere"]] + extra
        if not pts:   # this protocol's lines are not computed yet
            sr.numbers.append((f"regime map ({pr})", "not computed in this run", ""))
            continue
        by_protocol[pr] = pts
        fig, ax = plt.subplots(figsize=(7, 5))
        for reg, c in colors.items():
            rr = [r for r in pts if r["converged"] and r["regime"] == reg]
            ax.scatter([r["Cs"] for r in rr], [r["Cb"] for r in rr], c=c, s=14, label=reg)
            for r in rr:
                if reg == "anisotropic" and r.get("polygon_order"):
                    ax.annotate(str(r["polygon_order"]), (r["Cs"], r["Cb"]), fontsize=5, xytext=(3, 0),
                                textcoords="offset points")
        rolled = [r for r in pts if r.get("on_site") is False]
        if rolled:
            ax.scatter([r["Cs"] for r in rolled], [r["Cb"] for r in rolled], facecolors="none", edgecolors="k",
                       s=40, lw=0.6, label="rolled off the pole")
        crossed = [r for r in pts if r.get("self_intersecting")]
        if crossed:
            ax.scatter([r["Cs"] for r in crossed], [r["Cb"] for r in crossed], marker="x", c="k", s=18, lw=0.6,
                       label="self-intersecting")
        lrs = sorted(lines.values(), key=lambda l: l.Cs)
        disc = [l for l in lrs if l.kind == "discontinuous"]
        ax.plot([l.Cs for l in lrs], [l.Cb_jump_from_sphere for l in lrs], "k-", lw=0.8, label="jump from sphere")
        ax.plot([l.Cs for l in disc], [l.Cb_spinodal_low for l in disc], "b--", lw=0.8, label="spinodal low")
        ax.plot([l.Cs for l in disc], [l.Cb_spinodal_high for l in disc], "r--", lw=0.8, label="spinodal high")
        ax.plot([l.Cs for l in disc if l.Cb_equal_energy], [l.Cb_equal_energy for l in disc if l.Cb_equal_energy],
                "k:", lw=1, label="equal energy")
        cp = critical_point(lrs)
        if cp and cp["Cs_c"] > 0 and cp["Cb_c"] > 0:
            ax.errorbar([cp["Cs_c"]], [cp["Cb_c"]], xerr=[cp["Cs_c_err"]], yerr=[cp["Cb_c_err"]], fmt="*", color="m",
                        ms=10, label="critical point")
        ax.set_xscale("log"), ax.set_yscale("log"), ax.set_xlabel("C_s (eps)"), ax.set_ylabel("C_b (eps)")
        ax.legend(fontsize=6, ncol=2)
        ax.set_title(f"N=812, from the sphere, five-fold, {pr}; numbers: polygon order", fontsize=9)
        sr.figures.append(_save(fig, out, f"fig6_regime_map_{pr}"))
        counts = {reg: sum(1 for r in pts if r["converged"] and r["regime"] == reg) for reg in colors}
        sr.numbers.append((f"states per regime ({pr})", ", ".join(f"{k} {v}" for k, v in counts.items()), ""))
        orders = sorted({r["polygon_order"] for r in pts if r.get("polygon_order")})
        sr.numbers.append((f"polygon orders seen ({pr})", ", ".join(map(str, orders)), ""))
        multi = sorted((r["Cs"], round(r["Cb"], 3)) for r in pts if r["regime"] == "multi" and not r.get("self_intersecting"))
        sr.numbers.append((f"multi-buckled states, not self-intersecting ({pr})", ", ".join(map(str, multi[:12])) or "none",
                           "(Cs, Cb)"))
        crossed = sorted((r["Cs"], round(r["Cb"], 3)) for r in pts if r.get("self_intersecting"))
        sr.numbers.append((f"self-intersecting states (phantom shell; {pr})", ", ".join(map(str, crossed[:16])) or "none",
                           "(Cs, Cb)"))
        if rolled:
            sites: dict[str, int] = {}
            for r in rolled:
                sites[r.get("contact_site")] = sites.get(r.get("contact_site"), 0) + 1
            sr.numbers.append((f"rolled states: site under the contact centre ({pr})",
                               ", ".join(f"{k} {v}" for k, v in sites.items()), f"{len(rolled)} states"))
    if {"pole-balanced", "true-minimum"} <= set(by_protocol):
        _compare_protocols(sr, out, by_protocol["pole-balanced"], by_protocol["true-minimum"], colors)
    return sr


def protocol_differences(pole_balanced: list[dict], true_minimum: list[dict]) -> list[dict]:
    """The sphere-started states computed with both protocols at the same (C_s, C_b), and how
    they differ: one row per common point, sorted by (C_s, -C_b).

    A row carries both regimes, whether the true minimum left the start site where the
    pole-balanced state stayed on it (``rolled``; a pole-balanced state that drifted off by
    round-off and is stable is its own true minimum, and rolls nowhere), the site under the
    true minimum's contact centre, E_tot of both (eps) and ``differs``: the pole-balanced
    state is a saddle (the true minimum escaped from it), the regime changed, or the state
    rolled off its pole.
    """
    def key(r: dict) -> tuple:
        return (float(r["Cs"]), round(float(r["Cb"]), 9))

    pb = {key(r): r for r in pole_balanced if r.get("converged")}
    rows = []
    for r in true_minimum:
        a = pb.get(key(r))
        if a is None or not r.get("converged"):
            continue
        rolled = r.get("on_site") is False and a.get("on_site") is not False
        rows.append({"Cs": r["Cs"], "Cb": r["Cb"], "regime_pole_balanced": a["regime"], "regime_true_minimum": r["regime"],
                     "stable_pole_balanced": a.get("stable"), "rolled": rolled,
                     "contact_site": r.get("contact_site"), "E_tot_pole_balanced": a["E_tot"],
                     "E_tot_true_minimum": r["E_tot"], "H_over_R_pole_balanced": a["H"] / a["R"],
                     "H_over_R_true_minimum": r["H"] / r["R"],
                     "differs": rolled or a["regime"] != r["regime"] or a.get("stable") is False})
    return sorted(rows, key=lambda t: (t["Cs"], -t["Cb"]))


def _compare_protocols(sr: StudyResult, out: Path, pb: list[dict], tm: list[dict], colors: dict) -> None:
    """Both regime maps side by side on the common points, the rolled true minima marked, and
    the table of the points where the protocols differ (``regime_map_protocols.csv``)."""
    rows = protocol_differences(pb, tm)
    if not rows:
        return
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharex=True, sharey=True)
    for ax, side, title in ((axes[0], "pole_balanced", "pole-balanced"), (axes[1], "true_minimum", "true-minimum")):
        for reg, c in colors.items():
            rr = [t for t in rows if t[f"regime_{side}"] == reg]
            ax.scatter([t["Cs"] for t in rr], [t["Cb"] for t in rr], c=c, s=16, label=reg)
        if side == "pole_balanced":
            sad = [t for t in rows if t["stable_pole_balanced"] is False]
            ax.scatter([t["Cs"] for t in sad], [t["Cb"] for t in sad], marker="_", c="k", s=30, lw=0.8,
                       label="saddle")
        else:
            for site, m in (("six-fold", "s"), ("five-fold", "o"), ("face", "^")):
                rr = [t for t in rows if t["rolled"] and t["contact_site"] == site]
                if rr:
                    ax.scatter([t["Cs"] for t in rr], [t["Cb"] for t in rr], marker=m, facecolors="none",
                               edgecolors="k", s=55, lw=0.7, label=f"rolled onto a {site} site")
            ch = [t for t in rows if t["regime_pole_balanced"] != t["regime_true_minimum"]]
            ax.scatter([t["Cs"] for t in ch], [t["Cb"] for t in ch], marker="x", c="m", s=30, lw=0.8,
                       label="regime differs")
        ax.set_xscale("log"), ax.set_yscale("log"), ax.set_xlabel("C_s (eps)")
        ax.set_title(f"N=812, five-fold start, from the sphere: {title}", fontsize=9)
        ax.legend(fontsize=6, ncol=2)
    axes[0].set_ylabel("C_b (eps)")
    sr.figures.append(_save(fig, out, "fig6_regime_map_protocols"))
    _write_csv(Path(out) / "regime_map_protocols.csv", rows, tuple(rows[0]))
    diff = [t for t in rows if t["differs"]]
    rolled = [t for t in rows if t["rolled"]]
    sites: dict[str, int] = {}
    for t in rolled:
        sites[t["contact_site"]] = sites.get(t["contact_site"], 0) + 1
    sr.numbers.append(("common points (both protocols, from the sphere)", str(len(rows)),
                       f"{len(diff)} differ, {len(rolled)} true minima rolled off the pole"))
    sr.numbers.append(("rolled true minima: site under the contact centre", ", ".join(f"{k} {v}" for k, v in
                                                                                       sorted(sites.items())) or "none", ""))
    t = ("| C_s | C_b | regime (pole-balanced) | pole-balanced stable | regime (true-minimum) | rolled onto | "
         "H/R (PB) | H/R (TM) | E_tot PB - TM (eps) |\n|---|---|---|---|---|---|---|---|---|\n")
    for d in diff:
        t += (f"| {d['Cs']:g} | {d['Cb']:.4g} | {d['regime_pole_balanced']} | {d['stable_pole_balanced']} | "
              f"{d['regime_true_minimum']} | {d['contact_site'] if d['rolled'] else ''} | "
              f"{d['H_over_R_pole_balanced']:.3f} | {d['H_over_R_true_minimum']:.3f} | "
              f"{d['E_tot_pole_balanced'] - d['E_tot_true_minimum']:.4g} |\n")
    sr.tables.append("Points of the regime map where the protocols differ (five-fold start, from the sphere):\n\n" + t)


# ---------------------------------------------------------------- study 7
def _render(rec: dict, base: Path, png: Path) -> None:
    from discrete.mesh import geodesic_shell
    from discrete.render import render_views
    from discrete.vtk import load_restart, shell_fields

    mesh = geodesic_shell(rec["N"])
    x = load_restart(base / rec["state"], mesh)
    pd, _ = shell_fields(x, mesh, rec["Cb"])
    title = f"Cs={rec['Cs']:g} Cb={rec['Cb']:.3g} {rec['regime']} H/R={rec['H'] / rec['R']:.3f}"
    kw = {}
    import inspect

    if "cross_section" in inspect.signature(render_views).parameters:
        kw["cross_section"] = True
    render_views(png, x, mesh.faces, pd["bead_bending_energy"], "bending energy per bead (eps)", title=title, **kw)


def study_gallery(plan: Plan, out: Path) -> StudyResult:
    """Rendered states: along C_s = 100 from C_b = 50 to ~1.1, one per regime, a multi-buckled one."""
    k = (plan.n_main, plan.cs_main()[0], "five-fold", "pole-balanced")
    lr = run_lines(plan, out, [k]).get(k)
    sr = StudyResult("7. Gallery", "pole-balanced, five-fold, N = 812, from the sphere")
    if lr is None:
        sr.text = "Not computed in this run."
        return sr
    base = line_dir(out, *k)
    sph = sorted(_branches(out, lr)["sphere"], key=lambda r: -r["Cb"])
    gdir = Path(out) / "gallery"
    gdir.mkdir(parents=True, exist_ok=True)
    targets = [50.0, 10.0, 3.0, 1.5, 1.1] if not plan.quick else [50.0, 3.0, 1.1]
    chosen = []
    for t in targets:
        r = min(sph, key=lambda r: abs(math.log(r["Cb"] / t)))
        if r not in chosen:
            chosen.append(r)
    for r in chosen:
        png = gdir / f"cs100_cb{r['Cb']:.3g}.png"
        if not png.exists():
            _render(r, base, png)
        sr.figures.append(str(png.relative_to(out)))
    # one per regime and a multi-buckled state, from everything stored at N = 812, five-fold, pole-balanced
    pool = []
    for d in (Path(out) / "lines" / f"N{plan.n_main}" / "five-fold" / "pole-balanced").glob("*"):
        from .sweep import read_results

        pool += [(d, r) for r in read_results(d).values() if r["converged"] and r.get("init") == "sphere"]
    for reg in ("small", "disk", "isotropic", "anisotropic", "multi"):
        cand = [(d, r) for d, r in pool if r["regime"] == reg]
        # a phantom shell that passes through itself is no physical state: show one that does not
        clean = [(d, r) for d, r in cand if r.get("self_intersecting") is False]
        cand = sorted(clean or cand, key=lambda t: (t[1]["Cs"], -t[1]["Cb"]))
        if not cand:
            sr.numbers.append((f"{reg} state", "none found", ""))
            continue
        d, r = cand[len(cand) // 2]
        png = gdir / f"regime_{reg}.png"
        if not png.exists():
            _render(r, d, png)
        sr.figures.append(str(png.relative_to(out)))
        sr.numbers.append((f"{reg} state shown", f"Cs={r['Cs']:g}, Cb={r['Cb']:.3g}",
                           "self-intersecting" if r.get("self_intersecting") else ""))
    return sr


# ---------------------------------------------------------------- all
STUDY_FUNCS: dict[str, Callable[[Plan, Path], StudyResult]] = {
    "sweeps": study_sweeps, "transitions": study_transitions, "critical-points": study_critical_points,
    "ring": study_ring, "hysteresis": study_hysteresis, "regime-map": study_regime_map, "gallery": study_gallery,
}

SYMMETRY_NOTE = """## The undeformed Delta is zero (icosahedral symmetry)

The publication reports a small nonzero asphericity Delta of the undeformed mesh. Here it is
zero to round-off for every N (Delta {deltas}; the eigenvalues of the inertia tensor agree to
~1e-15 relative, and Delta's numerator cancels to ~1e-17).

Proof. (1) The mesh is invariant under the rotation group I of the icosahedron (order 60).
The icosahedron is. If a mesh (vertex positions and triangles) is mapped onto itself by a
rotation Q, so is its sqrt(3) refinement: Q maps each triangle's centroid to the centroid of
the image triangle, the new triangles and the flip of every old edge are defined by the
connectivity alone, and the projection onto the sphere commutes with rotations. By induction
every level N = 10 * 3^k + 2 keeps the symmetry. (2) The inertia tensor
I = (1/N) sum_i (r_i - r_c)(r_i - r_c)^T depends only on the set of vertex positions, so
Q I Q^T = I for every Q in the group. (3) Let a be a five-fold axis and Q the rotation by
72 degrees about it. I commutes with Q, so I maps the axis to itself (a is an eigenvector)
and maps the plane perpendicular to a to itself, where it commutes with a rotation by 72
degrees; a symmetric 2x2 matrix commuting with a rotation other than by 0 or 180 degrees is a
multiple of the identity. Hence I = alpha a a^T + beta (1 - a a^T). (4) Another five-fold axis
b (there are six, at 63.4 degrees to each other) is an eigenvector as well:
I b = beta b + (alpha - beta)(a.b) a with 0 < |a.b| < 1, which is parallel to b only if
alpha = beta. So I = beta 1, l1 = l2 = l3, Delta = (l1^2 + l2^2 + l3^2 - l1 l2 - l2 l3 - l3 l1)/
(l1 + l2 + l3)^2 = 0, Gamma1 = 1 and S = 0. A nonzero undeformed Delta can only come from a
mesh that breaks the symmetry (e.g. random points relaxed by repulsion) or from round-off.
"""


def undeformed_deltas(Ns=(92, 272, 812, 2432)) -> dict[int, float]:
    from discrete.mesh import geodesic_shell
    from discrete.observables import asphericities

    return {N: asphericities(np.asarray(geodesic_shell(N).positions))[1] for N in Ns}


def write_report(out: Path, plan: Plan, results: list[StudyResult], wall: float) -> Path:
    """``OUT/report.md``: every figure, the numbers read off it, an empty "published" column."""
    lines = [f"# Reproduction with the discrete model ({'quick' if plan.quick else 'full'} run)", "",
             "Komura, Tamura and Kato, Eur. Phys. J. E 18, 343 (2005), reproduced blind: the column "
             "`published` is left empty, to be filled from the publication.", "",
             f"Wall time of this run (including reuse of stored points): {wall:.0f} s on {plan.workers} "
             f"worker processes. Plan: {json.dumps({k: v for k, v in plan.__dict__.items()}, default=list)}", ""]
    for sr in results:
        lines += [f"## {sr.name}", "", f"Protocol: {sr.protocol}.", ""]
        for f in sr.figures:
            lines += [f"![{Path(f).stem}]({f})", ""]
        if sr.numbers:
            lines += ["| quantity | value | condition | published |", "|---|---|---|---|"]
            lines += [f"| {q} | {v} | {c} |  |" for q, v, c in sr.numbers]
            lines += [""]
        for t in sr.tables:
            lines += [t, ""]
        if sr.text:
            lines += [sr.text, ""]
    d = undeformed_deltas(plan.Ns)
    lines += [SYMMETRY_NOTE.format(deltas=", ".join(f"N={k}: {v:.1e}" for k, v in d.items()))]
    path = Path(out) / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def prefetch_keys(plan: Plan, studies: tuple = STUDIES) -> list[tuple]:
    """Every line the studies need, once, in priority order: the groups in order, at each
    the publication's C_s first."""
    need: set = set()
    main5 = [(plan.n_main, cs, "five-fold", "pole-balanced") for cs in plan.cs_main()]
    if set(studies) & {"sweeps", "ring", "hysteresis", "gallery"}:
        need |= set(main5)
    if "transitions" in studies:
        need |= set(transition_keys(plan))
    if "critical-points" in studies:
        need |= set(critical_keys(plan))
    if "regime-map" in studies:
        need |= {(plan.n_main, cs, "five-fold", pr) for pr, ro, n in plan.groups
                 if ro == "five-fold" and n == plan.n_main for cs in plan.cs_values(plan.n_main, pr)}
    order = {g: i for i, g in enumerate(plan.groups)}
    main_cs = plan.cs_main()
    first = (plan.n_main, "pole-balanced")
    ends = {main_cs[0], main_cs[len(main_cs) // 2], main_cs[-1]}

    def tier(k: tuple) -> tuple:
        # at n_main, pole-balanced: the publication's C_s from the five-fold start, then C_s =
        # 100, 500, 900 from the six-fold start, then the critical-point extras; then the rest
        if (k[0], k[3]) == first:
            six = k[2] != "five-fold"
            main = k[1] in main_cs
            t = (0 if main else 2) if not six else (1 if k[1] in ends else 3)
            return (t, 0, k[1])
        return (4, order.get((k[3], k[2], k[0]), len(order)), k[1])

    return sorted(need, key=tier)


def parse_group(text: str) -> tuple[str, str, int]:
    """``PROTOCOL/REST_ON/N`` (e.g. ``true-minimum/six-fold/812``) as a plan group."""
    parts = text.split("/")
    if len(parts) != 3 or not parts[2].isdigit():
        raise ParameterError(f"group must be PROTOCOL/REST_ON/N (e.g. true-minimum/six-fold/812); got {text!r}")
    return parts[0], parts[1], int(parts[2])


def select_groups(plan: Plan, groups: list[tuple] | None) -> Plan:
    """The plan restricted to ``groups`` (each one of the plan's own), kept in the plan's order."""
    if not groups:
        return plan
    for g in groups:
        if tuple(g) not in plan.groups:
            allowed = ", ".join("/".join(map(str, x)) for x in plan.groups)
            raise ParameterError(f"group must be one of {allowed}; got {'/'.join(map(str, g))}")
    want = {tuple(g) for g in groups}
    return replace(plan, groups=tuple(g for g in plan.groups if g in want))


def reproduce(out: str | Path, quick: bool = False, studies: tuple = STUDIES, workers: int = 2,
              progress: Callable[[str], None] | None = print, plan: Plan | None = None,
              compute: bool = True, groups: list[tuple] | None = None) -> tuple[Path, list[StudyResult], float]:
    """Run the studies (resumable) into ``out`` and write report.md; returns (report, results, wall s).

    ``plan`` overrides the plan chosen by ``quick`` (tests use a tiny one). With
    ``compute`` False no new point is computed: the report covers the lines complete so far.
    ``groups`` (``(protocol, rest_on, N)`` of the plan) restricts the group studies
    (transitions, critical points, regime map) to those groups, e.g. to compute one
    group now and report all of them later.
    """
    for s in studies:
        if s not in STUDY_FUNCS:
            raise ParameterError(f"study must be one of {', '.join(STUDIES)}; got {s!r}")
    if workers < 1:
        raise ParameterError(f"workers must be >= 1, got {workers}")
    if plan is None:
        plan = Plan.quick_plan(workers) if quick else Plan(workers=workers)
    plan = replace(select_groups(plan, groups), compute=compute)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if progress:
        progress("reproduce: computing the lines (priority order) ...")
    run_lines(plan, out, prefetch_keys(plan, studies), progress)
    results = []
    for s in studies:
        if progress:
            progress(f"reproduce: study {s} ...")
        results.append(STUDY_FUNCS[s](plan, out))
    wall = time.perf_counter() - t0
    return write_report(out, plan, results, wall), results, wall
