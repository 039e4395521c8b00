"""Compiled (numba) energy, gradient and Hessian kernels of the discrete shell.

The numpy reference of :mod:`discrete.energy` builds many temporaries per call
(gathers, cross products, ``bincount`` scatters), which costs ~1 ms at N = 812.
Here one fused, allocation-free pass does bonds, faces, hinges and beads:

1. beads: the z > 0 check and the 12-3 wall potential, initialising the gradient;
2. bonds: strain, E_s and the spring forces, scattered straight into the gradient;
3. faces: the unnormalised normal a = (x1 - x0) x (x2 - x0), 1/|a| and n = a/|a|;
4. faces again: gather the three neighbours' normals (face adjacency, no scatter),
   1 - n_alpha . n_beta per pair (each hinge counted half from each side), and
   dE_b/dn = -C_b m (m = sum of the neighbours' normals) pulled back to the corners.

The exact sparse Hessian uses the same passes with a fixed block-CSR pattern (3x3
blocks for every pair of beads that share a hinge); every contribution has a
precomputed slot in the scalar CSR ``data`` array, so a call only fills numbers
(no COO assembly, no sort). See :func:`make_kernel`.

All kernels are ``@njit(cache=True, fastmath=False, error_model="numpy")``: strict IEEE arithmetic, so the
numbers equal the reference to round-off (tested to 1e-12 relative), and compiled
code is cached on disk so a fresh process does not recompile.

Units: positions sigma, energies eps, gradients eps/sigma, Hessians eps/sigma^2.
"""
from __future__ import annotations

import os
import sys
import tempfile
from dataclasses import dataclass


