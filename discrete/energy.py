"""Energy of the bead-spring shell (docs/model.md) and its analytic gradient.

Plain numpy reference implementation: pure functions of the positions ``x``
((N, 3) array, sigma) and the parameters. Energies are in eps, gradients in
eps/sigma. The compiled kernels of :mod:`discrete.kernels` must reproduce these
numbers; tests compare the two.

* stretching ``E_s = sum_n (C_s/2) ((L_n - l_n)/l_n)^2`` over bonds,
* bending ``E_b = C_b sum_{hinges} (1 - n_alpha . n_beta)`` with outward unit
  normals of the two triangles sharing an edge (no spontaneous curvature),
* adhesion ``W = sum_i w(z_i)`` with the 12-3 wall potential w of
  :mod:`adhesion_common.potential`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adhesion_common.errors import check_positive_finite
from adhesion_common.potential import wall_energy_per_bead, wall_force_per_bead

from .mesh import ShellMesh


@dataclass(frozen=True)
class ElasticConstants:
    """Spring constant ``Cs`` and bending constant ``Cb`` (eps), validated finite and > 0."""

    Cs: float
    Cb: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "Cs", check_positive_finite("Cs", self.Cs))
        object.__setattr__(self, "Cb", check_positive_finite("Cb", self.Cb))


def _accumulate(n: int, idx: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Sum rows of ``vec`` (m, 3) into an (n, 3) array at row indices ``idx`` (m,)."""
    out = np.empty((n, 3))
    for c in range(3):
        out[:, c] = np.bincount(idx, weights=vec[:, c], minlength=n)
    return out


# ---------------------------------------------------------------- stretching
def bond_strains(x: np.ndarray, edges: np.ndarray, rest_lengths: np.ndarray) -> np.ndarray:
    """Relative extension (L - l)/l of every bond (dimensionless)."""
    L = np.linalg.norm(x[edges[:, 1]] - x[edges[:, 0]], axis=1)
    return (L - rest_lengths) / rest_lengths


def stretching_energy(x: np.ndarray, edges: np.ndarray, rest_lengths: np.ndarray, Cs: float) -> float:
    """E_s (eps) of positions ``x`` (N, 3) for bonds ``edges`` (E, 2) of natural lengths (E,)."""
    s = bond_strains(x, edges, rest_lengths)
    return 0.5 * Cs * float(s @ s)


def stretching_gradient(x: np.ndarray, edges: np.ndarray, rest_lengths: np.ndarray, Cs: float) -> np.ndarray:
    """dE_s/dx (N, 3), eps/sigma."""
    d = x[edges[:, 1]] - x[edges[:, 0]]
    L = np.linalg.norm(d, axis=1)
    coef = Cs * (L - rest_lengths) / (rest_lengths**2 * L)
    f = d * coef[:, None]
    n = len(x)
    return _accumulate(n, edges[:, 1], f) - _accumulate(n, edges[:, 0], f)


