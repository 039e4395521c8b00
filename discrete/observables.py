"""Observables of the discrete shell (SPEC 1.4) and the regime label (SPEC 1.5).

Every function is a pure, vectorized function of the bead positions ``x`` ((N, 3)
array, sigma) and, where needed, of the mesh connectivity; energies are in eps. The
definitions, tolerances and their justification are documented in
``docs/observables.md``; the short version:

* shape: the inertia (gyration) tensor of the beads and the asphericities
  Gamma1, Delta, S built from its eigenvalues;
* contact: the shared rule of :mod:`adhesion_common.contact` (a point is in contact
  when ``z - z_c <= 0.1 L0``, ``z_c`` the lowest bead height), applied to the beads
  (``n_contact``) and to the piecewise-linear surface (the *contact region*, whose
  area and radial moments give d, r and the contact-ring width without the bead
  quantization);
* axis: the vertical line through the centre of the contact footprint, so the
  indentation lengths stay meaningful when the shell has rolled off its pole;
* bending strip: the hinges carrying excess bending energy relative to the same
  hinge of the reference sphere; its radial spread is w, its angular Fourier
  spectrum gives the polygon order of anisotropic states;
* regime: from dimensionless comparisons (H2 against H1, the bottom curvature against
  1/R, the height of a second fold against the effective thickness h, the angular
  modulation of the strip energy against the mesh's own modulation).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from adhesion_common.contact import CONTACT_TOLERANCE_IN_L0, contact_tolerance, in_contact
from adhesion_common.mapping import effective_thickness
from adhesion_common.potential import wall_energy_per_bead

from .energy import hinge_bending_energies, stretching_energy
from .mesh import ShellMesh

#: keys of :meth:`Observables.as_dict`, in this order (the result.json contract)
OBSERVABLE_KEYS = ("Gamma1", "Delta", "S", "E_s", "E_b", "W", "E_tot", "H1", "H2", "H", "r", "d", "w",
                   "n_contact", "self_intersecting", "min_height", "regime", "polygon_order")
#: the regime labels of SPEC 1.5
REGIMES = ("small", "disk", "isotropic", "anisotropic", "multi")

# Classification thresholds (dimensionless; see docs/observables.md, "Regime label").
#: the bottom is inverted when the pole is nearer the mirror-inverted position (H2 = H1)
#: than the flattened one (H2 = 0)
INVERSION_RATIO = 0.5
#: the bottom is flat (a disk) when its mean curvature is below this fraction of 1/R,
#: i.e. nearer the flat value 0 than the sphere's 1/R
FLATNESS_RATIO = 0.5
#: anisotropic when an angular Fourier mode m >= 2 of the bending-strip energy exceeds
#: this fraction of the mean (an isotropic ring on the mesh shows about 0.1 at m = 5)
ANISOTROPY_THRESHOLD = 0.2
#: highest angular mode examined for the polygon order
MAX_POLYGON_ORDER = 12
#: a second inversion must rise above the pole by this many effective thicknesses h
MULTI_PROMINENCE_IN_H = 1.0
#: height band (in L0) whose footprint centroid is the contact centre
CENTRE_BAND_IN_L0 = 0.5


# ---------------------------------------------------------------- shape
def inertia_tensor(x: np.ndarray) -> np.ndarray:
    """Inertia (gyration) tensor of the beads, SPEC 1.4 (sigma^2).

    ``I_ab = 1/(2 N^2) sum_i sum_j (r_ia - r_ja)(r_ib - r_jb)``, evaluated in O(N) by
    the identity ``I = 1/N sum_i (r_i - r_mean)(r_i - r_mean)^T`` (the double sum
    expands into ``2 N sum_i r_i r_i^T - 2 (sum_i r_i)(sum_j r_j)^T``).

    Parameters
    ----------
    x : (N, 3) array
        Bead positions (sigma).

    Returns
    -------
    (3, 3) array
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    d = x - x.mean(axis=0)
    return d.T @ d / len(x)


def asphericities(x: np.ndarray) -> tuple[float, float, float]:
    """Shape measures of SPEC 1.4 from the eigenvalues l1 <= l2 <= l3 of the inertia tensor.

    Returns
    -------
    Gamma1 : float
        l1 / l3 (1 for an isotropic shape).
    Delta : float
        ``(l1^2 + l2^2 + l3^2 - (l1 l2 + l2 l3 + l3 l1)) / (l1 + l2 + l3)^2`` (0..1).
    S : float
        ``(l1 - lm)(l2 - lm)(l3 - lm) / (2 lm^3)`` (-1/8..1; negative = oblate).
    """
    l1, l2, l3 = np.linalg.eigvalsh(inertia_tensor(x))
    s = l1 + l2 + l3
    lm = s / 3.0
    gamma1 = l1 / l3
    delta = (l1 * l1 + l2 * l2 + l3 * l3 - (l1 * l2 + l2 * l3 + l3 * l1)) / (s * s)
    S = (l1 - lm) * (l2 - lm) * (l3 - lm) / (2.0 * lm**3)
    return float(gamma1), float(delta), float(S)


