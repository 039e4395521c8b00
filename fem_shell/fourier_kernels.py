"""Compiled kernels of the Fourier analysis (:mod:`fem_shell.fourier`): the m-independent parts.

Three loops that the numpy forms paid for in temporaries and call overhead (a 200-element
meridian has 1200 quadrature points, each with an 18 x 18 pointwise Hessian):

* :func:`strain_hessians`: the pointwise Hessian of a quadratic form of the frame strains
  (membrane, drilling, transverse shear, bending), ``J^T D J + sum_k sigma_k e_k''`` in the
  18 local quantities, from the strains' first-order parts J and their rotation-bilinear
  second-order parts (the structured form of :mod:`fem_shell.fourier_density`, point by
  point, skipping the structural zeros);
* :func:`element_parts`: the element matrices of the theta-integrated second variation,
  ``K0, K1, K2`` (class A), ``K0B`` (class B) and the metric ``M1``, from the pointwise
  Hessians through the selection maps of the harmonic fields;
* :func:`scatter_band`: the sum of element matrices on the free unknowns of a harmonic
  block in upper band storage, adding into every band entry in element order (the
  order of the reference ``np.bincount``, so the band is bitwise that of the same
  element matrices scattered by numpy).

Strains (in this order): E11, E22, g12, wd, g1, g2, B11, B22, tw, ta.
"""
from __future__ import annotations

import numpy as np

from adhesion_common.jit import njit

#: number of local quantities (6 fields, their s- and theta-derivatives)
NLOC = 18
#: the frame strains of the 3-D density, in the order of the kernels' arrays
STRAIN_NAMES = ("E11", "E22", "g12", "wd", "g1", "g2", "B11", "B22", "tw", "ta")
NSTRAIN = len(STRAIN_NAMES)


@njit(cache=True)
def _levi(i: int, j: int, k: int) -> float:
    if i == j or j == k or i == k:
        return 0.0
    return 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0


@njit(cache=True)
def _rotated(v0, gv, c, g, b) -> None:
    """E^T v to second order for v = v0 + gv.xi: c (3,), g (3, 18), b (3, 3, 18) with the
    quadratic part sum_{a, l} b[i, a, l] w_a xi_l (w = xi[3:6])."""
    for i in range(3):
        c[i] = v0[i]
        for l in range(NLOC):
            g[i, l] = gv[i, l]
            for a in range(3):
                b[i, a, l] = 0.0
    for i in range(3):
        for j in range(3):
            for k in range(3):
                e = _levi(i, j, k)
                if e != 0.0:
                    g[i, 3 + j] -= e * v0[k]
                    for l in range(NLOC):
                        if gv[k, l] != 0.0:
                            b[i, j, l] -= e * gv[k, l]
    for i in range(3):
        for j in range(3):
            b[i, i, 3 + j] += 0.5 * v0[j]
            b[i, j, 3 + j] -= 0.5 * v0[i]


@njit(cache=True)
def _add_rate(first: int, g, b) -> None:
    """Add axial(E^T dE) = dw - w x dw / 2 for dw = xi[first:first+3] to (g, b)."""
    for i in range(3):
        g[i, first + i] += 1.0
        for j in range(3):
            for k in range(3):
                e = _levi(i, j, k)
                if e != 0.0:
                    b[i, j, first + k] -= 0.5 * e


@njit(cache=True)
def _frame_component(comp: int, cp: float, sp: float, scale: float, c, g, b, oc, og, ob, k: int, coef: float) -> None:
    """Add coef * (component ``comp`` of the frame transform of (c, g, b), times scale) to strain k."""
    if comp == 0:
        x0, x2 = cp, sp
    elif comp == 1:
        x0, x2 = 0.0, 0.0
    else:
        x0, x2 = -sp, cp
    if comp == 1:
        oc[k] += coef * (c[1] * scale)
        for l in range(NLOC):
            og[k, l] += coef * (g[1, l] * scale)
            for a in range(3):
                ob[k, a, l] += coef * (b[1, a, l] * scale)
        return
    oc[k] += coef * ((x0 * c[0] + x2 * c[2]) * scale)
    for l in range(NLOC):
        og[k, l] += coef * ((x0 * g[0, l] + x2 * g[2, l]) * scale)
        for a in range(3):
            ob[k, a, l] += coef * ((x0 * b[0, a, l] + x2 * b[2, a, l]) * scale)


