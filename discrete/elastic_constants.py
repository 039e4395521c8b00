"""Elastic constants of the bead-spring lattice, measured from its own energy (docs/model.md).

The lattice mapping of docs/mapping.md (Seung and Nelson) is the small-strain, small-curvature limit of a
uniform triangular lattice. These functions measure what the discrete energy of
:mod:`discrete.energy` actually gives, so that the continuum model can be fed either the
formula or the measurement (:mod:`adhesion_common.mapping`, mapping ``"measured"``):

* :func:`flat_patch_moduli`: two-dimensional Young's modulus ``Yh``, Poisson ratio ``nu``
  and bulk modulus ``B`` from small uniform and uniaxial stretches of a flat triangular
  patch, the transverse strain relaxed (minimized) in the uniaxial test. Expected
  ``Yh = 2 C_s / (sqrt(3) a^2)``, ``nu = 1/3``, ``B = sqrt(3) C_s / (2 a^2)``.
* :func:`sphere_bulk_modulus`: ``B`` of the geodesic sphere itself, from a uniform
  inflation (every bond strains alike), on its actual bond lengths and reference area.
* :func:`cylinder_rigidity`: ``kappa`` from a flat patch rolled into a cylinder, with a
  lattice direction around the cylinder (``"around"``) or along its axis (``"along"``).
  Expected ``sqrt(3) C_b / 2``.
* :func:`sphere_mode_rigidity`: ``kappa`` of the geodesic sphere from the bending energy
  of an axisymmetric radial mode ``R (1 + a P_l(cos theta))``, against the continuum
  ``int kappa/2 (2H)^2 dA`` of the same surface (the Gaussian term is topological).
* :func:`sphere_gaussian_modulus`: ``kappa_G`` from the undeformed sphere,
  ``E_b = 4 pi (2 kappa + kappa_G)`` (Helfrich energy of a sphere with zero spontaneous
  curvature); known to be ``-4 kappa / 3`` for this bending energy, not the thin-plate
  ``-(1 - nu) kappa = -2 kappa / 3``.

All energies are per unit C_s or C_b (the energy is linear in both), lengths in sigma.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.special import eval_legendre

from adhesion_common.errors import ParameterError, check_int_range, check_positive_finite

from .energy import bending_energy, hinge_bending_energies, stretching_energy
from .mesh import DEFAULT_L0, geodesic_shell


# ---------------------------------------------------------------- flat lattice
def triangular_patch(n: int, a: float) -> tuple[np.ndarray, np.ndarray]:
    """Flat triangular lattice of n x n points with spacing ``a`` (sigma) and its triangles.

    Returns
    -------
    points : (n*n, 2) array
        Rows of points along x, successive rows shifted by a/2 and spaced a sqrt(3)/2.
    triangles : (2 (n-1)^2, 3) int array
    """
    n = check_int_range("n", n, 4)
    a = check_positive_finite("a", a)
    j, i = np.divmod(np.arange(n * n), n)
    pts = np.stack([i * a + (j % 2) * a / 2, j * a * math.sqrt(3) / 2], axis=1)
    tris = []
    for jj in range(n - 1):
        for ii in range(n - 1):
            p, q = jj * n + ii, (jj + 1) * n + ii
            if jj % 2 == 0:
                tris += [(p, p + 1, q), (p + 1, q + 1, q)]
            else:
                tris += [(p, p + 1, q + 1), (p, q + 1, q)]
    return pts, np.array(tris, dtype=np.int64)


def _edges_of(tris: np.ndarray) -> np.ndarray:
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def _interior_hinges(tris: np.ndarray) -> np.ndarray:
    """Pairs of triangles sharing an edge, (n_hinges, 2)."""
    he = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    face = np.tile(np.arange(len(tris)), 3)
    key = {tuple(e): f for e, f in zip(he.tolist(), face.tolist())}
    pairs = [(f, key[(b, a)]) for (a, b), f in zip(he.tolist(), face.tolist()) if (b, a) in key and a < b]
    return np.array(pairs, dtype=np.int64)


@dataclass(frozen=True)
class FlatModuli:
    """In-plane moduli of the flat lattice per unit C_s.

    Attributes
    ----------
    Yh : float
        Two-dimensional Young's modulus (C_s/sigma^2).
    nu : float
        Poisson ratio.
    B : float
        Two-dimensional bulk modulus (C_s/sigma^2): energy density 2 B e^2 under a uniform
        strain e.
    a : float
        Lattice spacing (sigma).
    strain : float
        Amplitude of the applied strains.
    interior_force : float
        Largest force on an interior bead of the affinely stretched patch, relative to a
        single bond's force: ~0 because the lattice is a Bravais lattice (no internal
        relaxation beyond the affine one).
    """

    Yh: float
    nu: float
    B: float
    a: float
    strain: float
    interior_force: float

    def as_dict(self) -> dict:
        return asdict(self)


def flat_patch_moduli(a: float = DEFAULT_L0, strain: float = 1e-4, n: int = 12) -> FlatModuli:
    """Measure Yh, nu and B of the flat spring lattice (docs/model.md stretching energy, C_s = 1).

    The energy density is the stretching energy of the bonds at the interior beads (half
    of every bond to each end) over their barycentric area. Uniform stretch e gives
    ``2 B e^2``; a uniaxial stretch e_x with the transverse strain e_y minimized gives
    ``Yh e_x^2 / 2`` and ``nu = -e_y / e_x``. Second derivatives by central differences
    at ``+-strain``.
    """
    a = check_positive_finite("a", a)
    strain = check_positive_finite("strain", strain)
    pts, tris = triangular_patch(n, a)
    edges = _edges_of(tris)
    rest = np.linalg.norm(pts[edges[:, 1]] - pts[edges[:, 0]], axis=1)
    lo, hi = pts.min(axis=0) + 1.5 * a, pts.max(axis=0) - 1.5 * a
    interior = np.all((pts > lo) & (pts < hi), axis=1)
    e1, e2 = pts[tris[:, 1]] - pts[tris[:, 0]], pts[tris[:, 2]] - pts[tris[:, 0]]
    area_tri = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    area_v = np.bincount(tris.ravel(), np.repeat(area_tri / 3.0, 3), len(pts))
    area = float(area_v[interior].sum())
    x3 = np.zeros((len(pts), 3))

    def density(ex: float, ey: float) -> float:
        x3[:, 0] = pts[:, 0] * (1.0 + ex)
        x3[:, 1] = pts[:, 1] * (1.0 + ey)
        s = (np.linalg.norm(x3[edges[:, 1]] - x3[edges[:, 0]], axis=1) - rest) / rest
        e_bond = 0.5 * s * s
        e_v = 0.5 * (np.bincount(edges[:, 0], e_bond, len(pts)) + np.bincount(edges[:, 1], e_bond, len(pts)))
        return float(e_v[interior].sum()) / area

    e = strain
    B = (density(e, e) + density(-e, -e) - 2 * density(0.0, 0.0)) / (e * e) / 4.0

    def relaxed(ex: float) -> tuple[float, float]:
        r = minimize_scalar(lambda ey: density(ex, ey), bracket=(-ex, 0.0), tol=1e-12)
        return float(r.fun), float(r.x)

    fp, eyp = relaxed(e)
    fm, eym = relaxed(-e)
    Yh = (fp + fm - 2 * density(0.0, 0.0)) / (e * e)
    nu = -0.5 * (eyp - eym) / e
    # force balance of the affine state: interior beads feel no net force
    x3[:, 0], x3[:, 1] = pts[:, 0] * (1 + e), pts[:, 1]
    from .energy import stretching_gradient

    g = stretching_gradient(x3, edges, rest, 1.0)
    bond_force = e / a
    return FlatModuli(Yh=Yh, nu=nu, B=B, a=a, strain=e,
                      interior_force=float(np.abs(g[interior]).max() / bond_force))


def cylinder_rigidity(orientation: str = "around", a: float = DEFAULT_L0, rho: float = 3.0,
                      n: int = 40) -> float:
    """Bending rigidity kappa / C_b of the lattice rolled into a cylinder of radius ``rho``.

    A flat patch of spacing ``a`` is wrapped isometrically onto the cylinder; the hinge
    energies of interior faces (away from the boundary) give the energy per area,
    ``kappa / (2 rho^2)``. ``orientation`` says whether a lattice (bond) direction runs
    around the cylinder (``"around"``) or along its axis (``"along"``).
    """
    if orientation not in ("around", "along"):
        raise ParameterError(f"orientation must be 'around' or 'along', got {orientation!r}")
    a = check_positive_finite("a", a)
    rho = check_positive_finite("rho", rho)
    pts, tris = triangular_patch(n, a)
    axis = 0 if orientation == "around" else 1
    u, v = pts[:, axis], pts[:, 1 - axis]
    x = np.stack([rho * np.sin(u / rho), v, rho * np.cos(u / rho)], axis=1)
    nrm = np.cross(x[tris[:, 1]] - x[tris[:, 0]], x[tris[:, 2]] - x[tris[:, 0]])
    out = np.einsum("ij,ij->i", nrm, x[tris].mean(axis=1) * [1, 0, 1]) < 0
    tris = tris.copy()
    tris[out] = tris[out][:, [0, 2, 1]]  # outward normals
    pairs = _interior_hinges(tris)
    centre = pts[tris].mean(axis=1)
    lo, hi = pts.min(axis=0) + 3 * a, pts.max(axis=0) - 3 * a
    inside = np.all((centre > lo) & (centre < hi), axis=1)
    e_h = hinge_bending_energies(x, tris, pairs, 1.0)
    e_f = 0.5 * (np.bincount(pairs[:, 0], e_h, len(tris)) + np.bincount(pairs[:, 1], e_h, len(tris)))
    per_area = e_f[inside].sum() / (inside.sum() * math.sqrt(3) / 4 * a * a)
    return float(2.0 * per_area * rho * rho)


# ---------------------------------------------------------------- geodesic sphere
def sphere_bulk_modulus(N: int, L0: float = DEFAULT_L0, strain: float = 1e-4) -> float:
    """Bulk modulus B / C_s (1/sigma^2) of the geodesic sphere from a uniform inflation.

    ``E_s(R (1 + e)) = 2 B e^2 * 4 pi R^2`` with the sphere's actual bonds and the reference
    area 4 pi R^2 of the continuum model; second derivative by central differences.
    """
    m = geodesic_shell(N, L0)
    x = np.asarray(m.positions)

    def E(e: float) -> float:
        return stretching_energy(x * (1.0 + e), m.edges, m.rest_lengths, 1.0)

    d2 = (E(strain) + E(-strain) - 2 * E(0.0)) / (strain * strain)
    return float(d2 / (4.0 * 4.0 * math.pi * m.R**2))


def _revolution_bending(R: float, l: int, amp: float, n_theta: int = 4001) -> float:
    """int 1/2 (k1 + k2)^2 dA of the surface r(theta) = R (1 + amp P_l(cos theta))."""
    th = np.linspace(0.0, math.pi, n_theta)
    c, s = np.cos(th), np.sin(th)
    P = eval_legendre(l, c)
    # derivatives of P_l(cos th) in th, from dP/dx and d2P/dx2 of the Legendre ODE
    with np.errstate(divide="ignore", invalid="ignore"):
        dPx = np.where(np.abs(s) > 1e-12, l * (eval_legendre(l - 1, c) - c * P) / (s * s + 1e-300),
                       np.sign(c) ** (l + 1) * l * (l + 1) / 2.0)
    d2Px = np.where(np.abs(s) > 1e-12, (2 * c * dPx - l * (l + 1) * P) / (1 - c * c + 1e-300),
                    np.sign(c) ** l * (l - 1) * l * (l + 1) * (l + 2) / 8.0)
    r = R * (1 + amp * P)
    dr = R * amp * (-s * dPx)
    d2r = R * amp * (s * s * d2Px - c * dPx)
    rho, z = r * s, -r * c
    drho, dz = dr * s + r * c, -dr * c + r * s
    d2rho = d2r * s + 2 * dr * c - r * s
    d2z = -d2r * c + 2 * dr * s + r * c
    sp = np.sqrt(drho**2 + dz**2)
    k1 = (drho * d2z - dz * d2rho) / sp**3
    with np.errstate(divide="ignore", invalid="ignore"):
        k2 = np.where(rho > 1e-12 * R, dz / (rho * sp), k1)
    f = 0.5 * (k1 + k2) ** 2 * 2 * math.pi * rho * sp
    from scipy.integrate import simpson

    return float(simpson(f, x=th))


def sphere_mode_rigidity(N: int, l: int = 2, amplitude: float = 1e-2, L0: float = DEFAULT_L0) -> float:
    """Bending rigidity kappa / C_b of the geodesic sphere from an axisymmetric mode.

    Every bead is moved radially to ``R (1 + a P_l(cos theta))`` (theta from the axis
    through the bottom five-fold vertex); the second difference in ``a`` of the discrete
    E_b is divided by that of the continuum ``int 1/2 (2H)^2 dA`` of the same surface.
    """
    l = check_int_range("l", l, 2)
    m = geodesic_shell(N, L0)
    x = np.asarray(m.positions)
    R = m.R
    rr = np.linalg.norm(x, axis=1)
    ct = -x[:, 2] / rr  # theta measured from the bottom pole (vertex 0)
    P = eval_legendre(l, ct)

    def Eb(a: float) -> float:
        return bending_energy(x * (1 + a * P)[:, None], m.faces, m.hinges, 1.0)

    a = amplitude
    d_disc = Eb(a) + Eb(-a) - 2 * Eb(0.0)
    d_cont = _revolution_bending(R, l, a) + _revolution_bending(R, l, -a) - 2 * _revolution_bending(R, l, 0.0)
    return float(d_disc / d_cont)


def sphere_gaussian_modulus(N: int, kappa: float, L0: float = DEFAULT_L0) -> float:
    """kappa_G / C_b from the undeformed sphere: E_b / (4 pi) - 2 kappa (kappa per C_b)."""
    m = geodesic_shell(N, L0)
    return float(bending_energy(np.asarray(m.positions), m.faces, m.hinges, 1.0) / (4 * math.pi) - 2 * kappa)


@dataclass(frozen=True)
class MeasuredConstants:
    """Measured continuum constants of the discrete lattice with N beads.

    Coefficients per unit of the discrete constants: ``Yh = yh_factor C_s / L0^2``,
    ``kappa = kappa_factor C_b``, ``kappa_G = gauss_ratio kappa``; ``nu`` dimensionless.
    ``details`` holds every individual measurement.
    """

    N: int
    yh_factor: float
    nu: float
    kappa_factor: float
    gauss_ratio: float
    details: dict

    def as_dict(self) -> dict:
        return asdict(self)


@lru_cache(maxsize=16)
def measure_constants(N: int, L0: float = DEFAULT_L0) -> MeasuredConstants:
    """All measurements for the geodesic shell with N beads (cached; about a second).

    The ``measured`` mapping takes nu from the flat patch, ``Yh = 2 B (1 - nu)`` with B
    from the inflation of the actual sphere (its bond lengths and area), kappa from the
    l = 2 mode of the sphere, and kappa_G from the sphere's bending energy with that kappa.
    """
    flat = flat_patch_moduli(L0)
    B = sphere_bulk_modulus(N, L0)
    nu = flat.nu
    Yh = 2.0 * B * (1.0 - nu)
    k_around = cylinder_rigidity("around", L0)
    k_along = cylinder_rigidity("along", L0)
    k_l2 = sphere_mode_rigidity(N, 2, L0=L0)
    k_l3 = sphere_mode_rigidity(N, 3, L0=L0)
    kG = sphere_gaussian_modulus(N, k_l2, L0)
    m = geodesic_shell(N, L0)
    bl = np.asarray(m.rest_lengths)
    details = {
        "flat_Yh_per_Cs_L0^-2": flat.Yh * L0 * L0, "flat_nu": flat.nu, "flat_B_per_Cs_L0^-2": flat.B * L0 * L0,
        "sphere_B_per_Cs_L0^-2": B * L0 * L0, "cylinder_kappa_around": k_around,
        "cylinder_kappa_along": k_along, "sphere_kappa_l2": k_l2, "sphere_kappa_l3": k_l3,
        "sphere_E_b_per_Cb": bending_energy(np.asarray(m.positions), m.faces, m.hinges, 1.0),
        "kappa_G_per_Cb": kG, "bond_length_rel_std": float(bl.std() / bl.mean()),
        "area_per_bead_over_lattice": float(4 * math.pi * m.R**2 / N / (math.sqrt(3) / 2 * L0 * L0)),
    }
    return MeasuredConstants(N=int(N), yh_factor=Yh * L0 * L0, nu=nu, kappa_factor=k_l2,
                             gauss_ratio=kG / k_l2, details=details)