# ---------------------------------------------------------------- contact region
@dataclass(frozen=True)
class ContactRegion:
    """The part of the piecewise-linear surface within the contact tolerance of the plane.

    All lengths in sigma, measured in the x-y plane (the substrate plane).

    Attributes
    ----------
    z_c : float
        Contact plane height (lowest bead).
    tolerance : float
        Contact tolerance (sigma).
    mask : (N,) bool array
        Beads in contact.
    area : float
        Projected area of the contact region (sigma^2).
    centre : (2,) array
        The contact centre (x, y), see :func:`contact_centre`.
    rho2 : float
        Area mean of the squared distance from the centre (sigma^2).
    outer, inner : float
        Radii of the annulus with the same area and mean squared radius:
        ``outer^2 = rho2 + area/(2 pi)``, ``inner^2 = rho2 - area/(2 pi)`` (exact for
        an annulus or a disk, inner = 0 for a disk).
    ring_radius : float
        Root-mean-square distance from the centre of the outer ring of the region: the
        clipped pieces farther out than half the farthest one (sigma). Equal to
        ``sqrt(rho2)`` unless there is a separate contact near the centre.
    """

    z_c: float
    tolerance: float
    mask: np.ndarray = field(repr=False)
    area: float
    centre: np.ndarray
    rho2: float
    outer: float
    inner: float
    ring_radius: float

    @property
    def n_contact(self) -> int:
        return int(self.mask.sum())

    @property
    def mid_radius(self) -> float:
        """Root-mean-square radius of the region (the radius of a thin ring)."""
        return math.sqrt(max(self.rho2, 0.0))


