"""Second variation of an axisymmetric equilibrium for Fourier harmonics cos/sin(m theta).

The axisymmetric Reissner model of :mod:`fem_shell.energy` is the restriction of a 3-D
Cosserat (Reissner-type) shell, whose density and pointwise Hessians are in
:mod:`fem_shell.fourier_density` (strains, energy terms, the check that the m = 0 block
is the axisymmetric tangent).

Perturbation of harmonic m (class "A"; for m >= 1 class "B" is the same problem turned
by pi/(2m)): in the local cylindrical basis ``(e_r, e_theta, e_z)``

    dX = u_r cos(m th) e_r + u_th sin(m th) e_theta + u_z cos(m th) e_z,
    Q  = exp([w]x) Q_eq,  w = w_r sin(m th) e_r - dpsi cos(m th) e_theta + w_z sin(m th) e_z

(spatial rotation vector; ``dpsi`` is the change of the meridian angle psi).  Per node
the unknowns are ``(u_r, u_z, dpsi, u_th, w_r, w_z)`` on the meridian's P2 nodes; at
m = 0 class A is the axisymmetric problem (r, z, psi) and class B the torsion
``(u_th, w_r, w_z)``.  The pointwise Hessian of the 3-D density in the 18 local
quantities (the six fields, their s- and theta-derivatives) is m-independent and is
computed once per equilibrium; the theta integral of harmonic m (cos^2, sin^2 -> pi, or
2 pi at m = 0) is quadratic in m, so the element matrices of every m >= 1 are
``pi (K0 + m K1 + m^2 K2)`` with three m-independent ones (:func:`harmonic_parts`).

Eigenvalues are generalized ones, ``K x = lambda M x`` with the mass-like metric
``M = int (|dX|^2 + l^2 |w|^2) dA`` and ``l^2 = h^2/12`` (h the mapped thickness; the
rotary inertia of a plate), so ``lambda`` (eps/sigma^4) converges under mesh refinement.
Zero modes are removed exactly by an M-orthogonal projection inside the shift-invert
operator (one band factorization near the lowest eigenvalue per harmonic) (translations parallel to the wall at m = 1, the rotation about the axis at
m = 0, and without a wall the remaining rigid motions).

Along a branch :func:`analyze` warm-starts every harmonic from the previous point's
modes and one band LDL^T at a shift proven below the new spectrum by its inertia;
:func:`harmonic_negatives` gives the verdict alone (the inertia of one band LDL^T per
harmonic just below zero).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, eigsh

from adhesion_common.errors import ParameterError

from .banded import band_ldlt_solve as _band_ldlt_solve
from .banded import (band_ldlt_factor_shifted, band_ldlt_solve_block, lower_family_negatives,
                     lower_shifted_negatives, sym_band_matvec)
from .energy import Coefficients, ShellModel, pinned_key
from .fourier_kernels import combine_bands, element_parts, occupied_bandwidth, scatter_band, verdict_bands
from .fourier_density import (FIELD_NAMES, NF, NLOC, _FIELD_MAP, energy_3d,  # noqa: F401  (re-exported)
                              pointwise_hessians, pointwise_hessians_reference)

#: half-bandwidth of a harmonic block (three nodes of six unknowns per element)
KU6 = 3 * NF - 1


# ---------------------------------------------------------------------------- harmonic blocks
def _theta_maps(m: int, cls: str) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Linear maps from the 12 amplitude quantities (value, s-derivative of each field,
    interleaved) to the cos- and sin-parts of the 18 local quantities, and the theta
    integrals of cos^2 and sin^2."""
    Tc = np.zeros((NLOC, 2 * NF))
    Ts = np.zeros((NLOC, 2 * NF))
    for k, (j, sgn, is_cos) in enumerate(_FIELD_MAP):
        if cls == "B":
            is_cos = not is_cos
        if is_cos:
            Tc[j, 2 * k] = sgn
            Tc[6 + j, 2 * k + 1] = sgn
            Ts[12 + j, 2 * k] = -m * sgn
        else:
            Ts[j, 2 * k] = sgn
            Ts[6 + j, 2 * k + 1] = sgn
            Tc[12 + j, 2 * k] = m * sgn
    wc, ws = (2.0 * np.pi, 0.0) if m == 0 else (np.pi, np.pi)
    return Tc, Ts, wc, ws


def _element_matrices(Hq: np.ndarray, Q) -> np.ndarray:
    """sum_q w B^T Hq B for (n_el, n_q, 12, 12) pointwise matrices -> (n_el, 18, 18)."""
    n_el, n_q = Q.w.shape
    B = np.zeros((n_el, n_q, 2 * NF, 3 * NF))
    for f in range(NF):
        B[:, :, 2 * f, f::NF] = Q.phi
        B[:, :, 2 * f + 1, f::NF] = Q.dphi
    HB = (Hq * Q.w[:, :, None, None]) @ B
    return (np.swapaxes(B, 2, 3) @ HB).sum(axis=1)


