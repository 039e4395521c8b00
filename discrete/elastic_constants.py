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
* :func:`hinge_curvature_forms`: every hinge's bending energy, to leading order in the
  curvature, as a quadratic form of the local curvature tensor in the meridian frame about
  a rest site; :func:`ring_bending_moduli` sums them over rings of polar angle into the
  lattice's local, direction-dependent bending moduli. The geodesic lattice is not a
  uniform triangular lattice: near a five-fold vertex it bends more easily along the
  meridians than around them, at every N (the distortion of the triangulation is set by
  the angle from the vertex, not by the bond length).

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
from .mesh import DEFAULT_L0, ShellMesh, geodesic_shell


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


# ---------------------------------------------------------------- local bending moduli
#: kappa / C_b of the uniform triangular lattice (the lattice mapping)
LATTICE_KAPPA_PER_CB = math.sqrt(3.0) / 2.0


def _plane_slopes(p: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Slopes (H, 2) of the planes z = c + g . p through three points p (H, 3, 2), z (H, 3)."""
    A = np.concatenate([np.ones(p.shape[:2] + (1,)), p], axis=2)
    return np.linalg.solve(A, z[..., None])[:, 1:, 0]


def curvature_forms(corners: np.ndarray, normal: np.ndarray, s_dir: np.ndarray) -> np.ndarray:
    """Leading-order bending energy of hinges as quadratic forms of the curvature tensor.

    Each hinge (a, b, c, d) (shared edge a-b, tips c and d) is unfolded isometrically into
    the plane and lifted onto the surface ``z = (1/2) p . K p`` of constant curvature tensor
    K; the two triangles' normals then differ by the difference of their planes' slopes,
    linear in K, so that ``1 - n1 . n2 = k . M k + O(K^4 a^4)`` with
    ``k = (k_ss, k_pp, k_sp)``, the components of K in the frame (s, p = normal x s).

    Parameters
    ----------
    corners : (H, 4, 3) array
        Reference positions of a, b, c, d (sigma).
    normal : (H, 3) array
        Unit surface normal at each hinge.
    s_dir : (H, 3) array
        A tangent direction at each hinge, the frame's s axis (need not be unit or exactly
        tangent: it is projected).

    Returns
    -------
    (H, 3, 3) array
        M (sigma^2): the hinge's bending energy is ``C_b k . M k`` (eps) for curvatures k in
        1/sigma.
    """
    X = np.asarray(corners, dtype=float)
    n = np.asarray(normal, dtype=float)
    ab = X[:, 1] - X[:, 0]
    l = np.linalg.norm(ab, axis=1)

    def unfold(tip: int, side: float) -> np.ndarray:
        ac = np.linalg.norm(X[:, tip] - X[:, 0], axis=1)
        bc = np.linalg.norm(X[:, tip] - X[:, 1], axis=1)
        along = (ac**2 - bc**2 + l**2) / (2 * l)
        return np.stack([along, side * np.sqrt(np.maximum(ac**2 - along**2, 0.0))], axis=1)

    P = np.stack([np.zeros((len(l), 2)), np.stack([l, np.zeros_like(l)], 1), unfold(2, 1.0), unfold(3, -1.0)], 1)
    P -= 0.5 * P[:, 1][:, None, :]                       # origin at the edge's midpoint
    ex = ab / l[:, None]
    ey = np.cross(n, ex)
    ey *= np.sign(np.einsum("ij,ij->i", X[:, 2] - 0.5 * (X[:, 0] + X[:, 1]), ey))[:, None]  # toward c
    s = np.stack([np.einsum("ij,ij->i", s_dir, ex), np.einsum("ij,ij->i", s_dir, ey)], 1)
    s /= np.linalg.norm(s, axis=1)[:, None]
    frame = np.stack([s, np.stack([-s[:, 1], s[:, 0]], 1)], 1)          # rows: s, p in the unfolded plane
    Q = np.einsum("hkj,hij->hki", P, frame)                             # corners in (s, p)
    basis = (np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [0.0, 1.0]]),
             np.array([[0.0, 1.0], [1.0, 0.0]]))
    G = np.empty((len(l), 2, 3))
    for j, K in enumerate(basis):
        z = 0.5 * np.einsum("hki,ij,hkj->hk", Q, K, Q)
        G[:, :, j] = _plane_slopes(Q[:, [0, 1, 2]], z[:, [0, 1, 2]]) - _plane_slopes(Q[:, [0, 1, 3]], z[:, [0, 1, 3]])
    return 0.5 * np.einsum("hai,haj->hij", G, G)


@dataclass(frozen=True)
class HingeForms:
    """The hinges of a resting geodesic shell as curvature forms (:func:`curvature_forms`).

    Attributes
    ----------
    polar_angle : (E,) array
        Polar angle (rad) of each hinge's edge midpoint from the rest site.
    forms : (E, 3, 3) array
        M (sigma^2) in the meridian frame: s along the meridian away from the site, p
        around the axis.
    R : float
        Reference radius (sigma).
    rest_on : str
    """

    polar_angle: np.ndarray
    forms: np.ndarray
    R: float
    rest_on: str

    def energy(self, k_ss: np.ndarray, k_pp: np.ndarray, k_sp: np.ndarray | float = 0.0) -> np.ndarray:
        """Bending energy per C_b of every hinge (E,) at curvatures (1/sigma) given per hinge."""
        n = len(self.polar_angle)
        k = np.stack([np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in (k_ss, k_pp, k_sp)], axis=-1)
        return np.einsum("hi,hij,hj->h", k, self.forms, k)


def _meridian_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Radial normal, unit meridian direction s (away from the bottom pole) and polar angle
    from the bottom pole (rad) at ``points`` (n, 3), relative to the sphere's centre."""
    normal = points / np.linalg.norm(points, axis=1)[:, None]
    up = np.array([0.0, 0.0, 1.0])
    s_dir = up - (normal @ up)[:, None] * normal
    s_dir /= np.linalg.norm(s_dir, axis=1)[:, None]
    theta = np.arctan2(np.hypot(points[:, 0], points[:, 1]), -points[:, 2])
    return normal, s_dir, theta


