"""Core checks of the axisymmetric shell FEM: exact sphere, tangent, Newton, Reissner."""
from __future__ import annotations

import math

import numpy as np
import pytest

from adhesion_common.potential import Z_MIN
from fem_shell.energy import Coefficients, ShellModel, ShellModelOptions
from fem_shell.meridian import Meridian
from fem_shell.banded import band_solve, morse_index
from fem_shell.newton import newton
from fem_shell.shell_setup import ShellSetup
from tests.conftest import assert_fem_derivatives

NU = 1.0 / 3.0


def plate_constants(Yh: float, h: float, nu: float = NU) -> tuple[float, float]:
    """kappa and kappa_bar of a homogeneous plate of thickness h (docs/fem.md)."""
    kappa = Yh * h * h / (12.0 * (1.0 - nu * nu))
    return kappa, -kappa * (1.0 - nu)


@pytest.mark.parametrize("bending", ["classical", "zero-spontaneous"])
def test_sphere_is_exact_equilibrium(bending):
    m = Meridian(0.75, 60)
    model = ShellModel(m, ShellModelOptions(bending=bending, fix_bottom_z=True))
    kappa, kbar = plate_constants(100.0, 0.05)
    a = model.assemble(m.reference_state(), Coefficients(Yh=100.0, kappa=kappa, kappa_bar=kbar), 2)
    # round-off level relative to a force scale of the constants
    force_scale = 100.0 * 0.75 + kappa / 0.75
    assert np.max(np.abs(a.grad)) <= 1e-13 * force_scale
    assert a.parts["E_s"] == 0.0 and a.parts["E_shear"] == 0.0
    assert morse_index(a.band) == 0


def test_zero_spontaneous_sphere_bending_energy_is_8_pi_kappa():
    m = Meridian(0.75, 60)
    model = ShellModel(m, ShellModelOptions(bending="zero-spontaneous", fix_bottom_z=True))
    c = Coefficients(Yh=10.0, kappa=2.5, kappa_bar=-1.0)
    parts = model.assemble(m.reference_state(), c, 0).parts
    assert parts["E_b"] == pytest.approx(8 * math.pi * 2.5, rel=1e-10)
    # the Gaussian term is the topological constant 4 pi kappa_bar, reported apart
    assert parts["E_gauss_const"] == pytest.approx(4 * math.pi * -1.0, rel=1e-14)


def _direct_zero_spontaneous(m: Meridian, u: np.ndarray, kappa: float) -> float:
    """int kappa/2 (psi' + sin psi / r0)^2 dA with the exact r0 (the definition)."""
    Q = m.full
    q = Q.fields(u[m.elem_dofs])
    r0 = m.R * np.sin(Q.s / m.R)
    ks = q[5]
    kp = np.sin(q[4]) / r0
    return float(np.sum(0.5 * kappa * (ks + kp) ** 2 * 2 * math.pi * r0 * Q.w))


def test_zero_spontaneous_identity_matches_definition_and_converges():
    """The integrated-by-parts form equals the definition up to a vanishing error."""
    errs = []
    for n_el in (20, 40, 80):
        m = Meridian(1.0, n_el)
        model = ShellModel(m, ShellModelOptions(bending="zero-spontaneous", fix_bottom_z=True))
        u = m.reference_state()
        X = m.nodal(u)
        t = m.s_nodes / m.R
        X[:, 2] = t + 0.3 * np.sin(2 * t) * np.sin(t) ** 2   # smooth, keeps psi(0)=0, psi(pi R)=pi
        Eb = model.assemble(u, Coefficients(kappa=1.0), 0).parts["E_b"]
        errs.append(abs(Eb - _direct_zero_spontaneous(m, u, 1.0)) / abs(Eb))
    assert errs[-1] < 1e-4
    assert errs[1] < errs[0] and errs[2] < errs[1]


@pytest.mark.parametrize("bending", ["classical", "zero-spontaneous"])
def test_tangent_and_gradient_match_finite_differences(bending):
    m = Meridian(0.75, 12)
    # every term at once, including the rigid top plate (its penalty is active on the top)
    model = ShellModel(m, ShellModelOptions(bending=bending, plate_height=Z_MIN + 1.45))
    c = Coefficients(Yh=50.0, kappa=1.0, kappa_bar=-0.6, adhesion=80.0, pressure=0.3,
                     force_top=0.2, force_bottom=0.1, plate_stiffness=30.0)
    rng = np.random.default_rng(3)
    u0 = m.reference_state(Z_MIN)
    u = u0 + 0.01 * rng.standard_normal(m.ndof)
    u[model.fixed] = u0[model.fixed]
    assert model.assemble(u, c, 0).parts["E_ext"] != 0.0
    assert_fem_derivatives(model, u, c)


