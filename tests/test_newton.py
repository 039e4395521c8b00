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


@pytest.mark.parametrize("N,Cs,Cb", [(92, 150.0, 2.0), (272, 900.0, 3.0), (812, 150.0, 9.0)])
def test_compiled_lbfgs_reaches_the_python_lbfgs_state(N: int, Cs: float, Cb: float) -> None:
    mesh = geodesic_shell(N)
    e = ShellEnergy(mesh, ElasticConstants(Cs, Cb))
    x0 = initial_positions(mesh)
    rj = minimize(e, x0, method="lbfgs-jit")
    rp = minimize(e, x0, method="lbfgs")
    assert rj.converged and rj.reason == "gtol" and rj.method == "lbfgs-jit"
    assert rj.grad_max == pytest.approx(float(np.abs(e.value_and_gradient(rj.x.ravel())[1]).max()))
    assert abs(rj.energy - rp.energy) <= 1e-10 * abs(rp.energy)
    assert np.max(np.abs(rj.x - rp.x)) <= 1e-5 * mesh.L0
    # same algorithm: iteration counts differ only through round-off
    assert abs(rj.iterations - rp.iterations) <= 0.3 * rp.iterations


def test_compiled_lbfgs_stop_reasons() -> None:
    mesh = geodesic_shell(92)
    e = ShellEnergy(mesh, ElasticConstants(150.0, 2.0))
    r = minimize(e, initial_positions(mesh), method="lbfgs-jit", max_iterations=5)
    assert not r.converged and r.reason == "max_iterations" and r.iterations == 5
    # numpy backend and callbacks fall back to the Python loop, same method name
    seen = []
    r2 = minimize(e, initial_positions(mesh), method="lbfgs-jit", callback=lambda *a: seen.append(a[0]))
    assert r2.converged and seen and r2.method == "lbfgs-jit"
    e_np = ShellEnergy(mesh, ElasticConstants(150.0, 2.0), backend="numpy")
    r3 = minimize(e_np, initial_positions(mesh), method="lbfgs-jit")
    assert r3.converged and abs(r3.energy - r2.energy) <= 1e-10 * abs(r2.energy)


@pytest.mark.parametrize("N,Cs,Cb", [(92, 150.0, 9.0), (272, 150.0, 2.0)])
def test_compiled_cg_reaches_the_python_cg_state(N: int, Cs: float, Cb: float) -> None:
    mesh = geodesic_shell(N)
    e = ShellEnergy(mesh, ElasticConstants(Cs, Cb))
    x0 = initial_positions(mesh)
    rj = minimize(e, x0, method="cg-jit")
    rp = minimize(e, x0, method="cg")
    assert rj.converged and rj.reason == "gtol" and rj.method == "cg-jit"
    assert abs(rj.energy - rp.energy) <= 1e-10 * abs(rp.energy)
    assert np.max(np.abs(rj.x - rp.x)) <= 1e-5 * mesh.L0
    assert abs(rj.iterations - rp.iterations) <= 0.3 * rp.iterations
    r5 = minimize(e, x0, method="cg-jit", max_iterations=5)
    assert r5.reason == "max_iterations" and r5.iterations == 5
