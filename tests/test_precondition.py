"""Hessian-preconditioned L-BFGS ("lbfgs-pre") reaches gtol and the same states as L-BFGS."""
from __future__ import annotations

import numpy as np
import pytest

from discrete.energy import ElasticConstants, ShellEnergy
from discrete.mesh import geodesic_shell, initial_positions
from discrete.minimize import minimize
from adhesion_common.errors import ParameterError
from discrete.precondition import HessianPreconditioner, lbfgs_polish, lbfgs_preconditioned
from discrete.relax import relax


@pytest.mark.parametrize("N,Cs,Cb", [(92, 150.0, 9.0), (272, 900.0, 3.0), (272, 150.0, 2.0)])
def test_preconditioned_lbfgs_reaches_the_lbfgs_state(N: int, Cs: float, Cb: float) -> None:
    mesh = geodesic_shell(N)
    e = ShellEnergy(mesh, ElasticConstants(Cs, Cb))
    x0 = initial_positions(mesh)
    ref = minimize(e, x0, method="lbfgs-jit")
    pre = minimize(e, x0, method="lbfgs-pre")
    assert ref.converged and pre.converged and pre.reason == "gtol"
    assert pre.grad_max <= 1e-7
    assert pre.energy == pytest.approx(ref.energy, rel=1e-9)
    # the curvature model pays: far fewer iterations than plain L-BFGS
    assert pre.iterations < ref.iterations / 2
    # and the gradient at the returned positions is the one reported
    _, g = e.value_and_gradient(pre.x.ravel())
    assert np.abs(g).max() == pytest.approx(pre.grad_max, rel=1e-12)


def test_preconditioner_is_positive_definite_and_solves() -> None:
    mesh = geodesic_shell(92)
    e = ShellEnergy(mesh, ElasticConstants(900.0, 3.0))
    rng = np.random.default_rng(3)
    x = (initial_positions(mesh) + 0.05 * mesh.L0 * rng.standard_normal((92, 3))).ravel()
    M = HessianPreconditioner(e, x)
    H = e.hessian(x).toarray() + M.mu * np.eye(x.size)
    assert np.linalg.eigvalsh(H).min() > 0
    b = rng.standard_normal(x.size)
    np.testing.assert_allclose(H @ M.solve(b), b, atol=1e-8 * np.abs(b).max() * np.abs(H).max())


def test_stale_preconditioner_is_refreshed() -> None:
    """Given the factorization of a shell a hundred times too stiff (steps far from the unit
    step), the minimizer refactorizes its own Hessian and still reaches the L-BFGS state."""
    mesh = geodesic_shell(272)
    e = ShellEnergy(mesh, ElasticConstants(900.0, 3.0))
    x0 = initial_positions(mesh).ravel()
    stiff = HessianPreconditioner(ShellEnergy(mesh, ElasticConstants(90000.0, 300.0)), x0)
    res = lbfgs_preconditioned(e, x0, preconditioner=stiff, refresh_after=3)
    assert res.converged and len(res.history) >= 2
    assert [h["iteration"] for h in res.history] == sorted(h["iteration"] for h in res.history)
    ref = minimize(e, x0, method="lbfgs-jit")
    assert res.energy == pytest.approx(ref.energy, rel=1e-9)


def test_true_minimum_escape_method_gives_the_same_minimum() -> None:
    """N = 92 at (900, 3): the pole-balanced state is a saddle; after the escape the
    preconditioned minimizer (default) and plain L-BFGS reach the same stable minimum."""
    a = relax(N=92, Cs=900, Cb=3, protocol="true-minimum")
    b = relax(N=92, Cs=900, Cb=3, protocol="true-minimum", escape_method="lbfgs-jit")
    ra, rb = a.as_dict(), b.as_dict()
    assert ra["escapes"] >= 1 and ra["escape_method"] == "lbfgs-pre" and ra["method"] == "lbfgs-jit"
    assert rb["escape_method"] == "lbfgs-jit"
    assert ra["stable"] and rb["stable"] and ra["converged"] and rb["converged"]
    assert ra["E_tot"] == pytest.approx(rb["E_tot"], rel=1e-9)


@pytest.mark.parametrize("N,Cs,Cb,switch", [(92, 150.0, 9.0, 1e-2), (272, 900.0, 3.0, 1e-2), (272, 150.0, 2.0, 1.0)])
def test_polish_reaches_the_lbfgs_state(N: int, Cs: float, Cb: float, switch: float) -> None:
    """``lbfgs-polish`` = lbfgs-jit down to switch_gtol, then lbfgs-pre: the first stage is
    the prefix of the lbfgs-jit path, and the end is the lbfgs-jit state."""
    mesh = geodesic_shell(N)
    e = ShellEnergy(mesh, ElasticConstants(Cs, Cb))
    x0 = initial_positions(mesh)
    ref = minimize(e, x0, method="lbfgs-jit")
    res = lbfgs_polish(e, x0, switch_gtol=switch)
    assert ref.converged and res.converged and res.reason == "gtol" and res.method == "lbfgs-polish"
    assert res.energy == pytest.approx(ref.energy, rel=1e-9)
    first = res.history[0]
    assert first["stage"] == "lbfgs-jit" and first["grad_max"] <= switch < ref.iterations
    # the first stage is lbfgs-jit stopped early: its end is lbfgs-jit's iterate of that number
    part = minimize(e, x0, method="lbfgs-jit", gtol=switch)
    assert part.iterations == first["iterations"] < ref.iterations
    assert len(res.history) >= 2 and res.iterations > first["iterations"]
    _, g = e.value_and_gradient(res.x.ravel())
    assert np.abs(g).max() == pytest.approx(res.grad_max, rel=1e-12) and res.grad_max <= 1e-7


