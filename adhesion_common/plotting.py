"""Shared figure conventions (matplotlib): log axes labelled with plain numbers.

Matplotlib labels a log axis ``10^0, 10^1`` by default; the parameters of this project
(C_s, C_b) are read as plain numbers (2, 5, 150), so every log axis of both models'
figures goes through :func:`plain_log_axis`.
"""
from __future__ import annotations

import math


def plain_number(value: float, _pos: object = None) -> str:
    """``'%g'`` of a tick value: 0.5, 2, 150, 1e+04 (exponents only beyond 6 digits)."""
    return f"{value:g}"


def plain_log_axis(ax, which: str = "x") -> None:
    """Label the log-scaled ``which`` axis ("x" or "y") of ``ax`` with plain numbers.

    Major ticks at 1, 2, 5 x 10^k when the axis spans at most three decades (at 10^k
    beyond), all labelled with :func:`plain_number`; minor ticks unlabelled. Call it after
    the data are plotted, so that the axis limits are known.
    """
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    if which not in ("x", "y"):
        raise ValueError(f"which must be 'x' or 'y', got {which!r}")
    axis = ax.xaxis if which == "x" else ax.yaxis
    lo, hi = sorted(ax.get_xlim() if which == "x" else ax.get_ylim())
    decades = math.log10(hi / lo) if lo > 0 and hi > 0 else math.inf
    axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0) if decades <= 3 else (1.0,)))
    axis.set_major_formatter(FuncFormatter(plain_number))
    axis.set_minor_formatter(NullFormatter())
