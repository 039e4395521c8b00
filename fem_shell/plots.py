"""Figures of the shell FEM's bifurcation results (matplotlib, Agg backend)."""
from __future__ import annotations

from adhesion_common.plotting import plain_log_axis

from .bifurcation import CuspResult


def plot_fold_curve(path, cusp: CuspResult, curve: list[dict]) -> None:
    """C_b of both folds and of the Maxwell point against C_s, with the cusp."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in sorted(curve, key=lambda r: r["Cs"]) if r["Cb_low"] is not None]
    fig, ax = plt.subplots(figsize=(5.5, 4))
    if rows:
        cs = [r["Cs"] for r in rows]
        ax.plot(cs, [r["Cb_low"] for r in rows], "-o", ms=3, label="fold: flattened branch ends")
        ax.plot(cs, [r["Cb_high"] for r in rows], "-o", ms=3, label="fold: buckled branch ends")
        mx = [(r["Cs"], r["maxwell_Cb"]) for r in rows if r["maxwell_Cb"] is not None]
        if mx:
            ax.plot(*zip(*mx), "--", color="k", lw=1, label="Maxwell (equal E_tot)")
    ax.plot([cusp.Cs_c], [cusp.Cb_c], "r*", ms=12, label="cusp (critical point)")
    ax.set_xscale("log")
    plain_log_axis(ax, "x")
    ax.set_xlabel("C_s")
    ax.set_ylabel("C_b")
    ax.set_title(f"N={cusp.N}, {cusp.bending}: H/h at the cusp = {cusp.H_over_h_c:.3g}", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
