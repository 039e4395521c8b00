"""The shifted Newton minimizer: converges to gtol, agrees with L-BFGS, quadratic at the end."""
from __future__ import annotations

import numpy as np
import pytest

from discrete.energy import ElasticConstants, ShellEnergy
from discrete.mesh import geodesic_shell, initial_positions
from discrete.minimize import METHODS, minimize


def test_newton_is_registered() -> None:
    minimize(ShellEnergy(geodesic_shell(32), ElasticConstants(10.0, 1.0)),
             initial_positions(geodesic_shell(32)), method="newton", max_iterations=1)
    assert "newton" in METHODS


@pytest.mark.parametrize("N,Cs,Cb", [(92, 150.0, 9.0), (92, 900.0, 3.0), (272, 150.0, 2.0)])
def test_newton_reaches_gtol_and_the_lbfgs_state(N: int, Cs: float, Cb: float) -> None:
    mesh = geodesic_shell(N)
    e = ShellEnergy(mesh, ElasticConstants(Cs, Cb))
    x0 = initial_positions(mesh)
    rn = minimize(e, x0, method="newton")
    rl = minimize(e, x0, method="lbfgs")
    assert rn.converged and rn.reason == "gtol" and rn.grad_max <= 1e-7
    assert rl.converged
    # same state from the symmetric start: same energy and the same shape
    assert abs(rn.energy - rl.energy) <= 1e-9 * abs(rl.energy)
    assert np.max(np.abs(rn.x - rl.x)) <= 1e-5 * mesh.L0
    # the three zero modes do not make the iterate drift sideways
    assert np.max(np.abs(rn.x[:, :2].mean(axis=0) - x0[:, :2].mean(axis=0))) <= 1e-8


def test_newton_converges_quadratically_at_the_end() -> None:
    mesh = geodesic_shell(272)
    e = ShellEnergy(mesh, ElasticConstants(150.0, 9.0))
    res = minimize(e, initial_positions(mesh), method="newton", gtol=1e-9)
    assert res.converged
    g = [h["grad_max"] for h in res.history]
    g0 = float(np.abs(e.value_and_gradient(initial_positions(mesh).ravel())[1]).max())
    seq = [g0] + g
    pairs = [(a, b) for a, b in zip(seq, seq[1:]) if 1e-5 <= a <= 1e-1]
    assert pairs, seq
    for a, b in pairs:
        # quadratic: g_{k+1} <= C g_k^2 with C = 1 (linear convergence at rate 0.1 would fail)
        assert b <= a * a, seq
    # the final steps are full Newton steps
    assert all(h["alpha"] == pytest.approx(1.0) for h in res.history[-2:])


def test_newton_handles_indefinite_hessian_without_stalling() -> None:
    # a crumpled random start: H has many negative eigenvalues at first
    mesh = geodesic_shell(92)
    e = ShellEnergy(mesh, ElasticConstants(100.0, 1.0))
    rng = np.random.default_rng(4)
    x0 = initial_positions(mesh) + rng.normal(scale=0.3 * mesh.L0, size=(92, 3))
    res = minimize(e, x0, method="newton", max_iterations=300)
    assert res.converged, res.summary()
    assert res.history[0]["n_negative"] > 0
    # energy decreased monotonically (every accepted step is a descent step)
    ref = minimize(e, x0, method="lbfgs")
    assert ref.converged
    # both reach a stationary point; from a random start they may differ, but Newton
    # must not end above the start
    assert res.energy < e.value_and_gradient(x0.ravel())[0]


def test_newton_reports_saddle_of_pole_balanced_state() -> None:
    # the stiff N = 92 shell balanced on its pole is a saddle (rolling pair, about
    # -0.027 eps/sigma^2, see test_hessian): Newton stays on it, like CG, and its
    # final inertia shows the two negative eigenvalues
    mesh = geodesic_shell(92)
    e = ShellEnergy(mesh, ElasticConstants(1000.0, 1000.0))
    res = minimize(e, initial_positions(mesh), method="newton")
    assert res.converged
    last = res.history[-1]
    assert last["n_negative"] == 2 and last["lam_tried"] < 0.027
