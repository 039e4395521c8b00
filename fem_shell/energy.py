"""Energy of the axisymmetric Reissner shell with adhesion: value, residual, tangent.

Pointwise model (docs/fem.md; mapping of the constants: docs/mapping.md); all densities are per unit REFERENCE area
``dA = 2 pi r0 ds`` unless noted, primes are d/ds on the reference arclength.

Strains (Reissner, measured from the discrete reference, see :mod:`fem_shell.meridian`)::

    e_s = r' cos psi + z' sin psi - a0          meridional stretch
    e_p = r / r0 - 1                            hoop stretch
    g   = z' cos psi - r' sin psi - g0          transverse shear (Kirchhoff: g = 0)
    b_s = psi' - psi0'                          change of meridional curvature
    b_p = (sin psi - sin psi0) / r0             change of hoop curvature

Energy densities::

    membrane  Yh / (2 (1 - nu^2)) (e_s^2 + 2 nu e_s e_p + e_p^2)
    shear     (alpha Yh / 2) g^2                stiff penalty, 2-point (reduced) Gauss rule
    bending   classical:        kappa/2 (b_s + b_p)^2 + kappa_bar b_s b_p
              zero-spontaneous: kappa/2 (k_s + k_p)^2 with k_s = psi', k_p = sin psi / r0
    adhesion  rho * eps_scale * W(z)            W the per-bead 12-3 potential
    loads     pressure p * V (V = int pi r^2 z' ds), pole forces, rigid plate penalty

Zero-spontaneous bending.  The curvatures per reference length (psi', sin psi / r0) are
the continuum limit of the discrete normal-normal energy, which counts hinges of the
reference lattice.  Writing k = b + 1/R and integrating the linear term by parts
exactly (r0 = R sin(s/R) vanishes at both poles, r0' = cos psi0)::

    E_b = int kappa/2 (b_s + b_p)^2 dA + (4 pi kappa / R) int (sin psi - psi cos psi0) ds - 8 pi kappa

whose gradient at the sphere vanishes pointwise, so the discrete sphere is an exact
equilibrium and E_b(sphere) = 8 pi kappa.  The Gaussian term kappa_bar k_s k_p
integrates to 2 pi kappa_bar int sin psi psi' ds = 4 pi kappa_bar for ANY closed
meridian (psi = 0 and pi at the poles; Gauss-Bonnet): a constant that exerts no force.
``8 pi kappa`` for the sphere means precisely that this constant is left out of E_b;
it is reported separately as ``E_gauss_const``.

Every term is linear in its coefficient (Yh, kappa, kappa_bar, adhesion density,
pressure, forces, plate stiffness), which gives exact parameter derivatives of the
residual for continuation (:meth:`ShellModel.residual` with derivative coefficients).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from adhesion_common.errors import ParameterError, check_positive_finite
from adhesion_common.jit import njit
from adhesion_common.mapping import POISSON_RATIO
from adhesion_common.potential import wall_curvature_per_bead, wall_energy_per_bead, wall_force_per_bead

from .meridian import Meridian, HALF_BANDWIDTH

BENDING_MODELS = ("classical", "zero-spontaneous")
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Coefficients:
    """Coefficients in which the energy is linear (units eps, sigma).

    Attributes
    ----------
    Yh : float
        Two-dimensional Young's modulus (eps/sigma^2).
    kappa : float
        Bending rigidity (eps).
    kappa_bar : float
        Gaussian modulus (eps); enters only the classical model's energy.
    adhesion : float
        Bead density times well depth, rho * eps_scale (1/sigma^2); 0 switches adhesion off.
    pressure : float
        External pressure (eps/sigma^3); positive compresses.
    force_top : float
        Downward point force on the top pole (eps/sigma).
    force_bottom : float
        Upward point force on the bottom pole (eps/sigma).
    plate_stiffness : float
        Penalty stiffness of the rigid frictionless top plate (eps/sigma^4); 0 = no plate.
    """

    Yh: float = 0.0
    kappa: float = 0.0
    kappa_bar: float = 0.0
    adhesion: float = 0.0
    pressure: float = 0.0
    force_top: float = 0.0
    force_bottom: float = 0.0
    plate_stiffness: float = 0.0

    def as_array(self) -> np.ndarray:
        return np.array([self.Yh, self.kappa, self.kappa_bar, self.adhesion, self.pressure,
                         self.force_top, self.force_bottom, self.plate_stiffness])

    @staticmethod
    def from_array(a: np.ndarray) -> "Coefficients":
        return Coefficients(*[float(x) for x in a])


@dataclass(frozen=True)
class ShellModelOptions:
    """Options that are not continuation coefficients.

    Attributes
    ----------
    nu : float
        Poisson ratio.
    bending : str
        ``"classical"`` or ``"zero-spontaneous"``.
    shear_penalty : float
        Transverse shear stiffness in units of Yh (dimensionless, >> 1).
    plate_height : float | None
        Height of the rigid top plate (sigma); None = no plate.
    floor_height : float | None
        Height of a rigid frictionless floor (sigma), a penalty on ``z < floor_height``
        with the same stiffness as the plate (plate compression between two plates);
        None = no floor.
    wall_smoothing : float
        Length (sigma) over which the overlap ramp of the plate and floor penalties is
        smoothed (softplus); 0 = the exact ramp max(overlap, 0), whose kink can stall
        Newton when many quadrature points sit at the contact edge.
    fix_bottom_z : bool
        Fix z at the bottom pole (removes the rigid translation when there is no adhesion).
    pinned_poles : bool or str
        ``True`` (or ``"both"``): both poles are held at their material points by point
        probes (the two-pole pinch under displacement control, :mod:`fem_shell.point_force`):
        z is fixed at both poles (at the values the state carries, i.e. the prescribed pole
        distance; the probe force is the reaction), and the harmonic analysis
        (:mod:`fem_shell.fourier`) keeps both pole points in place (m = 0: no u_z; m = 1: no
        horizontal translation), their rotation free (a probe applies no moment).
        ``"top"``: the top pole is held so (a probe), the bottom pole only centred on the
        axis (m = 1: no horizontal translation; its z free: a floor carries it).
        ``False``: neither.
    director_gaussian : bool
        Used only by the 3-D extension of the zero-spontaneous measure
        (:mod:`fem_shell.fourier_density`): keep the Gaussian term ``kappa_bar (b11 b22 - t^2)``
        of the director field modulo its null Lagrangian (Gauss-Bonnet), i.e. the penalty
        ``-kappa_bar ((K_1.a1 + K_2.a2)/2)^2`` on the antisymmetric part of the rotation
        gradient.  It vanishes identically on axisymmetric states, so the axisymmetric
        energy is the same either way.
    """

    nu: float = POISSON_RATIO
    bending: str = "classical"
    shear_penalty: float = 1.0e2
    plate_height: float | None = None
    floor_height: float | None = None
    wall_smoothing: float = 0.0
    fix_bottom_z: bool = False
    pinned_poles: bool | str = False
    director_gaussian: bool = True

    def __post_init__(self) -> None:
        if self.bending not in BENDING_MODELS:
            raise ParameterError(f"bending must be one of {', '.join(BENDING_MODELS)}, got {self.bending!r}")
        if not (-1.0 < self.nu < 0.5):
            raise ParameterError(f"nu must lie in (-1, 0.5), got {self.nu!r}")
        check_positive_finite("shear_penalty", self.shear_penalty)
        if self.pinned_poles not in PINNED_POLES:
            raise ParameterError(f"pinned_poles must be one of False, True, 'both', 'top'; got {self.pinned_poles!r}")


#: accepted values of ShellModelOptions.pinned_poles
PINNED_POLES = (False, True, "both", "top")


def pinned_key(pinned: bool | str) -> str:
    """``""`` (no probes), ``"both"`` or ``"top"`` for a ``pinned_poles`` value."""
    if pinned is True:
        return "both"
    return pinned if pinned else ""


@dataclass
class Assembly:
    """Energy (eps), residual (eps/sigma or eps per rad) and band tangent of one state.

    ``parts`` holds the energy split E_s (membrane), E_shear (penalty), E_b, W
    (adhesion), E_ext (loads); ``band`` is the (17, ndof) general band storage.
    """

    energy: float
    parts: dict
    grad: np.ndarray | None = None
    band: np.ndarray | None = None
    grad_dc: np.ndarray | None = None


def _ramp(x: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """max(x, 0) and its first two derivatives, softplus-smoothed over ``delta`` if > 0."""
    if delta <= 0.0:
        return np.maximum(x, 0.0), (x > 0.0).astype(float), np.zeros_like(x)
    t = x / delta
    sig = 0.5 * (1.0 + np.tanh(0.5 * t))  # logistic function, overflow-free
    return delta * np.logaddexp(0.0, t), sig, sig * (1.0 - sig) / delta


@njit(cache=True)
def add_tangent_band(H: np.ndarray, w: np.ndarray, phi: np.ndarray, dphi: np.ndarray,
                      band: np.ndarray) -> None:
    """Add sum_q w B^T H B of every element into the (17, ndof) band (in place).

    H has shape (6, 6, n_el, n_q) over q = (r, r', z, z', psi, psi'); element e couples
    the unknowns 6e .. 6e+8 (node-major), so entry (i, j) goes to band[8 + i - j, j].
    """
    n_el, n_q = w.shape
    ku = 8
    K = np.zeros((9, 9))
    # HB[f, 3 b + g] = (H B)[2 f, column of (node b, field g)], HD the same for row 2 f + 1:
    # the same products as K's entries need, formed once per point instead of once per
    # test function (the same expression tree: bit-identical)
    HB = np.empty((3, 9))
    HD = np.empty((3, 9))
    for e in range(n_el):
        K[:, :] = 0.0
        for q in range(n_q):
            wq = w[e, q]
            for f in range(3):
                for b in range(3):
                    pb = phi[e, q, b]
                    db = dphi[e, q, b]
                    for g in range(3):
                        HB[f, 3 * b + g] = H[2 * f, 2 * g, e, q] * pb + H[2 * f, 2 * g + 1, e, q] * db
                        HD[f, 3 * b + g] = H[2 * f + 1, 2 * g, e, q] * pb + H[2 * f + 1, 2 * g + 1, e, q] * db
            for a in range(3):
                pa = phi[e, q, a] * wq
                da = dphi[e, q, a] * wq
                for f in range(3):
                    for j in range(9):
                        K[3 * a + f, j] += pa * HB[f, j] + da * HD[f, j]
        base = 6 * e
        for i in range(9):
            for j in range(9):
                band[ku + i - j, base + j] += K[i, j]


@njit(cache=True)
def element_vectors(G: np.ndarray, w: np.ndarray, phi: np.ndarray, dphi: np.ndarray) -> np.ndarray:
    """g_e[3 a + f] = sum_q w (phi_a G[2 f] + dphi_a G[2 f + 1]): the element gradients,
    shape (n_el, 9) node-major, from the pointwise gradient G (6, n_el, n_q) over
    q = (r, r', z, z', psi, psi'); the companion of :func:`add_tangent_band`."""
    n_el, n_q = w.shape
    out = np.zeros((n_el, 9))
    for e in range(n_el):
        for q in range(n_q):
            wq = w[e, q]
            for a in range(3):
                pa = phi[e, q, a] * wq
                da = dphi[e, q, a] * wq
                for f in range(3):
                    out[e, 3 * a + f] += pa * G[2 * f, e, q] + da * G[2 * f + 1, e, q]
    return out


@njit(cache=True)
def membrane_bending_point(q: np.ndarray, cos_psi: np.ndarray, sin_psi: np.ndarray, r0: np.ndarray,
                           cos_psi0: np.ndarray, sin_psi0: np.ndarray, a0: np.ndarray, dpsi0: np.ndarray,
                           nu: float, Yh: float, kappa: float, kb: float, zs: float, order: int):
    """Membrane and bending densities per ds at the points and their q-derivatives.

    q = (r, r', z, z', psi, psi') of shape (6, n_el, n_q) with cos psi and sin psi; r0,
    cos psi0, sin psi0, a0, dpsi0 the reference values at the points. Strains: e_s = r' cos psi + z' sin psi - a0,
    e_phi = r / r0 - 1, b_s = psi' - psi0', b_phi = (sin psi - sin psi0) / r0; densities
    2 pi r0 [Yh / (2 (1 - nu^2)) (e_s^2 + 2 nu e_s e_phi + e_phi^2)] and
    2 pi r0 [kappa (b_s + b_phi)^2 / 2 + kb b_s b_phi] + zs (sin psi - psi cos psi0)
    (``zs`` = 4 pi kappa / R for the zero-spontaneous measure, else 0; ``kb`` = kappa_bar
    for the classical one, else 0). Gradient and Hessian as sums over strains:
    d e = sum_k (dF/d eps_k) d eps_k, d2 e = sum_kl eps_k' D eps_l' + sum_k dF/d eps_k eps_k''.
    Returns (e_mem, e_bend, G (6, n_el, n_q), H (6, 6, n_el, n_q); H is empty below order 2).
    """
    n_el, n_q = q.shape[1], q.shape[2]
    e_mem = np.zeros((n_el, n_q))
    e_bend = np.zeros((n_el, n_q))
    G = np.zeros((6, n_el, n_q))
    H = np.zeros((6, 6, n_el, n_q)) if order >= 2 else np.zeros((6, 6, 0, 0))
    Cm = Yh / (1.0 - nu * nu)
    for e in range(n_el):
        for p in range(n_q):
            r, dr, dz, psi, dpsi = q[0, e, p], q[1, e, p], q[3, e, p], q[4, e, p], q[5, e, p]
            cs, sn = cos_psi[e, p], sin_psi[e, p]
            R0 = r0[e, p]
            A = 2.0 * math.pi * R0
            inv_r0 = 1.0 / R0
            es = dr * cs + dz * sn - a0[e, p]
            gg = dz * cs - dr * sn            # shear without g0: the psi-derivative of es
            ep = r / R0 - 1.0
            bs = dpsi - dpsi0[e, p]
            bp = (sn - sin_psi0[e, p]) / R0
            e_mem[e, p] = A * 0.5 * Cm * (es * es + 2.0 * nu * es * ep + ep * ep)
            e_bend[e, p] = A * (0.5 * kappa * (bs + bp) ** 2 + kb * bs * bp) + zs * (sn - psi * cos_psi0[e, p])
            if order == 0:
                continue
            ses = A * Cm * (es + nu * ep)     # dF/d es (times area)
            sep = A * Cm * (ep + nu * es)
            mbs = A * (kappa * (bs + bp) + kb * bp)
            mbp = A * (kappa * (bs + bp) + kb * bs)
            # es: r' -> cs, z' -> sn, psi -> gg ; ep: r -> 1/r0 ; bs: psi' -> 1 ; bp: psi -> cs/r0
            G[0, e, p] = sep * inv_r0
            G[1, e, p] = ses * cs
            G[3, e, p] = ses * sn
            G[4, e, p] = ses * gg + mbp * cs * inv_r0 + zs * (cs - cos_psi0[e, p])
            G[5, e, p] = mbs
            if order < 2:
                continue
            # material part: eps' D eps' over the strain gradients (indices 1, 3, 4 for es; 0 for ep)
            Dm = A * Cm
            d_es = (cs, sn, gg)
            idx = (1, 3, 4)
            for a in range(3):
                for b in range(3):
                    H[idx[a], idx[b], e, p] += Dm * d_es[a] * d_es[b]
                H[idx[a], 0, e, p] += Dm * nu * d_es[a] * inv_r0
                H[0, idx[a], e, p] += Dm * nu * d_es[a] * inv_r0
            H[0, 0, e, p] += Dm * inv_r0 * inv_r0
            # bending: d b_s = e_psi', d b_p = cs/r0 e_psi
            dbp = cs * inv_r0
            H[5, 5, e, p] += A * kappa
            H[4, 4, e, p] += A * kappa * dbp * dbp
            H[4, 5, e, p] += A * (kappa + kb) * dbp
            H[5, 4, e, p] += A * (kappa + kb) * dbp
            # geometric part: dF/d es * es'' + dF/d bp * bp''
            H[1, 4, e, p] += -ses * sn
            H[4, 1, e, p] += -ses * sn
            H[3, 4, e, p] += ses * cs
            H[4, 3, e, p] += ses * cs
            H[4, 4, e, p] += -ses * (es + a0[e, p]) - mbp * sn * inv_r0 - zs * sn
    return e_mem, e_bend, G, H


@njit(cache=True)
def shear_point(q: np.ndarray, cos_psi: np.ndarray, sin_psi: np.ndarray, r0: np.ndarray, g0: np.ndarray,
                k: float, order: int):
    """Shear-penalty density per ds on the reduced rule and its q-derivatives.

    Density 2 pi r0 k g^2 / 2 with the shear strain g = z' cos psi - r' sin psi - g0 and
    k = shear_penalty * Yh; q = (r, r', z, z', psi, psi') of shape (6, n_el, n_q).
    Returns (e, G (6, n_el, n_q), H (6, 6, n_el, n_q)); G and H are empty below orders
    1 and 2. Compiled: in numpy its ~30 temporaries cost 10x the arithmetic.
    """
    n_el, n_q = q.shape[1], q.shape[2]
    e = np.zeros((n_el, n_q))
    G = np.zeros((6, n_el, n_q)) if order >= 1 else np.zeros((6, 0, 0))
    H = np.zeros((6, 6, n_el, n_q)) if order >= 2 else np.zeros((6, 6, 0, 0))
    idx = (1, 3, 4)
    for el in range(n_el):
        for p in range(n_q):
            dr, dz = q[1, el, p], q[3, el, p]
            cs, sn = cos_psi[el, p], sin_psi[el, p]
            A = TWO_PI * r0[el, p]
            g0p = g0[el, p]
            g = dz * cs - dr * sn - g0p
            e[el, p] = A * 0.5 * k * g * g
            if order == 0:
                continue
            es1 = dr * cs + dz * sn   # = -d g / d psi
            t = A * k * g
            G[1, el, p] = -t * sn
            G[3, el, p] = t * cs
            G[4, el, p] = -t * es1
            if order < 2:
                continue
            dg = (-sn, cs, -es1)
            for a in range(3):
                for b in range(3):
                    H[idx[a], idx[b], el, p] += A * k * dg[a] * dg[b]
            # g'' : (r', psi) -> -cs ; (z', psi) -> -sn ; (psi, psi) -> -(g + g0)
            H[1, 4, el, p] += -t * cs
            H[4, 1, el, p] += -t * cs
            H[3, 4, el, p] += -t * sn
            H[4, 3, el, p] += -t * sn
            H[4, 4, el, p] += -t * (g + g0p)
    return e, G, H


class ShellModel:
    """Energy functional of the shell on a :class:`~fem_shell.meridian.Meridian`.

    Parameters
    ----------
    meridian : Meridian
    options : ShellModelOptions
    """

    #: why the 3-D density of the Fourier analysis (:mod:`fem_shell.fourier_density`) is not this
    #: model's energy, or "" when it is
    harmonic_unsupported: str = ""

    def __init__(self, meridian: Meridian, options: ShellModelOptions) -> None:
        self.m = meridian
        self.opt = options
        self.R = meridian.R
        fixed = list(meridian.pole_dofs())
        pins = pinned_key(options.pinned_poles)
        if options.fix_bottom_z or pins == "both":
            fixed.append(meridian.dof(0, 1))
        if pins:
            fixed.append(meridian.dof(-1, 1))
        self.fixed = np.array(sorted(fixed))
        self.free = np.setdiff1d(np.arange(meridian.ndof), self.fixed)
        n = meridian.ndof
        nb = 2 * HALF_BANDWIDTH + 1
        mask = np.zeros((nb, n), dtype=bool)
        for j in self.fixed:
            mask[:, j] = True                       # column j
            for k in range(max(0, j - HALF_BANDWIDTH), min(n, j + HALF_BANDWIDTH + 1)):
                mask[HALF_BANDWIDTH + j - k, k] = True  # row j
        self._dirichlet_mask = mask
        #: the same entries as flat indices into the (17, ndof) band (a boolean mask over the
        #: whole band costs more than the assembly of the boundary rows)
        self._dirichlet_flat = np.flatnonzero(mask)
        self._ztop = meridian.dof(-1, 1)
        self._zbot = meridian.dof(0, 1)

    def with_options(self, **kw) -> "ShellModel":
        """A model on the same meridian with some options replaced."""
        return ShellModel(self.m, replace(self.opt, **kw))

    # ------------------------------------------------------------------ pointwise
    def pointwise_full(self, q: np.ndarray, c: Coefficients, order: int = 2):
        """Energy densities per ds of the full-rule terms at the points ``q`` and their derivatives.

        Parameters
        ----------
        q : ndarray, shape (6, n_el, n_q)
            ``(r, r', z, z', psi, psi')`` at the full rule's points (``Meridian.full.fields``).
        c : Coefficients
        order : int
            0: densities only; 1: and the gradient; 2: and the Hessian.

        Returns
        -------
        (dict, ndarray or None, ndarray or None)
            The densities per term (``E_s``, ``E_b``, ``W``, ``E_ext``; eps/sigma), the
            gradient (6, ...) and the Hessian (6, 6, ...) with respect to q.
        """
        return self._full_point(q, c, order)

    def _full_point(self, q: np.ndarray, c: Coefficients, order: int, energy: bool = True):
        """Energy density per ds (and its q-derivatives) of all terms on the full rule.

        ``energy=False`` (order >= 1): the densities of the adhesion and the loads are not
        evaluated (``W`` and ``E_ext`` are None); the derivatives are the same."""
        Q = self.m.full
        r, dr, z, dz, psi, dpsi = q
        zs = self.opt.bending == "zero-spontaneous"
        # the trigonometric functions by numpy, as the reference a0 was: the reference state's
        # strains are then exactly zero, not zero to an ulp
        e_mem, e_bend, G, H = membrane_bending_point(
            np.ascontiguousarray(q, dtype=float), np.cos(psi), np.sin(psi), Q.r0, Q.cos_psi0, Q.sin_psi0,
            Q.a0, Q.dpsi0, self.opt.nu, c.Yh, c.kappa, 0.0 if zs else c.kappa_bar,
            (4.0 * math.pi * c.kappa / self.R) if zs else 0.0, order)
        A = TWO_PI * Q.r0
        energy = energy or order == 0
        e_adh = np.zeros_like(r) if energy else None
        if c.adhesion != 0.0 and energy:
            # the per-bead potential of adhesion_common.potential smeared with the bead density
            e_adh = A * c.adhesion * wall_energy_per_bead(z)
        e_ext = np.zeros_like(r) if energy else None
        if c.pressure != 0.0 and energy:
            e_ext = e_ext + c.pressure * math.pi * r * r * dz
        # penalty walls: 1/2 k o^2 with o the overlap, ramp(z - zp) above the plate,
        # ramp(zf - z) below the floor; (o, o', o'') are d/dz of the overlap
        walls = []
        zp = self.opt.plate_height
        if c.plate_stiffness != 0.0 and zp is not None:
            o, do, d2o = _ramp(z - zp, self.opt.wall_smoothing)
            walls.append((o, do, d2o))
        zf = self.opt.floor_height
        if c.plate_stiffness != 0.0 and zf is not None:
            o, do, d2o = _ramp(zf - z, self.opt.wall_smoothing)
            walls.append((o, -do, d2o))
        for o, do, d2o in walls if energy else ():
            e_ext = e_ext + A * 0.5 * c.plate_stiffness * o * o
        dens = {"E_s": e_mem, "E_b": e_bend, "W": e_adh, "E_ext": e_ext}
        if order == 0:
            return dens, None, None
        if c.adhesion != 0.0:
            G[2] += A * c.adhesion * wall_force_per_bead(z)
        if c.pressure != 0.0:
            G[0] += c.pressure * TWO_PI * r * dz
            G[3] += c.pressure * math.pi * r * r
        for o, do, d2o in walls:
            G[2] += A * c.plate_stiffness * o * do
        if order < 2:
            return dens, G, None
        if c.adhesion != 0.0:
            H[2, 2] += A * c.adhesion * wall_curvature_per_bead(z)
        if c.pressure != 0.0:
            H[0, 0] += c.pressure * TWO_PI * dz
            H[0, 3] += c.pressure * TWO_PI * r
            H[3, 0] += c.pressure * TWO_PI * r
        for o, do, d2o in walls:
            H[2, 2] += A * c.plate_stiffness * (do * do + o * d2o)
        return dens, G, H

    def _shear_point(self, q: np.ndarray, c: Coefficients, order: int):
        """Shear-penalty density per ds on the reduced (2-point) rule."""
        if c.Yh == 0.0:
            z = np.zeros_like(q[0])
            return z, (np.zeros((6,) + z.shape) if order >= 1 else None), \
                (np.zeros((6, 6) + z.shape) if order >= 2 else None)
        Q = self.m.reduced
        psi = q[4]
        # cos and sin by numpy, as in the membrane kernel (the reference's g0 was)
        e, G, H = shear_point(np.ascontiguousarray(q, dtype=float), np.cos(psi), np.sin(psi), Q.r0, Q.g0,
                              self.opt.shear_penalty * c.Yh, order)
        return e, (G if order >= 1 else None), (H if order >= 2 else None)

    # ------------------------------------------------------------------ assembly
    def min_height(self, u: np.ndarray) -> float:
        """Lowest height among nodes and quadrature points (sigma): must stay > 0."""
        U = np.asarray(u)[self.m.elem_dofs]
        zq = self.m.full.fields(U)[2]
        return float(min(zq.min(), self.m.nodal(u)[:, 1].min()))

    def assemble(self, u: np.ndarray, c: Coefficients, order: int = 2,
                 apply_bc: bool = True, dc: Coefficients | None = None, energy: bool = True) -> Assembly:
        """Energy, gradient (order >= 1) and band tangent (order 2) at ``u``.

        ``energy=False`` (order >= 1): the energy is not evaluated (``energy`` NaN,
        ``parts`` empty), for Newton's residuals and tangents; gradient and tangent are
        the same numbers.

        The gradient is zeroed and the tangent replaced by a scaled identity on the
        symmetry-fixed unknowns, so the returned objects act on the free unknowns only.

        With ``dc`` (order >= 1) also the gradient for the coefficients ``dc``
        (``out.grad_dc``), reusing the interpolated fields: since the energy is linear in
        the coefficients this is dR/dlam when ``dc = dc/dlam``.

        Raises
        ------
        ParameterError
            If adhesion is on and a point of the shell is at z <= 0 (inside the wall).
        """
        u = np.asarray(u, dtype=float)
        m = self.m
        U = u[m.elem_dofs]
        qf = m.full.fields(U)
        if c.adhesion != 0.0 and qf[2].min() <= 0.0:
            raise ParameterError("a point of the shell is at z <= 0 (inside the substrate)")
        energy = energy or order == 0
        dens, Gf, Hf = self._full_point(qf, c, order, energy=energy)
        qr = m.reduced.fields(U)
        esh, Gr, Hr = self._shear_point(qr, c, order)
        wf, wr = m.full.w, m.reduced.w
        if energy:
            parts = {k: float(np.sum(v * wf)) for k, v in dens.items()}
            parts["E_shear"] = float(np.sum(esh * wr))
            if self.opt.bending == "zero-spontaneous":
                parts["E_b"] -= 8.0 * math.pi * c.kappa
            # point forces at the poles: potential of the loads
            parts["E_ext"] += c.force_top * u[self._ztop] - c.force_bottom * u[self._zbot]
            parts["E_gauss_const"] = 4.0 * math.pi * c.kappa_bar if self.opt.bending == "zero-spontaneous" else 0.0
            out = Assembly(energy=parts["E_s"] + parts["E_shear"] + parts["E_b"] + parts["W"] + parts["E_ext"],
                           parts=parts)
        else:
            out = Assembly(energy=math.nan, parts={})
        if order == 0:
            return out
        ge = self._element_vector(Gf, wf, m.full) + self._element_vector(Gr, wr, m.reduced)
        g = m.assemble_vector(ge)
        g[self._ztop] += c.force_top
        g[self._zbot] -= c.force_bottom
        if apply_bc:
            g[self.fixed] = 0.0
        out.grad = g
        if dc is not None:
            _, Gf2, _ = self._full_point(qf, dc, 1, energy=False)
            ge2 = self._element_vector(Gf2, wf, m.full)
            if dc.Yh != 0.0:  # else the shear term's gradient is zero
                _, Gr2, _ = self._shear_point(qr, dc, 1)
                ge2 = ge2 + self._element_vector(Gr2, wr, m.reduced)
            g2 = m.assemble_vector(ge2)
            g2[self._ztop] += dc.force_top
            g2[self._zbot] -= dc.force_bottom
            if apply_bc:
                g2[self.fixed] = 0.0
            out.grad_dc = g2
        if order >= 2:
            band = np.zeros((2 * HALF_BANDWIDTH + 1, m.ndof))
            add_tangent_band(np.ascontiguousarray(Hf), wf, m.full.phi, m.full.dphi, band)
            add_tangent_band(np.ascontiguousarray(Hr), wr, m.reduced.phi, m.reduced.dphi, band)
            if apply_bc:
                scale = float(np.max(np.abs(band[HALF_BANDWIDTH]))) or 1.0
                band.reshape(-1)[self._dirichlet_flat] = 0.0
                band[HALF_BANDWIDTH, self.fixed] = scale
            out.band = band
        return out

    @staticmethod
    def _element_vector(G: np.ndarray, w: np.ndarray, Q) -> np.ndarray:
        """g_e = sum_q w B^T G, shape (n_el, 9) node-major."""
        return element_vectors(np.ascontiguousarray(G), w, Q.phi, Q.dphi)

    def energy(self, u: np.ndarray, c: Coefficients) -> float:
        return self.assemble(u, c, order=0).energy

    def residual(self, u: np.ndarray, c: Coefficients) -> np.ndarray:
        """Gradient of the energy on the free unknowns (zero on the fixed ones)."""
        return self.assemble(u, c, order=1).grad

    def part_gradients(self, u: np.ndarray, c: Coefficients) -> dict[str, float]:
        """Norms of the residual contributions of each term (scale for convergence tests)."""
        out = {}
        for name, cc in (("stretch", Coefficients(Yh=c.Yh)), ("bend", Coefficients(kappa=c.kappa, kappa_bar=c.kappa_bar)),
                         ("adhesion", Coefficients(adhesion=c.adhesion)),
                         ("loads", Coefficients(pressure=c.pressure, force_top=c.force_top,
                                                force_bottom=c.force_bottom, plate_stiffness=c.plate_stiffness))):
            if not np.any(cc.as_array()):
                out[name] = 0.0
                continue
            out[name] = float(np.linalg.norm(self.assemble(u, cc, order=1, energy=False).grad))
        return out