@njit(cache=True)
def strain_hessians(r, dr, z, dz, psi, dpsi, r0, a0, g0, psi0, dpsi0, D, lin, weight) -> np.ndarray:
    """Pointwise Hessians (P, 18, 18) of ``weight * F(e)``, ``F = e.D.e/2 + lin.e``, of the
    ten frame strains e (order :data:`STRAIN_NAMES`) in the 18 local quantities.

    Inputs are the axisymmetric state and reference at the P points (arrays (P,)), the
    symmetric (10, 10) matrix D and the (10,) linear coefficients ``lin``.
    """
    H = np.empty((r.shape[0], NLOC, NLOC))
    strain_hessians_into(r, dr, z, dz, psi, dpsi, r0, a0, g0, psi0, dpsi0, D, lin, weight, H)
    return H


@njit(cache=True)
def strain_hessians_into(r, dr, z, dz, psi, dpsi, r0, a0, g0, psi0, dpsi0, D, lin, weight, H) -> None:
    """:func:`strain_hessians` written into ``H`` (P, 18, 18), which it overwrites (a
    buffer kept between calls: no fresh pages per equilibrium)."""
    P = r.shape[0]
    H[:, :, :] = 0.0
    v0 = np.zeros(3)
    gv = np.zeros((3, NLOC))
    cx, gx, bx = np.zeros(3), np.zeros((3, NLOC)), np.zeros((3, 3, NLOC))
    ct, gt, bt = np.zeros(3), np.zeros((3, NLOC)), np.zeros((3, 3, NLOC))
    cz, gz, bz = np.zeros(3), np.zeros((3, NLOC)), np.zeros((3, 3, NLOC))
    cs, gs, bs = np.zeros(3), np.zeros((3, NLOC)), np.zeros((3, 3, NLOC))
    ec = np.zeros(NSTRAIN)
    eg = np.zeros((NSTRAIN, NLOC))
    eb = np.zeros((NSTRAIN, 3, NLOC))
    DJ = np.zeros((NSTRAIN, NLOC))
    sig = np.zeros(NSTRAIN)
    zero_g = np.zeros((3, NLOC))
    # the strains the energy of this rule involves (the reduced rule: the transverse shear
    # alone); the others, and the frame vectors only they need, are skipped
    need = np.zeros(NSTRAIN, dtype=np.bool_)
    for k in range(NSTRAIN):
        need[k] = lin[k] != 0.0
        for l in range(NSTRAIN):
            if D[k, l] != 0.0:
                need[k] = True
    need_x = need[0] or need[2] or need[3] or need[4]
    need_t = need[1] or need[2] or need[3] or need[5]
    need_z = need[7] or need[8] or need[9]
    need_s = need[6] or need[8] or need[9]
    for p in range(P):
        cp, sp = np.cos(psi[p]), np.sin(psi[p])
        inv_r0 = 1.0 / r0[p]
        if need_x:
            # E^T x_s, x_s = (r' + U_r,s, U_th,s, z' + U_z,s)
            v0[0], v0[1], v0[2] = dr[p], 0.0, dz[p]
            gv[:, :] = 0.0
            gv[0, 6] = gv[1, 7] = gv[2, 8] = 1.0
            _rotated(v0, gv, cx, gx, bx)
        if need_t:
            # E^T x_theta, x_theta = (U_r,t - U_th, r + U_r + U_th,t, U_z,t)
            v0[0], v0[1], v0[2] = 0.0, r[p], 0.0
            gv[:, :] = 0.0
            gv[0, 12], gv[0, 1] = 1.0, -1.0
            gv[1, 0] = gv[1, 13] = 1.0
            gv[2, 14] = 1.0
            _rotated(v0, gv, ct, gt, bt)
        if need_z:
            # E^T e_z + axial(E^T dE/dtheta)
            v0[0], v0[1], v0[2] = 0.0, 0.0, 1.0
            _rotated(v0, zero_g, cz, gz, bz)
            _add_rate(15, gz, bz)
        if need_s:
            # axial(E^T dE/ds)
            cs[:] = 0.0
            gs[:, :] = 0.0
            bs[:, :, :] = 0.0
            _add_rate(9, gs, bs)
        ec[:] = 0.0
        eg[:, :] = 0.0
        eb[:, :, :] = 0.0
        # G1 = frame(E^T x_s), G2 = frame(E^T x_t)/r0, K1 = frame(d_s), K2 = frame(E^T e_z + d_t)/r0
        if need[0]:
            _frame_component(0, cp, sp, 1.0, cx, gx, bx, ec, eg, eb, 0, 1.0)        # E11 = G1.a1
        if need[1]:
            _frame_component(1, cp, sp, inv_r0, ct, gt, bt, ec, eg, eb, 1, 1.0)     # E22 = G2.a2
        if need[2]:
            _frame_component(0, cp, sp, inv_r0, ct, gt, bt, ec, eg, eb, 2, 1.0)     # g12 = G2.a1 + G1.a2
            _frame_component(1, cp, sp, 1.0, cx, gx, bx, ec, eg, eb, 2, 1.0)
        if need[3]:
            _frame_component(0, cp, sp, inv_r0, ct, gt, bt, ec, eg, eb, 3, 1.0)     # wd = G2.a1 - G1.a2
            _frame_component(1, cp, sp, 1.0, cx, gx, bx, ec, eg, eb, 3, -1.0)
        if need[4]:
            _frame_component(2, cp, sp, 1.0, cx, gx, bx, ec, eg, eb, 4, 1.0)        # g1 = G1.n
        if need[5]:
            _frame_component(2, cp, sp, inv_r0, ct, gt, bt, ec, eg, eb, 5, 1.0)     # g2 = G2.n
        if need[6]:
            _frame_component(1, cp, sp, 1.0, cs, gs, bs, ec, eg, eb, 6, -1.0)       # B11 = -K1.a2
        if need[7]:
            _frame_component(0, cp, sp, inv_r0, cz, gz, bz, ec, eg, eb, 7, 1.0)     # B22 = K2.a1
        if need[8]:
            _frame_component(0, cp, sp, 1.0, cs, gs, bs, ec, eg, eb, 8, 0.5)        # tw = (K1.a1 - K2.a2)/2
            _frame_component(1, cp, sp, inv_r0, cz, gz, bz, ec, eg, eb, 8, -0.5)
        if need[9]:
            _frame_component(0, cp, sp, 1.0, cs, gs, bs, ec, eg, eb, 9, 0.5)        # ta = (K1.a1 + K2.a2)/2
            _frame_component(1, cp, sp, inv_r0, cz, gz, bz, ec, eg, eb, 9, 0.5)
        ec[0] -= a0[p]
        ec[1] -= 1.0
        ec[4] -= g0[p]
        ec[6] += dpsi[p] - dpsi0[p]
        ec[7] -= np.sin(psi0[p]) * inv_r0
        # sigma = D e0 + lin, DJ = D J
        for k in range(NSTRAIN):
            s = lin[k]
            for l in range(NSTRAIN):
                if D[k, l] != 0.0:
                    s += D[k, l] * ec[l]
            sig[k] = s
        DJ[:, :] = 0.0
        for k in range(NSTRAIN):
            for l in range(NSTRAIN):
                dkl = D[k, l]
                if dkl != 0.0:
                    for a in range(NLOC):
                        if eg[l, a] != 0.0:
                            DJ[k, a] += dkl * eg[l, a]
        Hp = H[p]
        for k in range(NSTRAIN):
            for a in range(NLOC):
                jka = eg[k, a]
                if jka != 0.0:
                    for bb in range(NLOC):
                        Hp[a, bb] += jka * DJ[k, bb]
        for k in range(NSTRAIN):
            s = sig[k]
            if s != 0.0:
                for a in range(3):
                    for l in range(NLOC):
                        v = s * eb[k, a, l]
                        Hp[3 + a, l] += v
                        Hp[l, 3 + a] += v
        wp = weight[p]
        for a in range(NLOC):
            for bb in range(NLOC):
                Hp[a, bb] *= wp


