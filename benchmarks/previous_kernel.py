"""The energy kernel of the fourth performance round, kept as a baseline.

:func:`energy_gradient_round4` is :func:`discrete.kernels.energy_gradient` as it was up
to the fifth round: one loop per item type (beads, bonds, faces, faces again), with the
square root and division of each bond and face inside the gathering and scattering
loops. The benchmark times it beside the current kernel in the same run, and uses its
time to scale this machine to the one the targets were set on (its 41.6 us at N = 812
there); the tests check that the current kernel returns the same bits.
"""
from __future__ import annotations

import numpy as np

from adhesion_common.jit import njit
from adhesion_common.potential import WALL_PREFACTOR

#: energy + gradient at N = 812 of this kernel on the machine the targets were set on (us)
REFERENCE_812_US = 41.6


@njit(cache=True, fastmath=False, error_model="numpy")
def energy_gradient_round4(x, edges, rest, inv_rest2, faces, fadj, Cs, Cb, nrm, area, msum, g):  # pragma: no cover (jit)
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


def round4_arguments(kernel) -> tuple:
    """The arguments after the positions that :func:`energy_gradient_round4` takes, for
    the mesh and constants of a :class:`discrete.kernels.ShellKernel` (scratch buffers new)."""
    nf = len(kernel._faces)
    return (kernel._edges, kernel._rest, kernel._inv_rest2, kernel._faces, kernel._fadj, kernel.Cs, kernel.Cb,
            np.empty((nf, 3)), np.empty(nf), np.empty((nf, 3)))
