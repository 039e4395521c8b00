"""Pole-distance control of the lattice (discrete.pole_control): the constraint holds, the
pinching force is the derivative of the constrained minimum's energy, and a released state
is a free equilibrium (N = 92, a few seconds)."""
from __future__ import annotations

import numpy as np
import pytest

from discrete.energy import ElasticConstants, ShellEnergy
from discrete.mesh import geodesic_shell
from discrete.minimize import minimize
from discrete.pole_control import PoleDistanceEnergy, pole_beads, released_state
from discrete.sites import resting_positions

N, CS, CB = 92, 30.0, 0.3


@pytest.fixture(scope="module")
def squeezed():
    """The N = 92 sphere on its five-fold vertex with the poles pushed 0.02 sigma together."""
    mesh = geodesic_shell(N)
    x = resting_positions(mesh, "five-fold").copy()
    b, t = pole_beads(x)
    z0 = x[b, 2]
    x[:, 2] = z0 + (x[:, 2] - z0) * (1.0 - 0.02 / (x[t, 2] - z0))  # a uniform vertical squeeze
    return mesh, x, b, t


def _constrained(mesh, x0, b, t, Cb=CB):
    en = PoleDistanceEnergy(ShellEnergy(mesh, ElasticConstants(CS, Cb)), b, t)
    res = minimize(en, x0, method="lbfgs", gtol=1e-8)
    assert res.converged, res.reason
    return en, np.asarray(res.x).ravel(), res.energy


def test_constraint_is_kept_and_force_is_the_energy_derivative(squeezed):
    """The minimizer stays on z_top - z_bottom = D (a linear constraint, projected gradient),
    and the multiplier F equals dE*/dD of the constrained minima (envelope theorem), here by
    central differences of two neighbouring distances."""
    mesh, x, b, t = squeezed
    en, xf, _ = _constrained(mesh, x, b, t)
    D = en.distance(x)
    assert abs(en.distance(xf) - D) < 1e-12
    F = en.pinching_force(xf)
    dD = 1e-3
    E = []
    for s in (-1.0, 1.0):
        y = xf.reshape(-1, 3).copy()
        y[t, 2] += s * dD
        E.append(_constrained(mesh, y, b, t)[2])
    fd = (E[1] - E[0]) / (2 * dD)
    assert abs(F) > 1.0  # the squeezed shell pushes back: a force worth testing
    assert abs(fd - F) < 1e-3 * abs(F)


def test_released_state_recovers_the_free_equilibrium():
    """A free equilibrium of the lattice at (C_s, C_b), held at its own pole distance and
    released from a C_b 10 % off, comes back to that C_b (the force vanishes only there), and
    the released state's unprojected gradient vanishes: it is an equilibrium of the free lattice."""
    from studies.compare import discrete_state

    rec, x = discrete_state(N, CS, CB, "five-fold", check=False, gtol=1e-9)
    assert rec["converged"], rec["stop_reason"]
    mesh = geodesic_shell(N)
    b, t = pole_beads(resting_positions(mesh, "five-fold"))
    r = released_state(mesh, CS, x, 1.1 * CB, b, t, gtol=1e-9, force_tol=1e-6)
    assert r.converged, r.stop_reason
    assert abs(r.D - (x[t, 2] - x[b, 2])) < 1e-12
    assert r.Cb == pytest.approx(CB, rel=1e-5)
    _, g = ShellEnergy(mesh, ElasticConstants(CS, r.Cb)).value_and_gradient(r.x.ravel())
    assert np.abs(g).max() < 1e-5
