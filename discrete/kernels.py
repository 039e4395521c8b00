"""Compiled (numba) energy and gradient kernel of the discrete shell.

The numpy reference of :mod:`discrete.energy` builds many temporaries per call
(gathers, cross products, ``bincount`` scatters), which costs ~1 ms at N = 812.
Here one allocation-free kernel does beads, bonds, faces and hinges, in passes over
struct-of-arrays scratch columns (rows of two buffers kept in the kernel object):

1. beads: the z > 0 check, the 12-3 wall potential, the gradient initialised with dW/dz;
2. bonds: gather the bond vectors; strain, E_s and the spring force per bond over the
   contiguous columns (SIMD square roots and divisions); scatter the forces;
3. faces: gather the edge vectors; the unit normal n = a/|a| of
   a = (x1 - x0) x (x2 - x0) and 1/|a| (SIMD);
4. hinges, from each face: gather the three neighbours' normals (face adjacency, no
   scatter), 1 - n_alpha . n_beta per pair (each hinge counted half from each side) and
   m = the sum of the neighbours' normals; dE_b/dn = -C_b m pulled back to the corners
   (SIMD), then scattered.

The order of every floating-point operation is that of the earlier single-pass kernel
(one loop per item type with the square roots inside), so the results are bit for bit
the same; only the SIMD loops are new.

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
#: rows of the bond and face scratch buffers of :func:`energy_gradient`
BOND_WORK_ROWS = 4
FACE_WORK_ROWS = 14


@njit(cache=True, fastmath=False, error_model="numpy")
def energy_gradient(x, edges, rest, inv_rest2, faces, fadj, Cs, Cb, bw, fw, g):  # pragma: no cover (jit)
    """Fill ``g`` (3N,) with dE/dx and return (E_s, E_b, W, ok).

    ``inv_rest2`` (E,) holds 1/l^2; ``fadj`` (F, 3) the three faces sharing an edge with
    each face; ``bw`` (4, E) and ``fw`` (14, max(F, N)) are scratch buffers (rows of
    struct-of-arrays columns). ``ok`` is False (and g zero) when a bead is at z <= 0 or
    not finite.

    Every gathered or scattered loop does only loads, stores and additions; the square
    roots and divisions run in separate loops over contiguous columns, which the compiler
    turns into SIMD code (a scalar square root and division per bond and per face were
    most of the time). Every floating-point operation, and the order of the additions
    into each gradient component (wall, bonds in bond order, faces in face order) and
    into each energy sum, is that of the single-pass kernel it replaced, so the results
    are bit for bit the same (tested against a copy of it).
    """
    n_beads = x.shape[0] // 3
    for i in range(n_beads):
        if not x[3 * i + 2] > 0.0:  # also catches nan
            for j in range(x.shape[0]):
                g[j] = 0.0
            return np.inf, np.inf, np.inf, False
    # ---- beads: the 12-3 wall, the gradient initialised with dW/dz
    wb = fw[13]
    for i in range(n_beads):
        inv = 1.0 / x[3 * i + 2]
        inv3 = inv * inv * inv
        inv12 = inv3 * inv3 * inv3 * inv3
        wb[i] = inv12 - inv3
        g[3 * i] = 0.0
        g[3 * i + 1] = 0.0
        g[3 * i + 2] = WALL_PREFACTOR * (-12.0 * inv12 + 3.0 * inv3) * inv
    w = 0.0
    for i in range(n_beads):
        w += wb[i]
    w *= WALL_PREFACTOR

    # ---- bonds: E_s = Cs/2 sum ((L - l)/l)^2; gather the bond vectors, then strain and
    # spring force per bond (SIMD), then scatter the forces (bond order, as before)
    ne = edges.shape[0]
    bx = bw[0]
    by = bw[1]
    bz = bw[2]
    be = bw[3]
    for e in range(ne):
        a = 3 * edges[e, 0]
        b = 3 * edges[e, 1]
        bx[e] = x[b] - x[a]
        by[e] = x[b + 1] - x[a + 1]
        bz[e] = x[b + 2] - x[a + 2]
    for e in range(ne):
        dx = bx[e]
        dy = by[e]
        dz = bz[e]
        L = np.sqrt(dx * dx + dy * dy + dz * dz)
        d = L - rest[e]
        il2 = inv_rest2[e]   # precomputed 1/l^2 saves two divisions per bond
        be[e] = d * d * il2
        c = Cs * d * il2 / L
        bx[e] = c * dx
        by[e] = c * dy
        bz[e] = c * dz
    es = 0.0
    for e in range(ne):
        a = 3 * edges[e, 0]
        b = 3 * edges[e, 1]
        es += be[e]
        fx = bx[e]
        fy = by[e]
        fz = bz[e]
        g[b] += fx
        g[b + 1] += fy
        g[b + 2] += fz
        g[a] -= fx
        g[a + 1] -= fy
        g[a + 2] -= fz
    es *= 0.5 * Cs

    # ---- faces: edge vectors (gather), then unit normals n = a/|a| with
    # a = (x1 - x0) x (x2 - x0) (SIMD; one division per face: keep 1/|a|)
    nf = faces.shape[0]
    e1x = fw[0]
    e1y = fw[1]
    e1z = fw[2]
    e2x = fw[3]
    e2y = fw[4]
    e2z = fw[5]
    nx = fw[6]
    ny = fw[7]
    nz = fw[8]
    ir = fw[9]
    mx = fw[10]
    my = fw[11]
    mz = fw[12]
    for f in range(nf):
        i0 = 3 * faces[f, 0]
        i1 = 3 * faces[f, 1]
        i2 = 3 * faces[f, 2]
        e1x[f] = x[i1] - x[i0]
        e1y[f] = x[i1 + 1] - x[i0 + 1]
        e1z[f] = x[i1 + 2] - x[i0 + 2]
        e2x[f] = x[i2] - x[i0]
        e2y[f] = x[i2 + 1] - x[i0 + 1]
        e2z[f] = x[i2 + 2] - x[i0 + 2]
    for f in range(nf):
        ax = e1y[f] * e2z[f] - e1z[f] * e2y[f]
        ay = e1z[f] * e2x[f] - e1x[f] * e2z[f]
        az = e1x[f] * e2y[f] - e1y[f] * e2x[f]
        r = 1.0 / np.sqrt(ax * ax + ay * ay + az * az)
        ir[f] = r
        nx[f] = ax * r
        ny[f] = ay * r
        nz[f] = az * r

    # ---- hinges, seen from each face: gather the three neighbours' normals (face
    # adjacency, no scatter), E_b from the three pairs (each hinge is seen from both faces:
    # half each; summing 1 - dot per pair keeps the digits that C_b (F*3/2 - sum dot / 2)
    # would cancel), and m = the sum of the neighbours' normals
    eb = 0.0
    for f in range(nf):
        f0 = fadj[f, 0]
        f1 = fadj[f, 1]
        f2 = fadj[f, 2]
        px = nx[f]
        py = ny[f]
        pz = nz[f]
        ax0 = nx[f0]
        ay0 = ny[f0]
        az0 = nz[f0]
        ax1 = nx[f1]
        ay1 = ny[f1]
        az1 = nz[f1]
        ax2 = nx[f2]
        ay2 = ny[f2]
        az2 = nz[f2]
        d0 = px * ax0 + py * ay0 + pz * az0
        d1 = px * ax1 + py * ay1 + pz * az1
        d2 = px * ax2 + py * ay2 + pz * az2
        eb += (1.0 - d0) + (1.0 - d1) + (1.0 - d2)
        mx[f] = ax0 + ax1 + ax2
        my[f] = ay0 + ay1 + ay2
        mz[f] = az0 + az1 + az2
    eb *= 0.5 * Cb
    # dE/dn = -Cb m pulled back through dE/da = (I - n n^T) dE/dn / |a| to the corners:
    # g1 = e2 x q and g2 = q x e1 (SIMD), overwriting the edge vectors
    for f in range(nf):
        px = nx[f]
        py = ny[f]
        pz = nz[f]
        qmx = mx[f]
        qmy = my[f]
        qmz = mz[f]
        dot = px * qmx + py * qmy + pz * qmz
        s_ = -Cb * ir[f]
        qx = (qmx - dot * px) * s_
        qy = (qmy - dot * py) * s_
        qz = (qmz - dot * pz) * s_
        ux = e1x[f]
        uy = e1y[f]
        uz = e1z[f]
        vx = e2x[f]
        vy = e2y[f]
        vz = e2z[f]
        e1x[f] = vy * qz - vz * qy
        e1y[f] = vz * qx - vx * qz
        e1z[f] = vx * qy - vy * qx
        e2x[f] = qy * uz - qz * uy
        e2y[f] = qz * ux - qx * uz
        e2z[f] = qx * uy - qy * ux
    for f in range(nf):
        i0 = 3 * faces[f, 0]
        i1 = 3 * faces[f, 1]
        i2 = 3 * faces[f, 2]
        g1x = e1x[f]
        g1y = e1y[f]
        g1z = e1z[f]
        g2x = e2x[f]
        g2y = e2y[f]
        g2z = e2z[f]
        g[i1] += g1x
        g[i1 + 1] += g1y
        g[i1 + 2] += g1z
        g[i2] += g2x
        g[i2 + 1] += g2y
        g[i2 + 2] += g2z
        g[i0] -= g1x + g2x
        g[i0 + 1] -= g1y + g2y
        g[i0 + 2] -= g1z + g2z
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
        self._bond_work = np.empty((BOND_WORK_ROWS, len(self._edges)))
        self._face_work = np.empty((FACE_WORK_ROWS, max(nf, mesh.N)))
        # scratch of the Hessian assembly
        self._nrm = np.empty((nf, 3))
        self._area = np.empty(nf)
        self._msum = np.empty((nf, 3))
        self._pattern: HessianPattern | None = None
        self._jn: np.ndarray | None = None

    def energy_arguments(self) -> tuple:
        """The mesh arrays, constants and scratch buffers that :func:`energy_gradient` takes
        after the positions, in its order (for compiled loops around the kernel)."""
        return (self._edges, self._rest, self._inv_rest2, self._faces, self._fadj, self.Cs, self.Cb,
                self._bond_work, self._face_work)

    # ------------------------------------------------------------ energy
    def value_and_gradient(self, xf: np.ndarray) -> tuple[float, np.ndarray]:
        """E_tot (eps) and a new gradient array (3N,) (eps/sigma) at flat ``xf`` (3N,).

        Returns ``(inf, zeros)`` if a bead is at z <= 0 (or not finite).
        """
        if xf.ndim != 1 or xf.dtype != np.float64 or not xf.flags.c_contiguous:
            xf = np.ascontiguousarray(xf, dtype=np.float64).ravel()  # (N, 3) or other dtypes
        g = np.empty(xf.shape[0])
        es, eb, w, ok = energy_gradient(xf, *self.energy_arguments(), g)
        if not ok:
            return np.inf, g
        return es + eb + w, g

    def value_and_gradient_into(self, xf: np.ndarray, g: np.ndarray) -> float:
        """Like :meth:`value_and_gradient` but writes the gradient into ``g`` (3N,)."""
        es, eb, w, ok = energy_gradient(xf, *self.energy_arguments(), g)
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

