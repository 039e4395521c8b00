"""The compiled minimizers are the Python ones, statement by statement."""
from __future__ import annotations

import numpy as np
import pytest

from discrete.energy import ElasticConstants, ShellEnergy
from discrete.mesh import geodesic_shell, initial_positions
from discrete.minimize import minimize

from conftest import perturbed

PAIRS = [("lbfgs", "lbfgs-jit"), ("cg", "cg-jit")]


@pytest.mark.parametrize("python, compiled", PAIRS)
@pytest.mark.parametrize("start", ["sphere", "perturbed"])
def test_same_first_steps(python, compiled, start):
    """The first iterates of the Python loop and of its compiled twin agree to round-off,
    with the same number of energy evaluations (the same line-search trials)."""
    mesh = geodesic_shell(92)
    e = ShellEnergy(mesh, ElasticConstants(150.0, 2.0))
    x0 = initial_positions(mesh) if start == "sphere" else perturbed(mesh, 0.05, seed=3)
    iterates = []
    rp = minimize(e, x0, method=python, max_iterations=6,
                  callback=lambda it, x, f, g: iterates.append((x.copy(), f, e.evaluations)))
    assert len(iterates) == 6 and rp.reason == "max_iterations"
    for k in range(1, 7):
        rc = minimize(e, x0, method=compiled, max_iterations=k)
        assert rc.iterations == k and rc.reason == "max_iterations"
        xk, fk, _ = iterates[k - 1]
        # a step of ~1e-2 L0 per iteration: disagreement at the 1e-12 level is round-off
        assert np.max(np.abs(rc.x.ravel() - xk)) <= 1e-12 * mesh.R, k
        assert rc.energy == pytest.approx(fk, rel=1e-12, abs=1e-12)
        # moving at all: the iterates are not the start
        assert np.max(np.abs(xk - x0.ravel())) > 1e-6 * mesh.L0
    rc6 = minimize(e, x0, method=compiled, max_iterations=6)
    assert rc6.evaluations == rp.evaluations
