"""Compiled (numba) energy and gradient kernel of the discrete shell.

The numpy reference of :mod:`discrete.energy` builds many temporaries per call
(gathers, cross products, ``bincount`` scatters), which costs ~1 ms at N = 812.
Here one fused, allocation-free pass does bonds, faces, hinges and beads:

1. beads: the z > 0 check and the 12-3 wall potential, initialising the gradient;
2. bonds: strain, E_s and the spring forces, scattered straight into the gradient;
3. faces: the unnormalised normal a = (x1 - x0) x (x2 - x0), 1/|a| and n = a/|a|;
4. faces again: gather the three neighbours' normals (face adjacency, no scatter),
   1 - n_alpha . n_beta per pair (each hinge counted half from each side), and
   dE_b/dn = -C_b m (m = sum of the neighbours' normals) pulled back to the corners.

:class:`ShellKernel` (built by :func:`make_kernel`) bundles this kernel with the exact
sparse Hessian of :mod:`discrete.hessian_kernel`; the compiled L-BFGS and CG loops
around it live in :mod:`discrete.compiled_minimizers`.

All kernels are ``@njit(cache=True, fastmath=False, error_model="numpy")`` (see
:mod:`adhesion_common.jit`): strict IEEE arithmetic, so the numbers equal the reference to
round-off (tested to 1e-12 relative), and compiled code is cached on disk so a fresh
process does not recompile.

Units: positions sigma, energies eps, gradients eps/sigma, Hessians eps/sigma^2.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from adhesion_common.jit import njit
from adhesion_common.potential import WALL_PREFACTOR

from .face_geometry import unit_normal
from .hessian_kernel import HessianPattern, cached_pattern, hessian_fill
from .mesh import ShellMesh


# ====================================================================== energy
@njit(cache=True, fastmath=False, error_model="numpy")
def energy_gradient(x, edges, rest, inv_rest2, faces, fadj, Cs, Cb, nrm, area, msum, g):  # pragma: no cover (jit)
    """Fill ``g`` (3N,) with dE/dx and return (E_s, E_b, W, ok).

    ``inv_rest2`` (E,) holds 1/l^2; ``fadj`` (F, 3) the three faces sharing an edge with
    each face; ``nrm`` (F, 3) and ``area`` (F,) (holding 1/|a|) are scratch buffers
    (``msum`` is unused here, kept for a uniform signature). ``ok`` is False (and g
    zero) when a bead is at z <= 0 or not finite.
    """
    n_beads = x.shape[0] // 3
    # ---- beads first: the z > 0 check, W, and the gradient initialised with dW/dz
    w = 0.0
    for i in range(n_beads):
        z = x[3 * i + 2]
        if not z > 0.0:  # also catches nan
            for j in range(x.shape[0]):
                g[j] = 0.0
            return np.inf, np.inf, np.inf, False
        inv = 1.0 / z
        inv3 = inv * inv * inv
        inv12 = inv3 * inv3 * inv3 * inv3
        w += inv12 - inv3
        g[3 * i] = 0.0
        g[3 * i + 1] = 0.0
        g[3 * i + 2] = WALL_PREFACTOR * (-12.0 * inv12 + 3.0 * inv3) * inv
    w *= WALL_PREFACTOR

    # ---- bonds: E_s = Cs/2 sum ((L - l)/l)^2
    es = 0.0
    for e in range(edges.shape[0]):
        a = edges[e, 0]
        b = edges[e, 1]
        dx = x[3 * b] - x[3 * a]
        dy = x[3 * b + 1] - x[3 * a + 1]
        dz = x[3 * b + 2] - x[3 * a + 2]
        L = np.sqrt(dx * dx + dy * dy + dz * dz)
        d = L - rest[e]
        il2 = inv_rest2[e]   # precomputed 1/l^2 saves two divisions per bond
        es += d * d * il2
        c = Cs * d * il2 / L
        g[3 * b] += c * dx
        g[3 * b + 1] += c * dy
        g[3 * b + 2] += c * dz
        g[3 * a] -= c * dx
        g[3 * a + 1] -= c * dy
        g[3 * a + 2] -= c * dz
    es *= 0.5 * Cs

    # ---- faces: unit normals (one division per face: store 1/|a|)
    nf = faces.shape[0]
    for f in range(nf):
        i0 = 3 * faces[f, 0]
        i1 = 3 * faces[f, 1]
        i2 = 3 * faces[f, 2]
        e1x = x[i1] - x[i0]
        e1y = x[i1 + 1] - x[i0 + 1]
        e1z = x[i1 + 2] - x[i0 + 2]
        e2x = x[i2] - x[i0]
        e2y = x[i2 + 1] - x[i0 + 1]
        e2z = x[i2 + 2] - x[i0 + 2]
        ax = e1y * e2z - e1z * e2y
        ay = e1z * e2x - e1x * e2z
        az = e1x * e2y - e1y * e2x
        ir = 1.0 / np.sqrt(ax * ax + ay * ay + az * az)
        area[f] = ir
        nrm[f, 0] = ax * ir
        nrm[f, 1] = ay * ir
        nrm[f, 2] = az * ir

    # ---- faces again: gather the neighbours' normals (no scatter), E_b from the three
    # pairs (each hinge is seen from both faces: half each; summing 1 - dot per pair keeps
    # the digits that C_b (F*3/2 - sum dot / 2) would cancel), then dE/dn = -Cb m pulled
    # back through dE/da = (I - n n^T) dE/dn / |a| to the three corners
    eb = 0.0
    for f in range(nf):
        f0 = fadj[f, 0]
        f1 = fadj[f, 1]
        f2 = fadj[f, 2]
        nx = nrm[f, 0]
        ny = nrm[f, 1]
        nz = nrm[f, 2]
        d0 = nx * nrm[f0, 0] + ny * nrm[f0, 1] + nz * nrm[f0, 2]
        d1 = nx * nrm[f1, 0] + ny * nrm[f1, 1] + nz * nrm[f1, 2]
        d2 = nx * nrm[f2, 0] + ny * nrm[f2, 1] + nz * nrm[f2, 2]
        eb += (1.0 - d0) + (1.0 - d1) + (1.0 - d2)
        mx = nrm[f0, 0] + nrm[f1, 0] + nrm[f2, 0]
        my = nrm[f0, 1] + nrm[f1, 1] + nrm[f2, 1]
        mz = nrm[f0, 2] + nrm[f1, 2] + nrm[f2, 2]
        dot = nx * mx + ny * my + nz * mz
        s_ = -Cb * area[f]
        qx = (mx - dot * nx) * s_
        qy = (my - dot * ny) * s_
        qz = (mz - dot * nz) * s_
        i0 = 3 * faces[f, 0]
        i1 = 3 * faces[f, 1]
        i2 = 3 * faces[f, 2]
        e1x = x[i1] - x[i0]
        e1y = x[i1 + 1] - x[i0 + 1]
        e1z = x[i1 + 2] - x[i0 + 2]
        e2x = x[i2] - x[i0]
        e2y = x[i2 + 1] - x[i0 + 1]
        e2z = x[i2 + 2] - x[i0 + 2]
        # g1 = e2 x q, g2 = q x e1
        g1x = e2y * qz - e2z * qy
        g1y = e2z * qx - e2x * qz
        g1z = e2x * qy - e2y * qx
        g2x = qy * e1z - qz * e1y
        g2y = qz * e1x - qx * e1z
        g2z = qx * e1y - qy * e1x
        g[i1] += g1x
        g[i1 + 1] += g1y
        g[i1 + 2] += g1z
        g[i2] += g2x
        g[i2 + 1] += g2y
        g[i2 + 2] += g2z
        g[i0] -= g1x + g2x
        g[i0 + 1] -= g1y + g2y
        g[i0 + 2] -= g1z + g2z
    eb *= 0.5 * Cb
    return es, eb, w, True


@njit(cache=True, fastmath=False, error_model="numpy")
def energy_only(x, edges, rest, faces, hinges, Cs, Cb):  # pragma: no cover (jit)
    """(E_s, E_b, W) without the gradient, allocation-free apart from nothing."""
    n_beads = x.shape[0] // 3
    for i in range(n_beads):
        if not x[3 * i + 2] > 0.0:
            return np.inf, np.inf, np.inf
    es = 0.0
    for e in range(edges.shape[0]):
        a = edges[e, 0]
        b = edges[e, 1]
        dx = x[3 * b] - x[3 * a]
        dy = x[3 * b + 1] - x[3 * a + 1]
        dz = x[3 * b + 2] - x[3 * a + 2]
        s = (np.sqrt(dx * dx + dy * dy + dz * dz) - rest[e]) / rest[e]
        es += s * s
    eb = 0.0
    for h in range(hinges.shape[0]):
        na = unit_normal(x, faces, hinges[h, 0])
        nb = unit_normal(x, faces, hinges[h, 1])
        eb += Cb * (1.0 - (na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2]))
    w = 0.0
    for i in range(n_beads):
        z = x[3 * i + 2]
        inv3 = 1.0 / (z * z * z)
        w += inv3 * inv3 * inv3 * inv3 - inv3
    return 0.5 * Cs * es, eb, WALL_PREFACTOR * w


def face_adjacency(mesh: ShellMesh) -> np.ndarray:
    """(F, 3) int array: the three faces sharing an edge with each face (closed mesh)."""
    h = np.asarray(mesh.hinges, dtype=np.int64)
    nf = len(mesh.faces)
    faces_of = np.concatenate([h[:, 0], h[:, 1]])
    other = np.concatenate([h[:, 1], h[:, 0]])
    order = np.argsort(faces_of, kind="stable")
    counts = np.bincount(faces_of, minlength=nf)
    if not np.all(counts == 3):
        raise ValueError("every face of a closed triangulation has exactly three neighbours")
    return np.ascontiguousarray(other[order].reshape(nf, 3))


# ====================================================================== kernel object
class ShellKernel:
    """Compiled E_tot, gradient and Hessian for one mesh and one pair of constants.

    Created by :func:`make_kernel`; :class:`discrete.energy.ShellEnergy` calls it.
    Scratch buffers are allocated once here, so a call allocates only its outputs.

    Parameters
    ----------
    mesh : ShellMesh
    constants : ElasticConstants
        ``Cs``, ``Cb`` (eps).
    """

    def __init__(self, mesh: ShellMesh, constants) -> None:
        self.mesh = mesh
        self.Cs = float(constants.Cs)
        self.Cb = float(constants.Cb)
        self._edges = np.ascontiguousarray(mesh.edges, dtype=np.int64)
        self._rest = np.ascontiguousarray(mesh.rest_lengths, dtype=np.float64)
        self._inv_rest2 = 1.0 / self._rest**2
        self._faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        self._hinges = np.ascontiguousarray(mesh.hinges, dtype=np.int64)
        nf = len(self._faces)
        self._fadj = face_adjacency(mesh)
        self._nrm = np.empty((nf, 3))
        self._area = np.empty(nf)
        self._msum = np.empty((nf, 3))
        self._pattern: HessianPattern | None = None
        self._jn: np.ndarray | None = None

    def energy_arguments(self) -> tuple:
        """The mesh arrays, constants and scratch buffers that :func:`energy_gradient` takes
        after the positions, in its order (for compiled loops around the kernel)."""
        return (self._edges, self._rest, self._inv_rest2, self._faces, self._fadj, self.Cs, self.Cb,
                self._nrm, self._area, self._msum)

    # ------------------------------------------------------------ energy
    def value_and_gradient(self, xf: np.ndarray) -> tuple[float, np.ndarray]:
        """E_tot (eps) and a new gradient array (3N,) (eps/sigma) at flat ``xf`` (3N,).

        Returns ``(inf, zeros)`` if a bead is at z <= 0 (or not finite).
        """
        if xf.ndim != 1 or xf.dtype != np.float64 or not xf.flags.c_contiguous:
            xf = np.ascontiguousarray(xf, dtype=np.float64).ravel()  # (N, 3) or other dtypes
        g = np.empty(xf.shape[0])
        es, eb, w, ok = energy_gradient(xf, self._edges, self._rest, self._inv_rest2, self._faces, self._fadj,
                                         self.Cs, self.Cb, self._nrm, self._area, self._msum, g)
        if not ok:
            return np.inf, g
        return es + eb + w, g

    def value_and_gradient_into(self, xf: np.ndarray, g: np.ndarray) -> float:
        """Like :meth:`value_and_gradient` but writes the gradient into ``g`` (3N,)."""
        es, eb, w, ok = energy_gradient(xf, self._edges, self._rest, self._inv_rest2, self._faces, self._fadj,
                                         self.Cs, self.Cb, self._nrm, self._area, self._msum, g)
        return es + eb + w if ok else np.inf

    def value(self, xf: np.ndarray) -> float:
        """E_tot (eps) only (inf if a bead is at z <= 0)."""
        xf = np.ascontiguousarray(xf, dtype=np.float64).ravel()
        es, eb, w = energy_only(xf, self._edges, self._rest, self._faces, self._hinges, self.Cs, self.Cb)
        return es + eb + w

    def terms(self, xf: np.ndarray) -> tuple[float, float, float]:
        """(E_s, E_b, W) in eps at flat or (N, 3) positions."""
        xf = np.ascontiguousarray(xf, dtype=np.float64).ravel()
        return energy_only(xf, self._edges, self._rest, self._faces, self._hinges, self.Cs, self.Cb)

    # ------------------------------------------------------------ Hessian
    @property
    def pattern(self) -> HessianPattern:
        """The CSR pattern, built on first use (a few ms)."""
        if self._pattern is None:
            self._pattern = cached_pattern(self.mesh)
            self._jn = np.empty((len(self._faces), 3, 3, 3))
        return self._pattern

    def hessian_data(self, xf: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The CSR ``data`` array of the Hessian in :attr:`pattern` order (filled in place)."""
        pat = self.pattern
        data = np.empty(pat.nnz) if out is None else out
        hessian_fill(np.ascontiguousarray(xf, dtype=np.float64).ravel(), self._edges, self._rest, self._faces,
                     self._hinges, self.Cs, self.Cb, pat.bond_blk, pat.face_blk, pat.hinge_blk, pat.diag_blk,
                     pat.base, pat.rowlen, self._nrm, self._area, self._msum, self._jn, data)
        return data

    def hessian(self, xf: np.ndarray) -> sp.csr_matrix:
        """Exact sparse Hessian (3N, 3N) of E_tot (eps/sigma^2), CSR with sorted indices.

        The index arrays are shared between calls (never modify them in place);
        the data array is new each call.
        """
        pat = self.pattern
        H = sp.csr_matrix((self.hessian_data(xf), pat.indices, pat.indptr), shape=(pat.n, pat.n), copy=False)
        H.has_sorted_indices = True
        return H


def make_kernel(mesh: ShellMesh, constants) -> ShellKernel:
    """Compiled kernel object for ``mesh`` and ``constants`` (see :class:`ShellKernel`)."""
    return ShellKernel(mesh, constants)

