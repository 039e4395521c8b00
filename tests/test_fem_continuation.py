"""Continuation driver on a small problem with a known fold diagram."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fem_shell.continuation import continuation


class CubicProblem:
    """R = (u0^3 - u0 - lam, u1 - 0.3 u0^2): folds at u0 = +-1/sqrt(3), lam = -+2/(3 sqrt 3).

    Energy E = u0^4/4 - u0^2/2 - lam u0 + (u1 - 0.3 u0^2)^2/2 has the same critical
    points; Morse index 1 on the middle segment.
    """

    name = "lam"
    u_scale = np.ones(2)

    def residual(self, u, lam):
        return np.array([u[0] ** 3 - u[0] - lam - 0.6 * u[0] * (u[1] - 0.3 * u[0] ** 2),
                         u[1] - 0.3 * u[0] ** 2])

    def jac(self, u, lam):
        a = u[1] - 0.3 * u[0] ** 2
        return np.array([[3 * u[0] ** 2 - 1 - 0.6 * a + 0.36 * u[0] ** 2, -0.6 * u[0]],
                         [-0.6 * u[0], 1.0]])

    def residual_jacobian(self, u, lam):
        return self.residual(u, lam), self.jac(u, lam)

    def dres_dlam(self, u, lam):
        return np.array([-1.0, 0.0])

    def solve(self, J, rhs):
        return np.linalg.solve(J, rhs)

    def morse(self, J):
        return int(np.sum(np.linalg.eigvalsh(J) < 0))

    def max_step(self, u, du):
        return 1.0

    def residual_scale(self, u, lam):
        return 1.0

    def energy(self, u, lam):
        return u[0] ** 4 / 4 - u[0] ** 2 / 2 - lam * u[0] + (u[1] - 0.3 * u[0] ** 2) ** 2 / 2


def test_arclength_passes_both_folds_and_locates_them():
    P = CubicProblem()
    br = continuation(P, np.array([1.5, 0.6]), 1.5 ** 3 - 1.5, lam_stop=(-2.0, 2.0), ds=0.05,
                      ds_max=0.2, direction=-1.0)
    lam_fold = 2 / (3 * math.sqrt(3))
    assert len(br.folds) == 2
    found = sorted(f.lam for f in br.folds)
    assert found[0] == pytest.approx(-lam_fold, abs=1e-10)
    assert found[1] == pytest.approx(lam_fold, abs=1e-10)
    for f in br.folds:
        assert abs(abs(f.u[0]) - 1 / math.sqrt(3)) < 1e-4
    # stability labels: index 0 on the outer segments, 1 on the middle one
    for p in br.points:
        if p.fold:
            continue
        expected = 1 if abs(p.u[0]) < 1 / math.sqrt(3) - 1e-3 else 0
        if abs(abs(p.u[0]) - 1 / math.sqrt(3)) > 1e-3:
            assert p.morse_index == expected
    assert all(p.converged for p in br.points)


def test_natural_continuation_stops_at_the_fold():
    P = CubicProblem()
    br = continuation(P, np.array([1.5, 0.6]), 1.5 ** 3 - 1.5, lam_stop=(-2.0, 2.0), ds=0.05,
                      method="natural", direction=-1.0, ds_min=1e-4)
    assert "fold" in br.reason
    lam_fold = 2 / (3 * math.sqrt(3))
    assert br.points[-1].lam == pytest.approx(-lam_fold, abs=2e-3)
    assert min(p.lam for p in br.points) >= -lam_fold - 1e-12


def test_shell_continuation_in_adhesion_strength_and_cs():
    """Stronger adhesion flattens more; a softer shell (lower C_s) flattens more."""
    from fem_shell import api
    from fem_shell.shell_setup import ShellSetup

    S = ShellSetup(N=812, Cs=300.0, Cb=10.0, n_el=60)
    br = api.solve_branch(S, param="eps", stop=(1.0, 2.0), method="natural", direction=1.0, ds=0.1)
    assert all(r["converged"] for r in br.rows) and len(br.rows) > 3
    eps, H = br.column("eps"), br.column("H")
    assert np.all(np.diff(eps) > 0) and np.all(np.diff(H) > 0)
    br = api.solve_branch(S, param="Cs", stop=(150.0, 300.0), method="arclength", direction=-1.0)
    Cs, H = br.column("Cs"), br.column("H")
    order = np.argsort(Cs)
    assert np.all(np.diff(H[order]) < 0)


# ------------------------------------------------------------------ non-finite stops
class _Poisoned(CubicProblem):
    """The cubic problem whose residual (or tangent, or scale) is NaN/inf where asked."""

    def __init__(self, bad_residual=lambda u: False, bad_tangent=lambda u: False, scale=1.0):
        self.bad_residual, self.bad_tangent, self.scale = bad_residual, bad_tangent, scale

    def residual(self, u, lam):
        r = super().residual(u, lam)
        return r * np.nan if self.bad_residual(u) else r

    def jac(self, u, lam):
        J = super().jac(u, lam)
        return J * np.inf if self.bad_tangent(u) else J

    def residual_scale(self, u, lam):
        return self.scale


@pytest.mark.parametrize("problem", [
    _Poisoned(bad_residual=lambda u: True),
    _Poisoned(bad_tangent=lambda u: True),
    _Poisoned(scale=np.inf),      # an infinite tolerance must not pass for convergence
    _Poisoned(scale=np.nan),
], ids=["residual", "tangent", "inf-scale", "nan-scale"])
def test_newton_stops_at_once_on_non_finite(problem):
    from fem_shell.newton import newton

    r = newton(problem, np.array([1.5, 0.6]), 0.3, raise_on_failure=False)
    assert not r.converged
    assert r.stop_reason == "non_finite" and "non-finite" in r.reason
    assert r.iterations == 0


def test_newton_stop_reason_codes():
    from fem_shell.newton import newton

    P = CubicProblem()
    r = newton(P, np.array([1.5, 0.6]), 1.5 ** 3 - 1.5 + 0.1, raise_on_failure=False)
    assert r.converged and r.stop_reason in ("residual_tol", "roundoff_floor")
    r = newton(P, np.array([1.5, 0.6]), 1.0, maxiter=1, raise_on_failure=False)
    assert not r.converged and r.stop_reason == "max_iterations"
