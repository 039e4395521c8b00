"""Hessian eigenvalues, zero modes and the two protocols of docs/model.md."""
import numpy as np
import pytest

from discrete.energy import ElasticConstants, ShellEnergy
from discrete.mesh import geodesic_shell, initial_positions
from discrete.minimize import minimize
from discrete.relax import relax
from discrete.stability import check_stability, lowest_eigenpairs, zero_modes

from conftest import perturbed


def test_zero_modes_are_exact(mesh92):
    e = ShellEnergy(mesh92, ElasticConstants(150, 2))
    r = minimize(e, initial_positions(mesh92))
    H = e.hessian(r.x.ravel())
    U = zero_modes(r.x)
    assert np.allclose(U.T @ U, np.eye(3))
    assert np.abs(H @ U).max() < 1e-4 * abs(H).max()


def test_lowest_eigenvalues_match_dense_solver(mesh92):
    """ARPACK on the deflated Hessian agrees with a dense eigensolver on the complement
    of the zero modes, at an indefinite equilibrium (the pole-balanced saddle of N = 92 at
    (900, 3); the zero modes are eigenvectors only at an equilibrium)."""
    e = ShellEnergy(mesh92, ElasticConstants(900, 3))
    x = minimize(e, initial_positions(mesh92), gtol=1e-9).x.ravel()
    H = e.hessian(x)
    w, v, morse = lowest_eigenpairs(H, x, k=4)
    U = zero_modes(x)
    Q = np.linalg.qr(np.hstack([U, np.random.default_rng(0).standard_normal((x.size, x.size - 3))]))[0][:, 3:]
    wd = np.linalg.eigvalsh(Q.T @ H.toarray() @ Q)
    assert w[0] < 0
    assert w == pytest.approx(wd[:4], rel=1e-6, abs=1e-6)
    assert morse == np.sum(wd < -1e-4)
    assert np.abs(U.T @ v).max() < 1e-6


def test_pole_balanced_saddle_and_true_minimum():
    """N = 92 at (C_s, C_b) = (900, 3): from the symmetric start the minimizer stays on the
    five-fold pole, which is a saddle; the true-minimum protocol rolls off it to a stable,
    lower state, and both say which they are."""
    a = relax(N=92, Cs=900, Cb=3, protocol="pole-balanced")
    b = relax(N=92, Cs=900, Cb=3, protocol="true-minimum")
    ra, rb = a.as_dict(), b.as_dict()
    assert ra["converged"] and rb["converged"]
    assert ra["min_eigenvalue"] < 0 and ra["stable"] is False
    assert rb["min_eigenvalue"] > -rb["eig_tol"] and rb["stable"] is True
    assert rb["E_tot"] < ra["E_tot"]
    assert rb["escapes"] >= 1
    # the shell has tipped: the originally lowest bead is no longer under the centre
    xa, xb = a.x, b.x
    tilt = lambda x: np.degrees(np.arccos(-(x[0] - x.mean(0))[2] / np.linalg.norm(x[0] - x.mean(0))))
    assert tilt(xa) < 1e-3 and tilt(xb) > 5


def test_stable_state_is_stable_under_both_protocols(mesh92):
    """N = 92 at (150, 9) resting on a six-fold vertex: the minimizer reaches a local
    minimum (on the five-fold pole the same point is a saddle), so true-minimum has
    nothing to escape."""
    a = relax(N=92, Cs=150, Cb=9, rest_on="six-fold", protocol="pole-balanced").as_dict()
    b = relax(N=92, Cs=150, Cb=9, rest_on="six-fold", protocol="true-minimum").as_dict()
    assert a["converged"] and b["converged"]
    assert a["stable"] is True and a["min_eigenvalue"] > 0
    assert b["stable"] is True and b["escapes"] == 0
    assert b["E_tot"] == pytest.approx(a["E_tot"], rel=1e-12)
