"""Geodesic triangulation of the sphere by sqrt(3) subdivision of the icosahedron (docs/model.md).

Each refinement step inserts the centroid of every triangle, joins it to the three
corners, flips every old edge and pushes the new points onto the sphere, so the face
count triples: N = 10 * 3**k + 2 vertices, 2N - 4 faces, 3N - 6 edges. The old
vertices are never moved, so the twelve icosahedral five-fold vertices stay where
they were; vertex 0 is the five-fold vertex at the south pole (the bottom).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from adhesion_common.geodesic import DEFAULT_L0, geodesic_radius
from adhesion_common.spec import MAX_LEVEL, level_of_bead_number

__all__ = ["DEFAULT_L0", "MAX_LEVEL", "ShellMesh", "geodesic_radius", "geodesic_shell", "initial_positions",
           "level_of_bead_number"]


def _icosahedron() -> tuple[np.ndarray, np.ndarray]:
    """Unit icosahedron with vertex 0 at the south pole, faces oriented outward."""
    z = 1.0 / math.sqrt(5.0)
    rho = 2.0 / math.sqrt(5.0)
    verts = [(0.0, 0.0, -1.0)]
    verts += [(rho * math.cos(2 * math.pi * i / 5), rho * math.sin(2 * math.pi * i / 5), -z) for i in range(5)]
    verts += [(rho * math.cos(2 * math.pi * (i + 0.5) / 5), rho * math.sin(2 * math.pi * (i + 0.5) / 5), z) for i in range(5)]
    verts += [(0.0, 0.0, 1.0)]
    faces = []
    for i in range(5):
        a, b = 1 + i, 1 + (i + 1) % 5          # lower ring
        c, d = 6 + i, 6 + (i + 1) % 5          # upper ring (c sits between a and b)
        faces.append((0, b, a))
        faces.append((a, b, c))
        faces.append((c, b, d))
        faces.append((11, c, d))
    x = np.array(verts)
    f = np.array(faces, dtype=np.int64)
    return x, _orient_outward(x, f)


def _orient_outward(x: np.ndarray, f: np.ndarray) -> np.ndarray:
    a = np.cross(x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]])
    flip = np.einsum("ij,ij->i", a, x[f].mean(axis=1)) < 0
    f = f.copy()
    f[flip] = f[flip][:, [0, 2, 1]]
    return f


def _half_edges(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Directed half-edges (a, b) of every face, their face, and the face of the twin (b, a)."""
    he = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    face_of = np.tile(np.arange(len(faces)), 3)
    key = he[:, 0] * n_vertices + he[:, 1]
    order = np.argsort(key)
    twin_key = he[:, 1] * n_vertices + he[:, 0]
    pos = np.searchsorted(key[order], twin_key)
    if np.any(key[order][np.minimum(pos, len(key) - 1)] != twin_key):
        raise RuntimeError("mesh is not a closed oriented manifold")
    twin_face = face_of[order[pos]]
    return he, face_of, twin_face


