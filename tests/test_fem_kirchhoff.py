"""Second discretization (Kirchhoff-Love, cubic Hermite) against the Reissner P2 shell."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fem_shell import api
from fem_shell.energy import Coefficients
from fem_shell.kirchhoff import KirchhoffShell
from fem_shell.meridian import HALF_BANDWIDTH
from fem_shell.banded import band_solve
from fem_shell.newton import newton
from fem_shell.shell_setup import ShellSetup

NU = 1.0 / 3.0

# the Kirchhoff-Love referee generates its pointwise derivatives with sympy (optional dependency)
pytest.importorskip("sympy")


@pytest.mark.parametrize("bending", ["classical", "zero-spontaneous"])
def test_kl_tangent_sphere_and_8_pi_kappa(bending):
    c = Coefficients(Yh=50.0, kappa=1.0, kappa_bar=-0.6, adhesion=80.0)
    S = KirchhoffShell(0.75, 8, c, bending=bending)
    rng = np.random.default_rng(0)
    u0 = S.reference_state(1.2)
    u = u0 + 0.01 * rng.standard_normal(S.ndof)
    u[S.fixed] = u0[S.fixed]
    _, g, J = S.assemble(u, 2)
    free = np.setdiff1d(np.arange(S.ndof), S.fixed)
    h = 1e-6
    K = np.zeros((S.ndof, S.ndof))
    for j in range(S.ndof):
        for i in range(max(0, j - HALF_BANDWIDTH), min(S.ndof, j + HALF_BANDWIDTH + 1)):
            K[i, j] = J[HALF_BANDWIDTH + i - j, j]
    for i in free[::3]:
        e = np.zeros(S.ndof)
        e[i] = h
        assert (S.energy(u + e) - S.energy(u - e)) / (2 * h) == pytest.approx(g[i], rel=1e-6, abs=1e-7 * np.abs(g).max())
        col = (S.residual(u + e) - S.residual(u - e)) / (2 * h)
        assert np.max(np.abs(col[free] - K[free, i])) <= 1e-7 * np.abs(K).max()
    S0 = KirchhoffShell(0.75, 20, Coefficients(Yh=50.0, kappa=1.0, kappa_bar=-0.6), bending=bending,
                        fix_bottom_z=True)
    E0, g0, _ = S0.assemble(S0.reference_state(), 2)
    assert np.max(np.abs(g0)) < 1e-12 * 50.0
    assert E0 == pytest.approx(8 * math.pi if bending == "zero-spontaneous" else 0.0, rel=1e-8, abs=1e-20)


def test_kl_and_reissner_pole_stiffness_agree():
    h = 0.01
    kappa = h * h / (12 * (1 - NU * NU))
    c = Coefficients(Yh=1.0, kappa=kappa, kappa_bar=-kappa * (1 - NU))
    S = KirchhoffShell(1.0, 400, c, fix_bottom_z=True)
    _, _, J = S.assemble(S.reference_state(), 2)
    f = np.zeros(S.ndof)
    top_z = 4 * (S.nv - 1) + 2
    f[top_z] = -1.0
    k_kl = 2.0 / -band_solve(J, f)[top_z]
    from fem_shell.energy import ShellModel, ShellModelOptions
    from fem_shell.meridian import Meridian

    m = Meridian(1.0, 400)
    model = ShellModel(m, ShellModelOptions(bending="classical", fix_bottom_z=True))
    a = model.assemble(m.reference_state(), c, 2)
    f = np.zeros(m.ndof)
    f[m.dof(-1, 1)] = -1.0
    k_r = 2.0 / -band_solve(a.band, f)[m.dof(-1, 1)]
    assert k_kl == pytest.approx(k_r, rel=2e-4)


def test_kl_and_reissner_adhering_states_converge_to_each_other():
    """|H_Reissner(alpha) - H_KL| = O(1/alpha): the penalty reaches the Kirchhoff limit."""
    for Cb in (50.0, 3.0):
        diffs = []
        for alpha in (100.0, 1000.0):
            S = ShellSetup(N=812, Cs=900.0, Cb=Cb, n_el=300, grading=3.0, shear_penalty=alpha)
            eq = api.reach_buckled(S) if Cb < 10 else api.solve_equilibrium(S)
            X = S.meridian().nodal(eq.u)[0::2]
            U = np.column_stack([X[:, 0], np.cos(X[:, 2]), X[:, 1], np.sin(X[:, 2])])
            U[0, 0] = U[-1, 0] = U[0, 3] = U[-1, 3] = 0.0
            KS = KirchhoffShell(S.R, 300, S.coefficients(), bending=S.bending, grading=3.0)
            r = newton(KS, U.ravel(), 0.0)
            H_kl = 2 * S.R - KS.pole_distance(r.u)
            diffs.append(abs(eq.observables["H"] / H_kl - 1))
        assert diffs[0] < 2e-4
        assert diffs[1] < diffs[0] / 5