@njit(cache=True)
def _select(H, a_row, a_sign, b_row, b_sign, A) -> None:
    """A[i, j] += s_i t_j H[r_i, c_j] for the selection maps (row, sign) a and b (12 columns)."""
    for i in range(12):
        si = a_sign[i]
        if si == 0.0:
            continue
        ri = a_row[i]
        for j in range(12):
            sj = b_sign[j]
            if sj != 0.0:
                A[i, j] += (si * sj) * H[ri, b_row[j]]


@njit(cache=True)
def _block_masks(rows, signs, pairs, symmetrized: int):
    """Which field pairs (f, g) of each selected Hessian A can be nonzero: A of pair
    (ca, cb, sa, sb) is S_ca^T H S_cb + S_sa^T H S_sb, nonzero only in the rows of the
    fields that S_ca (S_sa) selects and the columns of those of S_cb (S_sb); the
    ``symmetrized`` one also in the transposed blocks.  (Class A: K0 couples cos with
    cos and sin with sin fields, K1 cos with sin, K2 like K0 on the values.)"""
    nt = len(pairs)
    mask = np.zeros((nt, 6, 6), dtype=np.bool_)
    for t in range(nt):
        ca, cb, sa, sb = pairs[t]
        for (x, y) in ((ca, cb), (sa, sb)):
            for f in range(6):
                if signs[x, 2 * f] == 0.0 and signs[x, 2 * f + 1] == 0.0:
                    continue
                for g in range(6):
                    if signs[y, 2 * g] != 0.0 or signs[y, 2 * g + 1] != 0.0:
                        mask[t, f, g] = True
                        if t == symmetrized:
                            mask[t, g, f] = True
    return mask


