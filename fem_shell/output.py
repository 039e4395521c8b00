"""Files written for a branch: branch.csv, meridian profiles, VTU/PVD, plot, run.json."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from .branches import BRANCH_COLUMNS, BranchResult
from .vtk import write_pvd, write_vtu


def _fmt(v) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, (bool, np.bool_)):
        return "1" if v else "0"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    v = float(v)
    return "" if math.isnan(v) else f"{v:.12g}"


def write_branch_csv(path: Path, br: BranchResult) -> Path:
    """branch.csv: the parameter by name, then BRANCH_COLUMNS; NaN cells are empty."""
    cols = (br.parameter,) + BRANCH_COLUMNS
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for row in br.rows:
            w.writerow([_fmt(row[c]) for c in cols])
    return path


def selected_points(br: BranchResult, every: int) -> list[int]:
    """Every ``every``-th point, the last one and all folds."""
    n = len(br.rows)
    sel = set(range(0, n, max(1, every))) | set(br.folds) | {n - 1}
    return sorted(sel)


def write_profiles(path: Path, br: BranchResult, points: list[int]) -> Path:
    """Meridian profiles (s, r, z, psi) of the selected points, long format CSV."""
    m = br.setup.meridian()
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["point", br.parameter, "s", "r", "z", "psi"])
        for i in points:
            s, X = m.sample(br.states[i], per_element=2)
            for k in range(len(s)):
                w.writerow([i, _fmt(br.rows[i][br.parameter]), _fmt(s[k]), _fmt(X[k, 0]), _fmt(X[k, 1]),
                            _fmt(X[k, 2])])
    return path


def write_vtk(outdir: Path, br: BranchResult, points: list[int]) -> Path:
    """VTU of the revolved surface of the selected points and a PVD along the branch."""
    vdir = outdir / "vtu"
    vdir.mkdir(parents=True, exist_ok=True)
    m = br.setup.meridian()
    entries = []
    for i in points:
        name = f"point_{i:04d}.vtu"
        write_vtu(vdir / name, m, br.states[i])
        # the PVD timestep is the point index: the parameter is not monotonic through folds
        entries.append((float(i), f"vtu/{name}"))
    return write_pvd(outdir / "branch.pvd", entries)


def plot_branch(path: Path, br: BranchResult) -> Path:
    """H against the parameter: stable (Morse index 0) solid, unstable dashed, folds marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = br.column(br.parameter)
    H = br.column("H")
    mi = br.column("morse_index")
    R = br.setup.R
    fig, ax = plt.subplots(figsize=(6, 4))
    for k in range(len(x) - 1):
        stable = mi[k] == 0 and mi[k + 1] == 0
        ax.plot(x[k:k + 2], H[k:k + 2] / R, "-" if stable else "--", color="C0" if stable else "C3", lw=1.5)
    if br.folds:
        ax.plot(x[br.folds], H[br.folds] / R, "ko", ms=5, label="fold")
    ax.plot([], [], "-", color="C0", label="stable (Morse index 0)")
    ax.plot([], [], "--", color="C3", label="unstable")
    ax.set_xscale("log")
    ax.set_xlabel(br.parameter)
    ax.set_ylabel("H / R")
    ax.set_title(f"N={br.setup.N}, {br.setup.bending}, Cs={br.setup.Cs:g}, Cb={br.setup.Cb:g}", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_all(outdir: str | Path, br: BranchResult, vtu_every: int = 20, extra: dict | None = None) -> dict:
    """Write every output of a branch into ``outdir``; returns the paths."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    pts = selected_points(br, vtu_every)
    paths = {
        "branch_csv": write_branch_csv(outdir / "branch.csv", br),
        "profiles": write_profiles(outdir / "meridian_profiles.csv", br, pts),
        "pvd": write_vtk(outdir, br, pts),
        "plot": plot_branch(outdir / f"H_vs_{br.parameter}.png", br),
    }
    run = {
        "setup": br.setup.record(),
        "bending": br.setup.bending,
        "parameter": br.parameter,
        "method": br.method,
        "stop_reason": br.reason,
        "n_points": len(br.rows),
        "all_converged": bool(all(r["converged"] for r in br.rows)),
        "max_residual_norm": float(max(r["residual_norm"] for r in br.rows)),
        "folds": [{br.parameter: br.rows[i][br.parameter], "H": br.rows[i]["H"],
                   "morse_index": br.rows[i]["morse_index"]} for i in br.folds],
        "observables": "SPEC 1.4 on the sampled meridian, see docs/fem.md",
    }
    if extra:
        run.update(extra)
    p = outdir / "run.json"
    p.write_text(json.dumps(run, indent=2, default=float))
    paths["run_json"] = p
    return {k: str(v) for k, v in paths.items()}