def _ensure_cache_dir() -> None:
    """Point numba's cache somewhere writable before numba is imported.

    numba caches next to the source (``discrete/__pycache__``) and falls back to a
    user-wide directory; on a read-only install without a usable HOME both can fail
    and every process would recompile (~10 s). We only set ``NUMBA_CACHE_DIR`` when
    the user has not and the package directory is not writable.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    here = os.path.dirname(os.path.abspath(__file__))
    if os.access(here, os.W_OK):
        return
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    for cand in (os.path.join(base, "shell-adhesion", "numba"),
                 os.path.join(tempfile.gettempdir(), f"shell-adhesion-numba-{os.getuid()}")):
        try:
            os.makedirs(cand, exist_ok=True)
        except OSError:
            continue
        if os.access(cand, os.W_OK):
            os.environ["NUMBA_CACHE_DIR"] = cand
            if "numba" in sys.modules:  # already imported: tell its config too
                import numba.core.config as _cfg

                _cfg.CACHE_DIR = cand
            return


_ensure_cache_dir()

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
from numba import njit  # noqa: E402

from adhesion_common.potential import WALL_PREFACTOR  # noqa: E402

from .mesh import ShellMesh  # noqa: E402


# ====================================================================== energy
@njit(cache=True, fastmath=False, error_model="numpy")
def _energy_gradient(x, edges, rest, inv_rest2, faces, fadj, Cs, Cb, nrm, area, msum, g):  # pragma: no cover (jit)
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
def _energy_only(x, edges, rest, faces, hinges, Cs, Cb):  # pragma: no cover (jit)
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
        na = _unit_normal(x, faces, hinges[h, 0])
        nb = _unit_normal(x, faces, hinges[h, 1])
        eb += Cb * (1.0 - (na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2]))
    w = 0.0
    for i in range(n_beads):
        z = x[3 * i + 2]
        inv3 = 1.0 / (z * z * z)
        w += inv3 * inv3 * inv3 * inv3 - inv3
    return 0.5 * Cs * es, eb, WALL_PREFACTOR * w


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _unit_normal(x, faces, f):  # pragma: no cover (jit)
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
    r = np.sqrt(ax * ax + ay * ay + az * az)
    return (ax / r, ay / r, az / r)


# ====================================================================== Hessian
@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _add_block(data, base, rowlen, p, M, scale, transpose):  # pragma: no cover (jit)
    """data[block p] += scale * M (or M^T): one 3x3 block of the scalar CSR array."""
    b = base[p]
    rl = rowlen[p]
    for r_ in range(3):
        for c in range(3):
            if transpose:
                data[b + r_ * rl + c] += scale * M[c, r_]
            else:
                data[b + r_ * rl + c] += scale * M[r_, c]


@njit(cache=True, fastmath=False, error_model="numpy")
def _hessian(x, edges, rest, faces, hinges, Cs, Cb, bond_blk, face_blk, hinge_blk, diag_blk,
             base, rowlen, nrm, area, msum, jn, data):  # pragma: no cover (jit)
    """Fill the CSR ``data`` array with the exact Hessian of E_tot at ``x``.

    Block slots: ``bond_blk`` (E, 4) = (aa, ab, ba, bb); ``face_blk`` (F, 9) = (i, j)
    corner pairs; ``hinge_blk`` (E, 9) = (corner i of face alpha, corner j of face beta),
    the transposed block going to (j, i) is found in ``hinge_blk`` of the swapped pair
    via ``transpose`` below; ``diag_blk`` (N,). ``jn`` (F, 3, 3, 3) scratch holds
    dn/dx_corner for every face.
    """
    for i in range(data.shape[0]):
        data[i] = 0.0
    K = np.empty((3, 3))
    # ---- stretching: per bond the 6x6 [[K, -K], [-K, K]] with
    # K = Cs/l^2 [u u^T + (1 - l/L)(I - u u^T)]
    for e in range(edges.shape[0]):
        a = edges[e, 0]
        b = edges[e, 1]
        d0 = x[3 * b] - x[3 * a]
        d1 = x[3 * b + 1] - x[3 * a + 1]
        d2 = x[3 * b + 2] - x[3 * a + 2]
        L = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        u = (d0 / L, d1 / L, d2 / L)
        l0 = rest[e]
        c = Cs / (l0 * l0)
        t = 1.0 - l0 / L
        for r_ in range(3):
            for s_ in range(3):
                uu = u[r_] * u[s_]
                K[r_, s_] = c * (uu + t * ((1.0 if r_ == s_ else 0.0) - uu))
        _add_block(data, base, rowlen, bond_blk[e, 0], K, 1.0, False)
        _add_block(data, base, rowlen, bond_blk[e, 1], K, -1.0, False)
        _add_block(data, base, rowlen, bond_blk[e, 2], K, -1.0, False)
        _add_block(data, base, rowlen, bond_blk[e, 3], K, 1.0, False)

    # ---- normals, |a| and neighbour sums m (as in the gradient)
    nf = faces.shape[0]
    for f in range(nf):
        n = _unit_normal(x, faces, f)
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
        area[f] = np.sqrt(ax * ax + ay * ay + az * az)
        for c in range(3):
            nrm[f, c] = n[c]
            msum[f, c] = 0.0
    for h in range(hinges.shape[0]):
        fa = hinges[h, 0]
        fb = hinges[h, 1]
        for c in range(3):
            msum[fa, c] += nrm[fb, c]
            msum[fb, c] += nrm[fa, c]

    # ---- bending, face-local part. With a(x) the unnormalised normal, n = a/r,
    # P = I - n n^T, J_i = da/dx_i = [x_{i-1} - x_{i+1}]_x (skew matrix of the cross
    # product), E_face = -Cb m . n:
    #   H_aa = Cb (q n^T + n q^T + (m.n) P) / r^2,  q = P m
    #   g_a  = -Cb q / r
    #   H_ij = J_i^T H_aa J_j + (second derivative of a, bilinear in x):
    #          block (i, i+1) = -[g_a]_x, block (i+1, i) = +[g_a]_x
    J = np.empty((3, 3, 3))   # J[i] = da/dx_i
    Haa = np.empty((3, 3))
    T = np.empty((3, 3))
    B = np.empty((3, 3))
    S = np.empty((3, 3))
    P = np.empty((3, 3))
    for f in range(nf):
        r = area[f]
        n = (nrm[f, 0], nrm[f, 1], nrm[f, 2])
        m = (msum[f, 0], msum[f, 1], msum[f, 2])
        mn = m[0] * n[0] + m[1] * n[1] + m[2] * n[2]
        q = (m[0] - mn * n[0], m[1] - mn * n[1], m[2] - mn * n[2])
        for i in range(3):
            for j in range(3):
                P[i, j] = (1.0 if i == j else 0.0) - n[i] * n[j]
                Haa[i, j] = Cb * (q[i] * n[j] + n[i] * q[j] + mn * P[i, j]) / (r * r)
        for k in range(3):
            vp = faces[f, (k + 2) % 3]
            vn = faces[f, (k + 1) % 3]
            w0 = x[3 * vp] - x[3 * vn]
            w1 = x[3 * vp + 1] - x[3 * vn + 1]
            w2 = x[3 * vp + 2] - x[3 * vn + 2]
            # [w]_x
            J[k, 0, 0] = 0.0
            J[k, 0, 1] = -w2
            J[k, 0, 2] = w1
            J[k, 1, 0] = w2
            J[k, 1, 1] = 0.0
            J[k, 1, 2] = -w0
            J[k, 2, 0] = -w1
            J[k, 2, 1] = w0
            J[k, 2, 2] = 0.0
            # dn/dx_k = P J_k / r, kept for the hinge cross terms
            for i in range(3):
                for j in range(3):
                    jn[f, k, i, j] = (P[i, 0] * J[k, 0, j] + P[i, 1] * J[k, 1, j] + P[i, 2] * J[k, 2, j]) / r
        ga = (-Cb * q[0] / r, -Cb * q[1] / r, -Cb * q[2] / r)
        S[0, 0] = 0.0
        S[0, 1] = -ga[2]
        S[0, 2] = ga[1]
        S[1, 0] = ga[2]
        S[1, 1] = 0.0
        S[1, 2] = -ga[0]
        S[2, 0] = -ga[1]
        S[2, 1] = ga[0]
        S[2, 2] = 0.0
        for i in range(3):
            # T = H_aa J_i ... we need J_i^T H_aa J_j: first T = J_i^T H_aa
            for r_ in range(3):
                for c in range(3):
                    T[r_, c] = J[i, 0, r_] * Haa[0, c] + J[i, 1, r_] * Haa[1, c] + J[i, 2, r_] * Haa[2, c]
            for j in range(3):
                for r_ in range(3):
                    for c in range(3):
                        B[r_, c] = T[r_, 0] * J[j, 0, c] + T[r_, 1] * J[j, 1, c] + T[r_, 2] * J[j, 2, c]
                if j == (i + 1) % 3:
                    for r_ in range(3):
                        for c in range(3):
                            B[r_, c] -= S[r_, c]
                elif i == (j + 1) % 3:
                    for r_ in range(3):
                        for c in range(3):
                            B[r_, c] += S[r_, c]
                _add_block(data, base, rowlen, face_blk[f, 3 * i + j], B, 1.0, False)

    # ---- bending, hinge cross part: d2(-Cb n_a . n_b)/dx_i(a) dx_j(b) = -Cb Jn_a,i^T Jn_b,j
    for h in range(hinges.shape[0]):
        fa = hinges[h, 0]
        fb = hinges[h, 1]
        for i in range(3):
            for j in range(3):
                for r_ in range(3):
                    for c in range(3):
                        B[r_, c] = (jn[fa, i, 0, r_] * jn[fb, j, 0, c] + jn[fa, i, 1, r_] * jn[fb, j, 1, c]
                                    + jn[fa, i, 2, r_] * jn[fb, j, 2, c])
                _add_block(data, base, rowlen, hinge_blk[h, 3 * i + j], B, -Cb, False)
                _add_block(data, base, rowlen, hinge_blk[h, 9 + 3 * j + i], B, -Cb, True)

    # ---- wall: only zz
    for i in range(x.shape[0] // 3):
        z = x[3 * i + 2]
        inv = 1.0 / z
        inv3 = inv * inv * inv
        p = diag_blk[i]
        data[base[p] + 2 * rowlen[p] + 2] += WALL_PREFACTOR * (156.0 * inv3 * inv3 * inv3 * inv3 - 12.0 * inv3) * inv * inv


# ====================================================================== pattern
@dataclass(frozen=True)
class HessianPattern:
    """Fixed CSR pattern of the Hessian (3x3 blocks for beads sharing a hinge).

    Attributes
    ----------
    indptr, indices : int arrays
        Scalar CSR structure of the (3N, 3N) matrix, sorted column indices.
    base, rowlen : (nnzb,) int arrays
        For block p: index of its (0, 0) entry in ``data`` and the scalar row length.
    bond_blk : (E, 4), face_blk : (F, 9), hinge_blk : (E, 18), diag_blk : (N,)
        Block numbers of every contribution (see :func:`_hessian`).
    """

    indptr: np.ndarray
    indices: np.ndarray
    base: np.ndarray
    rowlen: np.ndarray
    bond_blk: np.ndarray
    face_blk: np.ndarray
    hinge_blk: np.ndarray
    diag_blk: np.ndarray
    n: int

    @property
    def nnz(self) -> int:
        return int(self.indptr[-1])


def hessian_pattern(mesh: ShellMesh) -> HessianPattern:
    """Build the block pattern and every contribution's slot for ``mesh`` (once per mesh)."""
    N = mesh.N
    hv = mesh.hinge_vertices
    i = np.repeat(hv, 4, axis=1).ravel()
    j = np.tile(hv, (1, 4)).ravel()
    keys = np.unique(i * N + j)                  # block-row-major order
    brow = keys // N
    bcol = keys % N
    bptr = np.zeros(N + 1, dtype=np.int64)
    np.add.at(bptr, brow + 1, 1)
    bptr = np.cumsum(bptr)
    nb_row = np.diff(bptr)

    def blk(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        k = a.astype(np.int64) * N + b
        p = np.searchsorted(keys, k)
        assert np.all(keys[p] == k), "contribution outside the Hessian pattern"
        return p.astype(np.int64)

    base = 9 * bptr[brow] + 3 * (np.arange(len(keys)) - bptr[brow])
    rowlen = 3 * nb_row[brow]
    # scalar CSR structure
    indptr = np.empty(3 * N + 1, dtype=np.int64)
    indptr[0] = 0
    row_len = np.repeat(3 * nb_row, 3)
    indptr[1:] = np.cumsum(row_len)
    indices = np.empty(9 * len(keys), dtype=np.int64)
    for r in range(3):
        # entry (r, c) of block p sits at base + r*rowlen + c
        for c in range(3):
            indices[base + r * rowlen + c] = 3 * bcol + c
    e = mesh.edges
    bond_blk = np.stack([blk(e[:, 0], e[:, 0]), blk(e[:, 0], e[:, 1]),
                         blk(e[:, 1], e[:, 0]), blk(e[:, 1], e[:, 1])], axis=1)
    fv = mesh.faces
    face_blk = np.stack([blk(fv[:, a], fv[:, b]) for a in range(3) for b in range(3)], axis=1)
    fa = fv[mesh.hinges[:, 0]]
    fb = fv[mesh.hinges[:, 1]]
    hinge_blk = np.stack([blk(fa[:, a], fb[:, b]) for a in range(3) for b in range(3)]
                         + [blk(fb[:, b], fa[:, a]) for b in range(3) for a in range(3)], axis=1)
    diag_blk = blk(np.arange(N), np.arange(N))
    idx_dtype = np.int32 if 9 * len(keys) < 2**31 else np.int64
    return HessianPattern(indptr=indptr.astype(idx_dtype), indices=indices.astype(idx_dtype),
                          base=base.astype(np.int64), rowlen=rowlen.astype(np.int64),
                          bond_blk=np.ascontiguousarray(bond_blk), face_blk=np.ascontiguousarray(face_blk),
                          hinge_blk=np.ascontiguousarray(hinge_blk), diag_blk=diag_blk, n=3 * N)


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

    # ------------------------------------------------------------ energy
    def value_and_gradient(self, xf: np.ndarray) -> tuple[float, np.ndarray]:
        """E_tot (eps) and a new gradient array (3N,) (eps/sigma) at flat ``xf`` (3N,).

        Returns ``(inf, zeros)`` if a bead is at z <= 0 (or not finite).
        """
        if xf.ndim != 1 or xf.dtype != np.float64 or not xf.flags.c_contiguous:
            xf = np.ascontiguousarray(xf, dtype=np.float64).ravel()  # (N, 3) or other dtypes
        g = np.empty(xf.shape[0])
        es, eb, w, ok = _energy_gradient(xf, self._edges, self._rest, self._inv_rest2, self._faces, self._fadj,
                                         self.Cs, self.Cb, self._nrm, self._area, self._msum, g)
        if not ok:
            return np.inf, g
        return es + eb + w, g

    def value_and_gradient_into(self, xf: np.ndarray, g: np.ndarray) -> float:
        """Like :meth:`value_and_gradient` but writes the gradient into ``g`` (3N,)."""
        es, eb, w, ok = _energy_gradient(xf, self._edges, self._rest, self._inv_rest2, self._faces, self._fadj,
                                         self.Cs, self.Cb, self._nrm, self._area, self._msum, g)
        return es + eb + w if ok else np.inf

    def value(self, xf: np.ndarray) -> float:
        """E_tot (eps) only (inf if a bead is at z <= 0)."""
        xf = np.ascontiguousarray(xf, dtype=np.float64).ravel()
        es, eb, w = _energy_only(xf, self._edges, self._rest, self._faces, self._hinges, self.Cs, self.Cb)
        return es + eb + w

    def terms(self, xf: np.ndarray) -> tuple[float, float, float]:
        """(E_s, E_b, W) in eps at flat or (N, 3) positions."""
        xf = np.ascontiguousarray(xf, dtype=np.float64).ravel()
        return _energy_only(xf, self._edges, self._rest, self._faces, self._hinges, self.Cs, self.Cb)

    # ------------------------------------------------------------ Hessian
    @property
    def pattern(self) -> HessianPattern:
        """The CSR pattern, built on first use (a few ms)."""
        if self._pattern is None:
            self._pattern = _cached_pattern(self.mesh)
            self._jn = np.empty((len(self._faces), 3, 3, 3))
        return self._pattern

    def hessian_data(self, xf: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The CSR ``data`` array of the Hessian in :attr:`pattern` order (filled in place)."""
        pat = self.pattern
        data = np.empty(pat.nnz) if out is None else out
        _hessian(np.ascontiguousarray(xf, dtype=np.float64).ravel(), self._edges, self._rest, self._faces,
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


_PATTERNS: dict[int, tuple[ShellMesh, HessianPattern]] = {}


def _cached_pattern(mesh: ShellMesh) -> HessianPattern:
    # meshes hash by identity; keep a strong ref to the mesh so the id stays valid
    hit = _PATTERNS.get(id(mesh))
    if hit is not None and hit[0] is mesh:
        return hit[1]
    pat = hessian_pattern(mesh)
    if len(_PATTERNS) > 8:
        _PATTERNS.clear()
    _PATTERNS[id(mesh)] = (mesh, pat)
    return pat


def make_kernel(mesh: ShellMesh, constants) -> ShellKernel:
    """Compiled kernel object for ``mesh`` and ``constants`` (see :class:`ShellKernel`)."""
    return ShellKernel(mesh, constants)


# ====================================================================== compiled L-BFGS
# The Python L-BFGS of discrete.minimize spends ~5x more time in its own loop (two-loop
# recursion over 20 pairs, line-search bookkeeping: ~40 small numpy calls) than in the
# energy at N = 812. This is the same algorithm, statement by statement (same initial
# step, same memory, same round-off-robust Wolfe line search with the same constants and
# bracketing rules), compiled as one loop around the fused energy kernel.

@njit(cache=True, fastmath=False, error_model="numpy")
def _dot(a, b):  # pragma: no cover (jit)
    # eight independent partial sums: strict IEEE forbids the compiler to reassociate a
    # single running sum, whose add latency would then bound the whole L-BFGS loop
    n = a.shape[0]
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
    n8 = n - n % 8
    for i in range(0, n8, 8):
        s0 += a[i] * b[i]
        s1 += a[i + 1] * b[i + 1]
        s2 += a[i + 2] * b[i + 2]
        s3 += a[i + 3] * b[i + 3]
        s4 += a[i + 4] * b[i + 4]
        s5 += a[i + 5] * b[i + 5]
        s6 += a[i + 6] * b[i + 6]
        s7 += a[i + 7] * b[i + 7]
    for i in range(n8, n):
        s0 += a[i] * b[i]
    return ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))


@njit(cache=True, fastmath=False, error_model="numpy")
def _absmax(a):  # pragma: no cover (jit)
    m = 0.0
    for i in range(a.shape[0]):
        v = abs(a[i])
        if v > m:
            m = v
    return m


@njit(cache=True, fastmath=False, error_model="numpy")
def _wolfe(x, f0, g0, p, alpha0, c1, c2, max_evals, eps_scale, xt, gt, gbest, gnew,
           edges, rest, inv_rest2, faces, fadj, Cs, Cb, nrm, area, msum):  # pragma: no cover (jit)
    """Strong-Wolfe line search robust to energy round-off, statement by statement
    :func:`discrete.minimize._line_search`. On success ``gnew`` holds the gradient at
    ``x + a p``. Returns (found, a, f, evaluations)."""
    n = x.shape[0]
    d0 = _dot(g0, p)
    eps_f = 1e-12 * (abs(f0) + 1.0) * eps_scale
    lo = 0.0
    dlo = d0
    hi = -1.0       # "None"
    dhi = 0.0
    dhi_set = False
    a = alpha0
    have_best = False
    best_a = 0.0
    best_f = np.inf
    ft = np.inf
    nev = 0
    for _ in range(max_evals):
        for i in range(n):
            xt[i] = x[i] + a * p[i]
        es, eb, w, ok = _energy_gradient(xt, edges, rest, inv_rest2, faces, fadj, Cs, Cb, nrm, area, msum, gt)
        nev += 1
        ft = es + eb + w if ok else np.inf
        if not np.isfinite(ft):
            hi = a
            dhi_set = False
        else:
            d = _dot(gt, p)
            energy_ok = ft <= f0 + c1 * a * d0 + eps_f
            if energy_ok and abs(d) <= -c2 * d0:
                for i in range(n):
                    gnew[i] = gt[i]
                return True, a, ft, nev
            if not energy_ok:
                hi = a
                dhi = d
                dhi_set = True
            elif d > 0:
                hi = a
                dhi = d
                dhi_set = True
                if (not have_best) or ft < best_f:
                    have_best = True
                    best_a = a
                    best_f = ft
                    for i in range(n):
                        gbest[i] = gt[i]
            else:
                lo = a
                dlo = d
                if (not have_best) or ft <= best_f:
                    have_best = True
                    best_a = a
                    best_f = ft
                    for i in range(n):
                        gbest[i] = gt[i]
        if hi < 0.0:
            a = 4.0 * a
            continue
        width = hi - lo
        if dhi_set and dhi > 0 and dlo < 0:
            a = lo - dlo * width / (dhi - dlo)
            a = min(max(a, lo + 0.05 * width), hi - 0.05 * width)
        else:
            a = lo + 0.25 * width if not np.isfinite(ft) else lo + 0.5 * width
        if width <= 1e-16 * max(1.0, hi):
            break
    if have_best and best_a > 0 and best_f <= f0 + eps_f:
        for i in range(n):
            gnew[i] = gbest[i]
        return True, best_a, best_f, nev
    return False, 0.0, np.inf, nev


@njit(cache=True, fastmath=False, error_model="numpy")
def _lbfgs_loop(x, edges, rest, inv_rest2, faces, fadj, Cs, Cb, nrm, area, msum,
                gtol, max_iterations, memory, L0, c1, c2, max_evals):  # pragma: no cover (jit)
    """Run L-BFGS in place on ``x`` (3N,). Returns (f, g, iterations, evaluations, reason)
    with reason 0 = stopped by gtol or a non-finite energy, 1 = max_iterations,
    2 = line_search_failure."""
    n = x.shape[0]
    g = np.empty(n)
    es, eb, w, ok = _energy_gradient(x, edges, rest, inv_rest2, faces, fadj, Cs, Cb, nrm, area, msum, g)
    f = es + eb + w if ok else np.inf
    nev = 1
    S = np.empty((memory, n))
    Y = np.empty((memory, n))
    RHO = np.empty(memory)
    alphas = np.empty(memory)
    m = 0          # stored pairs
    head = 0       # ring index of the oldest pair
    q = np.empty(n)
    p = np.empty(n)
    xt = np.empty(n)
    gt = np.empty(n)
    gbest = np.empty(n)
    gnew = np.empty(n)
    reason = 1
    it = 0
    failures = 0
    eps_scale = max(1.0, np.sqrt(n) / 10.0)
    while it < max_iterations and np.isfinite(f):
        if _absmax(g) <= gtol:
            reason = 0
            break
        # ---- two-loop recursion
        for i in range(n):
            q[i] = g[i]
        for jj in range(m - 1, -1, -1):
            j = (head + jj) % memory
            a_ = RHO[j] * _dot(S[j], q)
            alphas[jj] = a_
            for i in range(n):
                q[i] -= a_ * Y[j, i]
        if m > 0:
            jl = (head + m - 1) % memory
            sc = _dot(S[jl], Y[jl]) / _dot(Y[jl], Y[jl])
        else:
            sc = 0.01 * L0 / max(_absmax(g), 1e-300)
        for i in range(n):
            q[i] *= sc
        for jj in range(m):
            j = (head + jj) % memory
            b_ = RHO[j] * _dot(Y[j], q)
            coef = alphas[jj] - b_
            for i in range(n):
                q[i] += coef * S[j, i]
        for i in range(n):
            p[i] = -q[i]
        if _dot(g, p) >= 0.0:
            m = 0
            head = 0
            sc = 0.01 * L0 / max(_absmax(g), 1e-300)
            for i in range(n):
                p[i] = -g[i] * sc
        # ---- line search (discrete.minimize._line_search)
        found, acc_a, acc_f, nls = _wolfe(x, f, g, p, 1.0, c1, c2, max_evals, eps_scale, xt, gt, gbest, gnew,
                                          edges, rest, inv_rest2, faces, fadj, Cs, Cb, nrm, area, msum)
        nev += nls
        if not found:
            failures += 1
            if failures > 2 or m == 0:
                reason = 2
                break
            m = 0
            head = 0
            continue
        failures = 0
        # ---- update the pairs (only if s.y > 0, as in the Python version) and the iterate
        sy = 0.0
        for i in range(n):
            sy += (acc_a * p[i]) * (gnew[i] - g[i])
        if sy > 1e-300:
            if m == memory:      # drop the oldest pair
                j = head
                head = (head + 1) % memory
            else:
                j = (head + m) % memory
                m += 1
            for i in range(n):
                S[j, i] = acc_a * p[i]
                Y[j, i] = gnew[i] - g[i]
            RHO[j] = 1.0 / sy
        for i in range(n):
            x[i] += acc_a * p[i]
            g[i] = gnew[i]
        f = acc_f
        it += 1
    if reason == 1 and it < max_iterations:
        reason = 0  # left the loop on a non-finite energy
    return f, g, it, nev, reason


def lbfgs_compiled(kernel: ShellKernel, x0: np.ndarray, gtol: float, max_iterations: int,
                   memory: int = 20, max_evals: int = 40) -> tuple[np.ndarray, float, np.ndarray, int, int, int]:
    """Run the compiled L-BFGS from ``x0`` with ``kernel``'s energy.

    Returns
    -------
    x, f, g, iterations, evaluations, reason
        ``reason``: 0 gtol or non-finite energy, 1 iteration limit, 2 line-search failure.
    """
    x = np.array(x0, dtype=np.float64).ravel()
    f, g, it, nev, reason = _lbfgs_loop(x, kernel._edges, kernel._rest, kernel._inv_rest2, kernel._faces,
                                        kernel._fadj, kernel.Cs, kernel.Cb, kernel._nrm, kernel._area,
                                        kernel._msum, float(gtol), int(max_iterations), int(memory),
                                        float(kernel.mesh.L0), 1e-4, 0.9, int(max_evals))
    return x, float(f), g, int(it), int(nev), int(reason)


@njit(cache=True, fastmath=False, error_model="numpy")
def _cg_loop(x, edges, rest, inv_rest2, faces, fadj, Cs, Cb, nrm, area, msum,
             gtol, max_iterations, L0, c1, c2, max_evals):  # pragma: no cover (jit)
    """Polak-Ribiere+ CG in place on ``x``, statement by statement
    :func:`discrete.minimize.conjugate_gradient`. Returns (f, g, iterations, evaluations,
    reason) with the reason codes of :func:`_lbfgs_loop`."""
    n = x.shape[0]
    g = np.empty(n)
    es, eb, w, ok = _energy_gradient(x, edges, rest, inv_rest2, faces, fadj, Cs, Cb, nrm, area, msum, g)
    f = es + eb + w if ok else np.inf
    nev = 1
    p = np.empty(n)
    for i in range(n):
        p[i] = -g[i]
    xt = np.empty(n)
    gt = np.empty(n)
    gbest = np.empty(n)
    gnew = np.empty(n)
    eps_scale = max(1.0, np.sqrt(n) / 10.0)
    alpha = 0.01 * L0 / max(_absmax(g), 1e-300)
    reason = 1
    it = 0
    while it < max_iterations and np.isfinite(f):
        if _absmax(g) <= gtol:
            reason = 0
            break
        d = _dot(g, p)
        if d >= 0:
            for i in range(n):
                p[i] = -g[i]
        found, a, fn, nls = _wolfe(x, f, g, p, alpha, c1, c2, max_evals, eps_scale, xt, gt, gbest, gnew,
                                   edges, rest, inv_rest2, faces, fadj, Cs, Cb, nrm, area, msum)
        nev += nls
        if not found:
            steepest = True
            for i in range(n):
                if p[i] != -g[i]:
                    steepest = False
                    break
            if steepest:
                reason = 2
                break
            for i in range(n):
                p[i] = -g[i]  # restart along steepest descent once
            found, a, fn, nls = _wolfe(x, f, g, p, 0.01 * L0 / max(_absmax(g), 1e-300), c1, c2, max_evals,
                                       eps_scale, xt, gt, gbest, gnew, edges, rest, inv_rest2, faces, fadj,
                                       Cs, Cb, nrm, area, msum)
            nev += nls
            if not found:
                reason = 2
                break
        for i in range(n):
            x[i] += a * p[i]
        gg = _dot(g, g)
        for i in range(n):
            gt[i] = gnew[i] - g[i]  # gt is free here: y = g_new - g
        beta = max(0.0, _dot(gnew, gt) / gg)
        d_old = _dot(g, p)
        for i in range(n):
            p[i] = -gnew[i] + beta * p[i]
        d_new = _dot(gnew, p)
        alpha = a * d_old / d_new if d_new < 0 else 0.01 * L0 / max(_absmax(gnew), 1e-300)
        f = fn
        for i in range(n):
            g[i] = gnew[i]
        it += 1
    if reason == 1 and it < max_iterations:
        reason = 0
    return f, g, it, nev, reason


def cg_compiled(kernel: ShellKernel, x0: np.ndarray, gtol: float, max_iterations: int,
                max_evals: int = 40) -> tuple[np.ndarray, float, np.ndarray, int, int, int]:
    """Run the compiled Polak-Ribiere+ CG from ``x0``; returns as :func:`lbfgs_compiled`."""
    x = np.array(x0, dtype=np.float64).ravel()
    f, g, it, nev, reason = _cg_loop(x, kernel._edges, kernel._rest, kernel._inv_rest2, kernel._faces,
                                     kernel._fadj, kernel.Cs, kernel.Cb, kernel._nrm, kernel._area,
                                     kernel._msum, float(gtol), int(max_iterations), float(kernel.mesh.L0),
                                     1e-4, 0.1, int(max_evals))
    return x, float(f), g, int(it), int(nev), int(reason)
