"""The 3-D shell density behind the Fourier analysis (:mod:`fem_shell.fourier`) and its pointwise Hessians.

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
  zero-spontaneous ``kappa/2 (B11 + B22)^2 + (2 kappa/R)(B11 + B22) - kappa_bar ta^2``
  with ``ta = (K_1.a1 + K_2.a2)/2``, i.e. ``kappa/2 (b11 + b22)^2 + kappa_bar (b11 b22 - t^2)``
  of the absolute curvatures up to a constant and a null Lagrangian: the director's
  Gauss-Bonnet density ``n.(n_s x n_theta) = (b11 b22 + (K_1.a1)(K_2.a2)) r0`` integrates
  to 4 pi for every director field, so ``kappa_bar (b11 b22 - t^2) = kappa_bar n.(n_s x
  n_theta)/r0 - kappa_bar ta^2``.  ``ta`` vanishes on every axisymmetric state, so the
  axisymmetric model (which leaves the Gaussian term out) is unchanged; the term
  restrains the antisymmetric rotation gradient, which the linear term's moment
  prestress otherwise drives negative (``ShellModelOptions.director_gaussian``, default
  on; off: the measure without it);
* adhesion ``rho W(z)`` at the height of each material point, loads as in
  :mod:`fem_shell.energy` (pressure times the enclosed volume
  ``V = -(1/3) int X . (X_s x X_theta) ds dtheta``, the penalties of the rigid plate and
  floor with the same softplus-smoothed ramp, ``wall_smoothing``).

For an axisymmetric state (``Q = R_z(theta) R_a2(-psi)``) these are exactly the strains
of :mod:`fem_shell.energy`, so the m = 0 block of the second variation restricted to
(r, z, psi) IS the axisymmetric tangent (test).  For the zero-spontaneous model the
linear term differs from the axisymmetric code's integrated-by-parts form only by a
functional linear in psi, which changes no second derivative.

The pointwise Hessian of the 3-D density in the 18 local quantities (the six fields
``(U_r, U_th, U_z, W_r, W_th, W_z)`` in the local cylindrical basis, their s- and
theta-derivatives) is m-independent: :func:`pointwise_hessians` evaluates it in
structured form (the strains' gradients and their rotation-bilinear second-order
parts, ``J^T D J + sum_k dF/de_k e_k''``), :func:`pointwise_hessians_reference` by generic
second-order Taylor arithmetic (:class:`Jet`) on the density functions themselves; the
two agree to round-off (test).  :func:`energy_3d` evaluates the exact (finite-rotation)
energy of a 3-D perturbed state, for finite-difference checks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from adhesion_common.errors import ParameterError
from adhesion_common.potential import wall_curvature_per_bead, wall_energy_per_bead, wall_force_per_bead

from .energy import Coefficients, ShellModel, _ramp
from .fourier_kernels import STRAIN_NAMES, strain_hessians, strain_hessians_into

#: local quantities of the pointwise Hessian: 6 fields, 6 s-derivatives, 6 theta-derivatives
NLOC = 18
#: unknowns per node of a harmonic block: (u_r, u_z, dpsi, u_th, w_r, w_z)
NF = 6
FIELD_NAMES = ("u_r", "u_z", "dpsi", "u_theta", "w_r", "w_z")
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
        "ta": 0.5 * (K1[0] + K2[1]),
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
        if model.opt.director_gaussian:
            f = f - c.kappa_bar * _sq(eps["ta"])
    else:
        f = f + 0.5 * c.kappa * _sq(tr) + c.kappa_bar * (eps["B11"] * eps["B22"] - _sq(eps["tw"]))
    f = f * b.r0
    if c.adhesion != 0.0:
        f = f + _adhesion(z, c.adhesion * b.r0)
    if c.plate_stiffness != 0.0:
        f = f + _walls(model, c, z, c.plate_stiffness * b.r0)
    if c.pressure != 0.0:
        # p V with V = -(1/3) int X . (X_s x X_theta) ds dtheta (= int pi r^2 z' ds when axisymmetric)
        cr = _cross(xs, xt)
        f = f + (-c.pressure / 3.0) * (X[0] * cr[0] + X[1] * cr[1] + X[2] * cr[2])
    return f


def _of_z(z, F, dF, d2F, weight):
    """weight * F(z) for arrays, or its second-order jet for a jet z (F, F', F'' callables)."""
    if isinstance(z, Jet):
        f0, f1, f2 = F(z.c), dF(z.c), d2F(z.c)
        g = None if z.g is None else z.g * (weight * f1)[:, None]
        h = None
        if z.g is not None:
            h = (weight * f2)[:, None, None] * z.g[:, :, None] * z.g[:, None, :]
        if z.h is not None:
            h = Jet._sum(h, z.h * (weight * f1)[:, None, None])
        return Jet(weight * f0, z.idx, g, h)
    return weight * F(z)


def _adhesion(z, weight):
    """weight * W(z) for arrays or for a jet z (W, W', W'' of the shared 12-3 potential)."""
    if not isinstance(z, Jet) and np.min(z) <= 0.0:
        raise ParameterError("a point of the shell is at z <= 0 (inside the substrate)")
    return _of_z(z, wall_energy_per_bead, wall_force_per_bead, wall_curvature_per_bead, weight)


def _wall_terms(model: ShellModel, c: Coefficients):
    """The penalty walls of :mod:`fem_shell.energy` as (e, e', e'') of z per unit stiffness:
    ``o^2/2`` with o the (softplus-smoothed) overlap above the plate and below the floor."""
    if c.plate_stiffness == 0.0:
        return []
    d = model.opt.wall_smoothing
    out = []
    for height, sign in ((model.opt.plate_height, 1.0), (model.opt.floor_height, -1.0)):
        if height is None:
            continue

        def parts(z, height=height, sign=sign):
            o, do, d2o = _ramp(sign * (z - height), d)
            return 0.5 * o * o, sign * o * do, do * do + o * d2o

        out.append(parts)
    return out


def _walls(model: ShellModel, c: Coefficients, z, weight):
    """weight * (the penalty walls' energy per unit stiffness) for arrays or a jet z."""
    f = 0.0
    for parts in _wall_terms(model, c):
        f = f + _of_z(z, lambda x, p=parts: p(x)[0], lambda x, p=parts: p(x)[1],
                      lambda x, p=parts: p(x)[2], weight)
    return f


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


def check_harmonic_support(model: ShellModel) -> None:
    """Refuse a model whose energy the 3-D density here does not represent.

    Raises
    ------
    ParameterError
        Naming the model and why (:attr:`~fem_shell.energy.ShellModel.harmonic_unsupported`).
    """
    if model.harmonic_unsupported:
        raise ParameterError(f"no Fourier (harmonic) stability analysis for {type(model).__name__}: "
                             f"{model.harmonic_unsupported}; use the smeared adhesion, or skip it "
                             "(modes = -1 on the command line)")


def pointwise_hessians_reference(model: ShellModel, u: np.ndarray, c: Coefficients) -> tuple[np.ndarray, np.ndarray]:
    """The pointwise Hessians of :func:`pointwise_hessians` by generic second-order Taylor
    arithmetic (:class:`Jet`) on the density functions themselves: the reference the
    structured evaluation is tested against.
    """
    check_harmonic_support(model)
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


# ---------------------------------------------------------------------------- structured Hessian
# Every strain is c + g.xi + (w-bilinear part): all second-order terms of the strains carry a
# factor of the rotation vector w (xi[3:6]), through E^T v = v - w x v + w x (w x v)/2 and
# axial(E^T dE) = dw - w x dw/2; fem_shell.fourier_kernels.strain_hessians evaluates
# J^T D J + sum_k sigma_k e_k'' from these parts point by point.
_LEVI = np.zeros((3, 3, 3))
_LEVI[0, 1, 2] = _LEVI[1, 2, 0] = _LEVI[2, 0, 1] = 1.0
_LEVI[0, 2, 1] = _LEVI[2, 1, 0] = _LEVI[1, 0, 2] = -1.0


def _strain_coefficients(model: ShellModel, c: Coefficients, rule: str) -> tuple[np.ndarray, np.ndarray]:
    """(D, lin) of the quadratic strain energy per reference area of one rule,
    ``F = e.D.e/2 + lin.e`` in the strains of :data:`fourier_kernels.STRAIN_NAMES`."""
    nu = model.opt.nu
    if rule == "full":
        Cm = c.Yh / (1.0 - nu * nu)
        coef = {("E11", "E11"): 0.5 * Cm, ("E11", "E22"): nu * Cm, ("E22", "E22"): 0.5 * Cm,
                ("g12", "g12"): 0.25 * (1.0 - nu) * Cm, ("wd", "wd"): 0.25 * (1.0 - nu) * Cm,
                ("B11", "B11"): 0.5 * c.kappa, ("B11", "B22"): c.kappa, ("B22", "B22"): 0.5 * c.kappa}
        lin = {}
        if model.opt.bending == "zero-spontaneous":
            lin = {"B11": 2.0 * c.kappa / model.R, "B22": 2.0 * c.kappa / model.R}
            if model.opt.director_gaussian:
                coef[("ta", "ta")] = -c.kappa_bar
        else:
            coef[("B11", "B22")] += c.kappa_bar
            coef[("tw", "tw")] = -c.kappa_bar
    else:
        k = model.opt.shear_penalty * c.Yh
        coef, lin = {("g1", "g1"): 0.5 * k, ("g2", "g2"): 0.5 * k}, {}
    pos = {k: i for i, k in enumerate(STRAIN_NAMES)}
    D = np.zeros((len(STRAIN_NAMES), len(STRAIN_NAMES)))
    for (a, b), v in coef.items():
        D[pos[a], pos[b]] += v
        D[pos[b], pos[a]] += v
    L = np.zeros(len(STRAIN_NAMES))
    for k, v in lin.items():
        L[pos[k]] = v
    return D, L


def pointwise_hessians(model: ShellModel, u: np.ndarray, c: Coefficients,
                       out: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Hessians of the 3-D density per ds dtheta in the 18 local quantities at every point.

    Returns (H_full, H_reduced) of shapes (n_el, 4, 18, 18) and (n_el, 2, 18, 18).
    The local quantities are (U_r, U_th, U_z, W_r, W_th, W_z), their s-derivatives and
    their theta-derivatives, in the local cylindrical basis.  Structured evaluation
    (strain gradients and their w-bilinear parts, ``J^T D J + sum sigma_k e_k''``,
    compiled point by point: :func:`fourier_kernels.strain_hessians`) plus the terms of
    the height and of the enclosed volume; equal to round-off to the generic
    second-order Taylor arithmetic of :func:`pointwise_hessians_reference` (test).
    ``out``: two C-contiguous arrays of those shapes to write into (buffers kept between
    calls); the same numbers.
    """
    check_harmonic_support(model)
    res = []
    for i, rule in enumerate(("full", "reduced")):
        b = _base(model, u, rule)
        D, L = _strain_coefficients(model, c, rule)
        args = (b.r, b.dr, b.z, b.dz, b.psi, b.dpsi, b.r0, b.a0, b.g0, b.psi0, b.dpsi0, D, L, b.r0)
        if out is None:
            H = strain_hessians(*args)
        else:
            H = out[i].reshape((-1, NLOC, NLOC))
            strain_hessians_into(*args, H)
        if rule == "full":
            if c.adhesion != 0.0:
                H[:, 2, 2] += c.adhesion * b.r0 * wall_curvature_per_bead(b.z)
            for parts in _wall_terms(model, c):
                H[:, 2, 2] += c.plate_stiffness * b.r0 * parts(b.z)[2]
            if c.pressure != 0.0:
                H += (-c.pressure / 3.0) * _triple_product_hessian(b)
        Q = getattr(model.m, rule)
        res.append(H.reshape(Q.w.shape + (NLOC, NLOC)))
    return res[0], res[1]


def _triple_product_hessian(b: _Base) -> np.ndarray:
    """Hessian (P, 18, 18) of X . (x_s x x_theta) (all three linear in the local quantities)."""
    P = b.r.size
    z0 = np.zeros(P)
    X0, xs0, xt0 = np.stack([b.r, z0, b.z]), np.stack([b.dr, z0, b.dz]), np.stack([z0, b.r, z0])
    gX, gs, gt = (np.zeros((3, NLOC)) for _ in range(3))
    gX[0, 0] = gX[1, 1] = gX[2, 2] = 1.0
    gs[0, 6] = gs[1, 7] = gs[2, 8] = 1.0
    gt[0, 12], gt[0, 1], gt[1, 0], gt[1, 13], gt[2, 14] = 1.0, -1.0, 1.0, 1.0, 1.0
    H = np.zeros((P, NLOC, NLOC))
    for (ga, gb, third, perm) in ((gX, gs, xt0, "ijk"), (gX, gt, xs0, "ikj"), (gs, gt, X0, "jki")):
        # sum eps_ijk over the pair (a, b) with the third factor's value
        L = np.einsum(perm + "->ijk", _LEVI) if perm != "ijk" else _LEVI
        Mk = np.einsum("abk,ax,by->kxy", L, ga, gb)          # constant (3, 18, 18)
        A = np.tensordot(third.T, Mk, axes=(1, 0))
        H += A + np.swapaxes(A, 1, 2)
    return H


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
    check_harmonic_support(model)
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