@njit(cache=True)
def _accumulate_blocks(A, w: float, phi, dphi, mask, Ke) -> None:
    """Ke += w B^T A B with B[2f, 6n + f] = phi[n], B[2f + 1, 6n + f] = dphi[n], on the
    field pairs (f, g) of ``mask`` only, where A can be nonzero: per entry there
    C[i, 6 n2 + g] = A[i, 2g] phi[n2] + A[i, 2g + 1] dphi[n2], then
    Ke[6 n1 + f, 6 n2 + g] += w phi[n1] C[2f, .] + w dphi[n1] C[2f + 1, .], the operations
    of the full product; elsewhere A vanishes and Ke stays +0, as under the full
    product (which added 0 there: two fifths of its work)."""
    for f in range(6):
        for g in range(6):
            if not mask[f, g]:
                continue
            a00, a01 = A[2 * f, 2 * g], A[2 * f, 2 * g + 1]
            a10, a11 = A[2 * f + 1, 2 * g], A[2 * f + 1, 2 * g + 1]
            for n2 in range(3):
                c0 = a00 * phi[n2] + a01 * dphi[n2]
                c1 = a10 * phi[n2] + a11 * dphi[n2]
                col = 6 * n2 + g
                for n1 in range(3):
                    Ke[6 * n1 + f, col] += w * phi[n1] * c0 + w * dphi[n1] * c1


