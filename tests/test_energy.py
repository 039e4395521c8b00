"""Energies and gradients of the discrete model (docs/model.md)."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from adhesion_common.potential import WALL_PREFACTOR, Z_MIN, wall_curvature_per_bead, wall_energy_per_bead, wall_force_per_bead
from discrete.energy import (
    ElasticConstants,
    ShellEnergy,
    adhesion_energy,
    adhesion_gradient,
    bending_energy,
    bending_gradient,
    stretching_energy,
    stretching_gradient,
)
from discrete.hessian_fd import finite_difference_hessian
from discrete.mesh import geodesic_shell, initial_positions

from conftest import perturbed

TERMS = {
    "stretching": (lambda x, m: stretching_energy(x, m.edges, m.rest_lengths, 150.0),
                   lambda x, m: stretching_gradient(x, m.edges, m.rest_lengths, 150.0)),
    "bending": (lambda x, m: bending_energy(x, m.faces, m.hinges, 2.0),
                lambda x, m: bending_gradient(x, m.faces, m.hinges, 2.0)),
    "adhesion": (lambda x, m: adhesion_energy(x), lambda x, m: adhesion_gradient(x)),
}


@pytest.mark.parametrize("term", TERMS)
@pytest.mark.parametrize("seed", [0, 1])
def test_gradient_equals_central_differences(small_mesh, term, seed):
    E, G = TERMS[term]
    m = small_mesh
    x = perturbed(m, amplitude=0.05, seed=seed)
    g = G(x, m)
    rng = np.random.default_rng(100 + seed)
    h = 1e-6
    for _ in range(3):  # random directions
        v = rng.standard_normal(x.shape)
        fd = (E(x + h * v, m) - E(x - h * v, m)) / (2 * h)
        assert np.sum(g * v) == pytest.approx(fd, rel=1e-6, abs=1e-7 * np.abs(g).sum())
    for i in rng.choice(x.size, 5, replace=False):  # single coordinates
        e = np.zeros(x.size)
        e[i] = h
        e = e.reshape(x.shape)
        fd = (E(x + e, m) - E(x - e, m)) / (2 * h)
        assert g.ravel()[i] == pytest.approx(fd, rel=1e-5, abs=1e-6 * np.abs(g).max())


def _rigid(x, seed, full=True):
    rng = np.random.default_rng(seed)
    if full:
        R = Rotation.random(random_state=seed).as_matrix()
        t = rng.standard_normal(3)
    else:  # the symmetries of the wall: rotation about z, translation in x, y
        R = Rotation.from_euler("z", rng.uniform(0, 2 * np.pi)).as_matrix()
        t = np.r_[rng.standard_normal(2), 0.0]
    c = x.mean(axis=0)
    return (x - c) @ R.T + c + t


@pytest.mark.parametrize("seed", [3, 4])
def test_invariances(mesh92, seed):
    m = mesh92
    x = perturbed(m, amplitude=0.05, seed=seed)
    y = _rigid(x, seed)
    assert stretching_energy(y, m.edges, m.rest_lengths, 150) == pytest.approx(
        stretching_energy(x, m.edges, m.rest_lengths, 150), rel=1e-10)
    assert bending_energy(y, m.faces, m.hinges, 2) == pytest.approx(bending_energy(x, m.faces, m.hinges, 2), rel=1e-10)
    z = _rigid(x, seed, full=False)
    assert adhesion_energy(z) == pytest.approx(adhesion_energy(x), rel=1e-12)
    # and the wall is not invariant under a tilt or a vertical shift
    assert abs(adhesion_energy(x + [0, 0, 0.1]) - adhesion_energy(x)) > 1e-3


def test_sphere_is_stress_free(small_mesh):
    x = initial_positions(small_mesh)
    assert stretching_energy(x, small_mesh.edges, small_mesh.rest_lengths, 1e3) == pytest.approx(0.0, abs=1e-24)
    assert np.abs(stretching_gradient(x, small_mesh.edges, small_mesh.rest_lengths, 1e3)).max() < 1e-9


def test_wall_potential_minimum():
    assert Z_MIN == pytest.approx(2 ** (2 / 9))
    assert wall_energy_per_bead(Z_MIN) == pytest.approx(-1.0, rel=1e-14)
    assert wall_force_per_bead(Z_MIN) == pytest.approx(0.0, abs=1e-13)
    z = np.linspace(0.8, 5, 2001)
    assert np.all(wall_energy_per_bead(z) >= -1.0 - 1e-14)
    h = 1e-5
    assert wall_curvature_per_bead(1.3) == pytest.approx(
        (wall_force_per_bead(1.3 + h) - wall_force_per_bead(1.3 - h)) / (2 * h), rel=1e-7)
    assert wall_energy_per_bead(0.0) == np.inf and wall_energy_per_bead(-1.0) == np.inf
    assert WALL_PREFACTOR == pytest.approx(2 ** (8 / 3) / 3)


def test_sphere_bending_energy_converges_to_lattice_limit():
    """Sum of (1 - n.n) over the triangulated sphere converges under refinement (successive
    differences shrink geometrically) to within 1 % of 4 pi / sqrt(3) = 4 pi (2 kappa +
    kappa_G) with kappa = sqrt(3) C_b / 2 and the lattice's kappa_G = -4 kappa / 3; the
    small excess is the non-uniformity of the projected geodesic lattice. The thin-plate
    thin-shell Gaussian modulus (kappa_bar = -2 kappa / 3) would give 8 pi / sqrt(3)."""
    Ns = [272, 812, 2432, 7292, 21872]
    E = []
    for N in Ns:
        m = geodesic_shell(N)
        E.append(bending_energy(m.positions, m.faces, m.hinges, 1.0))
    d = np.diff(E)
    assert np.all(d < 0)
    ratios = d[1:] / d[:-1]
    assert np.all((ratios > 0.05) & (ratios < 0.7))
    q = ratios[-1]
    limit = E[-1] + d[-1] * q / (1 - q)  # geometric (Richardson-type) extrapolation
    assert limit == pytest.approx(4 * np.pi / np.sqrt(3), rel=0.01)
    assert abs(limit - 8 * np.pi / np.sqrt(3)) > 0.4 * limit


@pytest.mark.parametrize("orientation", ["around", "along"])
def test_cylinder_bending_gives_seung_nelson_rigidity(orientation):
    """A triangular lattice rolled into a cylinder of radius rho stores
    (kappa / 2) / rho^2 per unit area with kappa = sqrt(3) C_b / 2 (docs/mapping.md), whichever
    lattice direction runs around the cylinder."""
    from discrete.elastic_constants import cylinder_rigidity

    assert cylinder_rigidity(orientation, a=0.1, rho=3.0) == pytest.approx(np.sqrt(3) / 2, rel=0.01)


def test_energy_object_matches_terms_and_flags_wall(mesh92):
    m = mesh92
    c = ElasticConstants(150, 2)
    e = ShellEnergy(m, c, backend="numpy")
    x = perturbed(m, amplitude=0.05)
    E, g = e.value_and_gradient(x.ravel())
    assert E == pytest.approx(e.terms(x).E_tot, rel=1e-13)
    assert g.shape == (3 * m.N,)
    y = x.copy()
    y[5, 2] = -0.01
    E2, _ = e.value_and_gradient(y.ravel())
    assert E2 == np.inf


def test_fd_hessian_matches_directional_derivative(mesh92):
    m = mesh92
    e = ShellEnergy(m, ElasticConstants(150, 2), backend="numpy")
    x = perturbed(m, amplitude=0.05, seed=7).ravel()
    H = finite_difference_hessian(e, x)
    assert abs(H - H.T).max() == 0.0
    rng = np.random.default_rng(8)
    h = 1e-6
    for _ in range(3):
        v = rng.standard_normal(x.size)
        hv = (e.value_and_gradient(x + h * v)[1] - e.value_and_gradient(x - h * v)[1]) / (2 * h)
        assert np.abs(H @ v - hv).max() < 1e-6 * np.abs(hv).max()


@pytest.mark.parametrize("bad", [dict(Cs=-1, Cb=1), dict(Cs=1, Cb=float("nan")), dict(Cs=0, Cb=1),
                                 dict(Cs=float("inf"), Cb=1), dict(Cs="x", Cb=1)])
def test_invalid_constants(bad):
    from adhesion_common.errors import ParameterError

    with pytest.raises(ParameterError, match="Cs|Cb"):
        ElasticConstants(**bad)
