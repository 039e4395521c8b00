"""One line search: the Python reference and the compiled one take the same steps.

Cases cover the accepted Wolfe point (long and short first trials), a bead hitting the
wall (infinite energy), too few evaluations (the fallback on the lowest point), and a
converged state where energy changes are at round-off (the rule that had drifted apart).
"""
from __future__ import annotations

import numpy as np
import pytest

from discrete.compiled_minimizers import line_search_compiled
from discrete.energy import ElasticConstants, ShellEnergy
from discrete.mesh import geodesic_shell, initial_positions
from discrete.minimize import minimize
from discrete.minimizer_base import wolfe_line_search


@pytest.fixture(scope="module")
def setting():
    mesh = geodesic_shell(92)
    e = ShellEnergy(mesh, ElasticConstants(150.0, 2.0))
    x0 = initial_positions(mesh).ravel()
    rng = np.random.default_rng(5)
    xr = x0 + 0.02 * mesh.L0 * rng.standard_normal(x0.size)
    xr[2::3] = np.maximum(xr[2::3], 0.9)
    xc = minimize(e, x0, method="lbfgs", gtol=1e-9).x.ravel()
    return mesh, e, {"sphere": x0, "rough": xr, "converged": xc}


@pytest.mark.parametrize("state", ["sphere", "rough", "converged"])
@pytest.mark.parametrize("alpha0, max_evals", [(1.0, 40), (1e-4, 40), (1e3, 40), (1.0, 1), (1.0, 2), (1e-3, 3)])
@pytest.mark.parametrize("c2", [0.9, 0.1])
def test_python_and_compiled_line_search_agree(setting, state, alpha0, max_evals, c2):
    mesh, e, xs = setting
    x = xs[state]
    f0, g0 = e.value_and_gradient(x)
    p = -g0 / max(float(np.abs(g0).max()), 1e-300) * mesh.L0  # moves the fastest bead by alpha L0
    py = wolfe_line_search(e.value_and_gradient, x, f0, g0, p, alpha0, 1e-4, c2, max_evals)
    jit = line_search_compiled(e.kernel, x, f0, g0, p, alpha0, 1e-4, c2, max_evals)
    assert (py is None) == (jit is None)
    if py is not None:
        assert jit[0] == pytest.approx(py[0], rel=1e-12)
        assert jit[1] == pytest.approx(py[1], rel=1e-13, abs=1e-13)
        assert np.allclose(jit[2], py[2], rtol=1e-10, atol=1e-12)


def test_fallback_at_round_off_is_the_same(setting):
    # at a converged state the energy change of a step is at round-off: with one evaluation
    # the strong Wolfe test may not pass, and both searches must fall back alike (a step
    # only on a real decrease)
    mesh, e, xs = setting
    x = xs["converged"]
    f0, g0 = e.value_and_gradient(x)
    p = -g0
    for alpha0 in (1e-3, 1.0, 30.0):
        py = wolfe_line_search(e.value_and_gradient, x, f0, g0, p, alpha0, 1e-4, 0.1, 1)
        jit = line_search_compiled(e.kernel, x, f0, g0, p, alpha0, 1e-4, 0.1, 1)
        assert (py is None) == (jit is None)
        if py is not None:
            assert py[0] == jit[0] == alpha0
            assert py[1] <= f0 + 1e-11 * (abs(f0) + 1.0)