@njit(cache=True)
def _accumulate_blocks_values(A, w: float, phi, mask, Ke) -> None:
    """:func:`_accumulate_blocks` for an A whose entries of derivative quantities (odd rows
    and columns) vanish (the theta-derivative parts, K2): their products, exact zeros,
    are left out, so Ke receives the same values."""
    for f in range(6):
        for g in range(6):
            if not mask[f, g]:
                continue
            a00 = A[2 * f, 2 * g]
            for n2 in range(3):
                c0 = a00 * phi[n2]
                col = 6 * n2 + g
                for n1 in range(3):
                    Ke[6 * n1 + f, col] += w * phi[n1] * c0


@njit(cache=True)
def _values_only(signs) -> bool:
    """True when the theta-derivative selections (maps 2 and 3, one factor m each) reach
    values only: K2's selected Hessian then has no derivative rows or columns."""
    for x in (2, 3):
        for i in range(1, 12, 2):
            if signs[x, i] != 0.0:
                return False
    return True


@njit(cache=True, inline="always")  # inlined where called, as the loops it replaces
def _add_point(Hq, rows, signs, pair, t: int, values_only: bool, w: float, phi, dphi, mask_t, A, Ke) -> None:
    """Ke += w B^T A B at one quadrature point for the selection ``pair`` (ca, cb, sa, sb)
    of part ``t``: A = S_ca^T H S_cb + S_sa^T H S_sb, symmetrized for K1 (t = 1), and for
    K2 (t = 2) on the values only when ``values_only``."""
    ca, cb, sa, sb = pair
    A[:, :] = 0.0
    _select(Hq, rows[ca], signs[ca], rows[cb], signs[cb], A)
    _select(Hq, rows[sa], signs[sa], rows[sb], signs[sb], A)
    if t == 1:
        for i in range(12):
            for j in range(i, 12):
                v = A[i, j] + A[j, i]
                A[i, j] = v
                A[j, i] = v
    if t == 2 and values_only:
        _accumulate_blocks_values(A, w, phi, mask_t, Ke)
    else:
        _accumulate_blocks(A, w, phi, dphi, mask_t, Ke)


@njit(cache=True, inline="always")  # inlined where called, as the loops it replaces
def _add_metric_point(w: float, r0: float, phi, mass_weight, Me) -> None:
    """Me += the metric (mass) matrix's contribution of one quadrature point: per field f,
    mass_weight[f] w r0 phi[n1] phi[n2]."""
    for n1 in range(3):
        for n2 in range(3):
            x = w * r0 * phi[n1] * phi[n2]
            for f in range(6):
                Me[6 * n1 + f, 6 * n2 + f] += mass_weight[f] * x


@njit(cache=True)
def element_parts(Hs, ws, phis, dphis, rows, signs, r0f, mass_weight):
    """Element matrices (n_el, 18, 18) of the theta-integrated second variation.

    ``Hs``, ``ws``, ``phis``, ``dphis``: tuples over the quadrature rules (full, reduced)
    of the pointwise Hessians (n_el, n_q, 18, 18), weights (n_el, n_q) and shape
    functions (n_el, n_q, 3).  ``rows``, ``signs`` (6, 12): the selection maps
    (local row and sign per amplitude quantity) of class A cos/sin at m = 0, the
    theta-derivative parts per unit m (cos/sin), and class B cos/sin at m = 0.
    ``r0f`` (n_el, n_q) the reference radius on the full rule, ``mass_weight`` (6,) the
    metric weight of each field.  Returns K0, K1, K2 (class A), K0B, M1 with
    ``K(m) = pi (K0 + m K1 + m^2 K2)`` (m >= 1), ``K(0) = 2 pi K0`` / ``2 pi K0B``; K0B is
    K0 itself (the same array) when the class-B maps are class A's cos and sin maps
    swapped (those of :func:`fem_shell.fourier._selection_maps`).
    """
    n_el = Hs[0].shape[0]
    # (K0, K1, K2, K0B): the cos and sin selection pairs of each, K1 symmetrized.  Class B
    # at m = 0 selects what class A's sin and cos parts select, in swapped order (the
    # torsion fields constant in theta are class A's sin fields at their values and
    # s-derivatives); the sum of the same two sandwiches in either order is the same
    # float, so K0B is then K0 itself, bitwise, and is not accumulated again
    same_b = True
    for i in range(12):
        if rows[4, i] != rows[1, i] or signs[4, i] != signs[1, i] or rows[5, i] != rows[0, i] \
                or signs[5, i] != signs[0, i]:
            same_b = False
    nt = 3 if same_b else 4
    K = np.zeros((nt, n_el, 18, 18))
    M1 = np.zeros((n_el, 18, 18))
    pairs = ((0, 0, 1, 1), (0, 2, 1, 3), (2, 2, 3, 3), (4, 4, 5, 5))
    mask = _block_masks(rows, signs, pairs, 1)
    A = np.zeros((12, 12))
    values_only = _values_only(signs)
    for rule in range(2):
        H, w, phi, dphi = Hs[rule], ws[rule], phis[rule], dphis[rule]
        for e in range(n_el):
            for q in range(w.shape[1]):
                for t in range(nt):
                    _add_point(H[e, q], rows, signs, pairs[t], t, values_only, w[e, q], phi[e, q], dphi[e, q],
                               mask[t], A, K[t, e])
    phi, w = phis[0], ws[0]
    for e in range(n_el):
        for q in range(w.shape[1]):
            _add_metric_point(w[e, q], r0f[e, q], phi[e, q], mass_weight, M1[e])
    return K[0], K[1], K[2], (K[0] if same_b else K[3]), M1


