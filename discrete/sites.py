"""Lattice sites the shell can rest on, the rigid rotation that puts one at the bottom,
and the site a (possibly rolled) state actually rests on.

The geodesic sphere has three kinds of distinguished sites (docs/model.md): the twelve
five-fold vertices (disclinations, the publication's start), the six-fold vertices and
the triangle centres. A disclination under the contact is a local imperfection, so the
start site is a study dimension:

* ``five-fold``: vertex 0, the south pole of the construction (the publication's start);
* ``six-fold``: the six-fold vertex farthest from all twelve five-fold ones (for every
  k >= 1 the vertex at the centre of an icosahedral face, 37.4 degrees from its nearest
  five-fold vertex);
* ``face``: the centroid of the triangle farthest from the five-fold vertices.

Ties between symmetry-equivalent candidates go to the one nearest the south pole, then
the lowest index, so the choice is deterministic. A site is stored as corner indices
and barycentric weights, so that its current position in any deformed state is the
same linear interpolation (a vertex is one corner with weight 1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from adhesion_common.errors import ParameterError

from .mesh import ShellMesh

#: the sites a shell can rest on; the first is the default
REST_SITES = ("five-fold", "six-fold", "face")
DEFAULT_REST_ON = REST_SITES[0]
#: candidates whose distance to the five-fold set is within this relative tolerance of
#: the largest one are treated as symmetry-equivalent
_TIE_TOL = 1e-9


@dataclass(frozen=True)
class Site:
    """A point of the lattice: corners and barycentric weights on the reference mesh.

    Attributes
    ----------
    kind : str
        One of :data:`REST_SITES`.
    vertices : tuple of int
        One vertex, or the three corners of a face.
    weights : tuple of float
        Barycentric weights (sum 1).
    face : int or None
        The face index for a face site.
    """

    kind: str
    vertices: tuple
    weights: tuple
    face: int | None = None

    def point(self, x: np.ndarray) -> np.ndarray:
        """Current position (3,) of the site in positions ``x`` (N, 3), sigma."""
        x = np.asarray(x, dtype=float).reshape(-1, 3)
        return np.asarray(self.weights) @ x[list(self.vertices)]


def check_rest_on(rest_on: str) -> str:
    """Validate a rest site name; :class:`ParameterError` names the allowed values."""
    if rest_on not in REST_SITES:
        raise ParameterError(f"rest_on must be one of {', '.join(REST_SITES)}; got {rest_on!r}")
    return rest_on


def _farthest(candidates: np.ndarray, points: np.ndarray, five: np.ndarray) -> int:
    """Index into ``candidates`` of the point farthest from the five-fold set (ties: nearest
    the south pole, then the lowest index)."""
    u = points / np.linalg.norm(points, axis=1)[:, None]
    f = five / np.linalg.norm(five, axis=1)[:, None]
    nearest = (u @ f.T).max(axis=1)           # cosine of the angle to the nearest five-fold vertex
    best = nearest.min()
    tied = np.flatnonzero(nearest <= best + _TIE_TOL)
    south = u[tied, 2]                         # lowest z first
    return int(candidates[tied[np.lexsort((tied, south))[0]]])


def rest_site(mesh: ShellMesh, rest_on: str = DEFAULT_REST_ON) -> Site:
    """The site of kind ``rest_on`` on ``mesh`` (see the module docstring)."""
    check_rest_on(rest_on)
    x = np.asarray(mesh.positions)
    five = x[mesh.five_fold]
    if rest_on == "five-fold":
        return Site("five-fold", (0,), (1.0,))
    if rest_on == "six-fold":
        six = np.setdiff1d(np.arange(mesh.N), mesh.five_fold)
        return Site("six-fold", (_farthest(six, x[six], five),), (1.0,))
    faces = np.asarray(mesh.faces)
    fidx = _farthest(np.arange(len(faces)), x[faces].mean(axis=1), five)
    return Site("face", tuple(int(v) for v in faces[fidx]), (1 / 3, 1 / 3, 1 / 3), face=fidx)


def rotation_to_bottom(direction: np.ndarray) -> np.ndarray:
    """The proper rotation (3, 3) taking unit vector ``direction`` to -z by the shortest arc.

    Rodrigues' formula about the axis ``direction x (-z)``; the identity when the direction
    is already -z and a half-turn about x when it is +z.
    """
    a = np.asarray(direction, dtype=float)
    a = a / np.linalg.norm(a)
    b = np.array([0.0, 0.0, -1.0])
    v = np.cross(a, b)
    c = float(a @ b)
    s = float(np.linalg.norm(v))
    if s < 1e-15:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = v / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def resting_positions(mesh: ShellMesh, rest_on: str = DEFAULT_REST_ON,
                      bottom_height: float | None = None) -> np.ndarray:
    """The undeformed sphere rotated rigidly so that the site ``rest_on`` is lowest, on the
    z axis, with the lowest bead at ``bottom_height`` (default: the wall minimum
    2^(2/9) sigma).

    For a vertex site the site itself is that lowest bead. A face is laid flat (its
    outward normal points down): the polyhedron is convex, so its three corners are then
    the lowest beads, at equal height, and the face centre is on the axis.
    """
    from adhesion_common.potential import Z_MIN

    site = rest_site(mesh, rest_on)
    x0 = np.asarray(mesh.positions)           # centred at the origin
    if site.face is None:
        down = site.point(x0)                  # a vertex of the convex polyhedron
    else:
        a, b, c = x0[list(site.vertices)]      # lay the face flat: its outward normal points down
        down = np.cross(b - a, c - a)
        down *= np.sign(down @ (a + b + c))
    Q = rotation_to_bottom(down)
    x = x0 @ Q.T
    x[:, :2] -= site.point(x)[:2]
    z0 = Z_MIN if bottom_height is None else bottom_height
    x[:, 2] += z0 - x[:, 2].min()
    return x


@dataclass(frozen=True)
class ContactSite:
    """Which lattice site of the reference sphere lies under the contact centre of a state.

    Attributes
    ----------
    kind : str
        ``five-fold``, ``six-fold`` (the nearest lattice point is a vertex of that valence)
        or ``face`` (a triangle centre is nearer than any vertex).
    distance : float
        Distance (in units of L0, on the reference sphere) from the point under the
        contact centre to that nearest lattice point.
    angle_to_five_fold : float
        Angle (degrees) on the reference sphere between the point under the contact
        centre and the nearest five-fold vertex.
    """

    kind: str
    distance: float
    angle_to_five_fold: float


def contact_site(x: np.ndarray, mesh: ShellMesh, bottom_face: int, centre: np.ndarray) -> ContactSite:
    """Map the bottom pole (the axis through ``centre`` piercing ``bottom_face``) back to the
    reference sphere and name the nearest lattice site.

    The barycentric coordinates of the axis in the projected bottom triangle are applied to
    the same triangle of the reference sphere; the nearest of all vertices and face centres
    there is the site the state rests on. This is how a rolled ``true-minimum`` state is
    said to rest on a five-fold vertex, a six-fold vertex or a face.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    f = np.asarray(mesh.faces)[bottom_face]
    p = x[f, :2] - np.asarray(centre, dtype=float)
    a, b, c = p
    l0 = b[0] * c[1] - b[1] * c[0]
    l1 = c[0] * a[1] - c[1] * a[0]
    l2 = a[0] * b[1] - a[1] * b[0]
    lam = np.array([l0, l1, l2]) / (l0 + l1 + l2)
    ref = np.asarray(mesh.positions)
    q = lam @ ref[f]
    q *= mesh.R / np.linalg.norm(q)
    faces = np.asarray(mesh.faces)
    cen = ref[faces].mean(axis=1)
    cen *= mesh.R / np.linalg.norm(cen, axis=1)[:, None]
    dv = np.linalg.norm(ref - q, axis=1)
    dc = np.linalg.norm(cen - q, axis=1)
    iv = int(np.argmin(dv))
    if dc.min() < dv[iv]:
        kind, dist = "face", float(dc.min())
    else:
        kind, dist = ("five-fold" if iv in set(mesh.five_fold.tolist()) else "six-fold"), float(dv[iv])
    five = ref[mesh.five_fold]
    cosang = (five @ q) / (mesh.R * np.linalg.norm(five, axis=1))
    ang = math.degrees(math.acos(float(np.clip(cosang.max(), -1.0, 1.0))))
    return ContactSite(kind=kind, distance=dist / mesh.L0, angle_to_five_fold=ang)
