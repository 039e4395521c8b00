"""The shared root finder (brentq with memoized, state-carrying evaluations)."""
from __future__ import annotations

import math

import pytest

from adhesion_common.roots import bracketed_root


def test_root_and_state_at_the_root() -> None:
    calls = []

    def f(x: float):
        calls.append(x)
        return math.cos(x), ("state", x)

    r = bracketed_root(f, 0.0, 3.0, fa=1.0, fb=math.cos(3.0), xtol=1e-13)
    assert r.converged and r.x == pytest.approx(math.pi / 2, abs=1e-12)
    assert r.info == ("state", r.x) and r.value == math.cos(r.x)
    assert 0.0 not in calls and 3.0 not in calls          # the known ends are not recomputed
    assert r.evaluations == len(calls) == len(set(calls))


def test_ftol_stops_early_and_same_sign_is_refused() -> None:
    loose = bracketed_root(lambda x: (x**3 - 2.0, None), 0.0, 2.0, xtol=1e-14, ftol=1e-3)
    tight = bracketed_root(lambda x: (x**3 - 2.0, None), 0.0, 2.0, xtol=1e-14)
    assert abs(loose.value) <= 1e-3 and loose.evaluations < tight.evaluations
    assert tight.x == pytest.approx(2.0 ** (1 / 3), abs=1e-13)
    with pytest.raises(ValueError):
        bracketed_root(lambda x: (x * x + 1.0, None), -1.0, 1.0, xtol=1e-12)