@njit(cache=True)
def scatter_band(Ke, rs, c0, nc, dense, Kf_dense, ku: int, n_free: int) -> np.ndarray:
    """Upper band storage (ku + 1, n_free) of the element matrices on the free unknowns.

    Element e contributes ``(Ke[e] + Ke[e]^T)/2`` gathered at the local rows ``rs[e]``
    (its free unknowns c0[e] .. c0[e] + nc[e] - 1), or, where ``dense[e] >= 0`` (the pole
    elements, whose free unknowns are combinations), the precomputed
    ``Kf_dense[dense[e]]``.  Every band entry receives its contributions in element order.
    """
    band = np.zeros((ku + 1, n_free))
    for e in range(Ke.shape[0]):
        n = nc[e]
        base = c0[e]
        de = dense[e]
        for a in range(n):
            gi = base + a
            for b in range(a, n):
                gj = base + b
                if de >= 0:
                    v = Kf_dense[de, a, b]
                else:
                    ra, rb = rs[e, a], rs[e, b]
                    v = 0.5 * (Ke[e, ra, rb] + Ke[e, rb, ra])
                band[ku + gi - gj, gj] += v
    return band


@njit(cache=True)
def combine_bands(B0: np.ndarray, B1: np.ndarray, B2: np.ndarray, m: float) -> np.ndarray:
    """``pi ((B0 + m B1) + m^2 B2)`` elementwise (the band of harmonic m >= 1), in the
    operation order of the numpy expression, without its temporaries."""
    out = np.empty_like(B0)
    mm = m * m
    for i in range(B0.shape[0]):
        for j in range(B0.shape[1]):
            out[i, j] = np.pi * ((B0[i, j] + m * B1[i, j]) + mm * B2[i, j])
    return out


@njit(cache=True)
def occupied_bandwidth(Kb: np.ndarray, Mb: np.ndarray) -> int:
    """The highest superdiagonal with a nonzero entry in K or M (upper band storage)."""
    ku = Kb.shape[0] - 1
    for top in range(ku + 1):
        for j in range(Kb.shape[1]):
            if Kb[top, j] != 0.0 or Mb[top, j] != 0.0:
                return ku - top
    return 0


