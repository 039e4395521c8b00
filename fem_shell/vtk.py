"""VTU of the revolved surface of a FEM state (thin adapter over meshio); collections are
written by :func:`adhesion_common.pvd.write_pvd`."""
from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np

from .meridian import Meridian


def revolve(m: Meridian, u: np.ndarray, n_phi: int = 48, per_element: int = 2) -> meshio.Mesh:
    """Quad surface mesh of the shell of revolution of the state ``u``.

    Point data: ``s`` (reference arclength, sigma), ``psi`` (rad), ``height`` (z, sigma).
    The poles are single points, joined to the first ring by triangles.
    """
    s, X = m.sample(u, per_element=per_element)
    r, z = X[:, 0], X[:, 1]
    phi = np.linspace(0.0, 2 * np.pi, n_phi, endpoint=False)
    nr = len(s)
    ring = np.arange(1, nr - 1)  # interior samples carry rings
    pts = [np.array([[0.0, 0.0, z[0]]])]
    for i in ring:
        pts.append(np.column_stack([r[i] * np.cos(phi), r[i] * np.sin(phi), np.full(n_phi, z[i])]))
    pts.append(np.array([[0.0, 0.0, z[-1]]]))
    P = np.vstack(pts)
    top = len(P) - 1

    def idx(k: int, j: int) -> int:  # k-th ring (0-based), j-th angle
        return 1 + k * n_phi + (j % n_phi)

    nk = len(ring)
    tris = [[0, idx(0, j + 1), idx(0, j)] for j in range(n_phi)]
    tris += [[top, idx(nk - 1, j), idx(nk - 1, j + 1)] for j in range(n_phi)]
    quads = [[idx(k, j), idx(k, j + 1), idx(k + 1, j + 1), idx(k + 1, j)]
             for k in range(nk - 1) for j in range(n_phi)]
    sp = np.concatenate([[s[0]], np.repeat(s[ring], n_phi), [s[-1]]])
    psp = np.concatenate([[X[0, 2]], np.repeat(X[ring, 2], n_phi), [X[-1, 2]]])
    return meshio.Mesh(P, [("triangle", np.array(tris)), ("quad", np.array(quads))],
                       point_data={"s": sp, "psi": psp, "height": P[:, 2].copy()})


def write_vtu(path: str | Path, m: Meridian, u: np.ndarray, **kw) -> Path:
    """Write the revolved surface of ``u`` to ``path`` (.vtu)."""
    path = Path(path)
    revolve(m, u, **kw).write(path)
    return path
