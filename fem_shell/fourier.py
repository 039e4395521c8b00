"""Second variation of an axisymmetric equilibrium for Fourier harmonics cos/sin(m theta).

The axisymmetric Reissner model of :mod:`fem_shell.energy` is the restriction of a 3-D
Cosserat (Reissner-type) shell: a position ``X(s, theta)`` and a rotation ``Q(s, theta)``
in SO(3) of the director frame ``(a1, a2, n)`` (reference: the meridian tangent, the hoop
direction ``e_theta``, the normal).  With ``Gamma_b = Q^T dX/dxi_b`` and
``K_b = axial(Q^T dQ/dxi_b)`` per reference length (``xi_1 = s``, ``xi_2 = r0 theta``)
the strains are, in frame components,

====================  =========================================  ===================
membrane              ``E11 = Gamma_1.a1 - a0``, ``E22 = Gamma_2.a2 - 1``,
                      ``g12 = Gamma_2.a1 + Gamma_1.a2`` (engineering shear)
drilling              ``wd = Gamma_2.a1 - Gamma_1.a2``               0 for axisymmetry
transverse shear      ``g1 = Gamma_1.n - g0``, ``g2 = Gamma_2.n``
bending               ``b11 = -K_1.a2``, ``b22 = K_2.a1``, twist ``t = (K_1.a1 - K_2.a2)/2``
====================  =========================================  ===================

and the energy per reference area ``dA = r0 ds dtheta`` is

* membrane ``Yh/(2(1-nu^2)) (E11^2 + 2 nu E11 E22 + E22^2 + (1-nu)/2 g12^2)``;
* drilling ``mu/2 wd^2`` with the shear modulus ``mu = Yh/(2(1+nu))`` (full rule; it
  ties the frame's in-plane rotation to the surface's, Hughes-Brezzi; a stiff penalty on
  the reduced rule would leave a spurious drilling mode that the bending prestress of the
  zero-spontaneous model drives negative);
* transverse shear ``alpha Yh/2 (g1^2 + g2^2)`` on the reduced (2-point) rule, as the
  axisymmetric shear penalty;
* bending with ``B11 = b11 - psi0'``, ``B22 = b22 - sin(psi0)/r0``:
  classical ``kappa/2 (B11 + B22)^2 + kappa_bar (B11 B22 - t^2)``;
  zero-spontaneous ``kappa/2 (B11 + B22)^2 + (2 kappa/R)(B11 + B22)``, i.e.
  ``kappa/2 (b11 + b22)^2`` up to a constant (the Gaussian term is left out, as in the
  axisymmetric model);
* adhesion ``rho W(z)`` at the height of each material point, loads as in
  :mod:`fem_shell.energy` (pressure times the enclosed volume
  ``V = -(1/3) int X . (X_s x X_theta) ds dtheta``, the rigid plate penalty).

For an axisymmetric state (``Q = R_z(theta) R_a2(-psi)``) these are exactly the strains
of :mod:`fem_shell.energy`, so the m = 0 block of the second variation restricted to
(r, z, psi) IS the axisymmetric tangent (test).  For the zero-spontaneous model the
linear term differs from the axisymmetric code's integrated-by-parts form only by a
functional linear in psi, which changes no second derivative.

Perturbation of harmonic m (class "A"; for m >= 1 class "B" is the same problem turned
by pi/(2m)): in the local cylindrical basis ``(e_r, e_theta, e_z)``

    dX = u_r cos(m th) e_r + u_th sin(m th) e_theta + u_z cos(m th) e_z,
    Q  = exp([w]x) Q_eq,  w = w_r sin(m th) e_r - dpsi cos(m th) e_theta + w_z sin(m th) e_z

(spatial rotation vector; ``dpsi`` is the change of the meridian angle psi).  Per node
the unknowns are ``(u_r, u_z, dpsi, u_th, w_r, w_z)`` on the meridian's P2 nodes; at
m = 0 class A is the axisymmetric problem (r, z, psi) and class B the torsion
``(u_th, w_r, w_z)``.  The pointwise Hessian of the 3-D density in the 18 local
quantities (the six fields, their s- and theta-derivatives) is m-independent and is
computed once per equilibrium by exact second-order Taylor arithmetic; each harmonic
block integrates it over theta analytically (cos^2, sin^2 -> pi, or 2 pi at m = 0).

Eigenvalues are generalized ones, ``K x = lambda M x`` with the mass-like metric
``M = int (|dX|^2 + l^2 |w|^2) dA`` and ``l^2 = h^2/12`` (h the mapped thickness; the
rotary inertia of a plate), so ``lambda`` (eps/sigma^4) converges under mesh refinement.
Zero modes are removed exactly by an M-orthogonal projection inside the shift-invert
operator (translations parallel to the wall at m = 1, the rotation about the axis at
m = 0, and without a wall the remaining rigid motions).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, eigsh

from adhesion_common.errors import ParameterError
from adhesion_common.potential import wall_curvature_per_bead, wall_energy_per_bead, wall_force_per_bead

from .banded import band_ldlt_factor as _band_ldlt, band_ldlt_solve as _band_ldlt_solve
from .energy import Coefficients, ShellModel

#: local quantities of the pointwise Hessian: 6 fields, 6 s-derivatives, 6 theta-derivatives
NLOC = 18
#: unknowns per node of a harmonic block: (u_r, u_z, dpsi, u_th, w_r, w_z)
NF = 6
FIELD_NAMES = ("u_r", "u_z", "dpsi", "u_theta", "w_r", "w_z")
#: half-bandwidth of a harmonic block (three nodes of six unknowns per element)
KU6 = 3 * NF - 1
#: field -> (index of its value among the local (U_r, U_th, U_z, W_r, W_th, W_z), sign, cos?)
_FIELD_MAP = ((0, 1.0, True), (2, 1.0, True), (4, -1.0, True), (1, 1.0, False), (3, 1.0, False),
              (5, 1.0, False))


# ---------------------------------------------------------------------------- second-order jets
class Jet:
    """Second-order Taylor expansion ``c + g.x + x.h.x/2`` at P points in NLOC variables.

    Only the variables a jet depends on are stored (``idx``; ``g`` (P, len(idx)), ``h``
    (P, len(idx), len(idx)), None when zero), which keeps the products cheap; products
    keep the exact second-order terms, all a Hessian at x = 0 needs.
    """

    __slots__ = ("c", "idx", "g", "h")
    __array_ufunc__ = None  # numpy arrays defer to the jet's operators

    def __init__(self, c, idx=(), g=None, h=None):
        self.c = c
        self.idx = tuple(idx)
        self.g = g
        self.h = h

    @staticmethod
    def var(i: int, P: int) -> "Jet":
        return Jet(np.zeros(P), (i,), np.ones((P, 1)))

    def _coerce(self, o):
        return o if isinstance(o, Jet) else Jet(np.broadcast_to(np.asarray(o, dtype=float), self.c.shape))

    @staticmethod
    def _union(a: "Jet", b: "Jet"):
        if a.idx == b.idx:
            return a.idx, None, None
        U = tuple(sorted(set(a.idx) | set(b.idx)))
        pos = {v: k for k, v in enumerate(U)}
        return U, [pos[v] for v in a.idx], [pos[v] for v in b.idx]

    @staticmethod
    def _lift_g(g, sel, n, P):
        if g is None or sel is None:
            return g
        out = np.zeros((P, n))
        out[:, sel] = g
        return out

    @staticmethod
    def _lift_h(h, sel, n, P):
        if h is None or sel is None:
            return h
        out = np.zeros((P, n, n))
        out[:, np.array(sel)[:, None], np.array(sel)[None, :]] = h
        return out

    @staticmethod
    def _sum(x, y, sign=1.0):
        if x is None:
            return None if y is None else sign * y
        if y is None:
            return x
        return x + sign * y

    def _binary(self, o, sign):
        U, sa, sb = self._union(self, o)
        P, n = self.c.shape[0], len(U)
        g = self._sum(self._lift_g(self.g, sa, n, P), self._lift_g(o.g, sb, n, P), sign)
        h = self._sum(self._lift_h(self.h, sa, n, P), self._lift_h(o.h, sb, n, P), sign)
        return Jet(self.c + sign * o.c, U, g, h)

    def __add__(self, o):
        return self._binary(self._coerce(o), 1.0)

    __radd__ = __add__

    def __sub__(self, o):
        return self._binary(self._coerce(o), -1.0)

    def __rsub__(self, o):
        return self._coerce(o) - self

    def __neg__(self):
        return Jet(-self.c, self.idx, None if self.g is None else -self.g, None if self.h is None else -self.h)

    def __mul__(self, o):
        if not isinstance(o, Jet):
            o = np.asarray(o, dtype=float)
            if o.ndim:
                g = None if self.g is None else self.g * o[:, None]
                h = None if self.h is None else self.h * o[:, None, None]
            else:
                g = None if self.g is None else self.g * o
                h = None if self.h is None else self.h * o
            return Jet(self.c * o, self.idx, g, h)
        a, b = self, o
        U, sa, sb = self._union(a, b)
        P, n = a.c.shape[0], len(U)
        ag, bg = self._lift_g(a.g, sa, n, P), self._lift_g(b.g, sb, n, P)
        ah, bh = self._lift_h(a.h, sa, n, P), self._lift_h(b.h, sb, n, P)
        g = self._sum(None if ag is None else ag * b.c[:, None], None if bg is None else bg * a.c[:, None])
        h = None
        if ah is not None:
            h = ah * b.c[:, None, None]
        if bh is not None:
            h = self._sum(h, bh * a.c[:, None, None])
        if ag is not None and bg is not None:
            gg = ag[:, :, None] * bg[:, None, :]
            h = self._sum(h, gg + np.swapaxes(gg, 1, 2))
        return Jet(a.c * b.c, U, g, h)

    __rmul__ = __mul__

    def hessian(self) -> np.ndarray:
        """The full (P, NLOC, NLOC) Hessian."""
        P = self.c.shape[0]
        H = np.zeros((P, NLOC, NLOC))
        if self.h is not None:
            sel = np.array(self.idx)
            H[:, sel[:, None], sel[None, :]] = self.h
        return H


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _sq(x):
    return x * x


# ---------------------------------------------------------------------------- the 3-D density
@dataclass
class _Base:
    """Axisymmetric state and reference at the points of one quadrature rule (arrays (P,))."""

    r: np.ndarray
    dr: np.ndarray
    z: np.ndarray
    dz: np.ndarray
    psi: np.ndarray
    dpsi: np.ndarray
    r0: np.ndarray
    a0: np.ndarray
    g0: np.ndarray
    psi0: np.ndarray
    dpsi0: np.ndarray


def _base(model: ShellModel, u: np.ndarray, rule: str) -> _Base:
    Q = getattr(model.m, rule)
    q = Q.fields(np.asarray(u, dtype=float)[model.m.elem_dofs])
    f = lambda a: np.ascontiguousarray(a).ravel()  # noqa: E731
    return _Base(*(f(x) for x in q), r0=f(Q.r0), a0=f(Q.a0), g0=f(Q.g0), psi0=f(Q.psi0), dpsi0=f(Q.dpsi0))


def _frame_T(psi_c, psi_s, v):
    """Components of a local-basis vector v in the frame (a1, a2, n) of the meridian angle."""
    return (psi_c * v[0] + psi_s * v[2], v[1], -psi_s * v[0] + psi_c * v[2])


def _strains(b: _Base, ETxs, ETxt, ETez, d_s, d_t) -> dict:
    """Frame strains from E^T x_s, E^T x_theta, E^T e_z and the rotation rates d_s, d_t.

    ``E = exp([w]x)`` is the perturbation rotation (local basis); ``d = axial(E^T dE)``.
    Works on arrays and on :class:`Jet` alike.
    """
    c, s = np.cos(b.psi), np.sin(b.psi)
    inv_r0 = 1.0 / b.r0
    G1 = _frame_T(c, s, ETxs)
    G2 = [x * inv_r0 for x in _frame_T(c, s, ETxt)]
    K1 = list(_frame_T(c, s, d_s))
    K1[1] = K1[1] - b.dpsi
    K2 = [x * inv_r0 for x in _frame_T(c, s, tuple(ETez[i] + d_t[i] for i in range(3)))]
    return {
        "E11": G1[0] - b.a0, "E22": G2[1] - 1.0, "g12": G2[0] + G1[1], "wd": G2[0] - G1[1],
        "g1": G1[2] - b.g0, "g2": G2[2],
        "B11": -K1[1] - b.dpsi0, "B22": K2[0] - np.sin(b.psi0) * inv_r0, "tw": 0.5 * (K1[0] - K2[1]),
    }


def _density_full(model: ShellModel, c: Coefficients, b: _Base, eps: dict, z, X=None, xs=None, xt=None):
    """Energy per ds dtheta of the full-rule terms (membrane, bending, adhesion, loads)."""
    nu = model.opt.nu
    Cm = c.Yh / (1.0 - nu * nu)
    E11, E22, g12 = eps["E11"], eps["E22"], eps["g12"]
    f = 0.5 * Cm * (_sq(E11) + 2.0 * nu * E11 * E22 + _sq(E22) + 0.5 * (1.0 - nu) * _sq(g12)
                    + 0.5 * (1.0 - nu) * _sq(eps["wd"]))
    tr = eps["B11"] + eps["B22"]
    if model.opt.bending == "zero-spontaneous":
        f = f + 0.5 * c.kappa * _sq(tr) + (2.0 * c.kappa / model.R) * tr
    else:
        f = f + 0.5 * c.kappa * _sq(tr) + c.kappa_bar * (eps["B11"] * eps["B22"] - _sq(eps["tw"]))
    f = f * b.r0
    if c.adhesion != 0.0:
        f = f + _adhesion(z, c.adhesion * b.r0)
    zp = model.opt.plate_height
    if c.plate_stiffness != 0.0 and zp is not None:
        f = f + _plate(z, zp, c.plate_stiffness * b.r0)
    if c.pressure != 0.0:
        # p V with V = -(1/3) int X . (X_s x X_theta) ds dtheta (= int pi r^2 z' ds when axisymmetric)
        cr = _cross(xs, xt)
        f = f + (-c.pressure / 3.0) * (X[0] * cr[0] + X[1] * cr[1] + X[2] * cr[2])
    return f


def _adhesion(z, weight):
    """weight * W(z) for arrays or for a jet z (W, W', W'' of the shared 12-3 potential)."""
    if isinstance(z, Jet):
        W, dW, d2W = wall_energy_per_bead(z.c), wall_force_per_bead(z.c), wall_curvature_per_bead(z.c)
        g = None if z.g is None else z.g * (weight * dW)[:, None]
        h = None
        if z.g is not None:
            h = (weight * d2W)[:, None, None] * z.g[:, :, None] * z.g[:, None, :]
        if z.h is not None:
            h = Jet._sum(h, z.h * (weight * dW)[:, None, None])
        return Jet(weight * W, z.idx, g, h)
    if np.min(z) <= 0.0:
        raise ParameterError("a point of the shell is at z <= 0 (inside the substrate)")
    return weight * wall_energy_per_bead(z)


def _plate(z, zp, weight):
    if isinstance(z, Jet):
        over = np.maximum(z.c - zp, 0.0)
        act = (z.c > zp).astype(float)
        d = Jet(over * act, z.idx, None if z.g is None else z.g * act[:, None],
                None if z.h is None else z.h * act[:, None, None])
        return 0.5 * weight * (d * d)
    over = np.maximum(z - zp, 0.0)
    return 0.5 * weight * over * over


def _density_reduced(model: ShellModel, c: Coefficients, b: _Base, eps: dict):
    """Energy per ds dtheta of the transverse-shear penalty on the reduced rule."""
    k = model.opt.shear_penalty * c.Yh
    return (0.5 * k * (_sq(eps["g1"]) + _sq(eps["g2"]))) * b.r0


def _local_vectors(b: _Base, xi):
    """Local-basis vectors of the perturbed state from the 18 local quantities ``xi``."""
    X = (b.r + xi[0], xi[1], b.z + xi[2])
    xs = (b.dr + xi[6], xi[7], b.dz + xi[8])
    xt = (xi[12] - xi[1], b.r + xi[0] + xi[13], xi[14])
    w, ws, wt = (xi[3], xi[4], xi[5]), (xi[9], xi[10], xi[11]), (xi[15], xi[16], xi[17])
    return X, xs, xt, w, ws, wt


def _jet_rotated(w, v):
    """E^T v = v - w x v + w x (w x v)/2 to second order."""
    a = _cross(w, v)
    bb = _cross(w, a)
    return tuple(v[i] - a[i] + 0.5 * bb[i] for i in range(3))


def pointwise_hessians(model: ShellModel, u: np.ndarray, c: Coefficients) -> tuple[np.ndarray, np.ndarray]:
    """Hessians of the 3-D density per ds dtheta in the 18 local quantities at every point.

    Returns (H_full, H_reduced) of shapes (n_el, 4, 18, 18) and (n_el, 2, 18, 18).
    The local quantities are (U_r, U_th, U_z, W_r, W_th, W_z), their s-derivatives and
    their theta-derivatives, in the local cylindrical basis.
    """
    out = []
    for rule, dens in (("full", _density_full), ("reduced", _density_reduced)):
        b = _base(model, u, rule)
        P = b.r.size
        xi = [Jet.var(i, P) for i in range(NLOC)]
        X, xs, xt, w, ws, wt = _local_vectors(b, xi)
        zero = np.zeros(P)
        ez = (zero, zero, zero + 1.0)
        d_s = tuple(ws[i] - 0.5 * _cross(w, ws)[i] for i in range(3))
        d_t = tuple(wt[i] - 0.5 * _cross(w, wt)[i] for i in range(3))
        eps = _strains(b, _jet_rotated(w, xs), _jet_rotated(w, xt), _jet_rotated(w, ez), d_s, d_t)
        if rule == "full":
            f = dens(model, c, b, eps, X[2], X=X, xs=xs, xt=xt)
        else:
            f = dens(model, c, b, eps)
        H = f.hessian()
        Q = getattr(model.m, rule)
        out.append(H.reshape(Q.w.shape + (NLOC, NLOC)))
    return out[0], out[1]


# ---------------------------------------------------------------------------- 3-D energy (checks)
def _rodrigues(w):
    """exp([w]x) for (3, P) rotation vectors, shape (P, 3, 3)."""
    w = np.asarray(w).T
    a = np.linalg.norm(w, axis=1)
    small = a < 1e-8
    a_s = np.where(small, 1.0, a)
    A = np.where(small, 1.0 - a * a / 6.0, np.sin(a_s) / a_s)
    B = np.where(small, 0.5 - a * a / 24.0, (1.0 - np.cos(a_s)) / (a_s * a_s))
    W = np.zeros((len(a), 3, 3))
    W[:, 0, 1], W[:, 0, 2], W[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    W[:, 1, 0], W[:, 2, 0], W[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    return np.eye(3) + A[:, None, None] * W + B[:, None, None] * (W @ W), W, a


def _right_jacobian(W, a):
    """T(w) with axial(E^T dE) = T(w) dw: I - (1-cos a)/a^2 [w] + (a - sin a)/a^3 [w]^2."""
    small = a < 1e-5
    a_s = np.where(small, 1.0, a)
    C1 = np.where(small, 0.5 - a * a / 24.0, (1.0 - np.cos(a_s)) / (a_s * a_s))
    C2 = np.where(small, 1.0 / 6.0 - a * a / 120.0, (a_s - np.sin(a_s)) / a_s ** 3)
    return np.eye(3) - C1[:, None, None] * W + C2[:, None, None] * (W @ W)


def energy_3d(model: ShellModel, u: np.ndarray, c: Coefficients, amplitudes: np.ndarray, m: int,
              n_theta: int | None = None) -> float:
    """Energy (eps) of the 3-D state perturbed by the class-A harmonic ``amplitudes`` (finite).

    ``amplitudes`` has shape (n_nodes, 6) in the order of FIELD_NAMES; the state is
    evaluated exactly (finite rotations by the Rodrigues formula) on ``n_theta`` equally
    spaced meridians (trapezoidal rule in theta).  Independent of the second-order
    expansion used for the Hessian; for checks by finite differences.
    """
    a = np.asarray(amplitudes, dtype=float).reshape(-1, NF)
    n_theta = n_theta or 4 * max(m, 1) + 8
    th = 2.0 * np.pi * np.arange(n_theta) / n_theta
    total = 0.0
    mm = model.m
    for rule in ("full", "reduced"):
        b = _base(model, u, rule)
        Q = getattr(mm, rule)
        wq = Q.w.ravel()
        Ua = a[2 * np.arange(mm.n_el)[:, None] + np.arange(3)[None, :]]   # (e, node, field)
        val = np.einsum("eqa,eaf->eqf", Q.phi, Ua).reshape(-1, NF)
        der = np.einsum("eqa,eaf->eqf", Q.dphi, Ua).reshape(-1, NF)
        for t in th:
            co, si = math.cos(m * t), math.sin(m * t)
            xi = np.zeros((NLOC, b.r.size))
            for k, (j, sgn, is_cos) in enumerate(_FIELD_MAP):
                tv, dtv = (co, -m * si) if is_cos else (si, m * co)
                xi[j] = sgn * tv * val[:, k]
                xi[6 + j] = sgn * tv * der[:, k]
                xi[12 + j] = sgn * dtv * val[:, k]
            X, xs, xt, w, ws, wt = _local_vectors(b, xi)
            E, W, ang = _rodrigues(np.array(w))
            Tm = _right_jacobian(W, ang)
            rot = lambda v: tuple(np.einsum("pji,jp->ip", E, np.array(v)))  # noqa: E731  E^T v
            d_s = tuple(np.einsum("pij,jp->ip", Tm, np.array(ws)))
            d_t = tuple(np.einsum("pij,jp->ip", Tm, np.array(wt)))
            ez = (np.zeros_like(b.r), np.zeros_like(b.r), np.ones_like(b.r))
            eps = _strains(b, rot(xs), rot(xt), rot(ez), d_s, d_t)
            if rule == "full":
                f = _density_full(model, c, b, eps, X[2], X=X, xs=xs, xt=xt)
            else:
                f = _density_reduced(model, c, b, eps)
            total += float(np.sum(f * wq)) * (2.0 * np.pi / n_theta)
    return total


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


@dataclass
class HarmonicBlock:
    """Second variation of one harmonic on the free unknowns.

    ``K``, ``M`` are sparse (n_free, n_free); ``T`` (n_full, n_free) maps free to nodal
    unknowns (orthonormal columns: pole conditions); ``zero_modes`` (n_free, k) are the
    exact zero modes removed from the spectrum, ``names`` their labels.
    """

    m: int
    cls: str
    K: sp.csr_matrix
    M: sp.csr_matrix
    T: sp.csr_matrix
    zero_modes: np.ndarray
    zero_names: list
    rolling: np.ndarray | None = None


def _pole_transform(n_nodes: int, m: int, cls: str, fix_bottom_z: bool) -> sp.csr_matrix:
    """Free -> nodal map with the regularity conditions at both poles (on the axis)."""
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
            if not (fix_bottom_z and node == 0):
                cols.append({base + 1: 1.0})         # u_z free (r = 0, psi fixed)
        elif m == 0:
            cols.append({base + 5: 1.0})             # drilling about the axis free
        elif m == 1:
            q = 1.0 / math.sqrt(2.0)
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


def _to_full(model: ShellModel, Ke: np.ndarray) -> sp.csr_matrix:
    n = NF * model.m.n_nodes
    dofs = (2 * NF * np.arange(model.m.n_el))[:, None] + np.arange(3 * NF)[None, :]
    I = np.repeat(dofs, 3 * NF, axis=1).ravel()
    J = np.tile(dofs, (1, 3 * NF)).ravel()
    return sp.csr_matrix((Ke.ravel(), (I, J)), shape=(n, n))


def harmonic_block(model: ShellModel, u: np.ndarray, c: Coefficients, m: int, cls: str = "A",
                   hessians: tuple | None = None) -> HarmonicBlock:
    """Assemble the second variation of harmonic ``m`` (class ``cls``) at the state ``u``.

    ``hessians`` (from :func:`pointwise_hessians`) may be passed to share them between m.
    """
    if int(m) != m or m < 0:
        raise ParameterError(f"harmonic m must be an integer >= 0, got {m!r}")
    if cls not in ("A", "B"):
        raise ParameterError(f"class must be 'A' or 'B', got {cls!r}")
    Hf, Hr = hessians if hessians is not None else pointwise_hessians(model, u, c)
    Ke = 0.0
    for H, Q in ((Hf, model.m.full), (Hr, model.m.reduced)):
        Tc, Ts, wc, ws = _theta_maps(m, cls)
        Hq = wc * (Tc.T @ H @ Tc)
        if ws:
            Hq = Hq + ws * (Ts.T @ H @ Ts)
        Ke = Ke + _element_matrices(Hq, Q)
    ell2 = metric_length2(c, model.opt.nu, model.R)
    Me = _element_matrices(_mass_pointwise(model.m.full, m, cls, ell2), model.m.full)
    T = _pole_transform(model.m.n_nodes, m, cls, model.opt.fix_bottom_z)
    Kf = (T.T @ _to_full(model, Ke) @ T).tocsr()
    Mf = (T.T @ _to_full(model, Me) @ T).tocsr()
    Kf = 0.5 * (Kf + Kf.T)
    modes = rigid_modes(model, u, m, cls)
    wall = c.adhesion != 0.0 or (c.plate_stiffness != 0.0 and model.opt.plate_height is not None)
    names = []
    if m == 1 and cls == "A":
        names = ["translation", "rolling"] if wall else ["translation", "rotation", "rolling"]
    elif m == 0 and cls == "B":
        names = ["rotation_z"]
    elif m == 0 and cls == "A" and not wall and not model.opt.fix_bottom_z:
        names = ["translation_z"]
    roll = T.T @ modes["rolling"] if "rolling" in modes else None
    cols = []
    for k in names:
        v = T.T @ modes[k]
        if k == "rolling":
            v = _near_null(Kf, Mf, v, [T.T @ modes[j] for j in names if j != "rolling"])
        cols.append(v)
    V = np.column_stack(cols) if cols else np.zeros((T.shape[1], 0))
    return HarmonicBlock(m=m, cls=cls, K=Kf, M=Mf, T=T, zero_modes=V, zero_names=names, rolling=roll)


# ---------------------------------------------------------------------------- spectra
def _near_null(K, M, v, exact: list, iterations: int = 3) -> np.ndarray:
    """The discrete near-null mode closest to the continuum symmetry field ``v``.

    Inverse iteration about zero (the symmetry's eigenvalue), M-orthogonal to the exact
    zero modes ``exact``: the interpolated field is only O(h^2) close to the discrete
    mode, whose eigenvalue is smaller by many orders.
    """
    from scipy.sparse.linalg import splu

    scale = float(np.max(np.abs(K.diagonal())) / np.max(M.diagonal()))
    lu = splu((K + 1e-9 * scale * M).tocsc())
    E = np.column_stack(exact) if exact else np.zeros((len(v), 0))

    def orth(x):
        if E.shape[1]:
            ME = M @ E
            x = x - E @ np.linalg.solve(E.T @ ME, ME.T @ x)
        return x / math.sqrt(float(x @ (M @ x)))

    x = orth(np.asarray(v, dtype=float))
    for _ in range(iterations):
        x = orth(lu.solve(M @ x))
    if x @ (M @ v) < 0:
        x = -x
    return x


def _upper_band(A: sp.spmatrix, ku: int) -> np.ndarray:
    """Upper band storage ab[ku + i - j, j] = A[i, j] (i <= j) of a symmetric matrix."""
    C = sp.triu(A).tocoo()
    if C.nnz and np.max(C.col - C.row) > ku:
        raise RuntimeError("matrix bandwidth exceeds the harmonic block's")
    ab = np.zeros((ku + 1, A.shape[0]))
    ab[ku + C.row - C.col, C.col] = C.data
    return ab


def _negatives(K: sp.spmatrix, M: sp.spmatrix, shift: float) -> int:
    """Number of eigenvalues of (K, M) below ``shift`` (inertia of K - shift M)."""
    return int(_band_ldlt(_upper_band((K - shift * M).tocsr(), KU6), KU6)[1])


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


def _shift_below(K, M, neg0: int, tau0: float):
    """A shift sigma < lambda_min with K - sigma M factorized, within about 2x of lambda_min."""
    tau = tau0
    W, nneg = _band_ldlt(_upper_band((K + tau * M).tocsr(), KU6), KU6)
    if nneg == 0:
        return -tau, W
    lo = tau
    for _ in range(80):
        tau *= 4.0
        W, nneg = _band_ldlt(_upper_band((K + tau * M).tocsr(), KU6), KU6)
        if nneg == 0:
            break
        lo = tau
    else:
        raise RuntimeError("no shift below the spectrum found")
    hi, Whi = tau, W
    for _ in range(3):   # log-bisection: a shift close to lambda_min speeds up Lanczos
        mid = math.sqrt(lo * hi)
        W, nneg = _band_ldlt(_upper_band((K + mid * M).tocsr(), KU6), KU6)
        if nneg == 0:
            hi, Whi = mid, W
        else:
            lo = mid
    return -hi, Whi


def block_spectrum(block: HarmonicBlock, k: int = 3) -> Spectrum:
    """The ``k`` lowest eigenvalues of ``K x = lambda M x`` with the symmetry modes removed.

    Shift-invert Lanczos (ARPACK) about a shift below the spectrum (a band LDL^T of
    ``K - sigma M`` without negative pivots proves it is below every eigenvalue), with
    the symmetry modes projected out M-orthogonally inside the operator.
    """
    K, M, V = block.K, block.M, block.zero_modes
    n = K.shape[0]
    kn = float(np.max(np.abs(K).sum(axis=1)))
    zres = {name: float(np.linalg.norm(K @ V[:, j]) / (kn * np.linalg.norm(V[:, j])))
            for j, name in enumerate(block.zero_names)}
    if V.shape[1]:
        # M-orthonormal basis of the span (rolling = rotation on an undeformed sphere)
        G = V.T @ (M @ V)
        ev, U = np.linalg.eigh(G)
        keep = ev > 1e-10 * ev.max()
        Vo = V @ (U[:, keep] / np.sqrt(ev[keep]))
        MVo = M @ Vo
        proj = lambda x: x - Vo @ (MVo.T @ x)     # noqa: E731  P = I - Vo Vo^T M
        proj_t = lambda b: b - MVo @ (Vo.T @ b)   # noqa: E731  P^T (acts on M x)
        nz = Vo.shape[1]
    else:
        proj = proj_t = lambda x: x  # noqa: E731
        nz = 0
    k = min(k, n - nz - 1)
    scale = float(np.max(np.abs(K.diagonal())) / np.max(M.diagonal()))
    sigma, W = _shift_below(K, M, 0, 1e-9 * scale)

    def opinv(x):
        # ARPACK passes b = M x and wants P (K - sigma M)^-1 M x
        return proj(_band_ldlt_solve(W, proj_t(np.asarray(x, dtype=float).ravel())))

    OP = LinearOperator((n, n), matvec=opinv, dtype=float)
    v0 = proj(np.random.default_rng(0).standard_normal(n))
    vals, vecs = eigsh(K, k=k, M=M, sigma=sigma, OPinv=OP, which="LM", v0=v0, tol=1e-10,
                       ncv=min(n - nz, max(2 * k + 10, 20)))
    order = np.argsort(vals)
    vals, vecs = vals[order], vecs[:, order]
    neg = int(np.sum(vals < 0.0))
    if neg == k:
        # more negatives than computed: the inertia just below zero (symmetry modes sit at
        # |lambda| << the shift 1e-9 scale and are not counted)
        neg = int(_band_ldlt(_upper_band((K + 1e-9 * scale * M).tocsr(), KU6), KU6)[1])
    roll = None
    if block.rolling is not None:
        vr = block.rolling
        info_roll = float(vr @ (K @ vr) / (vr @ (M @ vr)))
        roll = info_roll
        if "rolling" in block.zero_names:
            j = block.zero_names.index("rolling")
            vd = V[:, j]
            roll = float(vd @ (K @ vd) / (vd @ (M @ vd)))
            cosang = abs(float(vd @ (M @ vr))) / math.sqrt(float(vd @ (M @ vd)) * float(vr @ (M @ vr)))
        else:
            cosang = 1.0
    return Spectrum(m=block.m, cls=block.cls, values=vals, vectors=block.T @ vecs, negatives=neg,
                    zero_names=list(block.zero_names), zero_residuals=zres, rolling_rayleigh=roll,
                    info={"shift": sigma, **({"rolling_interpolant_rayleigh": info_roll,
                                              "rolling_overlap": cosang} if block.rolling is not None else {})})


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


def analyze(model: ShellModel, u: np.ndarray, c: Coefficients, modes: int = 12, k: int = 2) -> FourierResult:
    """Lowest eigenvalues of every harmonic m = 0..modes at the axisymmetric state ``u``."""
    if int(modes) != modes or modes < 0:
        raise ParameterError(f"modes must be an integer >= 0, got {modes!r}")
    H = pointwise_hessians(model, u, c)
    spectra = []
    lowest, negs = [], []
    roll = None
    zres = 0.0
    for m in range(int(modes) + 1):
        classes = ("A", "B") if m == 0 else ("A",)
        sps = [block_spectrum(harmonic_block(model, u, c, m, cls, hessians=H), k=k) for cls in classes]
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
