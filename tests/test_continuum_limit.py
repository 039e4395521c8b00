"""The continuum-limit rescaling keeps the shell's continuum constants and its energies
per reference area fixed while the lattice is refined at fixed R."""
from __future__ import annotations

import numpy as np
import pytest

from adhesion_common.mapping import discrete_to_continuum
from studies.continuum_limit import rescaled_spec, rescaling_exponents, sphere_energies_per_area

NS = (812, 2432, 7292)


@pytest.mark.parametrize("mapping", ["lattice", "measured"])
def test_rescaling_keeps_continuum_constants(mapping):
    ref = discrete_to_continuum(900.0, 5.0, 0.1, N=812, R=rescaled_spec(812, 900.0, 5.0).R, mapping=mapping)
    for N in NS:
        s = rescaled_spec(N, 900.0, 5.0, mapping=mapping)
        c = discrete_to_continuum(s.Cs, s.Cb, s.L0, N=N, R=s.R, mapping=mapping)
        assert s.R == pytest.approx(ref.R, rel=1e-12)
        assert (c.Yh, c.kappa, c.h) == pytest.approx((ref.Yh, ref.kappa, ref.h), rel=1e-12)
        assert c.bead_density * s.eps == pytest.approx(ref.bead_density, rel=1e-12)


def test_rescaling_power_laws():
    s = [rescaled_spec(N, 900.0, 5.0) for N in NS]
    lnN = np.log(NS)
    for key, b in rescaling_exponents().items():
        v = np.array([getattr(x, key) for x in s])
        slope = np.polyfit(lnN, np.log(v), 1)[0]
        assert slope == pytest.approx(b, abs=0.01)  # exact up to the mesh's R(N) at fixed L0


def test_sphere_energies_per_area_are_fixed():
    """Bending energy of the sphere, stretching energy of a uniform inflation and the wall
    energy of the resting sphere, per reference area: the same within 0.3 % from N = 812
    to 7292, with successive changes shrinking (convergence of the lattice sums)."""
    E = [sphere_energies_per_area(rescaled_spec(N, 900.0, 5.0)) for N in NS]
    for k in ("E_b", "E_s_inflated", "W"):
        v = np.array([e[k] for e in E])
        assert np.all(np.abs(v / v[-1] - 1) < 3e-3), k
        d = np.abs(np.diff(v))
        assert d[1] < d[0], k