def test_newton_converges_quadratically_with_adhesion():
    S = ShellSetup(N=812, Cs=300.0, Cb=20.0, n_el=60)
    P = S.problem("Cb", log=False)
    res = newton(P, S.meridian().reference_state(Z_MIN), 20.0)
    assert res.converged
    assert P.model.min_height(res.u) > 0
    e = np.array(res.history)
    floor = P.roundoff_floor(res.J, res.u)
    # iterates in the asymptotic range: below 10 % of the start, above 100x round-off
    k = [i for i in range(1, len(e) - 1) if e[i] < 0.1 * e[0] and e[i + 1] > 100 * floor
         and e[i - 1] > e[i]]
    assert len(k) >= 1, f"no asymptotic iterations to judge: {e}"
    for i in k:
        order = math.log(e[i + 1] / e[i]) / math.log(e[i] / e[i - 1])
        assert order > 1.8, f"convergence order {order:.2f} at iterate {i}: {e}"


def reissner_stiffness_ratio(h_over_R: float, n_el: int, shear_penalty: float = 100.0) -> float:
    """Numerical linear pole stiffness over Reissner's 4 Y h^2 / (R sqrt(3 (1 - nu^2)))."""
    R, Yh = 1.0, 1.0
    h = h_over_R * R
    kappa, kbar = plate_constants(Yh, h)
    m = Meridian(R, n_el)
    model = ShellModel(m, ShellModelOptions(bending="classical", fix_bottom_z=True,
                                            shear_penalty=shear_penalty))
    a = model.assemble(m.reference_state(), Coefficients(Yh=Yh, kappa=kappa, kappa_bar=kbar), 2)
    f = np.zeros(m.ndof)
    f[m.dof(-1, 1)] = -1.0  # unit pinching force; the bottom pole is held
    du = band_solve(a.band, f)
    delta = -du[m.dof(-1, 1)] / 2.0  # equal and opposite forces shorten by 2 delta
    k_reissner = 4.0 * Yh * h / (R * math.sqrt(3.0 * (1.0 - NU * NU)))
    return (1.0 / delta) / k_reissner


def test_reissner_point_load_stiffness():
    r01 = reissner_stiffness_ratio(0.01, 400)
    r02 = reissner_stiffness_ratio(0.02, 400)
    r005 = reissner_stiffness_ratio(0.005, 800)
    assert abs(r01 - 1) < 0.02
    assert abs(r005 - 1) < abs(r01 - 1) < abs(r02 - 1)


def test_shear_penalty_independence():
    """Results change by O(1/penalty): the Kirchhoff limit is reached."""
    ref = reissner_stiffness_ratio(0.01, 200, shear_penalty=1e4)
    d1 = abs(reissner_stiffness_ratio(0.01, 200, shear_penalty=10.0) - ref)
    d2 = abs(reissner_stiffness_ratio(0.01, 200, shear_penalty=100.0) - ref)
    assert d2 < 2e-3
    assert d2 < 0.3 * d1


def test_step_fraction_keeps_every_point_above_the_wall():
    # the line search's fraction-to-boundary rule: no trial point at or below z = 0, and
    # at least one point (node or quadrature point) loses exactly 80 % of its height;
    # against the same rule written with numpy on the interpolated fields
    S = ShellSetup(N=272, Cs=300.0, Cb=10.0, n_el=24)
    P = S.problem("Cb", log=True)
    m = S.meridian()
    u = m.reference_state(Z_MIN)
    rng = np.random.default_rng(5)
    for _ in range(5):
        du = rng.normal(size=u.shape) * P.u_scale * 0.05
        a = P.max_step(u, du)
        zq = m.full.fields(u[m.elem_dofs])[2].ravel()
        dzq = m.full.fields(du[m.elem_dofs])[2].ravel()
        z = np.concatenate([zq, m.nodal(u)[:, 1]])
        dz = np.concatenate([dzq, m.nodal(du)[:, 1]])
        down = dz < 0
        assert a == min(1.0, float(np.min(0.8 * z[down] / -dz[down])))
        zt = np.concatenate([m.full.fields((u + a * du)[m.elem_dofs])[2].ravel(), m.nodal(u + a * du)[:, 1]])
        assert zt.min() > 0.0
    assert P.max_step(u, np.abs(rng.normal(size=u.shape))) == 1.0   # nothing moves down
