"""Geometry of a triangulated closed surface, as pure vectorized functions of the vertex
positions ``x`` ((N, 3) array, sigma) and the faces ((F, 3) int array).

* shape: inertia (gyration) tensor and the asphericities Gamma1, Delta, S;
* moments of the part of the surface below a height (exact triangle clipping);
* the crossings of a vertical axis with the surface, and local fits (quadric height
  function, algebraic sphere) around a vertex neighbourhood;
* self-intersection (a radial-graph certificate, else segment-triangle tests on nearby
  face pairs).

Used by :mod:`discrete.observables`.
"""
from __future__ import annotations

import math

import numpy as np


def inertia_tensor(x: np.ndarray) -> np.ndarray:
    """Inertia (gyration) tensor of the beads, docs/observables.md (sigma^2).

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
    """Shape measures of docs/observables.md from the eigenvalues l1 <= l2 <= l3 of the inertia
    tensor (:func:`adhesion_common.shape.shape_measures`).

    Returns
    -------
    Gamma1 : float
        l1 / l3 (1 for an isotropic shape).
    Delta : float
        ``(l1^2 + l2^2 + l3^2 - (l1 l2 + l2 l3 + l3 l1)) / (l1 + l2 + l3)^2`` (0..1).
    S : float
        ``(l1 - lm)(l2 - lm)(l3 - lm) / (2 lm^3)`` (-1/8..1; negative = oblate).
    """
    from adhesion_common.shape import shape_measures

    return shape_measures(np.linalg.eigvalsh(inertia_tensor(x)))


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


def clipped_moments_per_face(x: np.ndarray, faces: np.ndarray, level: float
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


def clipped_moments(x: np.ndarray, faces: np.ndarray, level: float) -> tuple[float, np.ndarray, float]:
    """Projected area, first moment and polar second moment (about the origin) of the
    part of the piecewise-linear surface below height ``level``."""
    area, m1, m2 = clipped_moments_per_face(x, faces, level)
    return float(area.sum()), m1.sum(axis=0), float(m2.sum())


def neighbourhood(faces: np.ndarray, n: int, face: int, rings: int = 2) -> np.ndarray:
    """Vertices within ``rings`` topological rings of the corners of ``face``."""
    faces = np.asarray(faces)
    verts = np.unique(faces[face])
    mark = np.zeros(n, dtype=bool)
    for _ in range(rings):
        # the faces with a corner among verts (one pass over the faces: cheaper than
        # building the vertex-face incidence matrix for a few rings)
        mark[verts] = True
        verts = np.unique(faces[mark[faces].any(axis=1)])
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


def quadric_fit(x: np.ndarray, verts: np.ndarray, centre: np.ndarray) -> tuple[float, float]:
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


def sphere_fit_height(x: np.ndarray, verts: np.ndarray, centre: np.ndarray, z_guess: float) -> float | None:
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


def _pairs_intersect(tri: np.ndarray, faces: np.ndarray, cen: np.ndarray, rad: np.ndarray,
                     i: np.ndarray, j: np.ndarray) -> bool:
    """Does any candidate pair (i[k], j[k]) of triangles that share no vertex intersect?"""
    # a sharper cut per pair than the broad phase's, then drop pairs sharing a vertex
    close = np.linalg.norm(cen[i] - cen[j], axis=1) <= rad[i] + rad[j]
    i, j = i[close], j[close]
    share = (faces[i][:, :, None] == faces[j][:, None, :]).any(axis=(1, 2))
    i, j = i[~share], j[~share]
    if len(i) == 0:
        return False
    for a, b in ((i, j), (j, i)):             # edges of a against triangle b
        ta, tb = tri[a], tri[b]
        for k in range(3):
            if _segments_hit_triangles(ta[:, k], ta[:, (k + 1) % 3], tb[:, 0], tb[:, 1], tb[:, 2]).any():
                return True
    return False


#: pairs tested at once; bounds the memory of the narrow phase (about 1 kB per pair)
_PAIR_CHUNK = 200_000


#: relative margin of the radial-graph certificate: a face whose triple product about the
#: centre is below this fraction of the product of its corner distances counts as edge-on
_RADIAL_MARGIN = 1e-10


#: centres tried by :func:`self_intersecting` before the pair test: on the vertical through
#: the bead centroid, at these fractions of the way up to the highest bead (at N = 812 the
#: centroid certifies 36 of the 40 states of the benchmark sweep, half way up the rest)
_CERTIFICATE_HEIGHTS = (0.0, 0.5)


def radial_graph(x: np.ndarray, faces: np.ndarray, centre: np.ndarray | None = None) -> bool:
    """True if the closed surface is certified embedded: a radial graph about ``centre``.

    Let c be the centre (default: the bead centroid) and pi(p) = (p - c) / |p - c| the radial projection onto the unit
    sphere. When every face (a, b, d) has a triple product det(a - c, b - c, d - c) of one
    sign (beyond round-off), pi maps each face onto a spherical triangle of that
    orientation, adjacent faces onto opposite sides of their common edge, so pi is a
    branched covering of the sphere, with branch points at most at vertices. Its degree is
    the sum of the faces' signed solid angles over 4 pi. Degree 1 leaves no room for a
    branch point (a branch point of local degree w > 1 would give nearby directions w
    preimages), so pi is a bijection: no two points of the surface lie on one ray from c,
    and in particular no two faces intersect. The converse does not hold (a dimple seen
    edge-on from c fails the test without crossing anything), so False means "not
    certified", not "self-intersecting". Solid angles by the formula of Van Oosterom and
    Strackee (IEEE Trans. Biomed. Eng. 30, 125 (1983)).

    Parameters
    ----------
    x : (N, 3) array
        Positions (sigma) of a closed, consistently oriented triangulation of the sphere.
    faces : (F, 3) int array
    centre : (3,) array, optional
        The point c (sigma).
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    r = x[np.asarray(faces)] - (x.mean(axis=0) if centre is None else np.asarray(centre, dtype=float))
    a, b, d = r[:, 0], r[:, 1], r[:, 2]
    det = np.einsum("ij,ij->i", a, np.cross(b, d))
    la, lb, ld = (np.linalg.norm(v, axis=1) for v in (a, b, d))
    if det[0] < 0:                                   # inward-oriented faces: mirror the signs
        det = -det
    if not np.all(det > _RADIAL_MARGIN * la * lb * ld):
        return False
    denom = la * lb * ld + np.einsum("ij,ij->i", a, b) * ld + np.einsum("ij,ij->i", a, d) * lb \
        + np.einsum("ij,ij->i", b, d) * la
    total = float(np.sum(2.0 * np.arctan2(det, denom)))  # 4 pi times the degree
    return abs(total - 4.0 * math.pi) < math.pi


