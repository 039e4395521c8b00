"""Minimizers: they reach the tolerance, stop with a stated reason, and find minima."""
import numpy as np
import pytest

from adhesion_common.errors import ParameterError
from discrete.energy import ElasticConstants, ShellEnergy
from discrete.mesh import geodesic_shell, initial_positions
from discrete.minimize import METHODS, minimize


@pytest.fixture(scope="module")
def energy272():
    return ShellEnergy(geodesic_shell(272), ElasticConstants(150, 2))


@pytest.mark.parametrize("method", ["lbfgs", "cg"])
def test_converges_to_gtol_from_sphere(energy272, method):
    x0 = initial_positions(energy272.mesh)
    r = minimize(energy272, x0, method=method, gtol=1e-7)
    assert r.converged and r.reason == "gtol"
    _, g = energy272.value_and_gradient(r.x.ravel())
    assert np.abs(g).max() == pytest.approx(r.grad_max) and r.grad_max <= 1e-7
    assert r.energy < energy272.value_and_gradient(x0.ravel())[0]


def test_cg_and_lbfgs_find_the_same_state(energy272):
    x0 = initial_positions(energy272.mesh)
    a = minimize(energy272, x0, method="lbfgs")
    b = minimize(energy272, x0, method="cg")
    assert a.energy == pytest.approx(b.energy, rel=1e-10, abs=1e-9)
    assert np.abs(a.x - b.x).max() < 1e-5 * energy272.mesh.R


def test_minimum_survives_perturbation(energy272):
    """A reported minimum is a minimum: perturb it a little, re-minimize, and the energy
    does not drop below it (beyond round-off)."""
    r = minimize(energy272, initial_positions(energy272.mesh), gtol=1e-8)
    rng = np.random.default_rng(1)
    for trial in range(3):
        y = r.x + 0.02 * energy272.mesh.L0 * rng.standard_normal(r.x.shape)
        r2 = minimize(energy272, y, gtol=1e-8)
        assert r2.converged
        assert r2.energy >= r.energy - 1e-9 * abs(r.energy)


def test_iteration_limit_is_reported(energy272):
    r = minimize(energy272, initial_positions(energy272.mesh), max_iterations=5)
    assert not r.converged and r.reason == "max_iterations" and r.iterations == 5
    assert r.grad_max > 1e-7


def test_bead_below_wall_is_reported(energy272):
    x0 = initial_positions(energy272.mesh)
    x0[0, 2] = -0.1
    r = minimize(energy272, x0)
    assert not r.converged and r.reason == "bead_below_wall"


class _WrongGradient:
    """An energy whose gradient points uphill: no line search can succeed."""

    def __init__(self, e):
        self.e, self.mesh = e, e.mesh

    def value_and_gradient(self, xf):
        E, g = self.e.value_and_gradient(xf)
        return E, -g


@pytest.mark.parametrize("method", ["lbfgs", "cg"])
def test_line_search_failure_is_reported(energy272, method):
    r = minimize(_WrongGradient(energy272), initial_positions(energy272.mesh), method=method,
                 max_iterations=2000)
    assert not r.converged and r.reason == "line_search_failure"


def test_scipy_baseline_is_honest(energy272):
    r = minimize(energy272, initial_positions(energy272.mesh), method="scipy-cg", max_iterations=20000)
    assert r.converged == (r.grad_max <= 1e-7)
    assert r.reason in ("gtol", "line_search_failure", "max_iterations")


def test_bad_arguments(energy272):
    x0 = initial_positions(energy272.mesh)
    with pytest.raises(ParameterError, match="method"):
        minimize(energy272, x0, method="steepest")
    with pytest.raises(ParameterError, match="gtol"):
        minimize(energy272, x0, gtol=-1)
    assert {"cg", "lbfgs", "scipy-cg"} <= set(METHODS)


# ------------------------------------------------------------------ non-finite stops
ALL_METHODS = ["lbfgs", "lbfgs-jit", "cg", "cg-jit", "newton", "lbfgs-pre", "scipy-cg"]


@pytest.mark.parametrize("method", ALL_METHODS)
def test_overflowing_energy_stops_at_once(method):
    """C_s = 1e300: the energy is finite (~1e271) but the gradient's square overflows, so
    no line search can work; every method stops before its first step, with the reason."""
    mesh = geodesic_shell(92)
    e = ShellEnergy(mesh, ElasticConstants(1e300, 2.0))
    r = minimize(e, initial_positions(mesh), method=method)
    assert not r.converged and r.reason == "non_finite"
    if method != "scipy-cg":  # scipy's own loop tries a few steps before it gives up
        assert r.iterations == 0 and r.evaluations == 1


class _TurnsNaN:
    """Wraps an energy; from evaluation ``after`` on, the energy or the gradient is NaN."""

    def __init__(self, e, after, what):
        self.e, self.mesh, self.after, self.what, self.n = e, e.mesh, after, what, 0

    def value_and_gradient(self, xf):
        self.n += 1
        E, g = self.e.value_and_gradient(xf)
        if self.n >= self.after:
            if self.what == "energy":
                E = np.nan
            else:
                g = g.copy()
                g[7] = np.nan
        return E, g

    def hessian(self, xf):
        return self.e.hessian(xf)


@pytest.mark.parametrize("method", ["lbfgs", "cg", "newton", "lbfgs-pre"])
@pytest.mark.parametrize("what", ["energy", "gradient"])
def test_energy_turning_nan_mid_run_stops_at_once(energy272, method, what):
    """NaN is not the wall (+inf, where the line search backs off): the run stops at the
    first NaN evaluation instead of retrying until its limits."""
    wrapped = _TurnsNaN(energy272, after=6, what=what)
    r = minimize(wrapped, initial_positions(energy272.mesh), method=method)
    assert not r.converged and r.reason == "non_finite"
    assert wrapped.n == 6 and r.evaluations == 6
    assert np.all(np.isfinite(r.x)) and np.isfinite(r.energy)  # the last good iterate
