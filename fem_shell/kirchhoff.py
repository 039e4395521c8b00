"""Second discretization for verification: Kirchhoff-Love meridian on cubic Hermite elements.

Only (r, z) are unknowns, C1 cubic Hermite (scikit-fem ``ElementLineHermite``), with
nodal values and s-derivatives ``(r, r', z, z')`` per vertex; the meridian angle is
``psi = atan2(z', r')`` and the Kirchhoff constraint holds exactly (no shear penalty).
Strains (reference lengths, measured from the Hermite-interpolated sphere)::

    e_s = |x'| - |x0'|,   e_p = r / r0 - 1,
    b_s = psi' - psi0',   psi' = (r' z'' - z' r'') / |x'|^2,   b_p = (sin psi - sin psi0) / r0

and the same energy densities, bending models and adhesion as :mod:`fem_shell.energy`.
The pointwise gradient and Hessian in q = (r, r', r'', z, z', z'') are generated once
with sympy and evaluated vectorized.  It shares nothing with the Reissner code except
the wall potential, so agreement between the two is a genuine check.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from skfem import CellBasis, ElementLineHermite, MeshLine

from adhesion_common.errors import ParameterError
from adhesion_common.mapping import POISSON_RATIO
from adhesion_common.potential import wall_curvature_per_bead, wall_energy_per_bead, wall_force_per_bead

from .banded import band_solve, morse_index
from .energy import Coefficients
from .meridian import HALF_BANDWIDTH, graded_vertices

TWO_PI = 2.0 * math.pi


@lru_cache(maxsize=2)
def _pointwise(zero_spontaneous: bool):
    """Lambdified density, gradient (6) and Hessian (6x6) of the non-adhesive energy."""
    import sympy as sp

    r, rp, rpp, z, zp, zpp = sp.symbols("r rp rpp z zp zpp", real=True)
    r0, l0, dpsi0, spsi0, cpsi0, psi0 = sp.symbols("r0 l0 dpsi0 spsi0 cpsi0 psi0", real=True)
    Cm, nu, kap, kb, Rr = sp.symbols("Cm nu kap kb Rr", real=True)
    lam = sp.sqrt(rp ** 2 + zp ** 2)
    sn = zp / lam
    es = lam - l0
    ep = r / r0 - 1
    dpsi = (rp * zpp - zp * rpp) / lam ** 2
    bs = dpsi - dpsi0
    bp = (sn - spsi0) / r0
    A = 2 * sp.pi * r0
    f = A * Cm / 2 * (es ** 2 + 2 * nu * es * ep + ep ** 2)
    if zero_spontaneous:
        psi = sp.atan2(zp, rp)
        f += A * kap / 2 * (bs + bp) ** 2 + (4 * sp.pi * kap / Rr) * (sn - psi * cpsi0)
    else:
        f += A * (kap / 2 * (bs + bp) ** 2 + kb * bs * bp)
    q = [r, rp, rpp, z, zp, zpp]
    g = [sp.diff(f, v) for v in q]
    H = [[sp.diff(gi, v) for v in q] for gi in g]
    args = q + [r0, l0, dpsi0, spsi0, cpsi0, psi0, Cm, nu, kap, kb, Rr]
    return (sp.lambdify(args, f, "numpy"), sp.lambdify(args, g, "numpy"), sp.lambdify(args, H, "numpy"))


class KirchhoffShell:
    """Kirchhoff-Love shell of revolution on ``n_el`` cubic Hermite elements.

    Implements the :class:`fem_shell.newton.Problem` interface for a fixed set of
    coefficients (``lam`` is unused), so :func:`fem_shell.newton.newton` solves it.
    Unknowns: ``u[4 v + k]``, k = 0 r, 1 r', 2 z, 3 z' at vertex v.
    """

    name = "lam"

    def __init__(self, R: float, n_el: int, c: Coefficients, bending: str = "classical", nu: float = POISSON_RATIO,
                 grading: float = 1.0, fix_bottom_z: bool = False) -> None:
        if bending not in ("classical", "zero-spontaneous"):
            raise ParameterError(f"bending must be classical or zero-spontaneous, got {bending!r}")
        self.R, self.n_el, self.c, self.bending, self.nu = R, n_el, c, bending, nu
        self.mesh = MeshLine(graded_vertices(math.pi * R, n_el, grading))
        basis = CellBasis(self.mesh, ElementLineHermite(), intorder=7)
        self.w = np.asarray(basis.dx)
        self.s = np.asarray(basis.global_coordinates())[0]
        ne, nq = self.w.shape
        B = np.zeros((ne, nq, 6, 8))
        for i in range(4):
            bf = basis.basis[i][0]
            a, t = divmod(i, 2)  # vertex a of the element, t = 0 value / 1 derivative dof
            for f in range(2):
                col = 4 * a + 2 * f + t
                B[:, :, 3 * f, col] = np.asarray(bf)
                B[:, :, 3 * f + 1, col] = bf.grad[0]
                B[:, :, 3 * f + 2, col] = bf.hess[0][0]
        self.B = B
        self.nv = n_el + 1
        self.ndof = 4 * self.nv
        self.elem_dofs = (4 * np.arange(n_el))[:, None] + np.arange(8)[None, :]
        self.vx = self.mesh.p[0]
        ref = self.reference_state()
        q = self.fields(ref)
        self.r0 = q[0]
        self.l0 = np.hypot(q[1], q[4])
        self.psi0 = np.arctan2(q[4], q[1])
        self.dpsi0 = (q[1] * q[5] - q[4] * q[2]) / self.l0 ** 2
        self.spsi0 = q[4] / self.l0
        self.cpsi0 = q[1] / self.l0
        fixed = [0, 3, 4 * (self.nv - 1), 4 * (self.nv - 1) + 3]  # r = 0, z' = 0 at both poles
        if fix_bottom_z:
            fixed.append(2)
        self.fixed = np.array(sorted(fixed))
        self.u_scale = np.where(np.arange(self.ndof) % 2 == 0, R, 1.0)

    def reference_state(self, bottom_height: float = 0.0) -> np.ndarray:
        t = self.vx / self.R
        U = np.column_stack([self.R * np.sin(t), np.cos(t), self.R * (1 - np.cos(t)) + bottom_height, np.sin(t)])
        U[0, 0] = U[-1, 0] = 0.0
        U[0, 3] = U[-1, 3] = 0.0
        return U.ravel()

    def fields(self, u: np.ndarray) -> np.ndarray:
        U = np.asarray(u)[self.elem_dofs]
        return np.moveaxis((self.B @ U[:, None, :, None])[..., 0], 2, 0)

    def _args(self, q):
        c = self.c
        Cm = c.Yh / (1 - self.nu ** 2)
        return list(q) + [self.r0, self.l0, self.dpsi0, self.spsi0, self.cpsi0, self.psi0, Cm, self.nu,
                          c.kappa, c.kappa_bar, self.R]

    def assemble(self, u: np.ndarray, order: int = 2):
        f, gf, Hf = _pointwise(self.bending == "zero-spontaneous")
        q = self.fields(u)
        args = self._args(q)
        shape = self.w.shape
        e = np.broadcast_to(f(*args), shape) * self.w
        E = float(e.sum())
        zq = q[3]
        if self.c.adhesion:
            if zq.min() <= 0:
                raise ParameterError("a point of the shell is at z <= 0")
            E += float(np.sum(TWO_PI * self.r0 * self.c.adhesion * wall_energy_per_bead(zq) * self.w))
        if self.bending == "zero-spontaneous":
            E -= 8 * math.pi * self.c.kappa
        if order == 0:
            return E, None, None
        G = np.stack([np.broadcast_to(x, shape) for x in gf(*args)])
        if self.c.adhesion:
            G[3] = G[3] + TWO_PI * self.r0 * self.c.adhesion * wall_force_per_bead(zq)
        Gw = np.moveaxis(G * self.w, 0, 2)[:, :, None, :]
        ge = np.sum(Gw @ self.B, axis=1)[:, 0, :]
        g = np.bincount(self.elem_dofs.ravel(), weights=ge.ravel(), minlength=self.ndof)
        g[self.fixed] = 0.0
        if order == 1:
            return E, g, None
        H = np.array([[np.broadcast_to(x, shape) for x in row] for row in Hf(*args)])
        if self.c.adhesion:
            H[3, 3] = H[3, 3] + TWO_PI * self.r0 * self.c.adhesion * wall_curvature_per_bead(zq)
        Hw = np.moveaxis(H * self.w, (0, 1), (2, 3))
        Ke = np.sum(np.swapaxes(self.B, 2, 3) @ Hw @ self.B, axis=1)  # (e, 8, 8)
        band = np.zeros((2 * HALF_BANDWIDTH + 1, self.ndof))
        a = np.arange(8)
        rows = HALF_BANDWIDTH + a[:, None] - a[None, :]
        cols = self.elem_dofs[:, None, :] + 0 * a[None, :, None]
        np.add.at(band, (np.broadcast_to(rows, Ke.shape), cols), Ke)
        scale = float(np.max(np.abs(band[HALF_BANDWIDTH])))
        for j in self.fixed:
            band[:, j] = 0.0
            for k in range(max(0, j - HALF_BANDWIDTH), min(self.ndof, j + HALF_BANDWIDTH + 1)):
                band[HALF_BANDWIDTH + j - k, k] = 0.0
            band[HALF_BANDWIDTH, j] = scale
        return E, g, band

    # Problem interface (lam unused: fixed coefficients)
    def energy(self, u, lam=0.0):
        return self.assemble(u, 0)[0]

    def residual(self, u, lam=0.0):
        return self.assemble(u, 1)[1]

    def residual_jacobian(self, u, lam=0.0):
        _, g, J = self.assemble(u, 2)
        return g, J

    def dres_dlam(self, u, lam=0.0):
        return np.zeros(self.ndof)

    def solve(self, J, rhs):
        return band_solve(J, rhs)

    def shift(self, J, mu):
        Js = J.copy()
        Js[HALF_BANDWIDTH] += mu
        return Js

    def morse(self, J):
        return morse_index(J)

    def max_step(self, u, du):
        if not self.c.adhesion:
            return 1.0
        z, dz = self.fields(u)[3].ravel(), self.fields(du)[3].ravel()
        down = dz < 0
        if not np.any(down):
            return 1.0
        return float(min(1.0, np.min(0.8 * z[down] / -dz[down])))

    def residual_scale(self, u, lam=0.0):
        c = self.c
        char = (abs(c.Yh) * self.R ** 2 + abs(c.kappa) + abs(c.adhesion) * self.R ** 2) / self.R
        return max(float(np.linalg.norm(self.residual(u))), 1e-3 * char)

    def roundoff_floor(self, J, u):
        return float(np.finfo(float).eps * np.max(np.abs(J)) * np.linalg.norm(u))

    def pole_distance(self, u) -> float:
        U = np.asarray(u).reshape(self.nv, 4)
        return float(U[-1, 2] - U[0, 2])
