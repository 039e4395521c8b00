"""Exact sparse Hessian of the discrete shell's E_tot, assembled by a compiled kernel.

The Hessian has a fixed block-CSR pattern (3x3 blocks for every pair of beads that
share a hinge); every bond, face, hinge and wall contribution has a precomputed slot in
the scalar CSR ``data`` array (:func:`hessian_pattern`, once per mesh), so a call of
:func:`hessian_fill` only fills numbers (no COO assembly, no sort).
:class:`discrete.kernels.ShellKernel` is the user-facing entry point.

Units: positions sigma, Hessian entries eps/sigma^2.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adhesion_common.potential import WALL_PREFACTOR

from adhesion_common.jit import njit

from .face_geometry import unit_normal
from .mesh import ShellMesh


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
def hessian_fill(x, edges, rest, faces, hinges, Cs, Cb, bond_blk, face_blk, hinge_blk, diag_blk,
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
        n = unit_normal(x, faces, f)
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
        Block numbers of every contribution (see :func:`hessian_fill`).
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


_PATTERNS: dict[int, tuple[ShellMesh, HessianPattern]] = {}


def cached_pattern(mesh: ShellMesh) -> HessianPattern:
    # meshes hash by identity; keep a strong ref to the mesh so the id stays valid
    hit = _PATTERNS.get(id(mesh))
    if hit is not None and hit[0] is mesh:
        return hit[1]
    pat = hessian_pattern(mesh)
    if len(_PATTERNS) > 8:
        _PATTERNS.clear()
    _PATTERNS[id(mesh)] = (mesh, pat)
    return pat