def _sqrt3_refine(x: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = len(x)
    m = x[faces].mean(axis=1)
    m /= np.linalg.norm(m, axis=1)[:, None]
    he, f_in, f_twin = _half_edges(faces, n)
    keep = he[:, 0] < he[:, 1]            # each undirected edge once
    a, b = he[keep, 0], he[keep, 1]
    mi, mj = n + f_in[keep], n + f_twin[keep]
    # flipping edge (a, b) of faces (a, b, m_i), (b, a, m_j) gives (a, m_j, m_i), (b, m_i, m_j)
    new_faces = np.concatenate([np.stack([a, mj, mi], 1), np.stack([b, mi, mj], 1)])
    return np.vstack([x, m]), new_faces


@dataclass(frozen=True, eq=False)  # identity hash: meshes are cached and used as cache keys
class ShellMesh:
    """Triangulated spherical shell and its spring network.

    Attributes
    ----------
    positions : (N, 3) float array
        Reference (undeformed) bead positions (sigma), centred at the origin.
    faces : (2N-4, 3) int array
        Triangles, counter-clockwise seen from outside (outward normals).
    edges : (3N-6, 2) int array
        Bonds (springs), ``edges[:, 0] < edges[:, 1]``.
    rest_lengths : (3N-6,) float array
        Natural length of every bond: its length in the reference sphere (sigma).
    hinges : (3N-6, 2) int array
        The two faces sharing each edge, in the order of ``edges``.
    hinge_vertices : (3N-6, 4) int array
        (a, b, c, d): the shared edge (a, b), the tip c of the first face, d of the second.
    N, k : int
        Bead number and refinement level, N = 10 * 3**k + 2.
    L0 : float
        Mean bond length (sigma).
    R : float
        Radius of the reference sphere (sigma).
    """

    positions: np.ndarray
    faces: np.ndarray
    edges: np.ndarray
    rest_lengths: np.ndarray
    hinges: np.ndarray
    hinge_vertices: np.ndarray
    N: int
    k: int
    L0: float
    R: float
    five_fold: np.ndarray = field(repr=False)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    @property
    def n_edges(self) -> int:
        return len(self.edges)


@lru_cache(maxsize=16)
def _unit_geodesic(k: int) -> tuple[np.ndarray, np.ndarray]:
    x, f = _icosahedron()
    for _ in range(k):
        x, f = _sqrt3_refine(x, f)
    x.setflags(write=False)
    f.setflags(write=False)
    return x, f


def _edges_and_hinges(faces: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    he, f_in, f_twin = _half_edges(faces, n)
    keep = he[:, 0] < he[:, 1]
    edges = he[keep]
    hinges = np.stack([f_in[keep], f_twin[keep]], axis=1)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    edges, hinges = edges[order], hinges[order]
    # tip of a face opposite to edge (a, b): the vertex that is neither a nor b
    def tip(fidx: np.ndarray) -> np.ndarray:
        fv = faces[fidx]
        mask = (fv != edges[:, [0]]) & (fv != edges[:, [1]])
        return fv[mask]
    hv = np.stack([edges[:, 0], edges[:, 1], tip(hinges[:, 0]), tip(hinges[:, 1])], axis=1)
    return edges, hinges, hv


@lru_cache(maxsize=16)
def geodesic_shell(N: int, L0: float = DEFAULT_L0) -> ShellMesh:
    """Build the reference shell with ``N`` beads and mean bond length ``L0``.

    Parameters
    ----------
    N : int
        Bead number, 10 * 3**k + 2 with k = 1..9.
    L0 : float
        Mean bond length (sigma), default 0.1.
    """
    from adhesion_common.errors import check_positive_finite

    k = level_of_bead_number(N)
    L0 = check_positive_finite("L0", L0)
    xu, f = _unit_geodesic(k)
    faces = np.array(f)
    edges, hinges, hv = _edges_and_hinges(faces, len(xu))
    R = geodesic_radius(N, L0)   # L0 / UNIT_MEAN_BOND[k], the radius the FEM uses too
    x = np.array(xu) * R
    rest = np.linalg.norm(x[edges[:, 1]] - x[edges[:, 0]], axis=1)
    valence = np.bincount(edges.ravel(), minlength=len(x))
    arrays = [x, faces, edges, rest, hinges, hv]
    for a in arrays:
        a.setflags(write=False)
    five = np.flatnonzero(valence == 5)
    five.setflags(write=False)
    return ShellMesh(positions=x, faces=faces, edges=edges, rest_lengths=rest, hinges=hinges,
                     hinge_vertices=hv, N=int(N), k=k, L0=L0, R=float(R), five_fold=five)


def initial_positions(mesh: ShellMesh, bottom_height: float | None = None,
                      rest_on: str = "five-fold") -> np.ndarray:
    """The undeformed sphere resting on the site ``rest_on`` (default: the bottom five-fold
    vertex, vertex 0), rotated rigidly so that the site is lowest, on the z axis; see
    :func:`discrete.sites.resting_positions`.

    The lowest bead is placed at ``bottom_height`` (default: the wall minimum
    2^(2/9) sigma).
    """
    from .sites import resting_positions

    return resting_positions(mesh, rest_on, bottom_height)