def _tri_moments(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Area, first moment and polar second moment about the origin of 2-D triangles.

    ``a, b, c`` are (M, 2) corner arrays. Uses the exact integrals over a triangle:
    ``int p dA = A (a + b + c)/3`` and ``int |p|^2 dA = A/12 (|a|^2 + |b|^2 + |c|^2 + |a + b + c|^2)``.
    """
    u, v = b - a, c - a
    area = 0.5 * np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
    s = a + b + c
    m1 = area[:, None] * s / 3.0
    m2 = area / 12.0 * ((a * a).sum(1) + (b * b).sum(1) + (c * c).sum(1) + (s * s).sum(1))
    return area, m1, m2


def _clipped_moments_per_face(x: np.ndarray, faces: np.ndarray, level: float
                              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per triangle: projected area (F,), first moment (F, 2) and polar second moment
    about the origin (F,) of its part below height ``level``."""
    z = x[:, 2]
    s = z[faces] - level                       # (F, 3), <= 0 below the cut
    below = s <= 0.0
    nb = below.sum(axis=1)
    p = x[faces][:, :, :2]                     # projected corners (F, 3, 2)
    area = np.zeros(len(faces))
    m1 = np.zeros((len(faces), 2))
    m2 = np.zeros(len(faces))
    full = nb == 3
    if full.any():
        a_, m1_, m2_ = _tri_moments(p[full, 0], p[full, 1], p[full, 2])
        area[full], m1[full], m2[full] = a_, m1_, m2_
    part = (nb == 1) | (nb == 2)
    if part.any():
        sp, pp, bp = s[part], p[part], below[part]
        # the lone vertex: the only one below (nb = 1) or the only one above (nb = 2)
        lone_is_below = bp.sum(1) == 1
        lone = np.where(lone_is_below, np.argmax(bp, axis=1), np.argmin(bp, axis=1))
        i1, i2 = (lone + 1) % 3, (lone + 2) % 3
        r = np.arange(len(sp))
        s0, s1, s2 = sp[r, lone], sp[r, i1], sp[r, i2]
        p0, p1, p2 = pp[r, lone], pp[r, i1], pp[r, i2]
        q1 = p0 + (p1 - p0) * (s0 / (s0 - s1))[:, None]   # where the edges cross the cut
        q2 = p0 + (p2 - p0) * (s0 / (s0 - s2))[:, None]
        ta, tm1, tm2 = _tri_moments(p0, q1, q2)          # the corner triangle at the lone vertex
        fa, fm1, fm2 = _tri_moments(p0, p1, p2)
        # below-part = corner triangle (lone below) or whole minus corner (lone above)
        area[part] = np.where(lone_is_below, ta, fa - ta)
        m1[part] = np.where(lone_is_below[:, None], tm1, fm1 - tm1)
        m2[part] = np.where(lone_is_below, tm2, fm2 - tm2)
    return area, m1, m2


def _clipped_moments(x: np.ndarray, faces: np.ndarray, level: float) -> tuple[float, np.ndarray, float]:
    """Projected area, first moment and polar second moment (about the origin) of the
    part of the piecewise-linear surface below height ``level``."""
    area, m1, m2 = _clipped_moments_per_face(x, faces, level)
    return float(area.sum()), m1.sum(axis=0), float(m2.sum())


def contact_centre(x: np.ndarray, faces: np.ndarray, L0: float,
                   band_factor: float = CENTRE_BAND_IN_L0) -> np.ndarray:
    """Centre (x, y) of the contact footprint, sigma: the area centroid of the surface
    within ``band_factor * L0`` of the contact plane.

    The axis needs the centre of the footprint, not its extent. The band is wider than
    the contact tolerance so that it averages over the lattice roughness of a fold
    (beads straddle the fold line at heights up to ~slope * L0/2) and over a contact set
    of only a few beads; for an axisymmetric shape every band has the same centroid.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    A, m1, _ = _clipped_moments(x, faces, float(x[:, 2].min()) + band_factor * L0)
    if A > 0.0:
        return m1 / A
    return x[int(np.argmin(x[:, 2])), :2].copy()   # a single bead touches: point contact


def contact_region(x: np.ndarray, faces: np.ndarray, L0: float,
                   tolerance_factor: float = CONTACT_TOLERANCE_IN_L0,
                   centre: np.ndarray | None = None) -> ContactRegion:
    """Contact beads and the contact region of the piecewise-linear surface.

    The region is ``{p on the surface : z(p) - z_c <= tol}`` with z interpolated
    linearly on each triangle (exact clipping of every triangle by the plane
    ``z = z_c + tol``), projected onto the substrate plane. Unlike bead counts its
    area and moments change continuously with the shape and the tolerance.

    Parameters
    ----------
    x : (N, 3) array
        Bead positions (sigma).
    faces : (F, 3) int array
    L0 : float
        Mean bond length (sigma).
    tolerance_factor : float
        Contact tolerance in units of L0 (default: the shared rule, 0.1).
    centre : (2,) array, optional
        Centre for the radial moments; default :func:`contact_centre`.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    tol = contact_tolerance(L0, tolerance_factor)
    z = x[:, 2]
    z_c = float(z.min())
    mask = in_contact(z, tol)
    if centre is None:
        centre = contact_centre(x, faces, L0)
    centre = np.asarray(centre, dtype=float)
    fa, fm1, fm2 = _clipped_moments_per_face(x, faces, z_c + tol)
    A, m1, m2 = float(fa.sum()), fm1.sum(axis=0), float(fm2.sum())
    # second moment about the centre: |p - c|^2 = |p|^2 - 2 c.p + |c|^2
    rho2 = (m2 - 2.0 * centre @ m1) / A + centre @ centre if A > 0.0 else 0.0
    # the outer ring: pieces farther out than half the farthest piece, so that a second
    # contact near the centre (a second inversion touching down) does not pull r inwards
    ring_rho2 = rho2
    touched = fa > 0.0
    if touched.any():
        pc = fm1[touched] / fa[touched, None] - centre
        dist = np.hypot(pc[:, 0], pc[:, 1])
        outer_group = dist > 0.5 * dist.max()
        if outer_group.any():
            ga, gm1, gm2 = fa[touched][outer_group], fm1[touched][outer_group], fm2[touched][outer_group]
            ring_rho2 = float((gm2.sum() - 2.0 * centre @ gm1.sum(axis=0)) / ga.sum() + centre @ centre)
    half = A / (2.0 * math.pi)
    outer = math.sqrt(max(rho2 + half, 0.0))
    inner = math.sqrt(max(rho2 - half, 0.0))
    return ContactRegion(z_c=z_c, tolerance=tol, mask=mask, area=A, centre=centre, rho2=max(rho2, 0.0),
                         outer=outer, inner=inner, ring_radius=math.sqrt(max(ring_rho2, 0.0)))


# ---------------------------------------------------------------- poles on the axis
def _vertex_face_incidence(faces: np.ndarray, n: int):
    from scipy.sparse import csr_matrix

    f = len(faces)
    return csr_matrix((np.ones(3 * f), (faces.ravel(), np.repeat(np.arange(f), 3))), shape=(n, f))


def _neighbourhood(faces: np.ndarray, n: int, face: int, rings: int = 2) -> np.ndarray:
    """Vertices within ``rings`` topological rings of the corners of ``face``."""
    inc = _vertex_face_incidence(faces, n)
    verts = np.unique(faces[face])
    for _ in range(rings):
        fs = np.unique(inc[verts].indices)
        verts = np.unique(faces[fs])
    return verts


def axis_crossings(x: np.ndarray, faces: np.ndarray, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the vertical line through ``centre`` (x, y) pierces the surface.

    Returns
    -------
    z : (M,) array
        Heights of the crossings (sigma), z linearly interpolated on each pierced
        triangle (sorted ascending; a line through an edge or vertex is reported
        once per triangle containing it, with equal heights).
    face : (M,) int array
        The pierced triangles, in the same order.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    u = x[faces][:, :, :2] - np.asarray(centre, dtype=float)[None, None, :]
    a, b, c = u[:, 0], u[:, 1], u[:, 2]
    # barycentric coordinates of the axis point (the origin of u) in the projected triangle
    l0 = b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0]
    l1 = c[:, 0] * a[:, 1] - c[:, 1] * a[:, 0]
    l2 = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    area2 = l0 + l1 + l2
    scale = np.abs(u).max(axis=(1, 2)) ** 2
    ok = np.abs(area2) > 1e-12 * scale          # skip triangles seen edge-on
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.stack([l0, l1, l2], axis=1) / area2[:, None]
    eps = 1e-10
    hit = ok & np.all(lam >= -eps, axis=1)
    fidx = np.flatnonzero(hit)
    zf = np.einsum("ij,ij->i", lam[fidx], x[faces[fidx], 2])
    order = np.argsort(zf)
    return zf[order], fidx[order]


def _quadric_fit(x: np.ndarray, verts: np.ndarray, centre: np.ndarray) -> tuple[float, float]:
    """Height and mean curvature at the axis of a least-squares height function through ``verts``.

    Fits ``z = a + b u + c v + d u^2 + e u v + f v^2 + g (u^2 + v^2)^2`` with
    (u, v) = (x, y) - centre. The isotropic quartic term absorbs the next order of a
    sphere's height function (rho^4 / 8R^3), so a spherical patch is fitted to ~1e-6
    sigma instead of ~1e-4. Returns ``(a, d + f)``: the height on the axis and the
    mean curvature of a near-horizontal patch (positive when it curves up, 1/R at the
    bottom of a sphere, 0 for a flat disk, negative for an inverted cap).
    """
    uv = x[verts, :2] - centre
    u, v = uv[:, 0], uv[:, 1]
    rr = u * u + v * v
    A = np.stack([np.ones_like(u), u, v, u * u, u * v, v * v, rr * rr], axis=1)
    coef, *_ = np.linalg.lstsq(A, x[verts, 2], rcond=None)
    return float(coef[0]), float(coef[3] + coef[5])


def _sphere_fit_height(x: np.ndarray, verts: np.ndarray, centre: np.ndarray, z_guess: float) -> float | None:
    """Height on the axis of the least-squares (algebraic) sphere through ``verts``.

    Solves ``|p|^2 = 2 c.p + k`` for the centre c and k = rho^2 - |c|^2; exact for
    points on a sphere at any mesh resolution. Of the two crossings of the axis the one
    nearer ``z_guess`` is returned; None if the fitted sphere misses the axis.
    """
    p = x[verts]
    A = np.column_stack([2.0 * p, np.ones(len(p))])
    sol, *_ = np.linalg.lstsq(A, (p * p).sum(axis=1), rcond=None)
    c, k = sol[:3], sol[3]
    disc = k + c @ c - float(np.sum((c[:2] - centre) ** 2))
    if not disc >= 0.0:
        return None
    roots = c[2] + np.array([-1.0, 1.0]) * math.sqrt(disc)
    return float(roots[np.argmin(np.abs(roots - z_guess))])


@dataclass(frozen=True)
class Poles:
    """The two points of the shell on the vertical axis through the contact centre.

    Attributes
    ----------
    z_pole : float
        Bottom pole height: the lowest crossing of the axis, linearly interpolated on
        the pierced triangle (sigma).
    z_top : float
        Top height: the highest crossing, refined by a sphere fitted to the beads of
        the pierced triangle and their neighbours (sigma).
    bottom_curvature : float
        Mean curvature of the quadric fitted around the bottom pole (1/sigma):
        ~1/R for a sphere, ~0 for a flat disk, negative for an inverted cap.
    bottom_face, top_face : int
        The pierced triangles.
    """

    z_pole: float
    z_top: float
    bottom_curvature: float
    bottom_face: int
    top_face: int


def poles(x: np.ndarray, faces: np.ndarray, centre: np.ndarray) -> Poles:
    """Bottom pole and top of the shell on the vertical axis through ``centre``.

    The bottom uses plain linear interpolation: it is bounded by the heights of the
    pierced triangle's corners, exact at a vertex (bead 0 of a pole-balanced shell) and
    on a flat disk, and cannot overshoot near the sharp fold of a small inversion. The
    top is smooth and nearly spherical, where linear interpolation would sit inside the
    surface by up to ~L0^2/(6R) (0.002 sigma at N = 812) depending on where the axis
    pierces; a sphere fitted to the beads around the pierced triangle removes that bias
    (exactly for a spherical top, at any resolution), which matters when comparing a
    rolled shell with a pole-balanced one.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    centre = np.asarray(centre, dtype=float)
    zs, fs = axis_crossings(x, faces, centre)
    n = len(x)
    if len(zs) == 0:  # cannot happen for a closed surface; fall back on the nearest beads
        rho = np.linalg.norm(x[:, :2] - centre, axis=1)
        near = np.argsort(rho)[: max(3, n // 50)]
        lo, hi = near[np.argmin(x[near, 2])], near[np.argmax(x[near, 2])]
        bottom_f = int(np.flatnonzero((faces == lo).any(1))[0])
        top_f = int(np.flatnonzero((faces == hi).any(1))[0])
        z_pole = float(x[lo, 2])
    else:
        bottom_f, top_f = int(fs[0]), int(fs[-1])
        z_pole = float(zs[0])
    z_lin = float(zs[-1]) if len(zs) else float(x[faces[top_f], 2].max())
    z_top = _sphere_fit_height(x, _neighbourhood(faces, n, top_f, rings=1), centre, z_lin)
    # guard the fit: it may not move the top by more than a fraction of a bond
    L = np.linalg.norm(x[faces[top_f]] - x[np.roll(faces[top_f], 1)], axis=1).max()
    if z_top is None or not abs(z_top - z_lin) <= 0.25 * L:
        z_top = z_lin
    _, kappa = _quadric_fit(x, _neighbourhood(faces, n, bottom_f), centre)
    return Poles(z_pole=z_pole, z_top=float(z_top), bottom_curvature=kappa, bottom_face=bottom_f, top_face=top_f)


def indentation_lengths(x: np.ndarray, R: float, faces: np.ndarray, L0: float,
                        band_factor: float = CENTRE_BAND_IN_L0,
                        centre: np.ndarray | None = None) -> tuple[float, float, float]:
    """Indentation lengths H1, H2, H of SPEC 1.4 (sigma).

    ``H1 = 2R - (z_top - z_c)``, ``H2 = z_pole - z_c``, ``H = H1 + H2``, with ``z_c`` the
    lowest bead height and the poles on the vertical axis through the contact centre
    (the centroid of the contact footprint, :func:`contact_centre`), see :func:`poles`.
    They do not involve the contact tolerance.

    Parameters
    ----------
    x : (N, 3) array
        Bead positions (sigma).
    R : float
        Radius of the reference sphere (sigma).
    faces : (F, 3) int array
    L0 : float
        Mean bond length (sigma).
    band_factor : float
        Height band (in L0) of the footprint whose centroid is the contact centre.
    centre : (2,) array, optional
        Axis position (x, y); default :func:`contact_centre`.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    z_c = float(x[:, 2].min())
    if centre is None:
        centre = contact_centre(x, faces, L0, band_factor)
    p = poles(x, faces, centre)
    H1 = 2.0 * R - (p.z_top - z_c)
    H2 = p.z_pole - z_c
    return float(H1), float(H2), float(H1 + H2)


# ---------------------------------------------------------------- per-bead / per-face fields
def per_bead_adhesion(x: np.ndarray) -> np.ndarray:
    """Wall energy of every bead (N,), eps (+inf for a bead at z <= 0)."""
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    return np.asarray(wall_energy_per_bead(x[:, 2]), dtype=float)


def per_face_bending(x: np.ndarray, mesh: ShellMesh, Cb: float) -> np.ndarray:
    """Bending energy per triangle (F,), eps: every hinge energy split half to each of its faces.

    The sum over faces equals E_b.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    e = hinge_bending_energies(x, mesh.faces, mesh.hinges, Cb)
    nf = len(mesh.faces)
    return 0.5 * (np.bincount(mesh.hinges[:, 0], weights=e, minlength=nf)
                  + np.bincount(mesh.hinges[:, 1], weights=e, minlength=nf))


def excess_hinge_bending(x: np.ndarray, mesh: ShellMesh, Cb: float) -> np.ndarray:
    """Bending energy of every hinge minus that of the same hinge in the reference sphere (E,), eps.

    The reference value is taken hinge by hinge because it varies by a factor ~2 over
    the mesh (the hinges near the five-fold vertices are sharper).
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    return (hinge_bending_energies(x, mesh.faces, mesh.hinges, Cb)
            - hinge_bending_energies(np.asarray(mesh.positions), mesh.faces, mesh.hinges, Cb))


# ---------------------------------------------------------------- self-intersection
def _segments_hit_triangles(p: np.ndarray, q: np.ndarray, v0: np.ndarray, v1: np.ndarray,
                            v2: np.ndarray) -> np.ndarray:
    """Vectorized Moller-Trumbore: does segment p-q cross triangle (v0, v1, v2)? (M,) bool."""
    e1, e2 = v1 - v0, v2 - v0
    d = q - p
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    scale = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1) * np.linalg.norm(d, axis=1)
    ok = np.abs(det) > 1e-12 * scale            # a segment parallel to the plane: no crossing
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        t = p - v0
        u = np.einsum("ij,ij->i", t, pv) * inv
        qv = np.cross(t, e1)
        v = np.einsum("ij,ij->i", d, qv) * inv
        s = np.einsum("ij,ij->i", e2, qv) * inv
        # rows with det = 0 hold inf/nan here; they are masked by ``ok``
        return ok & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & (s >= 0.0) & (s <= 1.0)


