"""The shell FEM with the bending (and optionally stretching) moduli of a lattice: direction-dependent and
varying along the meridian.

A triangulated shell is not the uniform isotropic plate of the lattice formulas. To leading
order in the curvature, each hinge's bending energy is a quadratic form of the local curvature
tensor. Summed over a ring of polar angle about the site the shell rests on, these forms give
the lattice's local moduli in the meridian frame (docs/comparison.md, section 6d):
``beta_ss(s) kappa`` for meridional bending, ``beta_pp(s) kappa`` for bending around the axis,
and ``-beta_sp(s) kappa / 3`` for the cross coefficient. All three are 1 for the uniform
lattice, whose Gaussian modulus is ``-4 kappa / 3``. For an axisymmetric deformation the ring
sums are exact: the lattice's bending energy of a shell of revolution is
``int [beta_ss kappa/2 k_s^2 + beta_pp kappa/2 k_p^2 - beta_sp kappa/3 k_s k_p] dA``. The
curvatures are per reference length, ``k_s = psi'`` and ``k_p = sin(psi) / r0``.

:class:`LocalModuliModel` adds the difference from the uniform lattice to the zero-spontaneous
bending of :class:`~fem_shell.energy.ShellModel`:

    dE_b = int kappa [ (beta_ss - 1)/2 k_s^2 + (beta_pp - 1)/2 k_p^2 - (beta_sp - 1)/3 k_s k_p ] dA

The uniform lattice's Gaussian term is left out: it integrates to a constant. Every point's
value at the reference sphere is subtracted, so E_b(sphere) keeps its ``8 pi kappa``
convention. The sphere is no longer an equilibrium where the moduli vary along the meridian.
The lattice is not force-free either: it carries the same kind of bending prestress. The term
is linear in kappa, so continuation in C_b and its parameter derivative are unchanged. The
adhesion is the bead-sampled one of :mod:`fem_shell.bead_adhesion`, which makes this the
axisymmetric image of the lattice's elasticity and adhesion together.

The stretching counterpart is optional. The bonds' energy under a uniform small strain of a ring
gives local membrane moduli relative to the uniform lattice, ``alpha_ss``, ``alpha_pp`` and
``alpha_sp``. With them the membrane density becomes
``Yh/(2 (1 - nu^2)) [alpha_ss e_s^2 + alpha_pp e_p^2 + 2 nu alpha_sp e_s e_p]``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adhesion_common.errors import ParameterError

from .bead_adhesion import BeadSampledModel, BeadSampledSetup


def _profile(s_nodes: np.ndarray, values: np.ndarray, s: np.ndarray) -> np.ndarray:
    return np.interp(s, s_nodes, values)


class LocalModuliModel(BeadSampledModel):
    """:class:`BeadSampledModel` with the bending moduli profiles ``beta_ss``, ``beta_pp``, ``beta_sp``.

    Parameters
    ----------
    meridian, options, s_points, weights, density
        As :class:`BeadSampledModel`.
    moduli_s : (K,) array
        Reference arclengths (sigma), increasing, at which the profiles are given. They are
        linearly interpolated between these nodes and held constant beyond them.
    beta_ss, beta_pp, beta_sp : (K,) arrays
        The lattice's moduli relative to the uniform lattice (dimensionless).
    alpha_ss, alpha_pp, alpha_sp : (K,) arrays, optional
        The lattice's local stretching moduli relative to the uniform lattice
        (:func:`discrete.elastic_constants.ring_stretching_moduli`): the membrane density
        becomes ``Yh/(2 (1 - nu^2)) [alpha_ss e_s^2 + alpha_pp e_p^2 + 2 nu alpha_sp e_s e_p]``.
        Omitted: the uniform membrane.
    """

    def __init__(self, meridian, options, s_points, weights, density, moduli_s, beta_ss, beta_pp,
                 beta_sp, alpha_ss=None, alpha_pp=None, alpha_sp=None) -> None:
        super().__init__(meridian, options, s_points, weights, density)
        if options.bending != "zero-spontaneous":
            raise ParameterError("local bending moduli need the zero-spontaneous bending measure "
                                 "(curvatures per reference length)")
        ms = np.asarray(moduli_s, dtype=float)
        prof = [np.asarray(b, dtype=float) for b in (beta_ss, beta_pp, beta_sp)]
        if ms.ndim != 1 or len(ms) < 1 or np.any(np.diff(ms) <= 0) or any(p.shape != ms.shape for p in prof):
            raise ParameterError("moduli_s must increase and beta_ss, beta_pp, beta_sp must have its shape")
        if not all(np.all(np.isfinite(p)) and np.all(p > 0) for p in prof[:2]) or not np.all(np.isfinite(prof[2])):
            raise ParameterError("beta_ss and beta_pp must be finite and > 0, beta_sp finite")
        Q = self.m.full
        self._d_ss = _profile(ms, prof[0], Q.s) - 1.0
        self._d_pp = _profile(ms, prof[1], Q.s) - 1.0
        self._d_sp = -(_profile(ms, prof[2], Q.s) - 1.0) / 3.0
        ks0, kp0 = Q.dpsi0, Q.sin_psi0 / Q.r0
        self._sphere = 0.5 * self._d_ss * ks0 ** 2 + 0.5 * self._d_pp * kp0 ** 2 + self._d_sp * ks0 * kp0
        self._stretch = None
        alphas = (alpha_ss, alpha_pp, alpha_sp)
        if any(a is not None for a in alphas):
            al = [np.asarray(a, dtype=float) if a is not None else None for a in alphas]
            if any(a is None or a.shape != ms.shape or not np.all(np.isfinite(a)) for a in al) \
                    or not all(np.all(a > 0) for a in al[:2]):
                raise ParameterError("alpha_ss, alpha_pp, alpha_sp must all be given with the shape of moduli_s; "
                                     "alpha_ss and alpha_pp finite and > 0, alpha_sp finite")
            nu = options.nu
            # (a, b, c): the membrane's added coefficients of e_s^2/2, e_p^2/2 and e_s e_p, per Yh/(1 - nu^2)
            self._stretch = (_profile(ms, al[0], Q.s) - 1.0, _profile(ms, al[1], Q.s) - 1.0,
                             nu * (_profile(ms, al[2], Q.s) - 1.0))

    def _full_point(self, q: np.ndarray, c, order: int, energy: bool = True):
        dens, G, H = super()._full_point(q, c, order, energy)
        stretch = self._stretch is not None and c.Yh != 0.0
        if not stretch and c.kappa == 0.0:
            return dens, G, H
        cs, sn = np.cos(q[4]), np.sin(q[4])
        if stretch:
            self._add_membrane(q, cs, sn, c, order, dens, G, H)
        if c.kappa == 0.0:
            return dens, G, H
        Q = self.m.full
        ks = q[5]
        inv_r0 = 1.0 / Q.r0
        kp = sn * inv_r0
        Ak = 2.0 * np.pi * Q.r0 * c.kappa
        dss, dpp, dsp = self._d_ss, self._d_pp, self._d_sp
        dens["E_b"] = dens["E_b"] + Ak * (0.5 * dss * ks * ks + 0.5 * dpp * kp * kp + dsp * ks * kp - self._sphere)
        if order == 0:
            return dens, G, H
        m_s = dss * ks + dsp * kp          # dF/dk_s and dF/dk_p per (A kappa)
        m_p = dpp * kp + dsp * ks
        dkp = cs * inv_r0                  # dk_p/dpsi
        G[5] += Ak * m_s
        G[4] += Ak * m_p * dkp
        if order < 2:
            return dens, G, H
        H[5, 5] += Ak * dss
        H[4, 5] += Ak * dsp * dkp
        H[5, 4] += Ak * dsp * dkp
        H[4, 4] += Ak * (dpp * dkp * dkp - m_p * sn * inv_r0)
        return dens, G, H

    def _add_membrane(self, q, cs, sn, c, order, dens, G, H) -> None:
        """Add the local stretching moduli's difference from the uniform membrane in place.

        Reissner strains ``e_s = r' cos psi + z' sin psi - a0`` and ``e_p = r / r0 - 1``, as in
        :func:`fem_shell.energy.membrane_bending_point`; zero at the reference, so the term
        vanishes there."""
        Q = self.m.full
        r, dr, dz = q[0], q[1], q[3]
        inv_r0 = 1.0 / Q.r0
        es = dr * cs + dz * sn - Q.a0
        ep = r * inv_r0 - 1.0
        gg = dz * cs - dr * sn                       # d e_s / d psi
        A = 2.0 * np.pi * Q.r0 * c.Yh / (1.0 - self.opt.nu ** 2)
        a, b, cc = self._stretch
        dens["E_s"] = dens["E_s"] + A * (0.5 * a * es * es + 0.5 * b * ep * ep + cc * es * ep)
        if order == 0:
            return
        ses = A * (a * es + cc * ep)
        sep = A * (b * ep + cc * es)
        G[0] += sep * inv_r0
        G[1] += ses * cs
        G[3] += ses * sn
        G[4] += ses * gg
        if order < 2:
            return
        d_es = {1: cs, 3: sn, 4: gg}
        for i, di in d_es.items():
            for j, dj in d_es.items():
                H[i, j] += A * a * di * dj
            H[i, 0] += A * cc * di * inv_r0
            H[0, i] += A * cc * di * inv_r0
        H[0, 0] += A * b * inv_r0 * inv_r0
        # geometric part: dF/de_s times the second derivatives of e_s
        H[1, 4] += -ses * sn
        H[4, 1] += -ses * sn
        H[3, 4] += ses * cs
        H[4, 3] += ses * cs
        H[4, 4] += -ses * (es + Q.a0)


@dataclass(frozen=True)
class LocalModuliSetup(BeadSampledSetup):
    """A :class:`BeadSampledSetup` whose bending carries a lattice's local moduli profiles.

    Attributes
    ----------
    moduli_s : tuple of float
        Reference arclengths (sigma) of the profiles' nodes.
    beta_ss, beta_pp, beta_sp : tuple of float
        The local moduli relative to the uniform lattice at those nodes
        (:func:`discrete.elastic_constants.ring_bending_moduli`: ``kappa_ss``, ``kappa_pp``,
        ``kappa_sp_cross``).
    """

    moduli_s: tuple = ()
    beta_ss: tuple = ()
    beta_pp: tuple = ()
    beta_sp: tuple = ()
    alpha_ss: tuple = ()
    alpha_pp: tuple = ()
    alpha_sp: tuple = ()

    def model(self) -> LocalModuliModel:
        alphas = [np.asarray(a) if len(a) else None for a in (self.alpha_ss, self.alpha_pp, self.alpha_sp)]
        return LocalModuliModel(*self._bead_model_args(), np.asarray(self.moduli_s), np.asarray(self.beta_ss),
                                np.asarray(self.beta_pp), np.asarray(self.beta_sp), *alphas)

    def record(self) -> dict:
        d = super().record()
        for k in ("moduli_s", "beta_ss", "beta_pp", "beta_sp", "alpha_ss", "alpha_pp", "alpha_sp"):
            d.pop(k, None)
        d["bending_moduli"] = "lattice-local"
        d["stretching_moduli"] = "lattice-local" if len(self.alpha_ss) else "uniform"
        return d