def test_polish_is_honest_about_its_limits() -> None:
    mesh = geodesic_shell(92)
    e = ShellEnergy(mesh, ElasticConstants(150.0, 9.0))
    x0 = initial_positions(mesh)
    short = minimize(e, x0, method="lbfgs-polish", max_iterations=5)
    assert not short.converged and short.reason == "max_iterations" and short.iterations <= 5
    assert short.grad_max > 1e-7
    # a warm start below the hand-over goes to the preconditioned stage at once
    done = minimize(e, x0, method="lbfgs-jit", gtol=1e-4)
    warm = lbfgs_polish(e, done.x)
    assert warm.converged and warm.history[0]["iterations"] == 0 and warm.history[1]["iteration"] == 0
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ParameterError, match="switch_gtol"):
            lbfgs_polish(e, x0, switch_gtol=bad)


def test_polish_through_relax_and_the_study_chains() -> None:
    """``method="lbfgs-polish"`` is a relax option (and of the continuum-limit chains'
    discrete_state): the same state as ``lbfgs-jit`` at N = 92; a misspelt
    method is refused."""
    from studies.compare import discrete_state

    a = relax(N=92, Cs=150, Cb=9, method="lbfgs-polish", check=False).as_dict()
    b = relax(N=92, Cs=150, Cb=9, method="lbfgs-jit", check=False).as_dict()
    assert a["method"] == "lbfgs-polish" and a["converged"] and a["grad_norm"] <= 1e-7
    assert a["E_tot"] == pytest.approx(b["E_tot"], rel=1e-9)
    rec, _ = discrete_state(92, 150.0, 9.0, method="lbfgs-polish", check=False)
    assert rec["method"] == "lbfgs-polish" and rec["E_tot"] == pytest.approx(b["E_tot"], rel=1e-9)
    with pytest.raises(ParameterError, match="method"):
        relax(N=92, Cs=150, Cb=9, method="lbfgs-polsh")


def test_chained_sweep_takes_the_preconditioned_methods() -> None:
    """The continuum-limit chains (fixed R, warm starts from the previous C_b) with
    ``lbfgs-pre`` and ``lbfgs-polish`` end in the default's states at N = 92."""
    from studies.compare import chained_sweep
    from studies.continuum_limit import code_units, rescaled_spec

    spec = rescaled_spec(92, 150.0, 1.0)
    Cs, per_ref = code_units(spec)
    cbs = [9.0 * per_ref, 6.0 * per_ref]
    ref, _ = chained_sweep(92, Cs, cbs, L0=spec.L0)
    for method in ("lbfgs-pre", "lbfgs-polish"):
        recs, _ = chained_sweep(92, Cs, cbs, L0=spec.L0, method=method)
        assert [r["method"] for r in recs] == [method] * 2 and all(r["converged"] for r in recs)
        for a, b in zip(recs, ref):
            assert a["E_tot"] == pytest.approx(b["E_tot"], rel=1e-9)


@pytest.mark.parametrize("Cs,Cb", [(150.0, 9.0), (900.0, 3.0), (150.0, 2.0)])
def test_relax_with_polish_reaches_the_default_state(Cs: float, Cb: float) -> None:
    """``relax(method="lbfgs-polish")`` end to end (minimization, verdict, observables)
    ends in the state of the default ``lbfgs-jit`` at the benchmark points (N = 272): the
    same E_tot, Morse index, regime and lowest eigenvalues, in fewer iterations."""
    from adhesion_common.spec import DEFAULT_DISCRETE_METHOD
    from discrete.relax import DEFAULT_METHOD

    assert DEFAULT_METHOD == DEFAULT_DISCRETE_METHOD == "lbfgs-jit"
    new = relax(N=272, Cs=Cs, Cb=Cb, method="lbfgs-polish").as_dict()
    old = relax(N=272, Cs=Cs, Cb=Cb).as_dict()
    assert new["method"] == "lbfgs-polish" and old["method"] == "lbfgs-jit"
    assert new["converged"] and old["converged"]
    assert new["E_tot"] == pytest.approx(old["E_tot"], rel=1e-9)
    assert new["morse_index"] == old["morse_index"] and new["regime"] == old["regime"]
    np.testing.assert_allclose(new["lowest_eigenvalues"], old["lowest_eigenvalues"], rtol=1e-5, atol=1e-6)
    assert new["iterations"] < old["iterations"]