# ---------------------------------------------------------------- bending
def face_normals(x: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit outward normals (F, 3) and twice the areas (F,) of the triangles."""
    a = np.cross(x[faces[:, 1]] - x[faces[:, 0]], x[faces[:, 2]] - x[faces[:, 0]])
    norm = np.linalg.norm(a, axis=1)
    return a / norm[:, None], norm


def hinge_bending_energies(x: np.ndarray, faces: np.ndarray, hinges: np.ndarray, Cb: float) -> np.ndarray:
    """Bending energy C_b (1 - n_alpha . n_beta) of every hinge (E,), eps."""
    n, _ = face_normals(x, faces)
    return Cb * (1.0 - np.einsum("ij,ij->i", n[hinges[:, 0]], n[hinges[:, 1]]))


def bending_energy(x: np.ndarray, faces: np.ndarray, hinges: np.ndarray, Cb: float) -> float:
    """E_b (eps) over all pairs of faces sharing an edge."""
    return float(hinge_bending_energies(x, faces, hinges, Cb).sum())


def bending_gradient(x: np.ndarray, faces: np.ndarray, hinges: np.ndarray, Cb: float) -> np.ndarray:
    """dE_b/dx (N, 3), eps/sigma.

    With a = (x1 - x0) x (x2 - x0) and n = a/|a|, dE/da = (I - n n^T) dE/dn / |a|,
    and dE/dn_alpha = -C_b * (sum of the neighbouring normals n_beta).
    """
    n, norm = face_normals(x, faces)
    nf = len(faces)
    g_n = -Cb * (_accumulate(nf, hinges[:, 0], n[hinges[:, 1]]) + _accumulate(nf, hinges[:, 1], n[hinges[:, 0]]))
    q = (g_n - np.einsum("ij,ij->i", n, g_n)[:, None] * n) / norm[:, None]
    e1 = x[faces[:, 1]] - x[faces[:, 0]]
    e2 = x[faces[:, 2]] - x[faces[:, 0]]
    g1 = np.cross(e2, q)
    g2 = np.cross(q, e1)
    nv = len(x)
    return (_accumulate(nv, faces[:, 1], g1) + _accumulate(nv, faces[:, 2], g2)
            - _accumulate(nv, faces[:, 0], g1 + g2))


# ---------------------------------------------------------------- adhesion
def adhesion_energy(x: np.ndarray) -> float:
    """W (eps): the 12-3 wall potential summed over beads; +inf if a bead is at z <= 0."""
    return float(np.sum(wall_energy_per_bead(x[:, 2])))


def adhesion_gradient(x: np.ndarray) -> np.ndarray:
    """dW/dx (N, 3), eps/sigma (only z components are non-zero)."""
    g = np.zeros_like(x)
    g[:, 2] = wall_force_per_bead(x[:, 2])
    return g


# ---------------------------------------------------------------- total
@dataclass(frozen=True)
class EnergyTerms:
    """The energy components of one configuration (eps)."""

    E_s: float
    E_b: float
    W: float

    @property
    def E_tot(self) -> float:
        return self.E_s + self.E_b + self.W


def energy_terms(x: np.ndarray, mesh: ShellMesh, constants: ElasticConstants) -> EnergyTerms:
    """E_s, E_b and W of positions ``x`` on ``mesh``."""
    return EnergyTerms(
        E_s=stretching_energy(x, mesh.edges, mesh.rest_lengths, constants.Cs),
        E_b=bending_energy(x, mesh.faces, mesh.hinges, constants.Cb),
        W=adhesion_energy(x),
    )


def total_energy(x: np.ndarray, mesh: ShellMesh, constants: ElasticConstants) -> float:
    """E_tot = E_s + E_b + W (eps)."""
    return energy_terms(x, mesh, constants).E_tot


def total_gradient(x: np.ndarray, mesh: ShellMesh, constants: ElasticConstants) -> np.ndarray:
    """dE_tot/dx (N, 3), eps/sigma."""
    return (stretching_gradient(x, mesh.edges, mesh.rest_lengths, constants.Cs)
            + bending_gradient(x, mesh.faces, mesh.hinges, constants.Cb)
            + adhesion_gradient(x))


def total_energy_and_gradient(x: np.ndarray, mesh: ShellMesh, constants: ElasticConstants) -> tuple[float, np.ndarray]:
    """E_tot (eps) and its gradient (N, 3) (eps/sigma), numpy reference."""
    if np.any(x[:, 2] <= 0.0):
        return np.inf, np.zeros_like(x)
    return total_energy(x, mesh, constants), total_gradient(x, mesh, constants)


# ---------------------------------------------------------------- energy object
class ShellEnergy:
    """E_tot of one shell as a function of the flat coordinate vector, for the solvers.

    Bundles the mesh, the elastic constants and a backend, so that minimizers see only
    ``value_and_gradient(xf)`` of a flat (3N,) array. ``backend="numpy"`` is the plain
    reference above; ``backend="numba"`` uses the compiled kernels of
    :mod:`discrete.kernels` (same numbers to round-off, tested).

    Parameters
    ----------
    mesh : ShellMesh
    constants : ElasticConstants
    backend : {"numpy", "numba", "auto"}
        "auto" takes the compiled kernels when they are available.
    """

    def __init__(self, mesh: ShellMesh, constants: ElasticConstants, backend: str = "auto") -> None:
        self.mesh = mesh
        self.constants = constants
        self.evaluations = 0
        self._kernel = None
        if backend not in ("numpy", "numba", "auto"):
            from adhesion_common.errors import ParameterError

            raise ParameterError(f"backend must be one of numpy, numba, auto; got {backend!r}")
        if backend in ("numba", "auto"):
            try:
                from .kernels import make_kernel
            except ImportError:
                if backend == "numba":
                    raise
            else:
                self._kernel = make_kernel(mesh, constants)
        self.backend = "numba" if self._kernel is not None else "numpy"

    @property
    def kernel(self):
        """The compiled :class:`discrete.kernels.ShellKernel`, or None on the numpy backend."""
        return self._kernel

    @property
    def n_beads(self) -> int:
        return self.mesh.N

    def value_and_gradient(self, xf: np.ndarray) -> tuple[float, np.ndarray]:
        """E_tot (eps) and gradient (3N,) (eps/sigma) at flat positions ``xf`` (3N,).

        Returns ``(inf, zeros)`` when a bead is at z <= 0, so that line searches back off.
        """
        self.evaluations += 1
        if self._kernel is not None:
            return self._kernel.value_and_gradient(xf)
        E, g = total_energy_and_gradient(xf.reshape(-1, 3), self.mesh, self.constants)
        return E, g.ravel()

    def terms(self, x: np.ndarray) -> EnergyTerms:
        """E_s, E_b, W at positions ``x`` (N, 3) (numpy reference)."""
        return energy_terms(np.asarray(x).reshape(-1, 3), self.mesh, self.constants)

    def hessian(self, xf: np.ndarray):
        """Sparse Hessian (3N, 3N) of E_tot (eps/sigma^2): analytic when the compiled
        kernels provide it, else by finite differences of the gradient (graph coloring)."""
        if self._kernel is not None and hasattr(self._kernel, "hessian"):
            return self._kernel.hessian(xf)
        from .hessian_fd import finite_difference_hessian

        return finite_difference_hessian(self, xf)