@njit(cache=True)
def _scatter_lower(Ke, scale: float, rs, c0: int, nc: int, de: int, Kd, out) -> None:
    """Add element e's ``(scale Ke + (scale Ke)^T)/2`` on its free unknowns (or, for a
    pole element, ``Kd[de]``) into the lower column storage ``out[gi, gj - gi]``: the
    values and the order (element by element) of :func:`scatter_band`."""
    for a in range(nc):
        gi = c0 + a
        for b in range(a, nc):
            if de >= 0:
                v = Kd[de, a, b]
            else:
                ra, rb = rs[a], rs[b]
                v = 0.5 * (scale * Ke[ra, rb] + scale * Ke[rb, ra])
            out[gi, b - a] += v


@njit(cache=True)
def verdict_bands(Hs, ws, phis, dphis, rows, signs, r0f, mass_weight, plan1, plan0a, plan0b,
                  out1, out0a, out0b) -> None:
    """The bands of the verdict straight from the pointwise Hessians, element by element.

    Per element the matrices of :func:`element_parts` (K0, K1, K2 and the metric M1, the
    same operations in the same order) are accumulated in local arrays and added at once
    into the lower column storages (``L[j, k] = A[j + k, j]``): ``out1`` = (B0, B1, B2,
    M1) on the free unknowns of m >= 1 (``plan1``), ``out0a`` and ``out0b`` = (K, M) of
    m = 0, class A and B, from ``2 pi K0`` and ``2 pi M1`` (K0B is K0, see
    :func:`element_parts`).  A plan is (rs, c0, nc, dense_of, Kd) as for
    :func:`scatter_band`, Kd the pole elements' transformed matrices (k, n_matrices, 18, 18).
    The outputs are overwritten.  The bands equal those of :func:`scatter_band` applied
    to :func:`element_parts` bitwise (test); no element matrices are stored.
    """
    n_el = Hs[0].shape[0]
    for o in out1:
        o[:, :] = 0.0
    for o in out0a:
        o[:, :] = 0.0
    for o in out0b:
        o[:, :] = 0.0
    K = np.zeros((3, 18, 18))
    Me = np.zeros((18, 18))
    pairs = ((0, 0, 1, 1), (0, 2, 1, 3), (2, 2, 3, 3))
    mask = _block_masks(rows, signs, pairs, 1)
    A = np.zeros((12, 12))
    values_only = _values_only(signs)
    tp = 2.0 * np.pi
    rs1, c01, nc1, de1, Kd1 = plan1
    rsa, c0a, nca, dea, Kda = plan0a
    rsb, c0b, ncb, deb, Kdb = plan0b
    for e in range(n_el):
        K[:, :, :] = 0.0
        Me[:, :] = 0.0
        for rule in range(2):
            H, w, phi, dphi = Hs[rule], ws[rule], phis[rule], dphis[rule]
            for q in range(w.shape[1]):
                for t in range(3):
                    _add_point(H[e, q], rows, signs, pairs[t], t, values_only, w[e, q], phi[e, q], dphi[e, q],
                               mask[t], A, K[t])
        phi, w = phis[0], ws[0]
        for q in range(w.shape[1]):
            _add_metric_point(w[e, q], r0f[e, q], phi[e, q], mass_weight, Me)
        for t in range(3):
            _scatter_lower(K[t], 1.0, rs1[e], c01[e], nc1[e], de1[e], Kd1[:, t], out1[t])
        _scatter_lower(Me, 1.0, rs1[e], c01[e], nc1[e], de1[e], Kd1[:, 3], out1[3])
        _scatter_lower(K[0], tp, rsa[e], c0a[e], nca[e], dea[e], Kda[:, 0], out0a[0])
        _scatter_lower(Me, tp, rsa[e], c0a[e], nca[e], dea[e], Kda[:, 1], out0a[1])
        _scatter_lower(K[0], tp, rsb[e], c0b[e], ncb[e], deb[e], Kdb[:, 0], out0b[0])
        _scatter_lower(Me, tp, rsb[e], c0b[e], ncb[e], deb[e], Kdb[:, 1], out0b[1])
    for o in (out1[3],):
        for j in range(o.shape[0]):
            for k in range(o.shape[1]):
                o[j, k] = np.pi * o[j, k]
