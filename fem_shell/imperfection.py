"""An axisymmetric pole imperfection of the shell's reference shape.

The reference FEM measures every strain from the sphere (:mod:`fem_shell.meridian`).
:class:`ImperfectMeridian` replaces that reference by a sphere with a stress-free
axisymmetric dimple at the pole(s): the radius of the reference surface is

    rho(theta) = R - delta * exp(-(s / ell)^2),      s = R theta,

with theta the polar angle from the pole, ``delta`` (sigma) the inward depth at the pole
and ``ell`` (sigma) the dimple's width; ``poles = "both"`` puts the same dimple at the
antipodal pole too (the geodesic lattice has a five-fold vertex at both ends of the axis
through one: both sink), ``"bottom"`` only at the substrate side. delta < 0 is a bump.

The reference is parametrized by the sphere's arclength s (the unknowns keep their
meaning); the strains are measured from the P2 interpolant of the imperfect shape, so the
imperfect shell is an exact stress-free equilibrium of the elastic energy, as the sphere
is of the perfect one. The strains are per unit length of s, not of the imperfect
meridian's own arclength: the relative error is ``|X0'| - 1``, of order (delta/ell)^2 and
delta/R (1e-3 for the dimples studied), a constitutive error confined to the dimple.

Everything else (adhesion, the pole distance H = 2R - (z_top - z_c), the solvers of
:mod:`fem_shell.api`) is unchanged: :class:`ImperfectSetup` is a
:class:`~fem_shell.shell_setup.ShellSetup` whose meridian is imperfect, and
:class:`ImperfectBeadSampledSetup` combines the dimple with the bead-sampled adhesion of
:mod:`fem_shell.bead_adhesion`. The classic question is the knockdown: how much does a
dimple of depth delta ~ h move the buckling of a spherical shell (here: the folds of the
adhesion-driven transition and the cusp).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from adhesion_common.errors import ParameterError, check_positive_finite

from .bead_adhesion import BeadSampledSetup
from .meridian import Meridian
from .shell_setup import ShellSetup

IMPERFECTION_POLES = ("both", "bottom")


def dimple_radius(theta: np.ndarray, R: float, delta: float, ell: float, poles: str = "both"
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Radius rho(theta) (sigma) of the imperfect reference surface and d rho / d theta.

    Parameters
    ----------
    theta : array
        Polar angle from the bottom pole (rad), 0 .. pi.
    R : float
        Radius of the perfect sphere (sigma).
    delta, ell : float
        Inward depth at the pole and width of the dimple (sigma).
    poles : {"both", "bottom"}
    """
    theta = np.asarray(theta, dtype=float)
    rho = np.full_like(theta, R)
    drho = np.zeros_like(theta)
    ends = [(theta, 1.0)] if poles == "bottom" else [(theta, 1.0), (math.pi - theta, -1.0)]
    for t, sign in ends:
        s = R * t
        g = np.exp(-(s / ell) ** 2)
        rho -= delta * g
        # d/dtheta of -delta g(R t(theta)): dt/dtheta = sign
        drho -= delta * g * (-2.0 * s / ell ** 2) * R * sign
    return rho, drho


class ImperfectMeridian(Meridian):
    """A :class:`Meridian` whose reference is the dimpled sphere of :func:`dimple_radius`."""

    def __init__(self, R: float, n_el: int = 200, grading: float = 1.0, delta: float = 0.0,
                 ell: float = 0.1, poles: str = "both") -> None:
        self.delta = float(delta)
        self.ell = check_positive_finite("ell", ell)
        if poles not in IMPERFECTION_POLES:
            raise ParameterError(f"poles must be one of {', '.join(IMPERFECTION_POLES)}; got {poles!r}")
        if not math.isfinite(self.delta) or abs(self.delta) >= 0.5 * R:
            raise ParameterError(f"delta must be finite with |delta| < R/2 = {0.5 * R:.4g} sigma; got {delta!r}")
        self.poles = poles
        super().__init__(R, n_el, grading)

    def reference_nodal(self) -> np.ndarray:
        """Nodal (r, z, psi) of the imperfect reference; the perfect sphere's bottom at z = 0
        (so the dimpled bottom pole is at z = delta)."""
        t = self.s_nodes / self.R
        rho, drho = dimple_radius(t, self.R, self.delta, self.ell, self.poles)
        st, ct = np.sin(t), np.cos(t)
        X = np.empty((self.n_nodes, 3))
        X[:, 0] = rho * st
        X[:, 1] = self.R - rho * ct
        # tangent angle of the meridian (0 at the bottom pole, pi at the top)
        X[:, 2] = np.arctan2(drho * (-ct) + rho * st, drho * st + rho * ct)
        X[:, 2] = np.unwrap(X[:, 2])
        X[0, 0] = X[-1, 0] = 0.0
        X[0, 2], X[-1, 2] = 0.0, math.pi
        return X


@dataclass(frozen=True)
class ImperfectSetup(ShellSetup):
    """A :class:`ShellSetup` with a stress-free pole dimple of depth ``delta`` and width
    ``ell`` (sigma) in its reference shape (``poles``: "both" or "bottom")."""

    delta: float = 0.0
    ell: float = 0.1
    poles: str = "both"

    def meridian(self) -> ImperfectMeridian:
        key = (self.R, self.n_el, self.grading, self.delta, self.ell, self.poles)
        m = _IMPERFECT.get(key)
        if m is None:
            if len(_IMPERFECT) > 16:
                _IMPERFECT.clear()
            m = _IMPERFECT[key] = ImperfectMeridian(self.R, self.n_el, self.grading, self.delta, self.ell,
                                                    self.poles)
        return m

    def record(self) -> dict:
        d = super().record()
        d["imperfection"] = {"delta": self.delta, "ell": self.ell, "poles": self.poles}
        return d


@dataclass(frozen=True)
class ImperfectBeadSampledSetup(ImperfectSetup, BeadSampledSetup):
    """The dimpled reference of :class:`ImperfectSetup` with the bead-sampled adhesion of
    :class:`~fem_shell.bead_adhesion.BeadSampledSetup`."""


_IMPERFECT: dict = {}
