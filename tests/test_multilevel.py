"""The multilevel start on the sqrt(3) hierarchy: prolongation and the minimized states."""
from __future__ import annotations

import numpy as np
import pytest

from adhesion_common.errors import ParameterError
from adhesion_common.geodesic import geodesic_radius
from discrete.energy import ElasticConstants, ShellEnergy
from discrete.mesh import geodesic_shell, initial_positions
from discrete.minimize import minimize
from discrete.multilevel import multilevel_minimize, prolong
from studies.continuum_limit import code_units, rescaled_spec


def _same_radius(N_fine: int, coarse) -> object:
    return geodesic_shell(N_fine, coarse.R / geodesic_radius(N_fine, 1.0))


def test_prolongation_of_a_similarity_is_exact() -> None:
    """The reference sphere of level k, rotated, scaled and moved, prolongs to the same
    image of the sphere of level k + 1 (same R): the new beads keep their place relative
    to their face, in units of its size."""
    coarse = geodesic_shell(92, 0.1)
    fine = _same_radius(272, coarse)
    rng = np.random.default_rng(0)
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    t = np.array([0.3, -1.0, 2.0])
    y = prolong(1.1 * coarse.positions @ Q.T + t, coarse, fine)
    np.testing.assert_allclose(y, 1.1 * fine.positions @ Q.T + t, atol=1e-12)
    assert np.array_equal(y[:92], 1.1 * coarse.positions @ Q.T + t)
    # a smooth non-uniform map (an ellipsoid, strains differing by 0.15) moves the new
    # beads as it moves the sphere's, up to the map's anisotropy times the beads' height
    # above their faces, ~ L0^2 / R
    S = np.array([1.0, 1.05, 0.9])
    y2 = prolong(coarse.positions * S, coarse, fine)
    err = np.linalg.norm(y2 - fine.positions * S, axis=1).max()
    assert err < 2 * 0.15 * fine.L0 ** 2 / fine.R


def test_prolongation_refuses_mismatched_levels() -> None:
    coarse = geodesic_shell(92, 0.1)
    with pytest.raises(ParameterError, match="consecutive levels"):
        prolong(coarse.positions, coarse, geodesic_shell(272, 0.1))  # same L0: another R
    with pytest.raises(ParameterError, match="consecutive levels"):
        prolong(coarse.positions, coarse, _same_radius(812, coarse))
    with pytest.raises(ParameterError, match="beads"):
        prolong(coarse.positions[:-1], coarse, _same_radius(272, coarse))
    with pytest.raises(ParameterError, match="at least one level"):
        multilevel_minimize([], coarse.positions)


@pytest.mark.parametrize("method", ["lbfgs-jit", "lbfgs-polish"])
def test_multilevel_reaches_the_state_from_the_sphere(method: str) -> None:
    """At fixed R, (150, 9) referred to N = 812: solving N = 92, prolonging and refining on
    N = 272 ends in the state that lbfgs-jit reaches on N = 272 from the sphere."""
    energies = []
    for N in (92, 272):
        spec = rescaled_spec(N, 150.0, 9.0)
        energies.append(ShellEnergy(geodesic_shell(N, spec.L0), ElasticConstants(*code_units(spec))))
    res, levels = multilevel_minimize(energies, initial_positions(energies[0].mesh), method=method)
    ref = minimize(energies[1], initial_positions(energies[1].mesh), method="lbfgs-jit")
    assert [lv["N"] for lv in levels] == [92, 272] and all(lv["converged"] for lv in levels)
    assert res.converged and res.grad_max <= 1e-7 and ref.converged
    assert res.energy == pytest.approx(ref.energy, rel=1e-9)
    assert levels[-1]["E_tot"] == res.energy
