"""Figures label their log axes with plain numbers, in both models and the studies."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.figure  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from adhesion_common.plotting import plain_log_axis  # noqa: E402


def _labels(ax, which="x"):
    ax.figure.canvas.draw()
    ticks = ax.get_xticklabels() if which == "x" else ax.get_yticklabels()
    lo, hi = sorted(ax.get_xlim() if which == "x" else ax.get_ylim())
    return [t.get_text() for t, v in zip(ticks, ax.get_xticks() if which == "x" else ax.get_yticks())
            if lo <= v <= hi and t.get_text()]


@pytest.mark.parametrize("lo, hi, expected", [
    (1.0, 50.0, ["1", "2", "5", "10", "20", "50"]),
    (0.5, 9.0, ["0.5", "1", "2", "5"]),
    (1.0, 1e5, ["1", "10", "100", "1000", "10000", "100000"]),
])
def test_plain_numbers_on_a_log_axis(lo, hi, expected):
    fig, ax = plt.subplots()
    ax.plot([lo, hi], [1, 2])
    ax.set_xscale("log")
    ax.set_xlim(lo, hi)
    plain_log_axis(ax, "x")
    assert _labels(ax) == expected
    plt.close(fig)


@pytest.fixture
def saved_axes(monkeypatch):
    """The tick labels of every log axis of every figure saved while the fixture is active."""
    seen = []
    original = matplotlib.figure.Figure.savefig

    def spy(self, *a, **kw):
        self.canvas.draw()
        for ax in self.axes:
            if ax.get_xscale() == "log":
                seen.append(_labels(ax))
        return original(self, *a, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    return seen


def _is_plain(label: str) -> bool:
    try:
        float(label)
    except ValueError:
        return False
    return "$" not in label and "^" not in label


def test_sweep_figure_has_plain_log_ticks(saved_axes, tmp_path):
    from studies.plots import plot_sweep

    recs = [{"N": 92, "Cs": 150.0, "Cb": cb, "H": 1.0 - 0.1 * k, "R": 0.75, "Delta": 0.01 * k, "E_b": 1.0,
             "W": -1.0, "converged": True, "stable": True} for k, cb in enumerate((1.0, 2.0, 5.0, 20.0))]
    plot_sweep(recs, tmp_path / "s.png")
    # the shared x axis is labelled on the bottom row only
    assert any(saved_axes) and all(all(map(_is_plain, labels)) for labels in saved_axes)
