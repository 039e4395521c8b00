"""The bending prestress of the reference sphere, and energies that switch terms off.

The springs' natural lengths make the reference sphere free of stretching, but not of
bending forces: the normal-normal energy of docs/model.md has no reference curvature, and its
gradient at the geodesic sphere does not vanish. By symmetry it is radial at the twelve
five-fold vertices (``2.52 C_b`` per vertex, inward, at N = 812; ``4.30 C_b`` at N = 272)
and small at six-fold vertices far from them. Without adhesion the shell therefore
relaxes to a shape in which every five-fold vertex sits a little inside the sphere (a
dimple of depth ~ C_b / C_s in units of L0): the discrete model carries a built-in
imperfection at its disclinations, which the continuum sphere does not have.

:class:`ModifiedShellEnergy` wraps a :class:`~discrete.energy.ShellEnergy` for
diagnostics of the model comparison:

* ``adhesion=False`` removes the wall (the free shell);
* ``cancel_prestress=True`` adds the dead load that cancels the bending force of the
  reference sphere, ``E' = E - g_b(x_ref) . (x - x_ref)``, so the reference sphere is an
  exact equilibrium of the elastic energy, as in the continuum. The load sums to zero
  (translation invariance) and has no torque about the centre (rotation invariance), so
  the wrapped energy keeps the translational zero modes; it is not invariant under
  finite rotations, so it is a diagnostic for the pole-balanced states, not a model.
"""
from __future__ import annotations

import numpy as np

from .energy import ShellEnergy, bending_energy, bending_gradient, stretching_energy, stretching_gradient
from .mesh import ShellMesh


def reference_bending_force(mesh: ShellMesh, x_ref: np.ndarray, Cb: float) -> np.ndarray:
    """Gradient of E_b (eps/sigma) at the reference positions ``x_ref`` (N, 3).

    Zero for a continuum sphere; non-zero for the geodesic lattice (largest at the
    five-fold vertices, where it points outward: the bending energy pulls them inward).
    """
    return bending_gradient(np.asarray(x_ref, dtype=float).reshape(-1, 3), mesh.faces, mesh.hinges, Cb)


class ModifiedShellEnergy:
    """E_tot of a shell with the wall and/or the reference bending prestress switched off.

    Parameters
    ----------
    base : ShellEnergy
        The full energy (its compiled kernel does the work).
    x_ref : (N, 3) array
        Reference (undeformed) positions, in the orientation of the run.
    adhesion : bool
        Keep the wall potential.
    cancel_prestress : bool
        Add the dead load cancelling the reference sphere's bending force.
    """

    def __init__(self, base: ShellEnergy, x_ref: np.ndarray, adhesion: bool = True,
                 cancel_prestress: bool = False) -> None:
        self.base = base
        self.mesh = base.mesh
        self.constants = base.constants
        self.adhesion = bool(adhesion)
        self.cancel_prestress = bool(cancel_prestress)
        x_ref = np.asarray(x_ref, dtype=float).reshape(-1, 3)
        self.x_ref = x_ref
        self._g0 = (reference_bending_force(self.mesh, x_ref, base.constants.Cb).ravel()
                    if cancel_prestress else None)
        self.evaluations = 0

    @property
    def backend(self) -> str:
        return self.base.backend

    def value_and_gradient(self, xf: np.ndarray) -> tuple[float, np.ndarray]:
        """Energy (eps) and gradient (3N,) (eps/sigma) at flat positions ``xf``."""
        self.evaluations += 1
        x = xf.reshape(-1, 3)
        if self.adhesion:
            E, g = self.base.value_and_gradient(xf)
            if not np.isfinite(E):
                return E, g
            g = np.array(g, dtype=float)
        else:
            m, c = self.mesh, self.constants
            E = (stretching_energy(x, m.edges, m.rest_lengths, c.Cs) + bending_energy(x, m.faces, m.hinges, c.Cb))
            g = (stretching_gradient(x, m.edges, m.rest_lengths, c.Cs)
                 + bending_gradient(x, m.faces, m.hinges, c.Cb)).ravel()
        if self._g0 is not None:
            E -= float(self._g0 @ (xf - self.x_ref.ravel()))
            g = g - self._g0
        return float(E), g

    def hessian(self, xf: np.ndarray):
        """Sparse Hessian (the dead load is linear: it adds nothing); wall included only
        when ``adhesion`` (the wall part is diagonal in z)."""
        H = self.base.hessian(xf)
        if not self.adhesion:
            import scipy.sparse as sp

            from adhesion_common.potential import wall_curvature_per_bead

            d = np.zeros(len(xf))
            d[2::3] = wall_curvature_per_bead(xf.reshape(-1, 3)[:, 2])
            H = H - sp.diags(d)
        return H

