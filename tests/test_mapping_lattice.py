"""The discrete-to-continuum mapping returns the lattice's own constants, measured independently.

The continuum constants are measured from the discrete energy functions themselves,
independently of :mod:`adhesion_common.mapping`:

* bending rigidity kappa: a triangular lattice rolled into a cylinder of radius rho
  stores (kappa / 2) / rho^2 per unit area;
* 2-D Young's modulus Y h and Poisson ratio nu: a flat patch under small homogeneous
  strains (e_x, e_y) stores w = Yh / (2 (1 - nu^2)) (e_x^2 + e_y^2 + 2 nu e_x e_y) per
  unit area (an affine strain is an equilibrium of a Bravais lattice of central springs);
* thickness h from kappa = Y h^3 / (12 (1 - nu^2)), and Y = Yh / h.

Tolerances are 1 % or tighter, so a mapping 5 % off fails.
"""
from __future__ import annotations

import numpy as np
import pytest

from adhesion_common.mapping import discrete_to_continuum
from discrete.elastic_constants import cylinder_rigidity, triangular_patch
from discrete.energy import stretching_energy

CS, CB, L0 = 150.0, 2.0, 0.1


def _edges_by_faces(tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique edges (E, 2) and how many triangles share each (1 on the boundary, else 2)."""
    e = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    edges, count = np.unique(e, axis=0, return_counts=True)
    return edges, count


def measured_kappa(Cb: float, a: float, axis: int) -> float:
    """kappa (eps) of the lattice (spacing ``a``) rolled into a cylinder of radius 30 a, with
    a bond direction around the cylinder (axis 0) or along it (axis 1); the discreteness
    correction is O((a / rho)^2) ~ 1e-3 (discrete.elastic_constants.cylinder_rigidity)."""
    return Cb * cylinder_rigidity("around" if axis == 0 else "along", a=a, rho=30.0 * a)


def strain_energy_density(Cs: float, a: float, ex: float, ey: float, n: int = 8) -> float:
    """Stretching energy per unit area (eps/sigma^2) of a flat patch under the affine
    strain diag(ex, ey); each triangle owns half of each of its bonds, so boundary bonds
    count half and the density is that of the infinite lattice."""
    pts, tris = triangular_patch(n, a)
    edges, count = _edges_by_faces(tris)
    rest = np.linalg.norm(pts[edges[:, 1]] - pts[edges[:, 0]], axis=1)
    x = np.column_stack([pts[:, 0] * (1 + ex), pts[:, 1] * (1 + ey), np.zeros(len(pts))])
    inner, outer = count == 2, count == 1
    E = (stretching_energy(x, edges[inner], rest[inner], Cs)
         + 0.5 * stretching_energy(x, edges[outer], rest[outer], Cs))
    return E / (len(tris) * np.sqrt(3) / 4 * a * a)


def measured_plane_constants(Cs: float, a: float, h: float = 1e-4) -> tuple[float, float, float]:
    """(Yh, nu, C22 / C11) from central second differences of the strain energy density."""
    w = lambda ex, ey: strain_energy_density(Cs, a, ex, ey)  # noqa: E731
    C11 = (w(h, 0) - 2 * w(0, 0) + w(-h, 0)) / h**2
    C22 = (w(0, h) - 2 * w(0, 0) + w(0, -h)) / h**2
    C12 = (w(h, h) - w(h, -h) - w(-h, h) + w(-h, -h)) / (4 * h * h)
    nu = C12 / C11
    return C11 * (1 - nu * nu), nu, C22 / C11


@pytest.mark.parametrize("axis", [0, 1])
def test_kappa_is_the_cylinder_rigidity(axis):
    """Whichever lattice direction runs around the cylinder."""
    kappa = measured_kappa(CB, L0, axis)
    assert discrete_to_continuum(CS, CB, L0).kappa == pytest.approx(kappa, rel=0.01)
    assert kappa == pytest.approx(np.sqrt(3) / 2 * CB, rel=0.01)  # the closed form of docs/mapping.md


def test_plane_constants_of_a_stretched_patch():
    Yh, nu, iso = measured_plane_constants(CS, L0)
    c = discrete_to_continuum(CS, CB, L0)
    assert iso == pytest.approx(1.0, rel=1e-4)  # the lattice is isotropic in the plane
    assert c.Yh == pytest.approx(Yh, rel=1e-4)
    assert c.nu == pytest.approx(nu, rel=1e-4)
    assert nu == pytest.approx(1.0 / 3.0, rel=1e-4)


@pytest.mark.parametrize("Cs, Cb, L0", [(150.0, 2.0, 0.1), (900.0, 3.0, 0.1), (40.0, 20.0, 0.25)])
def test_thickness_and_young_modulus_follow_from_the_lattice(Cs, Cb, L0):
    kappa = measured_kappa(Cb, L0, axis=0)
    Yh, nu, _ = measured_plane_constants(Cs, L0)
    h = np.sqrt(12 * (1 - nu * nu) * kappa / Yh)
    c = discrete_to_continuum(Cs, Cb, L0)
    assert c.h == pytest.approx(h, rel=0.01)
    assert c.Y == pytest.approx(Yh / h, rel=0.01)
    assert c.kappa == pytest.approx(kappa, rel=0.01)
    assert c.Y * c.h**3 / (12 * (1 - c.nu**2)) == pytest.approx(c.kappa, rel=1e-12)


# ------------------------------------------------------------- hinges as curvature forms
def _flat_patch_hinges(n: int = 14, a: float = 0.1):
    """Corners (a, b, c, d) of the interior hinges of a flat patch, with their midpoints."""
    from discrete.elastic_constants import _interior_hinges

    pts, tris = triangular_patch(n, a)
    x = np.column_stack([pts, np.zeros(len(pts))])
    corners = []
    for f, g in _interior_hinges(tris):
        shared = [v for v in tris[f] if v in tris[g]]
        c = [v for v in tris[f] if v not in shared][0]
        d = [v for v in tris[g] if v not in shared][0]
        corners.append(x[[shared[0], shared[1], c, d]])
    corners = np.array(corners)
    return corners, 0.5 * (corners[:, 0] + corners[:, 1]), pts, a


@pytest.mark.parametrize("phi", [0.0, 0.4, np.pi / 6, 1.3])
def test_curvature_forms_of_the_uniform_lattice_are_isotropic(phi):
    """Summed over a flat patch, the hinges' curvature forms give, in every frame, the
    cylinder rigidity measured by wrapping the patch (an independent computation from exact
    hinge energies), and the lattice's Gaussian modulus -4 kappa/3 through the cross and
    twist coefficients."""
    from discrete.elastic_constants import curvature_forms

    corners, mid, pts, a = _flat_patch_hinges()
    normal = np.tile([0.0, 0.0, 1.0], (len(corners), 1))
    s_dir = np.tile([np.cos(phi), np.sin(phi), 0.0], (len(corners), 1))
    forms = curvature_forms(corners, normal, s_dir)
    # the lattice's density: each of the three bond directions once per a^2/(2 sqrt 3) of area
    edge = corners[:, 1] - corners[:, 0]
    direction = np.round(np.degrees(np.arctan2(edge[:, 1], edge[:, 0])) % 180.0 / 60.0).astype(int) % 3
    M = sum(forms[direction == j].mean(axis=0) for j in range(3)) / 3 / (a * a / (2 * np.sqrt(3)))
    kappa = cylinder_rigidity("around")
    assert 2 * M[0, 0] == pytest.approx(kappa, rel=0.03)
    assert 2 * M[1, 1] == pytest.approx(kappa, rel=0.03)
    assert M[0, 0] == pytest.approx(M[1, 1], rel=1e-9)
    assert 2 * M[0, 1] == pytest.approx(-kappa / 3, rel=0.03)   # kappa + kappa_G
    assert M[2, 2] == pytest.approx(4 * kappa / 3, rel=0.03)    # -kappa_G (twist)
    assert abs(M[0, 2]) < 1e-9 * M[0, 0] and abs(M[1, 2]) < 1e-9 * M[0, 0]


def test_curvature_forms_converge_to_the_sphere_bending_energy():
    """The forms at the sphere's own curvature 1/R sum to the exact bending energy of the
    geodesic sphere, with an error falling under refinement."""
    from discrete.elastic_constants import hinge_curvature_forms
    from discrete.energy import bending_energy
    from discrete.mesh import geodesic_shell

    errors = []
    for N in (92, 272, 812, 2432):
        mesh = geodesic_shell(N)
        h = hinge_curvature_forms(mesh, "five-fold")
        exact = bending_energy(np.asarray(mesh.positions), mesh.faces, mesh.hinges, 1.0)
        errors.append(abs(h.energy(1 / h.R, 1 / h.R).sum() / exact - 1))
    assert errors[-1] < 0.005
    assert all(b < a / 2 for a, b in zip(errors, errors[1:]))


def test_ring_moduli_reject_bad_rings():
    from adhesion_common.errors import ParameterError
    from discrete.elastic_constants import ring_bending_moduli

    for bad in ((0.0,), (0.0, 10.0, 5.0), (-1.0, 10.0), (0.0, 200.0), (0.0, float("nan"))):
        with pytest.raises(ParameterError, match="edges_deg"):
            ring_bending_moduli(92, "five-fold", bad)


def test_the_lattice_around_a_five_fold_vertex_bends_more_easily_along_meridians():
    """The geodesic triangulation's distortion is set by the angle from the vertex, not by
    the bond length: in a ring 8-32 degrees about a five-fold vertex the meridional modulus
    stays below the circumferential one, by a margin that does not shrink from N = 2432 to
    7292."""
    from discrete.elastic_constants import ring_bending_moduli

    five = [ring_bending_moduli(N, "five-fold", (8.0, 32.0))[0] for N in (2432, 7292)]
    gaps = [r["kappa_pp"] - r["kappa_ss"] for r in five]
    assert min(gaps) > 0.1
    assert abs(gaps[1] - gaps[0]) < 0.5 * gaps[0]


def test_ring_stretching_moduli_sum_to_a_uniform_dilation():
    """Under a uniform dilation every bond strains alike, so the rings' stretching moduli,
    weighted by area, must give back one bond's energy per bond: an identity of the
    aggregation and of the bonds' meridian directions (t_s^2 + t_p^2 = 1)."""
    import math

    from discrete.elastic_constants import ring_stretching_moduli
    from discrete.mesh import geodesic_shell

    N = 272
    mesh = geodesic_shell(N)
    edges = tuple(np.linspace(0.0, 180.0, 13))
    rows = ring_stretching_moduli(N, "five-fold", edges)
    c11 = 9.0 / (4.0 * math.sqrt(3.0) * mesh.L0**2)
    total = 0.0
    for r in rows:
        lo, hi = math.radians(r["theta_lo_deg"]), math.radians(r["theta_hi_deg"])
        area = 2 * math.pi * mesh.R**2 * (math.cos(lo) - math.cos(hi))
        total += area * c11 * (r["stretch_ss"] + r["stretch_pp"] + 2 * r["stretch_sp_cross"] / 3)
    assert total == pytest.approx(len(mesh.edges), rel=1e-12)
    assert sum(r["bonds"] for r in rows) == len(mesh.edges)
