"""The shell FEM with the bending moduli of a lattice: direction-dependent and varying along the meridian.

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
    """

    def __init__(self, meridian, options, s_points, weights, density, moduli_s, beta_ss, beta_pp,
                 beta_sp) -> None:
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

    def _full_point(self, q: np.ndarray, c, order: int):
        dens, G, H = super()._full_point(q, c, order)
        if c.kappa == 0.0:
            return dens, G, H
        Q = self.m.full
        psi, ks = q[4], q[5]
        sn, cs = np.sin(psi), np.cos(psi)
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

    def model(self) -> LocalModuliModel:
        base = super().model()
        return LocalModuliModel(self.meridian(), base.opt, base.s_points, base.weights, base.density,
                                np.asarray(self.moduli_s), np.asarray(self.beta_ss), np.asarray(self.beta_pp),
                                np.asarray(self.beta_sp))

    def record(self) -> dict:
        d = super().record()
        for k in ("moduli_s", "beta_ss", "beta_pp", "beta_sp"):
            d.pop(k, None)
        d["bending_moduli"] = "lattice-local"
        return d
