"""Files written for a branch: branch.csv, meridian profiles, VTU/PVD, plots (H against the
parameter, cross-sections), run.json."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from adhesion_common.plotting import plain_log_axis
from adhesion_common.record import csv_cell
from adhesion_common.pvd import write_pvd

from .branches import BRANCH_COLUMNS, BranchResult
from .vtk import write_vtu


def _fmt(v) -> str:
    """One CSV cell, as in every table of the project (empty when undefined)."""
    return csv_cell(v)


def write_branch_csv(path: Path, br: BranchResult) -> Path:
    """branch.csv: the parameter by name, then BRANCH_COLUMNS (the record's names), then
    ``br.extra_columns`` (e.g. the Fourier analysis' lambda_m0..lambda_mM, first_unstable_m);
    undefined cells are empty."""
    cols = ((br.parameter,) + tuple(c for c in BRANCH_COLUMNS if c != br.parameter)
            + tuple(getattr(br, "extra_columns", ())))
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for row in br.rows:
            w.writerow([_fmt(row.get(c, "")) for c in cols])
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
    """VTU of the revolved surface of the selected points and a PVD along the branch
    (timestep: the continuation parameter), plus one PVD per monotonic piece
    (``branch_segment<k>.pvd``) when the branch has folds."""
    vdir = outdir / "vtu"
    vdir.mkdir(parents=True, exist_ok=True)
    m = br.setup.meridian()
    entries = {}
    for i in points:
        name = f"point_{i:04d}.vtu"
        write_vtu(vdir / name, m, br.states[i])
        entries[i] = (float(br.rows[i][br.parameter]), f"vtu/{name}")
    # the timestep is the continuation parameter (what ParaView's time slider shows); it is
    # not monotonic through folds, so each monotonic piece between folds is also a series
    segments = branch_segments(len(br.rows), br.folds)
    if len(segments) > 1:
        for k, (a, b) in enumerate(segments):
            write_pvd(outdir / f"branch_segment{k}.pvd", [entries[i] for i in points if a <= i <= b])
    return write_pvd(outdir / "branch.pvd", [entries[i] for i in points])


def branch_segments(n: int, folds: list[int]) -> list[tuple[int, int]]:
    """Index ranges (first, last) of the pieces of a branch of ``n`` points between its
    folds; a fold point ends one piece and starts the next."""
    cuts = [0] + sorted(f for f in folds if 0 < f < n - 1) + [n - 1]
    return [(a, b) for a, b in zip(cuts[:-1], cuts[1:])]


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
    plain_log_axis(ax, "x")
    ax.set_xlabel(br.parameter)
    ax.set_ylabel("H / R")
    ax.set_title(f"N={br.setup.N}, {br.setup.bending}, Cs={br.setup.Cs:g}, Cb={br.setup.Cb:g}", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_sections(path: Path, br: BranchResult, points: list[int]) -> Path:
    """Cross-sections through the vertical mid-plane (the meridian and its mirror image,
    x = +-r) of the selected states, with the substrate z = 0 and the wall minimum.

    From outside, a mirror-buckled (inverted) bottom looks merely flattened; in the
    section it is the dip of the lower contour towards the shell's inside.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from adhesion_common.potential import Z_MIN

    m = br.setup.meridian()
    fig, ax = plt.subplots(figsize=(7.5, 5))
    cmap = plt.get_cmap("viridis")
    for k, i in enumerate(points):
        _, X = m.sample(br.states[i], per_element=2)
        r, z = X[:, 0], X[:, 1]
        c = cmap(k / max(1, len(points) - 1))
        label = f"{br.parameter} = {br.rows[i][br.parameter]:.4g}" + (" (fold)" if i in br.folds else "")
        ax.plot(np.concatenate([-r[::-1], r]), np.concatenate([z[::-1], z]), "-", color=c, lw=1.2, label=label)
    ax.axhline(0.0, color="0.5", lw=3)
    ax.axhline(Z_MIN, color="#7a9cc6", lw=0.8, ls=":")
    ax.text(ax.get_xlim()[0], 0.02, " z = 0 (substrate)", fontsize=7, va="bottom")
    ax.text(ax.get_xlim()[0], Z_MIN, f" wall minimum z = {Z_MIN:.4g}", fontsize=7, va="bottom")
    ax.set_aspect("equal")
    ax.set_xlabel("x (sigma), section y = 0")
    ax.set_ylabel("z (sigma)")
    ax.set_title(f"N={br.setup.N}, {br.setup.bending}: sections through the vertical mid-plane", fontsize=9)
    if len(points) <= 12:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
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
        "sections": plot_sections(outdir / "sections.png", br, pts),
    }
    run = {
        "setup": br.setup.record(),
        "bending": br.setup.bending,
        "parameter": br.parameter,
        "method": br.method,
        "continuation_stopped": br.reason,
        "n_points": len(br.rows),
        "all_converged": bool(all(r["converged"] for r in br.rows)),
        "max_grad_norm": float(max(r["grad_norm"] for r in br.rows)),
        "folds": [{br.parameter: br.rows[i][br.parameter], "H": br.rows[i]["H"],
                   "morse_index": br.rows[i]["morse_index"]} for i in br.folds],
        "observables": "docs/observables.md on the sampled meridian, see docs/fem.md",
    }
    if extra:
        run.update(extra)
    p = outdir / "run.json"
    p.write_text(json.dumps(run, indent=2, default=float))
    paths["run_json"] = p
    return {k: str(v) for k, v in paths.items()}


def write_state(outdir: str | Path, result, config_header: str = "") -> dict:
    """Outputs of a single FEM equilibrium (:class:`fem_shell.solve.FemResult`):
    result.json (the shared record), config.toml (reproduces the run), final.vtu (the
    revolved surface) and meridian_profile.csv (s, r, z, psi)."""
    from adhesion_common.record import write_result_json

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    eq = result.equilibrium
    m = eq.setup.meridian()
    paths = {"result_json": write_result_json(outdir / "result.json", result.as_dict())}
    (outdir / "config.toml").write_text(result.spec.to_toml(header=config_header))
    paths["config_toml"] = outdir / "config.toml"
    paths["vtu"] = write_vtu(outdir / "final.vtu", m, eq.u)
    path = outdir / "meridian_profile.csv"
    s, X = m.sample(eq.u, per_element=2)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["s", "r", "z", "psi"])
        for k in range(len(s)):
            w.writerow([_fmt(s[k]), _fmt(X[k, 0]), _fmt(X[k, 1]), _fmt(X[k, 2])])
    paths["profile"] = path
    return {k: str(v) for k, v in paths.items()}