def self_intersecting(x: np.ndarray, faces: np.ndarray) -> bool:
    """True if two triangles that share no vertex intersect.

    Candidate pairs are triangles whose centroids lie within the sum of the two
    largest centroid-to-corner distances (a cKDTree query); pairs sharing a vertex are
    excluded (adjacent triangles always touch). Two triangles intersect when an edge of
    one crosses the other, so each pair is decided by six segment-triangle tests.
    Touching in measure-zero configurations (exactly coplanar contact) is not detected.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    faces = np.asarray(faces)
    tri = x[faces]
    cen = tri.mean(axis=1)
    rad = np.linalg.norm(tri - cen[:, None, :], axis=2).max(axis=1)
    pairs = cKDTree(cen).query_pairs(2.0 * float(rad.max()), output_type="ndarray")
    if len(pairs) == 0:
        return False
    i, j = pairs[:, 0], pairs[:, 1]
    # a sharper cut per pair than the global radius, then drop pairs sharing a vertex
    close = np.linalg.norm(cen[i] - cen[j], axis=1) <= rad[i] + rad[j]
    fi, fj = faces[i], faces[j]
    share = (fi[:, :, None] == fj[:, None, :]).any(axis=(1, 2))
    keep = close & ~share
    i, j = i[keep], j[keep]
    if len(i) == 0:
        return False
    for a, b in ((i, j), (j, i)):             # edges of a against triangle b
        ta, tb = tri[a], tri[b]
        for k in range(3):
            if _segments_hit_triangles(ta[:, k], ta[:, (k + 1) % 3], tb[:, 0], tb[:, 1], tb[:, 2]).any():
                return True
    return False


# ---------------------------------------------------------------- bending strip
@dataclass(frozen=True)
class BendingStrip:
    """Radial and angular distribution of the excess bending energy around the contact centre.

    Attributes
    ----------
    radius : float
        Excess-energy-weighted median radius (sigma).
    width : float
        Twice the weighted interquartile range of the radius (sigma): the full width
        of a uniform strip, robust against the long low tail of the distribution.
    fourier : (MAX_POLYGON_ORDER + 1,) array
        |sum_h e_h exp(i m phi_h)| / sum_h e_h for m = 0..MAX_POLYGON_ORDER (m = 0 is 1).
    energy : float
        Total positive excess bending energy in the strip region (eps).
    """

    radius: float
    width: float
    fourier: np.ndarray
    energy: float

    @property
    def dominant_mode(self) -> tuple[int, float]:
        """The mode m >= 2 of largest amplitude and that amplitude.

        Ties (m sharp peaks give equal amplitudes at m, 2m, ...) go to the lowest mode,
        the polygon's order; peaks of finite width favour it anyway.
        """
        a = self.fourier[2:]
        m = 2 + int(np.flatnonzero(a >= a.max() - 1e-9)[0])
        return m, float(self.fourier[m])


def angular_modes(phi: np.ndarray, weights: np.ndarray, max_order: int = MAX_POLYGON_ORDER) -> np.ndarray:
    """Normalized angular Fourier amplitudes of a weighted set of directions.

    ``A_m = |sum_k w_k exp(i m phi_k)| / sum_k w_k`` for m = 0..max_order (A_0 = 1). A
    uniform ring gives A_m = 0 for m >= 1; weight concentrated at m equally spaced
    angles gives A_m = A_2m = ... = 1; a fraction f of the weight so concentrated, the
    rest uniform, gives A_m = f.

    Parameters
    ----------
    phi : (M,) array
        Angles (rad).
    weights : (M,) array
        Non-negative weights (e.g. eps), not all zero.
    """
    m = np.arange(max_order + 1)
    return np.abs(np.exp(1j * np.outer(m, phi)) @ weights) / float(np.sum(weights))


def _weighted_quantiles(v: np.ndarray, w: np.ndarray, qs: tuple[float, ...]) -> np.ndarray:
    o = np.argsort(v)
    cw = np.cumsum(w[o])
    cw /= cw[-1]
    return np.interp(qs, cw - 0.5 * w[o] / w.sum(), v[o])


def bending_strip(x: np.ndarray, mesh: ShellMesh, Cb: float, centre: np.ndarray, z_c: float,
                  z_top: float) -> BendingStrip | None:
    """The bending strip of a buckled bottom: hinges in the lower half carrying excess energy.

    Hinges are weighted by their positive excess bending energy
    (:func:`excess_hinge_bending`) and restricted to the lower half of the shell
    (midpoint below ``(z_c + z_top)/2``), where the contact and the fold are; the
    nearly spherical top carries no excess. Returns None when there is no excess.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    e = np.clip(excess_hinge_bending(x, mesh, Cb), 0.0, None)
    mid = 0.5 * (x[mesh.edges[:, 0]] + x[mesh.edges[:, 1]])
    e = np.where(mid[:, 2] < 0.5 * (z_c + z_top), e, 0.0)
    tot = float(e.sum())
    if not tot > 0.0:
        return None
    dxy = mid[:, :2] - centre
    rho = np.hypot(dxy[:, 0], dxy[:, 1])
    phi = np.arctan2(dxy[:, 1], dxy[:, 0])
    q1, q2, q3 = _weighted_quantiles(rho, e, (0.25, 0.5, 0.75))
    amp = angular_modes(phi, e)
    return BendingStrip(radius=float(q2), width=float(2.0 * (q3 - q1)), fourier=amp, energy=tot)


