"""Sparse Hessian by central finite differences of the analytic gradient.

The Hessian of E_tot couples two beads only when they belong to a common hinge (the
four vertices of two triangles sharing an edge). Beads whose coupling neighbourhoods
are disjoint can be perturbed together (Curtis-Powell-Reid compression), so a greedy
distance-2 colouring of the coupling graph needs only ~2 * 3 * (number of colours)
gradient evaluations. It is the independent check of the analytic Hessian and the
fallback where that is unavailable.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.sparse as sp

from .mesh import ShellMesh


def coupling_pairs(mesh: ShellMesh) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of all bead pairs (including i == i) that share a hinge."""
    hv = mesh.hinge_vertices
    i = np.repeat(hv, 4, axis=1).ravel()
    j = np.tile(hv, (1, 4)).ravel()
    key = np.unique(i * mesh.N + j)
    return key // mesh.N, key % mesh.N


@lru_cache(maxsize=8)
def _coloring(mesh: ShellMesh) -> np.ndarray:
    rows, cols = coupling_pairs(mesh)
    A = sp.csr_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(mesh.N, mesh.N))
    A2 = (A @ A).tocsr()  # distance-2 neighbourhoods
    color = -np.ones(mesh.N, dtype=np.int64)
    for v in range(mesh.N):
        nb = A2.indices[A2.indptr[v]:A2.indptr[v + 1]]
        used = set(color[nb][color[nb] >= 0].tolist())
        c = 0
        while c in used:
            c += 1
        color[v] = c
    return color


def finite_difference_hessian(energy, xf: np.ndarray, step: float | None = None) -> sp.csr_matrix:
    """Sparse symmetric Hessian (3N, 3N) of ``energy`` at flat positions ``xf``.

    Parameters
    ----------
    energy : ShellEnergy
        Provides ``mesh`` and ``value_and_gradient``.
    xf : (3N,) array
        Positions (sigma).
    step : float, optional
        Finite-difference step (sigma); default 1e-5 * L0.
    """
    mesh = energy.mesh
    N = mesh.N
    h = 1e-5 * mesh.L0 if step is None else step
    color = _coloring(mesh)
    rows, cols = coupling_pairs(mesh)
    data_r, data_c, data_v = [], [], []
    for c in range(color.max() + 1):
        members = np.flatnonzero(color == c)
        # for each coupled pair (i, j) with j of colour c, row i gets column j
        sel = color[cols] == c
        ri, cj = rows[sel], cols[sel]
        for a in range(3):
            e = np.zeros(3 * N)
            e[3 * members + a] = h
            _, gp = energy.value_and_gradient(xf + e)
            _, gm = energy.value_and_gradient(xf - e)
            dg = ((gp - gm) / (2 * h)).reshape(N, 3)
            for b in range(3):
                data_r.append(3 * ri + b)
                data_c.append(3 * cj + a)
                data_v.append(dg[ri, b])
    H = sp.csr_matrix((np.concatenate(data_v), (np.concatenate(data_r), np.concatenate(data_c))),
                      shape=(3 * N, 3 * N))
    return ((H + H.T) * 0.5).tocsr()