def hinge_curvature_forms(mesh: ShellMesh, rest_on: str = "five-fold") -> HingeForms:
    """:func:`curvature_forms` of every hinge of ``mesh`` resting on ``rest_on``.

    The frame's normal is the reference sphere's radial direction at the edge midpoint, s
    points along the meridian away from the rest site.
    """
    from .sites import resting_positions

    x = resting_positions(mesh, rest_on)
    X = x[np.asarray(mesh.hinge_vertices)] - x.mean(axis=0)
    normal, s_dir, theta = _meridian_frame(0.5 * (X[:, 0] + X[:, 1]))
    return HingeForms(theta, curvature_forms(X, normal, s_dir), float(mesh.R), rest_on)


def bond_meridian_directions(mesh: ShellMesh, rest_on: str = "five-fold") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every bond's direction in the meridian frame about the rest site.

    Returns
    -------
    polar_angle : (E,) array
        Polar angle (rad) of the bond's midpoint from the rest site.
    t_s, t_p : (E,) arrays
        Components of the bond's unit tangent-plane direction along the meridian and around
        the axis (``t_s^2 + t_p^2 = 1``): under a local deformation with principal stretches
        ``lambda_s, lambda_p`` the bond's strain is ``sqrt(t_s^2 lambda_s^2 + t_p^2
        lambda_p^2) - 1``.
    """
    from .sites import resting_positions

    x = resting_positions(mesh, rest_on)
    x = x - x.mean(axis=0)
    e = np.asarray(mesh.edges)
    normal, s_dir, theta = _meridian_frame(0.5 * (x[e[:, 0]] + x[e[:, 1]]))
    t = x[e[:, 1]] - x[e[:, 0]]
    t_s = np.einsum("ij,ij->i", t, s_dir)
    t_p = np.einsum("ij,ij->i", t, np.cross(normal, s_dir))
    n = np.hypot(t_s, t_p)
    return theta, t_s / n, t_p / n


def _ring_edges(edges_deg) -> np.ndarray:
    """Validated ring boundaries (degrees): at least two, increasing, within [0, 180]."""
    edges = np.asarray(edges_deg, dtype=float)
    if edges.ndim != 1 or len(edges) < 2 or not np.all(np.isfinite(edges)) or np.any(np.diff(edges) <= 0) \
            or edges[0] < 0 or edges[-1] > 180:
        raise ParameterError(f"edges_deg must be at least two increasing angles within [0, 180] degrees; "
                             f"got {list(edges_deg)}")
    return edges


def ring_bending_moduli(N: int, rest_on: str = "five-fold",
                        edges_deg: tuple = tuple(range(0, 64, 4)), L0: float = DEFAULT_L0) -> list[dict]:
    """The lattice's local bending moduli in rings of polar angle about the rest site.

    The hinges' forms summed over a ring and divided by its reference area give the
    energy density ``C_b k . M k`` of a curvature k uniform over the ring (in the rotating
    meridian frame). Returned relative to the uniform lattice (``kappa = sqrt(3) C_b / 2``,
    cross coefficient ``-kappa / 3``, i.e. ``kappa_G = -4 kappa / 3``):

    * ``kappa_ss``: meridional bending, density ``kappa_ss/2 k_ss^2`` (what a circular rim
      about the site costs);
    * ``kappa_pp``: circumferential bending;
    * ``kappa_sp_cross``: the coefficient of ``k_ss k_pp`` over ``-kappa / 3``.

    Parameters
    ----------
    N : int
        Bead number, 10 * 3**k + 2.
    rest_on : str
        Rest site (:data:`discrete.sites.REST_SITES`).
    edges_deg : sequence of float
        The rings' bounding polar angles (degrees), increasing, within [0, 180].
    """
    edges = _ring_edges(edges_deg)
    h = hinge_curvature_forms(geodesic_shell(N, L0), rest_on)
    edges = np.deg2rad(edges)
    rows = []
    k0 = LATTICE_KAPPA_PER_CB
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = (h.polar_angle >= lo) & (h.polar_angle < hi)
        area = 2 * math.pi * h.R**2 * (math.cos(lo) - math.cos(hi))
        M = h.forms[inside].sum(axis=0) / area
        rows.append({"N": int(N), "rest_on": rest_on, "theta_lo_deg": math.degrees(lo),
                     "theta_hi_deg": math.degrees(hi), "hinges": int(inside.sum()),
                     "kappa_ss": float(2 * M[0, 0] / k0), "kappa_pp": float(2 * M[1, 1] / k0),
                     "kappa_sp_cross": float(2 * M[0, 1] / (-k0 / 3))})
    return rows


def ring_stretching_moduli(N: int, rest_on: str = "five-fold",
                           edges_deg: tuple = tuple(range(0, 64, 4)), L0: float = DEFAULT_L0) -> list[dict]:
    """The lattice's local stretching moduli in rings of polar angle about the rest site.

    Each bond's energy ``C_s/2 eps_b^2`` under a uniform small strain (e_ss, e_pp) of the
    ring is ``C_s/2 (t_s^2 e_ss + t_p^2 e_pp)^2``
    (:func:`bond_meridian_directions`). Summed over the ring and divided by its reference
    area, it gives ``C_ss``, ``C_pp`` and the cross coefficient ``C_sp``. Returned relative to
    the uniform lattice of the lattice mapping: ``Yh / (1 - nu^2) = 9 C_s / (4 sqrt(3) L0^2)``
    for ``C_ss`` and ``C_pp``, and nu times that for ``C_sp``.

    Parameters
    ----------
    N, rest_on, edges_deg, L0
        As :func:`ring_bending_moduli`.

    Returns
    -------
    list of dict
        One row per ring: N, rest_on, theta_lo_deg, theta_hi_deg, bonds, ``stretch_ss``,
        ``stretch_pp``, ``stretch_sp_cross``.
    """
    edges = _ring_edges(edges_deg)
    mesh = geodesic_shell(N, L0)
    theta, t_s, t_p = bond_meridian_directions(mesh, rest_on)
    c11 = 9.0 / (4.0 * math.sqrt(3.0) * mesh.L0 ** 2)     # per C_s
    rows = []
    for lo, hi in zip(np.deg2rad(edges[:-1]), np.deg2rad(edges[1:])):
        inside = (theta >= lo) & (theta < hi)
        area = 2 * math.pi * mesh.R**2 * (math.cos(lo) - math.cos(hi))
        a, b = t_s[inside] ** 2, t_p[inside] ** 2
        rows.append({"N": int(N), "rest_on": rest_on, "theta_lo_deg": math.degrees(lo),
                     "theta_hi_deg": math.degrees(hi), "bonds": int(inside.sum()),
                     "stretch_ss": float((a * a).sum() / area / c11), "stretch_pp": float((b * b).sum() / area / c11),
                     "stretch_sp_cross": float((a * b).sum() / area / (c11 / 3.0))})
    return rows
