"""Figures of sweep results (matplotlib, Agg): the publication's observables against C_b."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from adhesion_common.plotting import plain_log_axis

#: panels of :func:`plot_sweep`: (record key or derived name, axis label)
SWEEP_PANELS = (
    ("H_over_R", "H / R"),
    ("Delta", "Delta"),
    ("E_b", "E_b (eps)"),
    ("W", "W (eps)"),
)


def _value(rec: dict, key: str) -> float:
    if key == "H_over_R":
        return rec["H"] / rec["R"] if rec.get("H") is not None else np.nan
    v = rec.get(key)
    return np.nan if v is None else float(v)


def plot_sweep(records: list[dict], path: str | Path, title: str | None = None) -> Path:
    """Plot H/R, Delta, E_b and W against C_b, one line per (N, C_s).

    Stable states are filled markers, saddles (lowest Hessian eigenvalue < 0) open ones;
    points that did not converge are drawn as red crosses and never joined to a line.

    Parameters
    ----------
    records : list of dict
        Sweep records (``results.jsonl`` rows, :func:`studies.sweep.read_results`).
    path : path
        PNG to write.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    lines = sorted({(r["N"], r["Cs"]) for r in records})
    for i, (N, Cs) in enumerate(lines):
        recs = sorted((r for r in records if (r["N"], r["Cs"]) == (N, Cs)), key=lambda r: r["Cb"])
        ok = [r for r in recs if r["converged"]]
        bad = [r for r in recs if not r["converged"]]
        color = f"C{i % 10}"
        for ax, (key, label) in zip(axes.flat, SWEEP_PANELS):
            cb = np.array([r["Cb"] for r in ok])
            y = np.array([_value(r, key) for r in ok])
            stable = np.array([bool(r.get("stable")) for r in ok], dtype=bool)
            ax.plot(cb, y, "-", color=color, lw=1, label=f"N={N}, Cs={Cs:g}")
            ax.plot(cb[stable], y[stable], "o", color=color, ms=3)
            ax.plot(cb[~stable], y[~stable], "o", mfc="none", color=color, ms=3)
            if bad:
                ax.plot([r["Cb"] for r in bad], [_value(r, key) for r in bad], "x", color="red", ms=5)
            ax.set_ylabel(label)
    for ax in axes.flat:
        ax.set_xscale("log")
        plain_log_axis(ax, "x")
    for ax in axes[1]:
        ax.set_xlabel("C_b (eps)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(title or "sweep: filled = stable, open = saddle, x = not converged", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
