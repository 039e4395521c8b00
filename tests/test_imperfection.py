"""The FEM with a pole dimple in its reference shape (fem_shell.imperfection) and the
five-fold dimple of the free lattice (studies.imperfection)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from adhesion_common.errors import ParameterError
from fem_shell.api import solve_equilibrium, sphere_start
from fem_shell.energy import Coefficients
from fem_shell.imperfection import ImperfectMeridian, ImperfectSetup, dimple_radius
from fem_shell.meridian import Meridian
from fem_shell.shell_setup import ShellSetup

R = 0.75


def test_dimple_radius_derivative_matches_finite_differences():
    t = np.linspace(0.0, math.pi, 41)
    for poles in ("both", "bottom"):
        rho, drho = dimple_radius(t, R, 0.01, 0.12, poles)
        k = 1e-6
        fd = (dimple_radius(t + k, R, 0.01, 0.12, poles)[0] - dimple_radius(t - k, R, 0.01, 0.12, poles)[0]) / (2 * k)
        assert np.allclose(drho, fd, rtol=1e-6, atol=1e-9)
        assert rho[0] == pytest.approx(R - 0.01)
        assert rho[-1] == pytest.approx(R - 0.01 if poles == "both" else R, abs=1e-12)


def test_zero_depth_is_the_perfect_meridian():
    a, b = Meridian(R, 30, 3.0), ImperfectMeridian(R, 30, 3.0, delta=0.0, ell=0.1)
    assert np.allclose(a.reference_nodal(), b.reference_nodal(), rtol=0, atol=1e-14)
    for q in ("r0", "z0", "psi0", "a0", "g0", "dpsi0"):
        assert np.allclose(getattr(a.full, q), getattr(b.full, q), rtol=0, atol=1e-12), q


def test_the_imperfect_reference_is_stress_free_and_lower_at_the_poles():
    for bending in ("zero-spontaneous", "classical"):
        S = ImperfectSetup(N=92, Cs=150.0, Cb=9.0, n_el=40, delta=0.02, ell=0.1, bending=bending)
        m, model = S.meridian(), S.model()
        c = S.coefficients()
        u = m.reference_state(0.0)
        g = model.assemble(u, Coefficients(Yh=c.Yh, kappa=c.kappa, kappa_bar=c.kappa_bar), order=1).grad
        # scale: the gradient of the perfect model at the same (dimpled) state
        perfect = ShellSetup(N=92, Cs=150.0, Cb=9.0, n_el=40, bending=bending).model()
        g_p = perfect.assemble(u, Coefficients(Yh=c.Yh, kappa=c.kappa, kappa_bar=c.kappa_bar), order=1).grad
        assert np.linalg.norm(g) < 1e-9 * np.linalg.norm(g_p)
    X = m.nodal(u)
    assert X[0, 1] == pytest.approx(0.02) and X[-1, 1] == pytest.approx(2 * R_of(92) - 0.02)


def R_of(N: int) -> float:
    return ShellSetup(N=N).R


def test_imperfect_energy_gradient_and_tangent_match_finite_differences():
    S = ImperfectSetup(N=92, Cs=150.0, Cb=9.0, n_el=24, delta=0.015, ell=0.08)
    model, c = S.model(), S.coefficients()
    u = sphere_start(S).copy()
    s = S.meridian().s_nodes
    u[1::3] += 0.01 * np.cos(s / S.R) ** 2
    u[2::3] += 0.02 * np.sin(2 * s / S.R)
    rng = np.random.default_rng(1)
    v = rng.standard_normal(len(u)) * 1e-3
    v[model.fixed] = 0.0
    a = model.assemble(u, c)
    h = 1e-6
    fd = (model.energy(u + h * v, c) - model.energy(u - h * v, c)) / (2 * h)
    assert float(a.grad @ v) == pytest.approx(fd, rel=1e-6)
    h = 1e-5
    fdg = (model.assemble(u + h * v, c, order=1).grad - model.assemble(u - h * v, c, order=1).grad) / (2 * h)
    n = len(u)
    Kv = np.zeros(n)
    for d in range(-8, 9):
        j = np.arange(max(0, -d), min(n, n - d))
        Kv[j + d] += a.band[8 + d][j] * v[j]
    assert np.linalg.norm(Kv - fdg) <= 1e-6 * np.linalg.norm(fdg)


def test_a_vanishing_dimple_recovers_the_perfect_shell_linearly():
    """H of the adhering shell tends to the perfect shell's as delta -> 0, with a linear
    first-order change (halving delta halves the change)."""
    base = dict(N=92, Cs=150.0, Cb=9.0, n_el=40)
    H0 = solve_equilibrium(ShellSetup(**base)).observables["H"]
    dH = [solve_equilibrium(ImperfectSetup(**base, delta=d, ell=0.1)).observables["H"] - H0
          for d in (2e-4, 1e-4)]
    assert abs(dH[1]) < 0.6 * abs(dH[0])
    assert dH[0] / dH[1] == pytest.approx(2.0, rel=0.05)
    # the dimple at both poles shortens the pole-to-pole distance: H grows
    assert dH[0] > 0


def test_imperfection_rejects_bad_input():
    with pytest.raises(ParameterError, match="poles"):
        ImperfectMeridian(R, 10, delta=0.01, poles="top")
    with pytest.raises(ParameterError, match="delta"):
        ImperfectMeridian(R, 10, delta=R)
    with pytest.raises(ParameterError, match="ell"):
        ImperfectMeridian(R, 10, delta=0.01, ell=0.0)
