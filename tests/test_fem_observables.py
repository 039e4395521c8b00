"""Observables (docs/observables.md) on synthetic meridians with known answers."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fem_shell.meridian import Meridian
from fem_shell.observables import indentation

R, L0 = 0.75, 0.1
TOL = 0.1 * L0


def _state(m: Meridian, transform) -> np.ndarray:
    u = m.reference_state(1.0)
    X = m.nodal(u)
    X[:, 1] = transform(X[:, 1] - 1.0) + 1.0
    return u


def test_undeformed_sphere():
    m = Meridian(R, 400)
    o = indentation(m, m.reference_state(1.0), L0=L0)
    assert o["H1"] == pytest.approx(0.0, abs=1e-12) and o["H2"] == pytest.approx(0.0, abs=1e-12)
    assert not o["buckled"]
    # contact band of the sphere: z - z_c <= tol  ->  r <= sqrt(2 R tol - tol^2)
    assert o["d"] == pytest.approx(math.sqrt(2 * R * TOL - TOL * TOL), rel=1e-3)


def test_flattened_sphere():
    H = 0.05
    m = Meridian(R, 400)
    o = indentation(m, _state(m, lambda z: np.maximum(z, H)), L0=L0)
    # the P2 interpolant of the kinked profile undershoots by O(element size * slope)
    assert o["H1"] == pytest.approx(H, abs=5e-4) and o["H2"] == pytest.approx(0.0, abs=5e-4)
    assert o["H"] == pytest.approx(H, abs=1e-12)
    d_flat = math.sqrt(2 * R * H - H * H)
    d_tol = math.sqrt(2 * R * (H + TOL) - (H + TOL) ** 2)
    assert d_flat < o["d"] <= d_tol * (1 + 1e-3)
    assert math.isnan(o["r"]) and math.isnan(o["w"])


def test_mirror_inverted_cap():
    H = 0.1
    m = Meridian(R, 400)
    o = indentation(m, _state(m, lambda z: np.where(z < H, 2 * H - z, z)), L0=L0)
    assert o["buckled"]
    assert o["H1"] == pytest.approx(H, abs=5e-4)
    assert o["H2"] == pytest.approx(H, abs=5e-4)  # H1 = H2 for a mirror-inverted cap
    assert o["H"] == pytest.approx(2 * H, abs=1e-12)
    r_rim = math.sqrt(2 * R * H - H * H)
    assert o["r"] == pytest.approx(r_rim, abs=0.02)
    assert math.isnan(o["d"])
    assert 0 < o["contact_ring_width"] < 0.2


def test_tolerance_changes_contact_lengths_not_indentation():
    H = 0.05
    m = Meridian(R, 400)
    u = _state(m, lambda z: np.maximum(z, H))
    a = indentation(m, u, L0=L0, tol=0.5 * TOL)
    b = indentation(m, u, L0=L0, tol=2 * TOL)
    assert a["H"] == b["H"] and a["H1"] == b["H1"]
    assert a["d"] < b["d"]


def test_self_intersection_of_the_meridian():
    from fem_shell.observables import meridian_self_intersects

    m = Meridian(R, 100)
    assert not meridian_self_intersects(m, m.reference_state(1.0))
    # the bottom cap pushed through the top of the shell
    u = m.reference_state(1.0)
    X = m.nodal(u)
    X[m.s_nodes < 0.3 * R, 1] = 1.0 + 2 * R + 0.2
    assert meridian_self_intersects(m, u)
    # a moderate inversion does not
    u = _state(m, lambda z: np.where(z < 0.3, 0.6 - z, z))
    assert not meridian_self_intersects(m, u)


def _all_pairs_crossing(P: np.ndarray) -> bool:
    """Reference: every non-adjacent pair of segments, orientation test."""
    a, b = P[:-1], P[1:]

    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    for i in range(len(a)):
        for j in range(i + 2, len(a)):
            if (orient(a[i], b[i], a[j]) * orient(a[i], b[i], b[j]) < 0
                    and orient(a[j], b[j], a[i]) * orient(a[j], b[j], b[i]) < 0):
                return True
    return False


def test_polyline_sweep_equals_all_pairs_test():
    """The sweep over x-overlapping segments finds a crossing exactly when the full pairwise
    test does: random walks (many crossings), smooth arcs with a dent pushed through."""
    from fem_shell.observables import polyline_self_intersects

    rng = np.random.default_rng(7)
    seen = set()
    for trial in range(150):
        n = int(rng.integers(3, 40))
        if trial % 3 == 0:
            P = np.cumsum(rng.standard_normal((n, 2)), axis=0)
        else:
            t = np.linspace(0.0, np.pi, n)
            P = np.stack([np.sin(t), -np.cos(t)], axis=1)
            k = int(rng.integers(0, n))
            P[k:k + 3, 1] += rng.uniform(-2.5, 0.5)  # a dent, sometimes through the far side
        ref = _all_pairs_crossing(P)
        seen.add(ref)
        assert polyline_self_intersects(P) == ref
    assert seen == {True, False}