def self_intersecting(x: np.ndarray, faces: np.ndarray) -> bool:
    """True if two triangles that share no vertex intersect.

    A surface certified embedded by :func:`radial_graph` about one of the centres
    :data:`_CERTIFICATE_HEIGHTS` (a flattened shell seen from its centroid; a buckled one,
    whose inverted cap hides part of it from the centroid, seen from higher up) is not
    self-intersecting; any other goes through the test below. Broad phase: two triangles are candidates when their centroids lie within the sum of
    their centroid-to-corner distances ``rad``. Most triangles are "ordinary" (``rad`` at
    most twice its 90 % quantile); their pairs come from one cKDTree query with that
    bounded radius, so their number grows like the number of triangles. The few strongly
    stretched triangles (a cap pushed through the shell stretches a band of them across
    the whole shell) are each queried on their own against all triangles. Candidates are
    decided in chunks of bounded size, stopping at the first hit, so memory stays
    bounded whatever the shape. Two triangles intersect when an edge of one crosses the
    other: six segment-triangle tests per pair, after pairs sharing a vertex (adjacent
    triangles always touch) are dropped. Touching in measure-zero configurations
    (exactly coplanar contact) is not detected.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    faces = np.asarray(faces)
    m = x.mean(axis=0)
    for f in _CERTIFICATE_HEIGHTS:
        if radial_graph(x, faces, m + [0.0, 0.0, f * (x[:, 2].max() - m[2])]):
            return False
    return _faces_cross(x, faces)


def _faces_cross(x: np.ndarray, faces: np.ndarray) -> bool:
    """The pair test of :func:`self_intersecting` (k-d tree broad phase, segment-triangle
    narrow phase), for any shape."""
    from scipy.spatial import cKDTree  # only here: importing it is ~0.4 s of a fresh process

    tri = x[faces]
    cen = tri.mean(axis=1)
    rad = np.linalg.norm(tri - cen[:, None, :], axis=2).max(axis=1)
    cut = 2.0 * float(np.quantile(rad, 0.9))
    ordinary = np.flatnonzero(rad <= cut)
    stretched = np.flatnonzero(rad > cut)

    ordinary_tree = cKDTree(cen[ordinary])
    pairs = ordinary_tree.query_pairs(2.0 * cut, output_type="ndarray")
    for start in range(0, len(pairs), _PAIR_CHUNK):
        block = ordinary[pairs[start:start + _PAIR_CHUNK]]
        if _pairs_intersect(tri, faces, cen, rad, block[:, 0], block[:, 1]):
            return True
    for n, b in enumerate(stretched):
        near = ordinary[ordinary_tree.query_ball_point(cen[b], rad[b] + cut)]
        later = stretched[n + 1:]             # each stretched-stretched pair once
        near = np.concatenate([near, later[np.linalg.norm(cen[later] - cen[b], axis=1) <= rad[b] + rad[later]]])
        for start in range(0, len(near), _PAIR_CHUNK):
            j = near[start:start + _PAIR_CHUNK]
            if _pairs_intersect(tri, faces, cen, rad, np.full(len(j), b), j):
                return True
    return False
