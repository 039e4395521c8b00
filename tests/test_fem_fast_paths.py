"""The FEM's faster paths compute the same numbers as the general ones they replace.

The continuation is sensitive to round-off through its step control (a corrector needing
one iteration more changes every later point), so these paths are required to give the
same numbers as the reference computations here, not merely close ones: the same band
solve as scipy.linalg.solve_banded, the same gradient and tangent with or without the
energy, the same round-off floor, the same model for equal setups. A branch traced with
them passes through the equilibria that a Newton solve at fixed C_b with the reference
computations (full assembly, scipy's band solve) reaches from a neighbouring point.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import solve_banded

from fem_shell import api
from fem_shell.banded import KU, band_solve
from fem_shell.equilibrium import observe, sphere_start
from fem_shell.newton import newton
from fem_shell.problem import ShellProblem
from fem_shell.shell_setup import ShellSetup


@pytest.fixture(scope="module")
def state():
    """An adhering equilibrium (C_s = 900, C_b = 20, 40 elements) and its problem in ln C_b."""
    S = ShellSetup(N=812, Cs=900.0, Cb=20.0, n_el=40)
    P = S.problem("Cb", log=True)
    r = newton(P, sphere_start(S), math.log(S.Cb))
    # a state off equilibrium too: the residual and the tangent's geometric part are not small
    u_off = r.u + 1e-3 * np.sin(np.arange(r.u.size))
    u_off[S.model().fixed] = r.u[S.model().fixed]
    return S, P, r, u_off


def test_band_solve_is_scipys_solve_banded_bit_for_bit(state):
    S, P, r, u_off = state
    lam = math.log(S.Cb)
    for u in (r.u, u_off):
        g, J = P.residual_jacobian(u, lam)
        for rhs in (g, np.column_stack([-g, P.dres_dlam(u, lam)])):
            x = band_solve(J, rhs)
            assert x.shape == rhs.shape
            assert np.array_equal(x, solve_banded((KU, KU), J, rhs, check_finite=False))
    singular = np.zeros((2 * KU + 1, 30))
    singular[KU] = 1.0
    singular[KU, 7] = 0.0
    with pytest.raises(np.linalg.LinAlgError):
        band_solve(singular, np.ones(30))


def test_assembly_without_the_energy_has_the_same_derivatives(state):
    S, P, r, u_off = state
    lam = math.log(S.Cb)
    c, dc = P.coefficients(lam), P.dcoefficients(lam)
    models = [S.model()]
    from fem_shell.bead_adhesion import BeadSampledModel

    m = S.meridian()
    s_beads = np.linspace(0.0, m.length, 57)
    models.append(BeadSampledModel(m, S.model().opt, s_beads, np.ones(57), c.adhesion))
    for model in models:
        for u in (r.u, u_off):
            full = model.assemble(u, c, order=2, dc=dc)
            lean = model.assemble(u, c, order=2, dc=dc, energy=False)
            assert np.array_equal(full.grad, lean.grad)
            assert np.array_equal(full.band, lean.band)
            assert np.array_equal(full.grad_dc, lean.grad_dc)
            assert math.isnan(lean.energy) and lean.parts == {}
            assert np.array_equal(model.assemble(u, c, order=1).grad, model.assemble(u, c, order=1, energy=False).grad)
            # order 0 is the energy: the flag cannot switch it off
            assert model.assemble(u, c, order=0, energy=False).energy == full.energy


def test_roundoff_floor_is_eps_max_abs_times_norm(state):
    S, P, r, u_off = state
    _, J = P.residual_jacobian(u_off, math.log(S.Cb))
    for K in (J, -J):
        expect = float(np.finfo(float).eps * np.max(np.abs(K)) * np.linalg.norm(u_off))
        assert P.roundoff_floor(K, u_off) == expect
    bad = J.copy()
    bad[3, 5] = np.nan
    assert math.isnan(P.roundoff_floor(bad, u_off))


def test_equal_setups_share_one_model_and_different_ones_do_not():
    from fem_shell.imperfection import ImperfectSetup

    a, b = ShellSetup(Cb=20.0, n_el=40), ShellSetup(Cb=3.0, n_el=40)  # C_b is not a model option
    assert a.model() is b.model()
    assert ShellSetup(Cb=20.0, n_el=40, bending="classical").model() is not a.model()
    assert ShellSetup(Cb=20.0, n_el=48).model() is not a.model()
    dimpled = ImperfectSetup(Cb=20.0, n_el=40, delta=0.05, ell=0.2)
    assert dimpled.model().m is dimpled.meridian() and dimpled.model() is not a.model()


def test_sampled_meridian_is_the_p2_interpolant(state):
    S, P, r, u_off = state
    m = S.meridian()
    s, X = m.sample(u_off, per_element=8)
    xi = np.linspace(0.0, 1.0, 9)[:-1]
    N = np.stack([(1 - xi) * (1 - 2 * xi), 4 * xi * (1 - xi), xi * (2 * xi - 1)], axis=-1)
    U = u_off[m.elem_dofs].reshape(m.n_el, 3, 3)
    ref = np.einsum("pa,eaf->epf", N, U).reshape(-1, 3)
    assert np.allclose(X[:-1], ref, rtol=0.0, atol=1e-13 * np.max(np.abs(ref)))
    assert np.array_equal(X[-1], m.nodal(u_off)[-1]) and s[-1] == m.length


class _ReferenceProblem(ShellProblem):
    """The shell problem with the general computations: the full assembly (with the
    energy) and scipy's band solve."""

    def residual(self, u, lam):
        return self.model.assemble(u, self.coefficients(lam), order=1).grad

    def residual_jacobian(self, u, lam):
        a = self.model.assemble(u, self.coefficients(lam), order=2, dc=self.dcoefficients(lam))
        self._cache = (u.copy(), lam, a.grad_dc)
        return a.grad, a.band

    def roundoff_floor(self, J, u):
        return float(np.finfo(float).eps * np.max(np.abs(J)) * np.linalg.norm(u))

    def solve(self, J, rhs):
        return solve_banded((KU, KU), J, rhs, overwrite_ab=False, check_finite=False)


def test_branch_points_are_the_equilibria_of_a_reference_newton_solve():
    """Each sampled branch point against Newton at its C_b with the reference computations,
    started from the previous branch point: both converged, the same E_tot to 1e-9 of itself
    and the same H to 1e-9 R (H is a small difference of heights on this flattened
    segment; both solves stop once the Newton step is below 1e-10 ||u||)."""
    S = ShellSetup(N=812, Cs=900.0, Cb=20.0, n_el=40)
    br = api.solve_branch(S, param="Cb", stop=(12.0, 20.0), method="arclength")
    assert br.reason.startswith("Cb left") and len(br.rows) >= 4
    assert all(row["converged"] for row in br.rows)
    P = S.problem("Cb", log=True)
    ref = _ReferenceProblem(P.model, P.coefficients.__wrapped__, name="Cb")
    for i in range(1, len(br.rows), max(1, len(br.rows) // 4)):
        row = br.rows[i]
        lam = math.log(row["Cb"])
        r = newton(ref, br.states[i - 1], lam)
        assert r.converged and r.iterations >= 2  # it had to move: a different C_b
        obs = observe(S, r.u, ref.coefficients(lam), Cb=row["Cb"])
        assert abs(obs["E_tot"] - row["E_tot"]) <= 1e-9 * abs(row["E_tot"]), (i, obs["E_tot"], row["E_tot"])
        assert abs(obs["H"] - row["H"]) <= 1e-9 * S.R, (i, obs["H"], row["H"])
