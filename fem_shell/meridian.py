"""The meridian of an axisymmetric shell: P2 mesh over the reference arclength.

The shell of revolution is described by three fields on the reference arclength
``s in [0, pi R]`` of the undeformed sphere of radius ``R``, measured from the
substrate-side (bottom) pole to the top pole (Reissner kinematics):

* ``r(s)``   distance from the symmetry axis (sigma),
* ``z(s)``   height above the substrate (sigma),
* ``psi(s)`` meridian angle of the shell director, 0 at the bottom pole and pi at the
  top pole of the sphere (rad).

All three are continuous P2 fields on a scikit-fem ``MeshLine`` with
``ElementLineP2``; scikit-fem provides the mesh, the quadrature rules and the basis
values.  The global unknowns are ordered node by node along the meridian,
``u = [r_0, z_0, psi_0, r_1, z_1, psi_1, ...]`` (node 2e is the left vertex of
element e, 2e+1 its midpoint), so that every element couples nine consecutive
unknowns and the tangent is a band matrix of half-bandwidth 8: factorization and
inertia (Morse index) then cost O(n).

The reference configuration is the P2 interpolant of the sphere, and all strains are
measured from that discrete reference, so the interpolated sphere is stress free
(an exact discrete equilibrium, not only up to interpolation error).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from skfem import CellBasis, ElementLineP2, MeshLine

from adhesion_common.jit import njit

from adhesion_common.errors import ParameterError, check_positive_finite

#: unknowns per node (r, z, psi)
NFIELD = 3
#: half-bandwidth of the tangent in the node-major ordering (9 consecutive unknowns per element)
HALF_BANDWIDTH = 8
#: quadrature order (polynomial exactness) of the full rule: 4 Gauss points per element
FULL_INTORDER = 7
#: quadrature order of the reduced rule for the transverse-shear penalty: 2 Gauss points
REDUCED_INTORDER = 3


@dataclass
class Quadrature:
    """Basis values and reference geometry at the quadrature points of one rule.

    Arrays have shape (n_el, n_q) unless noted.

    Attributes
    ----------
    w : ndarray
        Quadrature weight times Jacobian, i.e. the reference arclength element ds (sigma).
    s : ndarray
        Reference arclength at the points (sigma).
    B : ndarray, shape (n_el, n_q, 6, 9)
        Maps the nine element unknowns to q = (r, r', z, z', psi, psi') at the point
        (primes: d/ds).
    r0, z0, psi0 : ndarray
        Reference (interpolated sphere) values.
    a0 : ndarray
        Reference value of ``r' cos psi + z' sin psi`` (1 up to interpolation error).
    g0 : ndarray
        Reference value of ``z' cos psi - r' sin psi`` (0 up to interpolation error).
    dpsi0 : ndarray
        Reference psi' (= 1/R exactly: psi0 = s/R is in the P2 space).
    """

    w: np.ndarray
    s: np.ndarray
    B: np.ndarray
    r0: np.ndarray
    z0: np.ndarray
    psi0: np.ndarray
    a0: np.ndarray
    g0: np.ndarray
    dpsi0: np.ndarray
    phi: np.ndarray | None = None
    dphi: np.ndarray | None = None

    @cached_property
    def cos_psi0(self) -> np.ndarray:
        """cos psi0 at the points (the reference is fixed; the energy needs it at every assembly)."""
        return np.cos(self.psi0)

    @cached_property
    def sin_psi0(self) -> np.ndarray:
        """sin psi0 at the points."""
        return np.sin(self.psi0)

    def fields(self, U: np.ndarray) -> np.ndarray:
        """q = (r, r', z, z', psi, psi') at the points, shape (6, n_el, n_q).

        Parameters
        ----------
        U : ndarray, shape (n_el, 9)
            Element unknowns (node-major: node, field).
        """
        return interpolate_fields(self.phi, self.dphi, np.ascontiguousarray(U, dtype=float))


@njit(cache=True)
def interpolate_fields(phi: np.ndarray, dphi: np.ndarray, U: np.ndarray) -> np.ndarray:
    """q[2 f] = sum_a phi[e, q, a] U[e, 3 a + f] and q[2 f + 1] the same with dphi: the
    fields (r, z, psi) and their s-derivatives at the points, shape (6, n_el, n_q).

    Compiled: the numpy form (a batched matmul and two moveaxis) costs more in call
    overhead than in arithmetic at a few hundred elements, and runs at every assembly.
    """
    n_el, n_q, n_node = phi.shape
    out = np.zeros((2 * NFIELD, n_el, n_q))
    for e in range(n_el):
        for q in range(n_q):
            for a in range(n_node):
                pa = phi[e, q, a]
                da = dphi[e, q, a]
                for f in range(NFIELD):
                    x = U[e, NFIELD * a + f]
                    out[2 * f, e, q] += pa * x
                    out[2 * f + 1, e, q] += da * x
    return out


#: poles a meridian mesh can be graded towards
GRADED_POLES = ("bottom", "top", "both")


def graded_vertices(length: float, n_el: int, grading: float, poles: str = "bottom",
                    width: float = 0.25) -> np.ndarray:
    """Vertex arclengths, refined towards the bottom pole (or the top, or both) when ``grading`` > 1.

    A node density proportional to ``1 + (grading - 1) * exp(-x / width)``, with ``x = s / L``
    the fraction of the meridian from the refined pole (``poles="both"``: the sum of the
    two poles' terms, the vertices mirror-symmetric about the equator to the last bit),
    puts up to ``grading`` times more elements near the refined pole(s) without changing
    the element count: the substrate side, where contact and the bending strip live
    (bottom, the default), or the poles of a point-loaded shell (both).

    Parameters
    ----------
    length : float
        Meridian length (sigma).
    n_el : int
        Number of elements.
    grading : float
        Element density at a refined pole over that far from it (>= 1 refines; 1 uniform).
    poles : str
        ``"bottom"`` (s = 0), ``"top"`` (s = length) or ``"both"``.
    width : float
        Decay length of the refinement as a fraction of the meridian, in (0, 1].
    """
    if poles not in GRADED_POLES:
        raise ParameterError(f"poles must be one of {', '.join(GRADED_POLES)}, got {poles!r}")
    if not (0.0 < width <= 1.0):
        raise ParameterError(f"width must lie in (0, 1], got {width!r}")
    if grading == 1.0:
        return np.linspace(0.0, length, n_el + 1)
    x = np.linspace(0.0, 1.0, 4001)
    if poles == "both":
        dens = 1.0 + (grading - 1.0) * (np.exp(-x / width) + np.exp(-(1.0 - x) / width))
    else:
        dens = 1.0 + (grading - 1.0) * np.exp(-x / width)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(x))])
    cdf /= cdf[-1]
    t = np.interp(np.linspace(0.0, 1.0, n_el + 1), cdf, x)
    t[0], t[-1] = 0.0, 1.0
    if poles == "both":
        t = 0.5 * (t + (1.0 - t[::-1]))
    elif poles == "top":
        t = 1.0 - t[::-1]
    return t * length


class Meridian:
    """P2 discretization of the meridian of a sphere of radius ``R``.

    Parameters
    ----------
    R : float
        Radius of the reference sphere (sigma).
    n_el : int
        Number of P2 elements along the meridian (>= 4).
    grading : float, optional
        Ratio of element density at the refined pole(s) to that far away (1 = uniform).
    poles : str, optional
        Which pole(s) the mesh is refined towards: ``"bottom"`` (default), ``"top"``, ``"both"``.
    width : float, optional
        Decay length of the refinement as a fraction of the meridian (:func:`graded_vertices`).

    Attributes
    ----------
    n_nodes : int
        2 n_el + 1 nodes (vertices and midpoints), ordered by arclength.
    ndof : int
        3 n_nodes unknowns.
    s_nodes : ndarray
        Reference arclength of the nodes (sigma).
    full, reduced : Quadrature
        4-point rule for membrane, bending, adhesion and loads; 2-point (reduced) rule
        for the transverse-shear penalty.
    """

    def __init__(self, R: float, n_el: int = 200, grading: float = 1.0, poles: str = "bottom",
                 width: float = 0.25) -> None:
        self.R = check_positive_finite("R", R)
        if int(n_el) != n_el or n_el < 4:
            raise ParameterError(f"n_el must be an integer >= 4, got {n_el!r}")
        self.n_el = int(n_el)
        self.grading = check_positive_finite("grading", grading)
        self.length = np.pi * self.R
        self.graded_poles, self.grading_width = poles, float(width)
        self.mesh = MeshLine(graded_vertices(self.length, self.n_el, self.grading, poles, width))
        self.n_nodes = 2 * self.n_el + 1
        self.ndof = NFIELD * self.n_nodes
        # node-major ordering: element e owns nodes 2e (left), 2e+1 (mid), 2e+2 (right);
        # scikit-fem's local P2 functions are (left vertex, right vertex, midpoint)
        self._local_perm = np.array([0, 2, 1])
        xv = self.mesh.p[0]
        t = self.mesh.t
        if not np.all(xv[t[1]] > xv[t[0]]) or not np.all(np.diff(xv[t[0]]) > 0):
            raise RuntimeError("MeshLine elements are expected in ascending order")
        self.s_nodes = np.empty(self.n_nodes)
        self.s_nodes[0::2] = xv
        self.s_nodes[1::2] = 0.5 * (xv[:-1] + xv[1:])
        self.elem_dofs = (6 * np.arange(self.n_el))[:, None] + np.arange(9)[None, :]
        self.full = self._quadrature(FULL_INTORDER)
        self.reduced = self._quadrature(REDUCED_INTORDER)
        self._band_index = self._make_band_index()

    # ------------------------------------------------------------------ geometry
    def reference_nodal(self) -> np.ndarray:
        """Nodal (r, z, psi) of the reference sphere, bottom pole at z = 0, shape (n_nodes, 3)."""
        t = self.s_nodes / self.R
        X = np.empty((self.n_nodes, 3))
        X[:, 0] = self.R * np.sin(t)
        X[:, 1] = self.R * (1.0 - np.cos(t))
        X[:, 2] = t
        # the poles are exactly on the axis (sin(pi) is not exactly 0 in floating point)
        X[0, 0] = X[-1, 0] = 0.0
        return X

    def reference_state(self, bottom_height: float = 0.0) -> np.ndarray:
        """Unknown vector of the reference sphere with its bottom pole at ``bottom_height``."""
        X = self.reference_nodal()
        X[:, 1] += bottom_height
        return X.ravel()

    def _quadrature(self, intorder: int) -> Quadrature:
        basis = CellBasis(self.mesh, ElementLineP2(), intorder=intorder)
        perm = self._local_perm
        phi = np.stack([np.asarray(basis.basis[i][0]) for i in perm], axis=-1)       # (e, q, 3)
        dphi = np.stack([basis.basis[i][0].grad[0] for i in perm], axis=-1)    # (e, q, 3)
        n_el, n_q = phi.shape[:2]
        B = np.zeros((n_el, n_q, 6, 9))
        for f in range(NFIELD):
            B[:, :, 2 * f, f::3] = phi
            B[:, :, 2 * f + 1, f::3] = dphi
        X = self.reference_nodal().ravel()
        U = X[self.elem_dofs]
        # same arithmetic as Quadrature.fields, so the reference state is stress free to the bit
        tmp = Quadrature(*([None] * 9), phi=phi, dphi=dphi)
        q = tmp.fields(U)
        r0, dr0, z0, dz0, psi0, dpsi0 = q
        s = np.asarray(basis.global_coordinates())[0]
        return Quadrature(
            phi=np.ascontiguousarray(phi),
            dphi=np.ascontiguousarray(dphi),
            w=np.asarray(basis.dx),
            s=s,
            B=B,
            r0=r0,
            z0=z0,
            psi0=psi0,
            a0=dr0 * np.cos(psi0) + dz0 * np.sin(psi0),
            g0=dz0 * np.cos(psi0) - dr0 * np.sin(psi0),
            dpsi0=dpsi0,
        )

    # ------------------------------------------------------------------ dofs
    def dof(self, node: int, field: int) -> int:
        """Global index of ``field`` (0 r, 1 z, 2 psi) at ``node`` (negative counts from the top)."""
        return NFIELD * (node % self.n_nodes) + field

    def nodal(self, u: np.ndarray) -> np.ndarray:
        """View of ``u`` as (n_nodes, 3) nodal (r, z, psi)."""
        return np.asarray(u).reshape(self.n_nodes, NFIELD)

    def pole_dofs(self) -> list[int]:
        """Unknowns fixed by symmetry: r = 0 and psi = 0 / pi at both poles."""
        return [self.dof(0, 0), self.dof(0, 2), self.dof(-1, 0), self.dof(-1, 2)]

    # ------------------------------------------------------------------ band assembly
    def _make_band_index(self) -> np.ndarray:
        """Flat index into a (17, ndof) band array for every element-matrix entry.

        Entry (i, j) of the matrix lives at band[8 + i - j, j] (LAPACK general band
        storage with 8 sub- and super-diagonals).
        """
        a = np.arange(9)
        rows = HALF_BANDWIDTH + a[:, None] - a[None, :]          # (9, 9)
        cols = self.elem_dofs[:, None, :] + 0 * a[None, :, None]  # (e, 9, 9): column = dof b
        flat = rows[None, :, :] * self.ndof + cols
        return flat.ravel()

    def assemble_band(self, Ke: np.ndarray) -> np.ndarray:
        """Sum element matrices (n_el, 9, 9) into a (17, ndof) band array."""
        nb = 2 * HALF_BANDWIDTH + 1
        band = np.bincount(self._band_index, weights=Ke.ravel(), minlength=nb * self.ndof)
        return band.reshape(nb, self.ndof)

    def assemble_vector(self, ge: np.ndarray) -> np.ndarray:
        """Sum element vectors (n_el, 9) into a global vector."""
        return np.bincount(self.elem_dofs.ravel(), weights=ge.ravel(), minlength=self.ndof)

    # ------------------------------------------------------------------ sampling
    def sample(self, u: np.ndarray, per_element: int = 4) -> tuple[np.ndarray, np.ndarray]:
        """Evaluate (r, z, psi) at ``per_element`` + 1 points per element.

        Returns
        -------
        s : ndarray, shape (m,)
            Reference arclength of the samples (sigma), ascending, both poles included.
        X : ndarray, shape (m, 3)
            (r, z, psi) at the samples.
        """
        xi = np.linspace(0.0, 1.0, per_element + 1)[:-1]
        # Lagrange P2 on [0,1] with nodes 0, 1/2, 1 in node order (left, mid, right)
        N = np.stack([(1 - xi) * (1 - 2 * xi), 4 * xi * (1 - xi), xi * (2 * xi - 1)], axis=-1)
        U = np.asarray(u)[self.elem_dofs].reshape(self.n_el, 3, NFIELD)  # (e, node, field)
        # (p, a) @ (e, a, f): a batched product; einsum's generic loop costs ~20x here
        X = np.matmul(N, U).reshape(-1, NFIELD)
        xv = self.mesh.p[0]
        s = (xv[:-1, None] + (xv[1:] - xv[:-1])[:, None] * xi[None, :]).ravel()
        X = np.vstack([X, self.nodal(u)[-1]])
        s = np.concatenate([s, [self.length]])
        return s, X