def _selection(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(row, sign) of each column of a map with at most one nonzero per column (sign 0: none)."""
    rows = np.argmax(T != 0, axis=0)
    return rows, T[rows, np.arange(T.shape[1])]


def _sandwich(H: np.ndarray, Ta: np.ndarray, Tb: np.ndarray) -> np.ndarray:
    """Ta^T H Tb for selection maps Ta, Tb (a gather, no products)."""
    ra, sa = _selection(Ta)
    rb, sb = _selection(Tb)
    return H[..., ra[:, None], rb[None, :]] * (sa[:, None] * sb[None, :])


def _mass_pointwise(Q, m: int, cls: str, ell2: float) -> np.ndarray:
    """Pointwise metric (|dX|^2 + ell^2 |w|^2) r0 integrated over theta, (n_el, n_q, 12, 12)."""
    wc, ws = (2.0 * np.pi, 0.0) if m == 0 else (np.pi, np.pi)
    Mq = np.zeros(Q.w.shape + (2 * NF, 2 * NF))
    for k, (j, sgn, is_cos) in enumerate(_FIELD_MAP):
        if cls == "B":
            is_cos = not is_cos
        weight = (wc if is_cos else ws) * (1.0 if j < 3 else ell2)
        Mq[:, :, 2 * k, 2 * k] = weight * Q.r0
    return Mq


def rigid_modes(model: ShellModel, u: np.ndarray, m: int, cls: str = "A") -> dict:
    """Nodal fields (n_nodes*6) of the symmetry modes of harmonic (m, cls).

    m = 1, A: ``translation`` (along x, parallel to the wall: exact), ``rotation`` (rigid,
    about the horizontal y axis through the origin: exact without a wall) and
    ``rolling``: the material flowing through a fixed shape, i.e. the reference sphere
    turned about the horizontal axis through its centre, ``X(Y) -> X(R^-1 Y)``.  Rolling
    is an exact symmetry of the continuum energy at every state (homogeneous, isotropic
    reference sphere, wall energy per reference area), broken only by the
    discretization; on the undeformed sphere it is the rigid rotation.
    m = 0, A: ``translation_z``; m = 0, B: ``rotation_z`` (about the symmetry axis).
    """
    X = model.m.nodal(u)
    r, z, psi = X[:, 0], X[:, 1], X[:, 2]
    n = model.m.n_nodes
    out = {}
    if m == 1 and cls == "A":
        t = np.zeros((n, NF))
        t[:, 0], t[:, 3] = 1.0, -1.0
        out["translation"] = t.ravel()
        v = np.zeros((n, NF))
        v[:, 0], v[:, 3], v[:, 1] = z, -z, -r
        v[:, 4], v[:, 2] = 1.0, -1.0
        out["rotation"] = v.ravel()
        out["rolling"] = _rolling(model, u).ravel()
    elif m == 0 and cls == "A":
        v = np.zeros((n, NF))
        v[:, 1] = 1.0
        out["translation_z"] = v.ravel()
    elif m == 0 and cls == "B":
        v = np.zeros((n, NF))
        v[:, 3], v[:, 5] = r, 1.0
        out["rotation_z"] = v.ravel()
    return out


def _rolling(model: ShellModel, u: np.ndarray) -> np.ndarray:
    """Nodal interpolant of the rolling field (class A, m = 1), shape (n_nodes, 6).

    With t = s/R and alpha = psi0 - psi: ``u_r = R r'``, ``u_z = R z'``,
    ``u_th = -r cot t``, ``dpsi = R psi'``, ``w_r = cot t sin(alpha) - cos(alpha)``,
    ``w_z = sin(alpha) - cot t (1 - cos(alpha))`` (derivatives of the P2 state at the
    nodes, averaged between the two elements at a vertex; the pole values are the limits).
    """
    mm = model.m
    R = model.R
    Un = np.asarray(u)[mm.elem_dofs].reshape(mm.n_el, 3, 3)        # (e, node, field)
    xv = mm.mesh.p[0]
    he = np.diff(xv)
    # derivative of the element P2 interpolant at its local nodes xi = 0, 1/2, 1
    D = np.array([[-3.0, 4.0, -1.0], [-1.0, 0.0, 1.0], [1.0, -4.0, 3.0]])  # d/dxi at (0, 1/2, 1)
    dn = np.einsum("ab,ebf->eaf", D, Un) / he[:, None, None]
    d = np.zeros((mm.n_nodes, 3))
    cnt = np.zeros(mm.n_nodes)
    for a in range(3):
        idx = 2 * np.arange(mm.n_el) + a
        np.add.at(d, idx, dn[:, a])
        np.add.at(cnt, idx, 1.0)
    d /= cnt[:, None]
    X = mm.nodal(u)
    r, psi = X[:, 0], X[:, 2]
    t = mm.s_nodes / R
    alpha = t - psi
    out = np.zeros((mm.n_nodes, NF))
    out[:, 0] = R * d[:, 0]
    out[:, 1] = R * d[:, 1]
    out[:, 2] = R * d[:, 2]
    inner = slice(1, mm.n_nodes - 1)
    cot = 1.0 / np.tan(t[inner])
    out[inner, 3] = -r[inner] * cot
    out[inner, 4] = cot * np.sin(alpha[inner]) - np.cos(alpha[inner])
    out[inner, 5] = np.sin(alpha[inner]) - cot * (1.0 - np.cos(alpha[inner]))
    # poles: r cot t -> +-R r', sin(alpha) cot t -> +-R alpha' (t = 0 and t = pi)
    for node, sgn in ((0, 1.0), (-1, 1.0)):
        out[node, 3] = -sgn * R * d[node, 0]
        out[node, 4] = sgn * R * (1.0 / R - d[node, 2]) - np.cos(alpha[node])
        out[node, 5] = 0.0
    return out


def metric_length2(c: Coefficients, nu: float, R: float) -> float:
    """l^2 = h^2/12 of the rotary term of the metric, h^2 = 12 (1-nu^2) kappa / Yh (sigma^2)."""
    if c.Yh > 0 and c.kappa > 0:
        return (1.0 - nu * nu) * c.kappa / c.Yh
    return 1e-4 * R * R


@dataclass
class HarmonicBlock:
    """Second variation of one harmonic on the free unknowns.

    ``Kb``, ``Mb`` are the matrices in upper symmetric band storage
    (``Kb[KU6 + i - j, j] = K[i, j]``, i <= j; half-bandwidth :data:`KU6`), ``K``, ``M``
    the same as sparse (n_free, n_free) matrices (built on first use); ``T``
    (n_full, n_free) maps free to nodal unknowns (orthonormal columns: pole conditions);
    ``zero_modes`` (n_free, k) are the exact zero modes removed from the spectrum,
    ``zero_names`` their labels.
    """

    m: int
    cls: str
    Kb: np.ndarray
    Mb: np.ndarray
    T: sp.csr_matrix
    zero_modes: np.ndarray
    zero_names: list
    rolling: np.ndarray | None = None
    _sparse: dict = field(default_factory=dict, repr=False)

    @property
    def K(self) -> sp.csr_matrix:
        return _cached(self, "K", lambda: _band_to_sparse(self.Kb))

    @property
    def M(self) -> sp.csr_matrix:
        return _cached(self, "M", lambda: _band_to_sparse(self.Mb))


@lru_cache(maxsize=32)
def _pole_transform(n_nodes: int, m: int, cls: str, fix_bottom_z: bool, pinned: str = "") -> sp.csr_matrix:
    """Free -> nodal map with the regularity conditions at both poles (on the axis).

    ``pinned`` (:func:`fem_shell.energy.pinned_key`): ``"both"``: both pole points held in
    place (point probes): no u_z at m = 0, no translation across the axis at m = 1 (the
    rotation about a horizontal axis stays free); ``"top"``: the top pole so, the bottom
    pole only without the translation across the axis (m = 1).
    """
    n = NF * n_nodes
    cols = []  # list of (dict row->value)
    active = range(NF)
    if m == 0:
        active = (0, 1, 2) if cls == "A" else (3, 4, 5)
    for node in range(n_nodes):
        pole = node in (0, n_nodes - 1)
        base = NF * node
        if not pole:
            for f in active:
                cols.append({base + f: 1.0})
            continue
        if m == 0 and cls == "A":
            held = pinned == "both" or (pinned == "top" and node == n_nodes - 1)
            if not held and not (fix_bottom_z and node == 0):
                cols.append({base + 1: 1.0})         # u_z free (r = 0, psi fixed)
        elif m == 0:
            cols.append({base + 5: 1.0})             # drilling about the axis free
        elif m == 1:
            q = 1.0 / math.sqrt(2.0)
            if not pinned:
                cols.append({base + 0: q, base + 3: -q})  # u_r = -u_th: translation across the axis
            cols.append({base + 4: q, base + 2: -q})  # w_r = -dpsi: rotation about a horizontal axis
        # m >= 2: everything vanishes on the axis
    rows, cc, vals = [], [], []
    for j, col in enumerate(cols):
        for i, v in col.items():
            rows.append(i)
            cc.append(j)
            vals.append(v)
    return sp.csr_matrix((vals, (rows, cc)), shape=(n, len(cols)))


def _transform_key(m: int, cls: str) -> tuple[int, str]:
    """The pole transform depends on m only through m = 0 (and its class), 1, >= 2."""
    return (0, cls) if m == 0 else (min(int(m), 2), "A")


@lru_cache(maxsize=32)
def _scatter_plan(n_nodes: int, mk: int, cls: str, fix_bottom_z: bool, pinned: str = ""):
    """Element-to-band map of the free unknowns of a harmonic block.

    On every element the free unknowns are either a selection of the nodal ones (the
    element matrix on them is a gather, ``Ke[e, rs[a], rs[b]]``) or, on the two pole
    elements, combinations (``Te^T Ke Te``).  Returns (rs (n_el, 18), dense element
    indices, their Te (k, 18, 18), the upper-triangle selection (e, a, b), the flat band
    positions, n_free): entry ``[sel]`` of the free element matrices adds into
    ``band.ravel()[flat]``.
    """
    T = _pole_transform(n_nodes, mk, cls, fix_bottom_z, pinned).tocsr()
    n_el = (n_nodes - 1) // 2
    n_free = T.shape[1]
    rs = np.zeros((n_el, 3 * NF), dtype=np.int64)
    c0 = np.zeros(n_el, dtype=np.int64)
    nc = np.zeros(n_el, dtype=np.int64)
    dense, Tdense = [], []
    for e in range(n_el):
        blk = T[2 * NF * e: 2 * NF * e + 3 * NF].tocoo()
        lo, hi = int(blk.col.min()), int(blk.col.max()) + 1
        c0[e], nc[e] = lo, hi - lo
        Te = np.zeros((3 * NF, 3 * NF))
        Te[blk.row, blk.col - lo] = blk.data
        if np.all(blk.data == 1.0) and np.all(np.bincount(blk.col - lo, minlength=hi - lo) == 1):
            rs[e, blk.col - lo] = blk.row
        else:
            dense.append(e)
            Tdense.append(Te)
    E, A, B = np.meshgrid(np.arange(n_el), np.arange(3 * NF), np.arange(3 * NF), indexing="ij")
    gi, gj = c0[E] + A, c0[E] + B
    keep = (A < nc[E]) & (B < nc[E]) & (gi <= gj)
    sel = (E[keep], A[keep], B[keep])
    flat = (KU6 + gi[keep] - gj[keep]) * n_free + gj[keep]
    dense_of = np.full(n_el, -1, dtype=np.int64)
    dense_of[np.array(dense, dtype=np.int64)] = np.arange(len(dense))
    return (rs, np.array(dense, dtype=np.int64), np.array(Tdense).reshape(-1, 3 * NF, 3 * NF), sel, flat, n_free,
            c0, nc, dense_of)


def _scatter_band_compiled(Ke: np.ndarray, plan) -> np.ndarray:
    """:func:`_scatter_band` compiled (:func:`fourier_kernels.scatter_band`): the same band,
    bitwise (the same element matrices on the free unknowns, added in element order)."""
    rs, dense, Td, _, _, n_free, c0, nc, dense_of = plan
    Kd = np.zeros((0, 3 * NF, 3 * NF))
    if len(dense):
        Ks = 0.5 * (Ke[dense] + np.swapaxes(Ke[dense], 1, 2))
        Kd = np.ascontiguousarray(np.swapaxes(Td, 1, 2) @ Ks @ Td)
    return scatter_band(np.ascontiguousarray(Ke), rs, c0, nc, dense_of, Kd, KU6, n_free)


def _scatter_band(Ke: np.ndarray, plan) -> np.ndarray:
    """Upper band storage (KU6+1, n_free) of the sum of the element matrices on the free unknowns
    (numpy: the reference of :func:`_scatter_band_compiled`)."""
    rs, dense, Td, sel, flat, n_free = plan[:6]
    Ks = 0.5 * (Ke + np.swapaxes(Ke, 1, 2))
    Kf = Ks[np.arange(Ke.shape[0])[:, None, None], rs[:, :, None], rs[:, None, :]]
    if len(dense):
        Kf[dense] = np.swapaxes(Td, 1, 2) @ Ks[dense] @ Td
    band = np.bincount(flat, weights=Kf[sel], minlength=(KU6 + 1) * n_free)
    return band.reshape(KU6 + 1, n_free)


def _band_to_sparse(ab: np.ndarray) -> sp.csr_matrix:
    """The symmetric matrix of an upper band storage as CSR."""
    ku, n = ab.shape[0] - 1, ab.shape[1]
    U = sp.diags([ab[ku - d, d:] for d in range(ku + 1)], list(range(ku + 1)), shape=(n, n), format="csr")
    return (U + sp.triu(U, 1, format="csr").T).tocsr()


def _band_matvec(ab: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A x for the symmetric matrix of an upper band storage; x (n,) or (n, k)."""
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        return sym_band_matvec(ab, np.ascontiguousarray(x[:, None]))[:, 0]
    return sym_band_matvec(ab, np.ascontiguousarray(x))


def _band_abs_rowsum_max(ab: np.ndarray) -> float:
    """max_i sum_j |A_ij| (the infinity norm) of the symmetric matrix of an upper band storage."""
    return float(np.max(_band_matvec(np.abs(ab), np.ones(ab.shape[1]))))


@dataclass
class HarmonicParts:
    """The m-independent pieces of every harmonic block of one equilibrium.

    Element matrices (n_el, 18, 18) of the nodal unknowns: ``K(m) = pi (K0 + m K1 + m^2 K2)``
    for m >= 1 (the theta-derivatives bring one factor m each), ``K(0) = 2 pi K0`` on
    the axisymmetric class and ``2 pi K0B`` on the torsion class; the metric
    ``M(m) = pi M1`` (m >= 1), ``2 pi M1`` (m = 0).
    """

    K0: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    K0B: np.ndarray
    M1: np.ndarray
    reference: bool = False
    _bands: dict = field(default_factory=dict, repr=False)

    def element_matrices(self, m: int, cls: str) -> tuple[np.ndarray, np.ndarray]:
        if m == 0:
            return 2.0 * math.pi * (self.K0 if cls == "A" else self.K0B), 2.0 * math.pi * self.M1
        return math.pi * (self.K0 + m * self.K1 + (m * m) * self.K2), math.pi * self.M1

    def bands(self, m: int, cls: str, plan) -> tuple[np.ndarray, np.ndarray]:
        """Band storage of K(m) and M(m) on the free unknowns of ``plan``.

        The scatter is linear, so the bands of K0, K1, K2 and M1 are scattered once per
        pole transform (m = 0 per class, m = 1, m >= 2) and combined per m."""
        b = self.scattered(m, cls, plan)
        if m == 0:
            return b
        return combine_bands(b[0], b[1], b[2], float(m)), b[3]

    def scattered(self, m: int, cls: str, plan) -> tuple:
        """The m-independent bands of the pole transform of (m, cls) on ``plan``, scattered
        once: ``(K, M)`` at m = 0, ``(B0, B1, B2, pi M1)`` for m >= 1 (the bands of K0, K1,
        K2 and the metric, shared by every m of the transform)."""
        key = _transform_key(m, cls) + (id(plan),)
        if key not in self._bands:
            scatter = _scatter_band if self.reference else _scatter_band_compiled
            if m == 0:
                self._bands[key] = tuple(scatter(x, plan) for x in self.element_matrices(0, cls))
            else:
                B0, B1, B2, M1 = (scatter(x, plan) for x in (self.K0, self.K1, self.K2, self.M1))
                self._bands[key] = (B0, B1, B2, math.pi * M1)
        return self._bands[key]


def _selection_maps() -> tuple[np.ndarray, np.ndarray]:
    """(rows, signs) (6, 12) of the selection maps of :func:`element_parts`: class A cos and
    sin parts at m = 0, the theta-derivative parts per unit m (cos, sin), class B at m = 0."""
    Tc0, Ts0, _, _ = _theta_maps(0, "A")
    Tc1, Ts1, _, _ = _theta_maps(1, "A")
    Tb0, Tbs0, _, _ = _theta_maps(0, "B")
    maps = [_selection(T) for T in (Tc0, Ts0, Tc1 - Tc0, Ts1 - Ts0, Tb0, Tbs0)]
    return (np.array([r for r, _ in maps], dtype=np.int64), np.array([sg for _, sg in maps], dtype=float))


def _mass_weights(ell2: float) -> np.ndarray:
    """Metric weight of each field (FIELD_NAMES order): 1 for displacements, l^2 for rotations."""
    return np.array([1.0 if j < 3 else ell2 for (j, _, _) in _FIELD_MAP])


def harmonic_parts(model: ShellModel, u: np.ndarray, c: Coefficients, hessians: tuple | None = None) -> HarmonicParts:
    """The m-independent element matrices of :class:`HarmonicParts` at the state ``u``.

    Compiled (:func:`fourier_kernels.element_parts`); equal to round-off to the numpy
    sandwiches of :func:`harmonic_parts_reference` (test).
    """
    Hf, Hr = hessians if hessians is not None else pointwise_hessians(model, u, c)
    F, Rq = model.m.full, model.m.reduced
    rows, signs = _selection_maps()
    ell2 = metric_length2(c, model.opt.nu, model.R)
    K0, K1, K2, K0B, M1 = element_parts((np.ascontiguousarray(Hf), np.ascontiguousarray(Hr)),
                                        (np.ascontiguousarray(F.w), np.ascontiguousarray(Rq.w)),
                                        (np.ascontiguousarray(F.phi), np.ascontiguousarray(Rq.phi)),
                                        (np.ascontiguousarray(F.dphi), np.ascontiguousarray(Rq.dphi)),
                                        rows, signs, np.ascontiguousarray(F.r0), _mass_weights(ell2))
    return HarmonicParts(K0=K0, K1=K1, K2=K2, K0B=K0B, M1=M1)


def harmonic_parts_reference(model: ShellModel, u: np.ndarray, c: Coefficients,
                             hessians: tuple | None = None) -> HarmonicParts:
    """:func:`harmonic_parts` by numpy sandwiches of the pointwise Hessians and batched
    element products, the bands scattered by ``np.bincount``: the reference of the
    compiled path (the previous implementation, kept for the tests)."""
    Hf, Hr = hessians if hessians is not None else pointwise_hessians(model, u, c)
    out = {}
    for cls in ("A", "B"):
        Tc0, Ts0, _, _ = _theta_maps(0, cls)
        Tc1, Ts1, _, _ = _theta_maps(1, cls)
        Tc1, Ts1 = Tc1 - Tc0, Ts1 - Ts0
        parts = [0.0, 0.0, 0.0]
        for H, Q in ((Hf, model.m.full), (Hr, model.m.reduced)):
            A0 = _sandwich(H, Tc0, Tc0) + _sandwich(H, Ts0, Ts0)
            parts[0] = parts[0] + _element_matrices(A0, Q)
            if cls == "A":
                A1 = _sandwich(H, Tc0, Tc1) + _sandwich(H, Ts0, Ts1)
                A1 = A1 + np.swapaxes(A1, -1, -2)
                A2 = _sandwich(H, Tc1, Tc1) + _sandwich(H, Ts1, Ts1)
                parts[1] = parts[1] + _element_matrices(A1, Q)
                parts[2] = parts[2] + _element_matrices(A2, Q)
        out[cls] = parts
    ell2 = metric_length2(c, model.opt.nu, model.R)
    M1 = _element_matrices(_mass_pointwise(model.m.full, 1, "A", ell2), model.m.full) / math.pi
    return HarmonicParts(K0=out["A"][0], K1=out["A"][1], K2=out["A"][2], K0B=out["B"][0], M1=M1,
                         reference=True)


def harmonic_block(model: ShellModel, u: np.ndarray, c: Coefficients, m: int, cls: str = "A",
                   hessians: tuple | None = None, parts: HarmonicParts | None = None) -> HarmonicBlock:
    """Assemble the second variation of harmonic ``m`` (class ``cls``) at the state ``u``.

    ``hessians`` (from :func:`pointwise_hessians`) or ``parts`` (from
    :func:`harmonic_parts`) may be passed to share them between m.
    """
    if int(m) != m or m < 0:
        raise ParameterError(f"harmonic m must be an integer >= 0, got {m!r}")
    if cls not in ("A", "B"):
        raise ParameterError(f"class must be 'A' or 'B', got {cls!r}")
    m = int(m)
    if parts is None:
        parts = harmonic_parts(model, u, c, hessians)
    mk, kc = _transform_key(m, cls)
    pinned = pinned_key(model.opt.pinned_poles)
    T = _pole_transform(model.m.n_nodes, mk, kc, model.opt.fix_bottom_z, pinned)
    plan = _scatter_plan(model.m.n_nodes, mk, kc, model.opt.fix_bottom_z, pinned)
    Kb, Mb = parts.bands(m, cls, plan)
    modes = rigid_modes(model, u, m, cls)
    names = _symmetry_names(model, c, m, cls)
    roll = T.T @ modes["rolling"] if "rolling" in modes else None
    cols = []
    for k in names:
        v = T.T @ modes[k]
        if k == "rolling":
            v = _near_null(Kb, Mb, v, [T.T @ modes[j] for j in names if j != "rolling"])
        cols.append(v)
    V = np.column_stack(cols) if cols else np.zeros((T.shape[1], 0))
    return HarmonicBlock(m=m, cls=cls, Kb=Kb, Mb=Mb, T=T, zero_modes=V, zero_names=names, rolling=roll)


def _symmetry_names(model: ShellModel, c: Coefficients, m: int, cls: str) -> list:
    """The symmetry modes of harmonic (m, cls) removed from its spectrum (:func:`rigid_modes`)."""
    wall = c.adhesion != 0.0 or (c.plate_stiffness != 0.0 and (model.opt.plate_height is not None
                                                              or model.opt.floor_height is not None))
    pinned = pinned_key(model.opt.pinned_poles)
    if m == 1 and cls == "A" and pinned:
        # the probes hold material points: neither a translation nor a rotation about a
        # horizontal axis nor rolling (which moves the material under the probes) is a symmetry
        return []
    if m == 1 and cls == "A":
        return ["translation", "rolling"] if wall else ["translation", "rotation", "rolling"]
    if m == 0 and cls == "B":
        return ["rotation_z"]
    if m == 0 and cls == "A" and not wall and not model.opt.fix_bottom_z and not pinned:
        return ["translation_z"]
    return []


# ---------------------------------------------------------------------------- spectra
def _general_band(ab: np.ndarray, kl_extra: int = 0) -> np.ndarray:
    """General band storage (LAPACK gb*, ``kl_extra`` leading rows for the LU fill-in) of
    the symmetric matrix of an upper band storage: ``G[kl_extra + ku + i - j, j] = A[i, j]``."""
    ku, n = ab.shape[0] - 1, ab.shape[1]
    G = np.zeros((kl_extra + 2 * ku + 1, n))
    G[kl_extra: kl_extra + ku + 1] = ab
    for d in range(1, ku + 1):
        G[kl_extra + ku + d, : n - d] = ab[ku - d, d:]
    return G


class _BandLU:
    """LU with partial pivoting (LAPACK gbtrf/gbtrs) of a symmetric band matrix (any inertia)."""

    def __init__(self, ab: np.ndarray):
        from scipy.linalg.lapack import dgbtrf

        self.ku = ab.shape[0] - 1
        self.lu, self.piv, info = dgbtrf(_general_band(ab, self.ku), self.ku, self.ku)
        if info < 0:
            raise RuntimeError(f"dgbtrf: illegal argument {-info}")
        self.singular = info > 0

    def solve(self, b: np.ndarray) -> np.ndarray:
        from scipy.linalg.lapack import dgbtrs

        x, info = dgbtrs(self.lu, self.ku, self.ku, b, self.piv)
        if info != 0:
            raise RuntimeError(f"dgbtrs: illegal argument {-info}")
        return x


def _near_null(Kb, Mb, v, exact: list, iterations: int = 3) -> np.ndarray:
    """The discrete near-null mode closest to the continuum symmetry field ``v``.

    Inverse iteration about zero (the symmetry's eigenvalue), M-orthogonal to the exact
    zero modes ``exact``: the interpolated field is only O(h^2) close to the discrete
    mode, whose eigenvalue is smaller by many orders.
    """
    scale = float(np.max(np.abs(Kb[KU6])) / np.max(Mb[KU6]))
    # K + 1e-9 scale M is positive definite unless the harmonic is strongly unstable: then
    # the band LDL^T without pivoting is backward stable; otherwise LU with pivoting
    W, nneg = _shifted_ldlt(Kb, Mb, -1e-9 * scale)
    if nneg == 0:
        solve = lambda b: _band_ldlt_solve(W, b)  # noqa: E731
    else:
        solve = _BandLU(Kb + 1e-9 * scale * Mb).solve
    E = np.column_stack(exact) if exact else np.zeros((len(v), 0))
    Mv = lambda x: _band_matvec(Mb, x)  # noqa: E731
    ME = Mv(E) if E.shape[1] else None

    def orth(x):
        if E.shape[1]:
            x = x - E @ np.linalg.solve(E.T @ ME, ME.T @ x)
        return x / math.sqrt(float(x @ Mv(x)))

    x = orth(np.asarray(v, dtype=float))
    for _ in range(iterations):
        x = orth(solve(Mv(x)))
    if x @ Mv(v) < 0:
        x = -x
    return x


def _shifted_ldlt(Kb: np.ndarray, Mb: np.ndarray, shift: float) -> tuple[np.ndarray, int]:
    """Band LDL^T of K - shift M and its negative count, on the bandwidth the pair occupies.

    The m = 0 blocks (three unknowns per node) use 8 of the storage's 17 superdiagonals;
    the elimination on the empty ones only subtracts exact zeros, so the trimmed factors
    are those of the full storage (4x cheaper there)."""
    return band_ldlt_factor_shifted(Kb, Mb, float(shift), occupied_bandwidth(Kb, Mb))


def _negatives_band(Kb: np.ndarray, Mb: np.ndarray, shift: float) -> int:
    """Number of eigenvalues of (K, M) below ``shift`` (inertia of K - shift M, band LDL^T)."""
    return int(_shifted_ldlt(Kb, Mb, shift)[1])


@dataclass
class Spectrum:
    """Lowest generalized eigenvalues (eps/sigma^4) of one harmonic block, symmetry modes removed.

    ``vectors`` are nodal fields (n_nodes*6, k); ``negatives`` the number of negative
    eigenvalues (Morse index of the harmonic); ``zero_residuals`` maps each removed mode
    to ``|K v| / (|K|_inf |v|)`` (round-off for exact ones); ``rolling_rayleigh`` is
    ``v.K v / v.M v`` of the rolling mode (m = 1), which the continuum has at zero.
    """

    m: int
    cls: str
    values: np.ndarray
    vectors: np.ndarray
    negatives: int
    zero_names: list
    zero_residuals: dict
    rolling_rayleigh: float | None = None
    info: dict = field(default_factory=dict)

    @property
    def zero_mode_residual(self) -> float:
        """Largest residual of the EXACT zero modes (rolling excluded)."""
        return max([v for k, v in self.zero_residuals.items() if k != "rolling"], default=0.0)


def _shift_below(Kb, Mb, tau0: float):
    """A shift sigma < lambda_min with K - sigma M factorized (band LDL^T without negative
    pivots: the proof), within about 2x of lambda_min when that is negative."""
    tau = tau0
    W, nneg = _shifted_ldlt(Kb, Mb, -tau)
    if nneg == 0:
        return -tau, W
    lo = tau
    for _ in range(80):
        tau *= 4.0
        W, nneg = _shifted_ldlt(Kb, Mb, -tau)
        if nneg == 0:
            break
        lo = tau
    else:
        raise RuntimeError("no shift below the spectrum found")
    hi, Whi = tau, W
    for _ in range(3):   # log-bisection: a shift close to lambda_min speeds up the iteration
        mid = math.sqrt(lo * hi)
        W, nneg = _shifted_ldlt(Kb, Mb, -mid)
        if nneg == 0:
            hi, Whi = mid, W
        else:
            lo = mid
    return -hi, Whi


def _cached(block: HarmonicBlock, name: str, f):
    """f() computed once per block and per band array (a replaced Kb or Mb recomputes)."""
    hit = block._sparse.get(name)
    if hit is None or hit[0] is not block.Kb or hit[1] is not block.Mb:
        hit = (block.Kb, block.Mb, f())
        block._sparse[name] = hit
    return hit[2]


def _zero_mode_basis(block: HarmonicBlock):
    """M-orthonormal basis Vo of the symmetry modes' span and M Vo (rolling = rotation on an
    undeformed sphere, hence the rank test)."""
    return _cached(block, "zero_mode_basis", lambda: _zero_mode_basis_of(block))


def _zero_mode_basis_of(block: HarmonicBlock):
    V = block.zero_modes
    if not V.shape[1]:
        return V, V
    Vo = V @ _gram_basis(V, _band_matvec(block.Mb, V))
    return Vo, _band_matvec(block.Mb, Vo)


def _gram_basis(V: np.ndarray, MV: np.ndarray) -> np.ndarray:
    """Coefficients C with V C an M-orthonormal basis of span(V) (``MV = M V``); directions
    of relative Gram eigenvalue below 1e-10 dropped (rolling = rotation on an undeformed
    sphere)."""
    ev, U = np.linalg.eigh(V.T @ MV)
    keep = ev > 1e-10 * ev.max()
    return U[:, keep] / np.sqrt(ev[keep])


def _rayleigh_ritz(Kb, Mb, Y, KY=None, MY=None):
    """Ritz values (ascending) and M-orthonormal Ritz vectors of (K, M) on span(Y)
    (``KY``, ``MY``: the products, if known)."""
    import scipy.linalg as sl

    KY = _band_matvec(Kb, Y) if KY is None else KY
    MY = _band_matvec(Mb, Y) if MY is None else MY
    A, B = Y.T @ KY, Y.T @ MY
    A, B = 0.5 * (A + A.T), 0.5 * (B + B.T)
    theta, C = sl.eigh(A, B)
    return theta, Y @ C, KY @ C, MY @ C


def _complement(block: HarmonicBlock):
    """The symmetry modes Vo, the M-orthogonal projection onto their complement and its
    transpose, and the scale |K|/|M| of the diagonal: (Vo, proj, proj_t, scale)."""
    Kb, Mb = block.Kb, block.Mb
    Vo, MVo = _zero_mode_basis(block)
    if Vo.shape[1]:
        proj = lambda X: X - Vo @ (MVo.T @ X)     # noqa: E731
        proj_t = lambda X: X - MVo @ (Vo.T @ X)   # noqa: E731
    else:
        proj = proj_t = lambda X: X               # noqa: E731
    scale = float(np.max(np.abs(Kb[KU6])) / np.max(Mb[KU6]))
    return Vo, proj, proj_t, scale


def _complement_and_shift(block: HarmonicBlock):
    """What both eigensolvers start from: :func:`_complement` and a shift proven below the
    spectrum with its band LDL^T.

    Returns (Vo, proj, proj_t, scale, sigma, W).
    """
    Vo, proj, proj_t, scale = _complement(block)
    sigma, W = _shift_below(block.Kb, block.Mb, 1e-9 * scale)
    return Vo, proj, proj_t, scale, sigma, W


def _symmetry_rayleigh(block: HarmonicBlock, Vo: np.ndarray) -> list:
    """Rayleigh quotients of the M-orthonormal symmetry modes (a shift above one counts it)."""
    return _cached(block, "symmetry_rayleigh", lambda: [float(v @ _band_matvec(block.Kb, v)) for v in Vo.T])


def _clears_symmetry_modes(s1: float, zray: list, scale: float) -> bool:
    """A shift well away from the symmetry modes' (near-zero) eigenvalues."""
    zmax = max([abs(z) for z in zray], default=0.0)
    return s1 < -10.0 * zmax or s1 > 10.0 * zmax + 1e-12 * scale


def _proven_shift(block: HarmonicBlock, s1: float, zray: list):
    """Band LDL^T of K - s1 M if its inertia proves that no eigenvalue of the complement of
    the symmetry modes lies below s1 (negative count = symmetry modes below s1), else None."""
    expected = sum(1 for z in zray if z < s1)
    W1, nneg = _shifted_ldlt(block.Kb, block.Mb, s1)
    if nneg == expected and np.all(W1[:, 0] != 0.0):
        return W1
    return None


def _subspace_eigs(block: HarmonicBlock, k: int, start: np.ndarray | None = None, tol: float = 1e-13,
                   maxit: int = 60, shift_hint: float | None = None):
    """The k lowest eigenpairs of (K, M) on the M-complement of the symmetry modes.

    Shift-invert subspace iteration with Rayleigh-Ritz on a block of 2k + 2 vectors
    (``start``: initial vectors on the free unknowns, e.g. the modes of the neighbouring
    harmonic; random otherwise): first about a shift proven below the whole spectrum
    (band LDL^T without negative pivots), then, once the lowest Ritz value has settled to
    1 %, about a shift just below it (band LDL^T; its inertia, the negative count equal
    to the number of symmetry modes below the shift, proves that no eigenvalue of the
    complement lies below it).  Converged when every wanted Ritz pair
    has ``|K x - theta M x| <= tol |K x|``, at most 30 times the round-off floor
    ``eps ||K| |x||``, or below 1e-8 and no longer halving (the residual of a stiff block
    has a floor of order eps |K| |x|, far above eps |K x|; the eigenvalue error is of the
    order of the squared residual).
    ``shift_hint`` (warm start along a branch: a value just below the previous point's
    lowest eigenvalue, with ``start`` its modes): ONE band LDL^T at that shift, whose
    inertia proves it below the complement's spectrum, and iteration about it; if the
    inertia refutes it (an eigenvalue has moved below), the cold path above.
    Returns (values, vectors, info), or None if not converged.
    """
    Kb, Mb = block.Kb, block.Mb
    n = Kb.shape[1]
    W = None
    if shift_hint is not None:
        Vo, proj, proj_t, scale = _complement(block)
        zray = _symmetry_rayleigh(block, Vo)
        if _clears_symmetry_modes(shift_hint, zray, scale):
            W = _proven_shift(block, shift_hint, zray)
        sigma = shift_hint
        warm = W is not None
    if W is None:
        Vo, proj, proj_t, scale, sigma, W = _complement_and_shift(block)
        warm = False
    nz = Vo.shape[1]
    b = min(2 * k + 2, n - nz)
    X = np.random.default_rng(0).standard_normal((n, b))
    if start is not None:
        S0 = np.asarray(start, dtype=float).reshape(n, -1)[:, :b]
        X[:, :S0.shape[1]] = S0
    X = proj(X)
    solve = lambda B: band_ldlt_solve_block(W, np.ascontiguousarray(B))  # noqa: E731
    # Rayleigh quotients of the symmetry modes: a shift above them counts them as negatives
    zray = _symmetry_rayleigh(block, Vo)
    shifted = warm
    theta_old = None
    floor, res_old = None, None
    info = {"shift": sigma, "iterations": 0, "shift_refined": warm, "factorizations": 1, "warm": warm}
    if shift_hint is not None and not warm:
        info["factorizations"] += 1
    MX = _band_matvec(Mb, X)
    for it in range(1, maxit + 1):
        rhs = proj_t(MX)
        X = proj(solve(rhs))
        if nz == 0:
            # (K - sigma M) X = rhs: K X from the solve, no product with the stiff K (the
            # residuals below are then those of the solve, accurate to its backward error,
            # the order of the round-off floor eps |K| |x| of a product)
            MY = _band_matvec(Mb, X)
            theta, X, KX, MX = _rayleigh_ritz(Kb, Mb, X, KY=rhs + sigma * MY, MY=MY)
        else:
            theta, X, KX, MX = _rayleigh_ritz(Kb, Mb, X)
        R = KX[:, :k] - MX[:, :k] * theta[None, :k]
        res = np.linalg.norm(R, axis=0) / np.maximum(np.linalg.norm(KX[:, :k], axis=0), 1e-300)
        info["iterations"] = it
        done = bool(np.all(res <= tol))
        if not done and (res.max() < 1e-6 or (res_old is not None and np.all(res > 0.5 * res_old))):
            # the round-off floor of the residual, eps | |K| |x| | against |K x| (once: it
            # changes little between iterations that are this close)
            if floor is None:
                absK = np.abs(Kb)
                floor = np.finfo(float).eps * np.linalg.norm(_band_matvec(absK, np.abs(X[:, :k])), axis=0) / \
                    np.maximum(np.linalg.norm(KX[:, :k], axis=0), 1e-300)
            stalled = res_old is not None and bool(np.all(res > 0.5 * res_old))
            # the Ritz values from the solves (no symmetry modes) settle to 1e-11 one or two
            # iterations before the residuals reach their floor; the eigenvalue error is
            # then of the order of the last change
            settled = nz == 0 and theta_old is not None and \
                bool(np.all(np.abs(theta[:k] - theta_old[:k]) <= 1e-11 * np.abs(theta[:k])))
            done = bool(np.all(res <= 30.0 * floor)) or (stalled and res.max() < 1e-8) or settled
        if done:
            info["residual"] = float(res.max())
            info["residual_floor"] = float(floor.max()) if floor is not None else 0.0
            info["ritz"] = theta.copy()
            return theta[:k], X[:, :k], info
        res_old = res
        settled = theta_old is not None and abs(theta[0] - theta_old[0]) <= 1e-2 * abs(theta[0] - sigma)
        theta_old = theta
        if not shifted and settled:
            shifted = True
            gap = theta[min(k, b - 1)] - theta[0]
            s1 = theta[0] - 0.05 * gap - 1e-2 * abs(theta[0] - sigma)
            # the shift must clear the symmetry modes' eigenvalues and improve on the proven one
            if s1 > sigma and _clears_symmetry_modes(s1, zray, scale):
                info["factorizations"] += 1
                W1 = _proven_shift(block, s1, zray)
                if W1 is not None:
                    # the same factors serve the solves: indefinite only in the symmetry modes'
                    # directions, which are projected out; an inexact solve would only slow the
                    # iteration, whose residuals are measured with K itself
                    solve = lambda B, W1=W1: band_ldlt_solve_block(W1, np.ascontiguousarray(B))  # noqa: E731
                    sigma = s1
                    info.update(shift=s1, shift_refined=True)
    return None


def _arpack_eigs(block: HarmonicBlock, k: int):
    """The k lowest eigenpairs by shift-invert Lanczos (ARPACK) about a shift proven below
    the spectrum, the symmetry modes projected out inside the operator (the reference)."""
    K, M = block.K, block.M
    n = block.Kb.shape[1]
    Vo, proj, proj_t, _, sigma, W = _complement_and_shift(block)
    nz = Vo.shape[1]

    def opinv(x):
        # ARPACK passes b = M x and wants P (K - sigma M)^-1 M x
        return proj(_band_ldlt_solve(W, proj_t(np.asarray(x, dtype=float).ravel())))

    OP = LinearOperator((n, n), matvec=opinv, dtype=float)
    v0 = proj(np.random.default_rng(0).standard_normal(n))
    vals, vecs = eigsh(K, k=k, M=M, sigma=sigma, OPinv=OP, which="LM", v0=v0, tol=1e-10,
                       ncv=min(n - nz, max(2 * k + 10, 20)))
    order = np.argsort(vals)
    return vals[order], vecs[:, order], {"shift": sigma}


def block_spectrum(block: HarmonicBlock, k: int = 3, method: str = "subspace",
                   start: np.ndarray | None = None, shift_hint: float | None = None) -> Spectrum:
    """The ``k`` lowest eigenvalues of ``K x = lambda M x`` with the symmetry modes removed.

    ``method``: ``"subspace"`` (default; shift-invert subspace iteration with a refined
    shift, :func:`_subspace_eigs`, falling back to ARPACK if it does not converge) or
    ``"arpack"`` (shift-invert Lanczos about a shift proven below the spectrum).  Both
    project the symmetry modes out M-orthogonally and agree to round-off (test).
    ``start`` and ``shift_hint``: warm start of the subspace iteration (see
    :func:`_subspace_eigs`).
    """
    if method not in ("subspace", "arpack"):
        raise ParameterError(f"method must be 'subspace' or 'arpack', got {method!r}")
    Kb, Mb, V = block.Kb, block.Mb, block.zero_modes
    n = Kb.shape[1]
    kn = _band_abs_rowsum_max(Kb) if V.shape[1] else 1.0
    zres = {name: float(np.linalg.norm(_band_matvec(Kb, V[:, j])) / (kn * np.linalg.norm(V[:, j])))
            for j, name in enumerate(block.zero_names)}
    nz = _zero_mode_basis(block)[0].shape[1]
    k = min(k, n - nz - 1)
    out = _subspace_eigs(block, k, start=start, shift_hint=shift_hint) if method == "subspace" else None
    if out is None:
        out = _arpack_eigs(block, k)
        out[2]["method"] = "arpack"
    else:
        out[2]["method"] = "subspace"
    vals, vecs, info = out
    neg = int(np.sum(vals < 0.0))
    if neg == k:
        # maybe more negatives than computed: the inertia just below zero (symmetry modes
        # sit at |lambda| << the shift 1e-9 scale and are not counted)
        scale = float(np.max(np.abs(Kb[KU6])) / np.max(Mb[KU6]))
        neg = max(neg, _negatives_band(Kb, Mb, -1e-9 * scale))
    roll = None
    if block.rolling is not None:
        vr = block.rolling
        info_roll = float(vr @ _band_matvec(Kb, vr) / (vr @ _band_matvec(Mb, vr)))
        roll = info_roll
        if "rolling" in block.zero_names:
            j = block.zero_names.index("rolling")
            vd = V[:, j]
            Mvd = _band_matvec(Mb, vd)
            roll = float(vd @ _band_matvec(Kb, vd) / (vd @ Mvd))
            cosang = abs(float(Mvd @ vr)) / math.sqrt(float(vd @ Mvd) * float(vr @ _band_matvec(Mb, vr)))
        else:
            cosang = 1.0
        info.update(rolling_interpolant_rayleigh=info_roll, rolling_overlap=cosang)
    return Spectrum(m=block.m, cls=block.cls, values=vals, vectors=block.T @ vecs, negatives=neg,
                    zero_names=list(block.zero_names), zero_residuals=zres, rolling_rayleigh=roll,
                    info=info)


@dataclass
class FourierResult:
    """Stability of one axisymmetric equilibrium against harmonics m = 0..M.

    ``lowest[m]`` the lowest eigenvalue of harmonic m (m = 0: the lower of the
    axisymmetric and torsional classes), ``negatives[m]`` its number of negative
    eigenvalues, ``first_unstable_m`` the smallest m with a negative eigenvalue (None if
    stable), ``rolling_rayleigh`` the Rayleigh quotient of rolling about the bottom pole
    (m = 1).
    """

    modes: int
    lowest: np.ndarray
    negatives: np.ndarray
    spectra: list
    first_unstable_m: int | None
    first_unstable_m_ge2: int | None
    rolling_rayleigh: float | None
    zero_mode_residual: float


def _warm_start(sp_prev: Spectrum, blk: HarmonicBlock):
    """Start vectors and shift for a block from the spectrum of the same harmonic at the
    previous branch point: its modes, and a shift below its lowest Ritz value by 5 % of
    the gap to the next one and of the value's magnitude."""
    th = sp_prev.info.get("ritz")
    if th is None or len(th) < 2:
        return None, None
    delta = 0.05 * (th[1] - th[0]) + 0.05 * abs(th[0])
    return blk.T.T @ sp_prev.vectors, float(th[0] - delta)


def analyze(model: ShellModel, u: np.ndarray, c: Coefficients, modes: int = 12, k: int = 1,
            method: str = "subspace", previous: "FourierResult | None" = None) -> FourierResult:
    """Lowest eigenvalues of every harmonic m = 0..modes at the axisymmetric state ``u``.

    The m-independent parts (pointwise Hessians, element matrices) are computed once;
    the spectrum of harmonic m >= 3 starts from the modes of m - 1 (same unknowns).
    ``k`` eigenvalues per block (the lowest is what is reported); the number of negative
    ones is the inertia when the lowest is negative.

    ``previous``: the result at the neighbouring branch point (same mesh and ``modes``):
    every harmonic starts from its modes there and from one band LDL^T at a shift just
    below its lowest eigenvalue there, proven below the new spectrum by its inertia
    (:func:`_subspace_eigs`; the cold path where the inertia refutes it).
    """
    if int(modes) != modes or modes < 0:
        raise ParameterError(f"modes must be an integer >= 0, got {modes!r}")
    if previous is not None and previous.modes < modes:
        raise ParameterError(f"previous result has modes {previous.modes} < {modes}")
    parts = harmonic_parts(model, u, c)
    spectra = []
    lowest, negs = [], []
    roll = None
    zres = 0.0
    prev = None
    old = {} if previous is None else {(sp_.m, sp_.cls): sp_ for sp_ in previous.spectra}
    for m in range(int(modes) + 1):
        classes = ("A", "B") if m == 0 else ("A",)
        sps = []
        for cls in classes:
            blk = harmonic_block(model, u, c, m, cls, parts=parts)
            start = blk.T.T @ prev if (prev is not None and m >= 3) else None
            hint = None
            if (m, cls) in old and method == "subspace":
                start, hint = _warm_start(old[(m, cls)], blk)
            sps.append(block_spectrum(blk, k=k, method=method, start=start, shift_hint=hint))
        prev = sps[0].vectors
        spectra.extend(sps)
        lowest.append(min(s.values[0] for s in sps))
        negs.append(sum(s.negatives for s in sps))
        zres = max([zres] + [s.zero_mode_residual for s in sps])
        if m == 1:
            roll = sps[0].rolling_rayleigh
    negs = np.array(negs)
    unst = np.nonzero(negs > 0)[0]
    unst2 = unst[unst >= 2]
    return FourierResult(modes=int(modes), lowest=np.array(lowest), negatives=negs, spectra=spectra,
                         first_unstable_m=int(unst[0]) if len(unst) else None,
                         first_unstable_m_ge2=int(unst2[0]) if len(unst2) else None,
                         rolling_rayleigh=roll, zero_mode_residual=zres)


#: the verdict's shift below zero, relative to the scale |K|/|M| of a block's diagonal
_VERDICT_SHIFT = 1e-12


def _verdict_shift(zray: list, scale: float) -> float:
    """The verdict's shift: ``-max(1e-12 scale, 10 |z|)`` over the round-off-sized
    (< 1e-9 scale) Rayleigh quotients z of the symmetry modes."""
    return -max([_VERDICT_SHIFT * scale] + [10.0 * abs(z) for z in zray if abs(z) < 1e-9 * scale])


def _block_negatives(blk: HarmonicBlock) -> int:
    """Negative eigenvalues of one block outside its symmetry modes (the verdict of
    :func:`harmonic_negatives`)."""
    Vo, _, _, scale = _complement(blk)
    zray = _symmetry_rayleigh(blk, Vo)
    sigma = _verdict_shift(zray, scale)
    return _negatives_band(blk.Kb, blk.Mb, sigma) - sum(1 for z in zray if z < sigma)


@lru_cache(maxsize=32)
def _family_range(n_nodes: int, fix_bottom_z: bool, pinned: str) -> tuple[int, int]:
    """The free unknowns of m >= 2 within those of m = 1: the columns ``lo .. hi - 1`` of the
    m = 1 pole transform are those of m >= 2 (the nodes off the axis; the poles add the
    m = 1 combinations before and after), so the m >= 2 matrices are principal
    submatrices of the m = 1 ones, bands included."""
    T1 = _pole_transform(n_nodes, 1, "A", fix_bottom_z, pinned).tocsc()
    T2 = _pole_transform(n_nodes, 2, "A", fix_bottom_z, pinned).tocsc()
    rows1 = T1.indices[T1.indptr[:-1]]
    lo = int(np.searchsorted(rows1, NF))                      # columns of the bottom pole node
    hi = lo + T2.shape[1]
    if (T1[:, lo:hi] != T2).nnz:
        raise RuntimeError("the m >= 2 unknowns are not a contiguous block of the m = 1 ones")
    return lo, hi


def _default_shift_negatives(model: ShellModel, u: np.ndarray, c: Coefficients, m: int, cls: str,
                             parts: "HarmonicParts | None", nneg: int) -> int:
    """The verdict of harmonic (m, cls) from the negative count ``nneg`` of its band LDL^T
    at the default shift ``sigma_0 = -1e-12 |K|/|M|``.

    Without negative pivots the verdict is 0 whatever the symmetry modes: K - sigma_0 M
    is then positive definite, so every Rayleigh quotient z exceeds sigma_0 (no mode
    is subtracted) and the reference's shift ``-max(-sigma_0, 10 |z|) <= sigma_0`` has
    no eigenvalue below it; the symmetry modes (the rolling near-null vector, the
    exact fields' quotients) matter only with negative pivots, and then the reference
    path decides (:func:`_block_negatives` of the block; ``parts`` None: computed
    then).  Without symmetry modes the reference's shift is sigma_0 itself and ``nneg``
    its count.
    """
    if nneg == 0 or not _symmetry_names(model, c, m, cls):
        return int(nneg)
    if parts is None:
        parts = harmonic_parts(model, u, c)
    return _block_negatives(harmonic_block(model, u, c, m, cls, parts=parts))


@lru_cache(maxsize=8)
def _verdict_plans(n_nodes: int, fix_bottom_z: bool, pinned: str):
    """The scatter plans of the verdict's bands (m >= 1, m = 0 class A, class B): per plan
    (rs, c0, nc, dense_of, dense element indices, their Te), and the pole elements."""
    out = []
    for mk, cls in ((1, "A"), (0, "A"), (0, "B")):
        rs, dense, Td, _, _, n_free, c0, nc, dense_of = _scatter_plan(n_nodes, mk, cls, fix_bottom_z, pinned)
        out.append((rs, c0, nc, dense_of, dense, Td, n_free))
    poles = np.unique(np.concatenate([p[4] for p in out])).astype(np.int64)
    return tuple(out), poles


@lru_cache(maxsize=4)
def _verdict_workspace(shape_full: tuple, shape_reduced: tuple, sizes: tuple) -> dict:
    """Buffers of the verdict kept between calls (pointwise Hessians, the bands, the
    factors): an equilibrium after the first costs no fresh pages (on this machine the
    page faults of the previous arrays' 7 MB were a third of the verdict's time)."""
    n1, na, nb = sizes
    w = KU6 + 1
    return {"H": (np.zeros(shape_full), np.zeros(shape_reduced)),
            "b1": tuple(np.zeros((n1, w)) for _ in range(4)),
            "b0a": (np.zeros((na, w)), np.zeros((na, w))),
            "b0b": (np.zeros((nb, w)), np.zeros((nb, w))),
            "factor": np.zeros(max(sizes) * w)}


def _pole_transformed(pole_parts: tuple, pos: np.ndarray, Td: np.ndarray, scale: float | None) -> np.ndarray:
    """Td^T (Ke + Ke^T)/2 Td of the pole elements at ``pos`` of ``pole_parts`` for every
    matrix of a plan, stacked (k, n_matrices, 18, 18): the numbers of
    :func:`_scatter_band_compiled` (``scale``: the factor 2 pi of m = 0 applied first)."""
    out = []
    for Ke in pole_parts:
        Ke = Ke[pos] if scale is None else scale * Ke[pos]
        Ks = 0.5 * (Ke + np.swapaxes(Ke, 1, 2))
        out.append(np.swapaxes(Td, 1, 2) @ Ks @ Td)
    return np.ascontiguousarray(np.stack(out, axis=1).reshape(len(pos), len(pole_parts), 3 * NF, 3 * NF))


def verdict_band_storage(model: ShellModel, u: np.ndarray, c: Coefficients, hessians: tuple | None = None) -> dict:
    """The bands of the verdict in lower column storage (``L[j, k] = A[j + k, j]``):
    ``"b1"`` = (B0, B1, B2, pi M1) of m >= 1 on the m = 1 unknowns, ``"b0a"``/``"b0b"`` =
    (K, M) of m = 0, class A / B; bitwise the bands of :meth:`HarmonicParts.scattered`
    (test).  The arrays are the verdict's buffers, overwritten by the next call.

    Compiled element by element (:func:`fourier_kernels.verdict_bands`), no element
    matrices stored; only the two pole elements' matrices (whose free unknowns of m = 1
    are combinations) come first through :func:`fourier_kernels.element_parts`.
    """
    F, Rq = model.m.full, model.m.reduced
    pinned = pinned_key(model.opt.pinned_poles)
    plans, poles = _verdict_plans(model.m.n_nodes, model.opt.fix_bottom_z, pinned)
    ws = _verdict_workspace(F.w.shape + (NLOC, NLOC), Rq.w.shape + (NLOC, NLOC), tuple(p[6] for p in plans))
    if hessians is None:
        hessians = pointwise_hessians(model, u, c, out=ws["H"])
    Hf, Hr = (np.ascontiguousarray(x) for x in hessians)
    rows, signs = _selection_maps()
    mw = _mass_weights(metric_length2(c, model.opt.nu, model.R))
    arrays = ((F.w, Rq.w), (F.phi, Rq.phi), (F.dphi, Rq.dphi))
    ws_, phis, dphis = (tuple(np.ascontiguousarray(x) for x in a) for a in arrays)
    r0f = np.ascontiguousarray(F.r0)
    pole_parts = ()
    if len(poles):
        K0, K1, K2, _, M1 = element_parts((Hf[poles], Hr[poles]), tuple(x[poles] for x in ws_),
                                          tuple(x[poles] for x in phis), tuple(x[poles] for x in dphis),
                                          rows, signs, np.ascontiguousarray(r0f[poles]), mw)
        pole_parts = (K0, K1, K2, M1)
    kplans = []
    for i, (rs, c0, nc, dense_of, dense, Td, _) in enumerate(plans):
        nmat = 4 if i == 0 else 2
        if len(dense):
            pos = np.searchsorted(poles, dense)
            src = pole_parts if i == 0 else (pole_parts[0], pole_parts[3])
            Kd = _pole_transformed(src, pos, Td, None if i == 0 else 2.0 * math.pi)
        else:
            Kd = np.zeros((0, nmat, 3 * NF, 3 * NF))
        kplans.append((rs, c0, nc, dense_of, Kd))
    verdict_bands((Hf, Hr), ws_, phis, dphis, rows, signs, r0f, mw, kplans[0], kplans[1], kplans[2],
                  ws["b1"], ws["b0a"], ws["b0b"])
    return {"b1": ws["b1"], "b0a": ws["b0a"], "b0b": ws["b0b"], "factor": ws["factor"]}


def harmonic_negatives(model: ShellModel, u: np.ndarray, c: Coefficients, modes: int = 12,
                       timings: dict | None = None) -> np.ndarray:
    """Verdict only: the number of negative eigenvalues of every harmonic m = 0..modes.

    One band LDL^T of ``K - sigma M`` per harmonic at a shift just below zero,
    ``sigma = -max(1e-12 |K|/|M|, 10 z)`` with z the largest round-off-sized
    (< 1e-9 |K|/|M|) Rayleigh quotient of the symmetry modes; its inertia minus the
    symmetry modes whose Rayleigh quotient lies below sigma (the near-null rolling mode
    may sit below: it is the discrete mode itself, its quotient its eigenvalue); m = 0
    sums both classes.  No eigenvalues are computed.

    The bands come straight from the pointwise Hessians (:func:`verdict_band_storage`:
    m = 0 per class, and the m-independent bands of every m >= 1 on the m = 1
    unknowns, in the factors' lower column storage).  Every harmonic is first factored
    at the default shift ``-1e-12 |K|/|M|`` (:func:`fem_shell.banded.lower_shifted_negatives`
    for m = 0; for m >= 1 :func:`fem_shell.banded.lower_family_negatives`, which combines
    ``pi ((B0 + m B1) + m^2 B2) - sigma M`` straight into one reused factor buffer, m >= 2
    on the principal submatrix of the m = 1 unknowns, :func:`_family_range`).  A harmonic
    with symmetry modes (m = 0 torsion, m = 1) needs them only if that factorization has
    negative pivots (:func:`_default_shift_negatives`, the reference path then).  The
    same counts as :func:`harmonic_negatives_reference` (tests).

    ``timings``: if a dict, the wall-clock seconds of the stages are stored in it
    (``hessians``, ``element_matrices`` (the bands), ``m0``, ``m1`` (its factorization and
    symmetry modes), ``m_ge2``), for the benchmarks.
    """
    if int(modes) != modes or modes < 0:
        raise ParameterError(f"modes must be an integer >= 0, got {modes!r}")
    clock = [time.perf_counter()]

    def stage(name):
        now = time.perf_counter()
        if timings is not None:
            timings[name] = now - clock[0]
        clock[0] = now

    F, Rq = model.m.full, model.m.reduced
    pinned = pinned_key(model.opt.pinned_poles)
    plans, _ = _verdict_plans(model.m.n_nodes, model.opt.fix_bottom_z, pinned)
    ws = _verdict_workspace(F.w.shape + (NLOC, NLOC), Rq.w.shape + (NLOC, NLOC), tuple(p[6] for p in plans))
    H = pointwise_hessians(model, u, c, out=ws["H"])
    stage("hessians")
    bands = verdict_band_storage(model, u, c, H)
    stage("element_matrices")
    buf = bands["factor"]
    total = 0
    for cls, (Kl, Ml) in (("A", bands["b0a"]), ("B", bands["b0b"])):
        scale = float(np.max(np.abs(Kl[:, 0])) / np.max(Ml[:, 0]))
        n = lower_shifted_negatives(Kl, Ml, -_VERDICT_SHIFT * scale, buf)
        total += _default_shift_negatives(model, u, c, 0, cls, None, int(n))
    out = [total]
    stage("m0")
    if modes >= 1:
        b1 = bands["b1"]
        n1 = b1[0].shape[0]
        nneg = lower_family_negatives(*b1, np.ones(1), 0, n1, _VERDICT_SHIFT, buf)[0]
        out.append(_default_shift_negatives(model, u, c, 1, "A", None, int(nneg)))
        stage("m1")
    if modes >= 2:
        lo, hi = _family_range(model.m.n_nodes, model.opt.fix_bottom_z, pinned)
        out.extend(int(x) for x in lower_family_negatives(*b1, np.arange(2, int(modes) + 1).astype(float), lo, hi,
                                                          _VERDICT_SHIFT, buf))
        stage("m_ge2")
    return np.array(out)


def harmonic_negatives_reference(model: ShellModel, u: np.ndarray, c: Coefficients, modes: int = 12) -> np.ndarray:
    """:func:`harmonic_negatives` block by block (a band and a block per harmonic, the
    previous implementation, kept as the reference of the test)."""
    if int(modes) != modes or modes < 0:
        raise ParameterError(f"modes must be an integer >= 0, got {modes!r}")
    parts = harmonic_parts(model, u, c)
    return np.array([sum(_block_negatives(harmonic_block(model, u, c, m, cls, parts=parts))
                         for cls in (("A", "B") if m == 0 else ("A",))) for m in range(int(modes) + 1)])