def inner_sheet(x: np.ndarray, mesh: ShellMesh, centre: np.ndarray, contact: np.ndarray,
                bottom_face: int) -> np.ndarray:
    """Beads of the inverted part of the bottom: the connected piece of the surface around
    the bottom pole that lies inside the contact ring. (N,) bool.

    The ring's inner edge ``r_cut`` is the smallest distance from the centre among the
    contact beads of the outer ring (those farther out than half the largest contact
    distance, so that a second contact near the centre does not count as the ring). The
    piece is found by a flood fill over bonds, from the corners of the pierced bottom
    triangle, through beads with ``rho < r_cut``: the outer sheet meets the inverted cap
    only at the fold, where ``rho >= r_cut``, so it is never reached.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rho = np.linalg.norm(x[:, :2] - centre, axis=1)
    rc = rho[contact]
    if rc.size == 0:
        return np.zeros(len(x), dtype=bool)
    ring = rc[rc > 0.5 * rc.max()]
    r_cut = float(ring.min()) if ring.size else float(rc.max())
    inside = rho < r_cut
    e = mesh.edges[inside[mesh.edges[:, 0]] & inside[mesh.edges[:, 1]]]
    n = len(x)
    g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, label = connected_components(g, directed=False)
    seeds = [v for v in mesh.faces[bottom_face] if inside[v]]
    if not seeds:
        return np.zeros(n, dtype=bool)
    return inside & np.isin(label, label[seeds])


def second_inversion_rise(x: np.ndarray, sheet: np.ndarray, z_pole: float) -> float:
    """Height (sigma) by which the inverted sheet rises above the bottom pole.

    Zero for a single inverted cap (its pole is its highest point); positive when the
    centre has folded back down, a second inversion inside the first.
    """
    if not sheet.any():
        return 0.0
    return max(0.0, float(x[sheet, 2].max()) - z_pole)


# ---------------------------------------------------------------- all observables
@dataclass(frozen=True)
class Observables:
    """SPEC 1.4 observables and the SPEC 1.5 regime of one configuration.

    Energies in eps, lengths in sigma. ``r`` and ``w`` are None for unbuckled states,
    ``d`` for buckled ones, ``polygon_order`` except for anisotropic states.
    ``details`` holds diagnostic values (contact centre, ring radii, Fourier amplitude,
    bottom curvature, ...) that are not part of the result contract.
    """

    Gamma1: float
    Delta: float
    S: float
    E_s: float
    E_b: float
    W: float
    E_tot: float
    H1: float
    H2: float
    H: float
    r: float | None
    d: float | None
    w: float | None
    n_contact: int
    self_intersecting: bool
    min_height: float
    regime: str
    polygon_order: int | None
    details: dict = field(default_factory=dict, repr=False, compare=False)

    def as_dict(self) -> dict[str, Any]:
        """The contract keys as plain Python floats, ints, bools, str or None."""
        out: dict[str, Any] = {}
        for k in OBSERVABLE_KEYS:
            v = getattr(self, k)
            if v is None or isinstance(v, str):
                out[k] = v
            elif isinstance(v, (bool, np.bool_)):
                out[k] = bool(v)
            elif isinstance(v, (int, np.integer)):
                out[k] = int(v)
            else:
                out[k] = float(v)
        return out


def classify(H1: float, H2: float, R: float, h: float, tolerance: float, bottom_curvature: float,
             strip: BendingStrip | None, rise: float) -> tuple[str, int | None]:
    """Regime label and polygon order from the measured geometry (see docs/observables.md).

    Parameters
    ----------
    H1, H2 : float
        Indentation lengths (sigma).
    R : float
        Reference radius (sigma).
    h : float
        Effective thickness sqrt(8 Cb L0^2 / Cs) (sigma).
    tolerance : float
        Contact tolerance (sigma).
    bottom_curvature : float
        Mean curvature at the bottom pole (1/sigma).
    strip : BendingStrip or None
    rise : float
        Height by which the inverted sheet rises above the pole (sigma),
        :func:`second_inversion_rise`.
    """
    # a second inversion first: its pole may come back down to the plane (small H2)
    if rise > MULTI_PROMINENCE_IN_H * h and rise > 2.0 * tolerance:
        return "multi", None
    inverted = H2 > tolerance and H2 > INVERSION_RATIO * H1
    if not inverted:
        return ("disk" if bottom_curvature * R < FLATNESS_RATIO else "small"), None
    if strip is not None:
        m, amp = strip.dominant_mode
        if amp >= ANISOTROPY_THRESHOLD:
            return "anisotropic", m
    return "isotropic", None


def measure(x: np.ndarray, mesh: ShellMesh, Cs: float, Cb: float,
            tolerance_factor: float = CONTACT_TOLERANCE_IN_L0,
            centre: np.ndarray | None = None) -> Observables:
    """All observables of positions ``x`` on ``mesh`` with constants Cs, Cb (eps).

    Parameters
    ----------
    x : (N, 3) or (3N,) array
        Bead positions (sigma).
    mesh : ShellMesh
    Cs, Cb : float
        Spring and bending constants (eps).
    tolerance_factor : float
        Contact tolerance in units of L0 (default: the shared rule).
    centre : (2,) array, optional
        (x, y) of the vertical axis of the poles and radial moments; default the contact
        centre (:func:`contact_centre`). A caller passes the current point of the rest
        site of a shell still resting on it.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    gamma1, delta, S = asphericities(x)
    E_s = stretching_energy(x, mesh.edges, mesh.rest_lengths, Cs)
    hinge_e = hinge_bending_energies(x, mesh.faces, mesh.hinges, Cb)
    E_b = float(hinge_e.sum())
    W = float(per_bead_adhesion(x).sum())
    region = contact_region(x, mesh.faces, mesh.L0, tolerance_factor, centre=centre)
    pl = poles(x, mesh.faces, region.centre)
    z_c = region.z_c
    H1 = 2.0 * mesh.R - (pl.z_top - z_c)
    H2 = pl.z_pole - z_c
    h = effective_thickness(Cs, Cb, mesh.L0)
    strip = bending_strip(x, mesh, Cb, region.centre, z_c, pl.z_top)
    sheet = inner_sheet(x, mesh, region.centre, region.mask, pl.bottom_face)
    rise = second_inversion_rise(x, sheet, pl.z_pole)
    regime, order = classify(H1, H2, mesh.R, h, region.tolerance, pl.bottom_curvature, strip, rise)
    buckled = regime in ("isotropic", "anisotropic", "multi")
    r = region.ring_radius if buckled else None
    w = (strip.width if strip is not None else None) if buckled else None
    d = None if buckled else region.outer
    details = {
        "contact_centre": region.centre.tolist(), "contact_area": region.area,
        "ring_inner": region.inner, "ring_outer": region.outer,
        "contact_ring_width": region.outer - region.inner, "z_c": z_c, "z_pole": pl.z_pole,
        "z_top": pl.z_top, "bottom_curvature": pl.bottom_curvature, "h": h,
        "strip_radius": None if strip is None else strip.radius,
        "strip_width": None if strip is None else strip.width,
        "dominant_mode": None if strip is None else strip.dominant_mode[0],
        "dominant_amplitude": None if strip is None else strip.dominant_mode[1],
        "second_inversion_rise": rise, "tolerance": region.tolerance,
    }
    return Observables(Gamma1=gamma1, Delta=delta, S=S, E_s=E_s, E_b=E_b, W=W, E_tot=E_s + E_b + W,
                       H1=float(H1), H2=float(H2), H=float(H1 + H2), r=r, d=d, w=w,
                       n_contact=region.n_contact, self_intersecting=self_intersecting(x, mesh.faces),
                       min_height=z_c, regime=regime, polygon_order=order, details=details)
