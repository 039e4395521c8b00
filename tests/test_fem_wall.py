"""The FEM's adhesion is the shared per-bead wall potential smeared with the bead density.

For a rigid sphere of radius R whose bottom is at height z_b, the smeared adhesion energy
has a closed form: with z = z_b + R (1 - cos theta), dA = 2 pi R dz, so
``W_tot = 2 pi R rho [F(z_b + 2R) - F(z_b)]`` with F a primitive of the per-bead potential
W(z) = (2^(8/3)/3)(z^-12 - z^-3), and the force on a rigid translation is
``dW_tot/dz_b = 2 pi R rho [W(z_b + 2R) - W(z_b)]``. The FEM's quadrature reproduces both
to ~1e-10 at N = 812; a 1 % shift of the wall minimum (W(z) -> W(z / 1.01)) changes them by
more than 1 % at every height tested, including the minimum Z_MIN itself.
"""
from __future__ import annotations

import math

import pytest

from adhesion_common.potential import WALL_PREFACTOR, Z_MIN, wall_energy_per_bead
from fem_shell.shell_setup import ShellSetup


def wall_primitive(z: float) -> float:
    """A primitive of the per-bead wall energy (eps sigma), independent of the shared code."""
    return WALL_PREFACTOR * (-(z ** -11) / 11.0 + z ** -2 / 2.0)


@pytest.mark.parametrize("z_b", [0.8, Z_MIN, 1.2, 1.6])
def test_smeared_adhesion_of_a_rigid_sphere(z_b: float) -> None:
    setup = ShellSetup(N=812, Cs=900.0, Cb=50.0)
    model, m, c = setup.model(), setup.meridian(), setup.coefficients()
    R = setup.R
    rho = setup.continuum().bead_density
    assert c.adhesion == pytest.approx(rho, rel=1e-15)           # eps = 1
    assert rho == pytest.approx(setup.N / (4.0 * math.pi * R * R), rel=1e-15)
    u = m.reference_state(z_b)
    a = model.assemble(u, c, order=1, apply_bc=False)
    energy = 2.0 * math.pi * R * rho * (wall_primitive(z_b + 2.0 * R) - wall_primitive(z_b))
    assert a.parts["W"] == pytest.approx(energy, rel=1e-7)
    # no other term acts on a rigid translation of the reference sphere
    z_dofs = [m.dof(i, 1) for i in range(len(m.nodal(u)))]
    force = 2.0 * math.pi * R * rho * (wall_energy_per_bead(z_b + 2.0 * R) - wall_energy_per_bead(z_b))
    assert float(a.grad[z_dofs].sum()) == pytest.approx(force, rel=1e-7)
