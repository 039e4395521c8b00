"""The shell FEM with the adhesion summed over bead positions instead of smeared.

The reference FEM smears the per-bead wall potential over the reference area with the
bead density ``rho = N / (4 pi R^2)`` (docs/mapping.md).  To measure what that smearing
changes, :class:`BeadSampledModel` keeps the continuum elasticity but evaluates the
adhesion at material points of the meridian placed at the reference arclengths
``s_i = R theta_i`` of the discrete model's beads (``theta_i`` the polar angle of bead
i from the site the shell rests on), one bead per point:

    W = eps_scale * sum_i W(z(s_i))

so a pole bead becomes a point at s = 0 and every ring of the lattice a ring of the
shell of revolution.  It is the axisymmetric image of the lattice's adhesion: the
lattice's own elasticity is not involved.  With the points on a uniform fine grid of
area weights it reduces to the smeared model (test).

:class:`BeadSampledSetup` is a :class:`~fem_shell.shell_setup.ShellSetup` whose model is the
bead-sampled one, so every solver of :mod:`fem_shell.api` (equilibria, branches, folds,
the cusp) runs on it unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from adhesion_common.errors import ParameterError
from adhesion_common.potential import wall_curvature_per_bead, wall_energy_per_bead, wall_force_per_bead

from .energy import Assembly, Coefficients, ShellModel, ShellModelOptions
from .meridian import HALF_BANDWIDTH, Meridian
from .shell_setup import ShellSetup


def p2_point_basis(m: Meridian, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """z-unknowns and P2 basis values at reference arclengths ``s`` (sigma).

    Returns
    -------
    zdofs : (P, 3) int array
        Global indices of z at the three nodes (left, mid, right) of each point's element.
    N : (P, 3) array
        Lagrange P2 basis values at the points, so that ``z(s_p) = N[p] @ u[zdofs[p]]``.
    """
    s = np.asarray(s, dtype=float)
    if np.any(s < 0.0) or np.any(s > m.length * (1 + 1e-12)):
        raise ParameterError(f"point arclengths must lie in [0, pi R] = [0, {m.length:.6g}]")
    xv = m.mesh.p[0]
    e = np.clip(np.searchsorted(xv, s, side="right") - 1, 0, m.n_el - 1)
    xi = (s - xv[e]) / (xv[e + 1] - xv[e])
    N = np.stack([(1 - xi) * (1 - 2 * xi), 4 * xi * (1 - xi), xi * (2 * xi - 1)], axis=-1)
    zdofs = 6 * e[:, None] + 3 * np.arange(3)[None, :] + 1
    return zdofs, N


class BeadSampledModel(ShellModel):
    """Shell energy with the adhesion evaluated at material points (beads) of the meridian.

    Parameters
    ----------
    meridian : Meridian
    options : ShellModelOptions
    s_points : (P,) array
        Reference arclengths of the beads from the bottom pole (sigma).
    weights : (P,) array
        Beads per point (1 for a bead; area weights times density for a quadrature).
    density : float
        The smeared bead density rho (1/sigma^2) that ``Coefficients.adhesion`` carries:
        the well-depth scale is ``adhesion / density``, so continuation in eps still works.
    """

    harmonic_unsupported = ("its wall acts on the lattice's beads, while the 3-D density of the Fourier "
                            "analysis has the smeared wall (and the uniform moduli)")

    def __init__(self, meridian: Meridian, options: ShellModelOptions, s_points: np.ndarray,
                 weights: np.ndarray, density: float) -> None:
        super().__init__(meridian, options)
        self.s_points = np.asarray(s_points, dtype=float)
        self.weights = np.asarray(weights, dtype=float)
        if self.weights.shape != self.s_points.shape:
            raise ParameterError("weights must have the shape of s_points")
        self.density = float(density)
        self._zd, self._N = p2_point_basis(meridian, self.s_points)
        n = meridian.ndof
        i, j = np.repeat(self._zd, 3, axis=1), np.tile(self._zd, (1, 3))   # (P, 9) pairs
        self._band_flat = ((HALF_BANDWIDTH + i - j) * n + j).ravel()
        self._NN = (self._N[:, :, None] * self._N[:, None, :]).reshape(len(self.s_points), 9)

    def point_heights(self, u: np.ndarray) -> np.ndarray:
        """Heights z(s_i) of the beads (sigma)."""
        return np.einsum("pa,pa->p", self._N, np.asarray(u)[self._zd])

    def _point_gradient(self, scale: float, dW: np.ndarray) -> np.ndarray:
        return np.bincount(self._zd.ravel(), weights=((scale * self.weights * dW)[:, None] * self._N).ravel(),
                           minlength=self.m.ndof)

    def assemble(self, u: np.ndarray, c: Coefficients, order: int = 2,
                 apply_bc: bool = True, dc: Coefficients | None = None, energy: bool = True) -> Assembly:
        """As :meth:`ShellModel.assemble`, with the adhesion summed over the beads."""
        scale = c.adhesion / self.density
        energy = energy or order == 0
        out = super().assemble(u, replace(c, adhesion=0.0), order, apply_bc,
                               None if dc is None else replace(dc, adhesion=0.0), energy=energy)
        need = scale != 0.0 or (dc is not None and dc.adhesion != 0.0)
        if not need:
            return out
        zp = self.point_heights(u)
        if zp.min() <= 0.0:
            raise ParameterError("a bead of the shell is at z <= 0 (inside the substrate)")
        dW = wall_force_per_bead(zp) if order >= 1 else None
        d2W = wall_curvature_per_bead(zp) if order >= 2 else None
        if energy:
            Wsum = scale * float(self.weights @ wall_energy_per_bead(zp))
            out.parts["W"] += Wsum
            out.energy += Wsum
        if order == 0:
            return out
        g = self._point_gradient(scale, dW)
        if apply_bc:
            g[self.fixed] = 0.0
        out.grad = out.grad + g
        if dc is not None and dc.adhesion != 0.0:
            g2 = self._point_gradient(dc.adhesion / self.density, dW)
            if apply_bc:
                g2[self.fixed] = 0.0
            out.grad_dc = out.grad_dc + g2
        if order >= 2 and scale != 0.0:
            band = out.band
            k = scale * self.weights * d2W
            band += np.bincount(self._band_flat, weights=(k[:, None] * self._NN).ravel(),
                                minlength=band.size).reshape(band.shape)
            if apply_bc:
                diag = float(np.max(np.abs(band[HALF_BANDWIDTH]))) or 1.0
                band[self._dirichlet_mask] = 0.0
                band[HALF_BANDWIDTH, self.fixed] = diag
        return out


def bead_arclengths(x: np.ndarray, R: float) -> np.ndarray:
    """Reference arclengths ``R theta_i`` (sigma) of beads from the lowest point's direction.

    Parameters
    ----------
    x : (N, 3) array
        Bead positions of the undeformed sphere of radius R in the resting orientation
        (the site it rests on at the bottom, on the vertical axis through the centre).
    R : float
        Reference radius (sigma).
    """
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    d = x - x.mean(axis=0)
    # atan2 keeps full precision near the poles, where arccos of a cosine near 1 does not
    return R * np.arctan2(np.hypot(d[:, 0], d[:, 1]), -d[:, 2])


@dataclass(frozen=True)
class BeadSampledSetup(ShellSetup):
    """A :class:`ShellSetup` whose adhesion is summed over the beads at ``bead_s``.

    Attributes
    ----------
    bead_s : tuple of float
        Reference arclengths of the beads (sigma), e.g. :func:`bead_arclengths` of the
        discrete sphere resting on a given site.
    site : str
        Label of the resting site the arclengths come from (recorded only).
    """

    bead_s: tuple = ()
    site: str = ""

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.bead_s) == 0:
            raise ParameterError("bead_s must list the reference arclengths of the beads")

    def _bead_model_args(self) -> tuple:
        """(meridian, options, s_points, weights, density) of the bead-sampled model."""
        return (self.meridian(), ShellSetup.model(self).opt, np.asarray(self.bead_s), np.ones(len(self.bead_s)),
                self.coefficients().adhesion / self.eps)

    def model(self) -> BeadSampledModel:
        return BeadSampledModel(*self._bead_model_args())

    def record(self) -> dict:
        d = super().record()
        d.pop("bead_s", None)
        d["adhesion"] = "bead-sampled"
        d["n_beads_sampled"] = len(self.bead_s)
        return d
