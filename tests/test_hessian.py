"""The analytic sparse Hessian equals finite differences; the eigen routine excludes the zero modes."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from discrete.energy import ElasticConstants, ShellEnergy
from discrete.hessian import lowest_eigenvalues, zero_mode_basis
from discrete.hessian_fd import finite_difference_hessian
from discrete.kernels import make_kernel
from discrete.mesh import geodesic_shell, initial_positions


def perturbed(N: int, scale: float, seed: int) -> np.ndarray:
    mesh = geodesic_shell(N)
    rng = np.random.default_rng(seed)
    return (initial_positions(mesh) + rng.normal(scale=scale * mesh.L0, size=(N, 3))).ravel()


@pytest.mark.parametrize("N,Cs,Cb", [(32, 150.0, 2.0), (92, 900.0, 3.0), (272, 100.0, 50.0)])
def test_hessian_matches_colored_finite_differences(N: int, Cs: float, Cb: float) -> None:
    mesh = geodesic_shell(N)
    c = ElasticConstants(Cs, Cb)
    x = perturbed(N, 0.2, N)
    H = make_kernel(mesh, c).hessian(x)
    H_fd = finite_difference_hessian(ShellEnergy(mesh, c, backend="numpy"), x)
    scale = abs(H_fd).max()
    # central differences with h = 1e-5 L0: truncation ~ h^2 |E'''|, round-off ~ eps |g| / h
    assert abs(H - H_fd).max() <= 1e-6 * scale
    # same sparsity structure (no coupling missed, none invented)
    assert H.nnz == H_fd.nnz
    assert abs(H - H.T).max() <= 1e-12 * scale


@pytest.mark.parametrize("N", [92, 812])
def test_hessian_vector_product_matches_gradient_difference(N: int) -> None:
    # independent of the colouring: H v against (g(x + h v) - g(x - h v)) / 2h, random v
    mesh = geodesic_shell(N)
    c = ElasticConstants(150.0, 2.0)
    kern = make_kernel(mesh, c)
    x = perturbed(N, 0.2, 7)
    H = kern.hessian(x)
    rng = np.random.default_rng(1)
    for _ in range(3):
        v = rng.standard_normal(3 * N)
        h = 1e-6 * mesh.L0
        _, gp = kern.value_and_gradient(x + h * v)
        _, gm = kern.value_and_gradient(x - h * v)
        fd = (gp - gm) / (2 * h)
        Hv = H @ v
        assert np.max(np.abs(Hv - fd)) <= 1e-6 * np.max(np.abs(Hv))


def test_hessian_separate_terms_by_constants() -> None:
    # the Hessian is linear in (Cs, Cb) plus the wall: H(2Cs, Cb) - H(Cs, Cb) = H_s(Cs)
    mesh = geodesic_shell(92)
    x = perturbed(92, 0.2, 3)
    H1 = make_kernel(mesh, ElasticConstants(100.0, 5.0)).hessian(x)
    H2 = make_kernel(mesh, ElasticConstants(200.0, 5.0)).hessian(x)
    H3 = make_kernel(mesh, ElasticConstants(100.0, 10.0)).hessian(x)
    Hs = H2 - H1
    Hb = H3 - H1
    Hw = H1 - Hs - Hb
    # the wall part is diagonal and only in zz
    Hw = Hw.tocoo()
    big = np.abs(Hw.data) > 1e-9 * abs(H1).max()
    assert np.all(Hw.row[big] == Hw.col[big]) and np.all(Hw.row[big] % 3 == 2)
    # stretching and bending are invariant under all rigid motions: H t = 0 for a translation
    for a in range(3):
        t = np.zeros(3 * 92)
        t[a::3] = 1.0
        assert np.max(np.abs(Hs @ t)) <= 1e-9 * abs(Hs).max()
        assert np.max(np.abs(Hb @ t)) <= 1e-9 * abs(Hb).max()


def test_hessian_zero_modes_translation_exact() -> None:
    mesh = geodesic_shell(272)
    kern = make_kernel(mesh, ElasticConstants(300.0, 3.0))
    x = perturbed(272, 0.2, 11)
    H = kern.hessian(x)
    U = zero_mode_basis(x)
    assert np.allclose(U.T @ U, np.eye(3), atol=1e-12)
    # x and y translations are exact null vectors everywhere (the wall sees only z)
    assert np.max(np.abs(H @ U[:, :2])) <= 1e-9 * abs(H).max()


def test_hessian_reuses_pattern_and_returns_fresh_data() -> None:
    mesh = geodesic_shell(92)
    kern = make_kernel(mesh, ElasticConstants(150.0, 2.0))
    x = perturbed(92, 0.1, 0)
    H1 = kern.hessian(x)
    H2 = kern.hessian(x + 1e-3)
    assert np.shares_memory(H1.indices, H2.indices) and np.shares_memory(H1.indptr, H2.indptr)
    assert H1.data is not H2.data and not np.array_equal(H1.data, H2.data)
    assert isinstance(H1, sp.csr_matrix) and H1.has_sorted_indices


@pytest.mark.parametrize("N,Cs,Cb", [(92, 150.0, 2.0), (272, 900.0, 3.0)])
def test_lowest_eigenvalues_match_dense(N: int, Cs: float, Cb: float) -> None:
    mesh = geodesic_shell(N)
    kern = make_kernel(mesh, ElasticConstants(Cs, Cb))
    x = perturbed(N, 0.1, 2)  # far from equilibrium: many negative eigenvalues
    H = kern.hessian(x)
    U = zero_mode_basis(x)
    P = np.eye(3 * N) - U @ U.T
    # dense reference on the complement of the (approximate) zero modes
    w_all = np.linalg.eigvalsh(P @ H.toarray() @ P)
    # drop the 3 eigenvalues that belong to the zero-mode directions (P U = 0)
    Q = np.linalg.eigh(P @ H.toarray() @ P)[1]
    in_span = np.linalg.norm(U.T @ Q, axis=0) > 0.5
    w_ref = np.sort(w_all[~in_span])
    w, v = lowest_eigenvalues(H, x, k=6)
    assert w.shape == (6,) and v.shape == (3 * N, 6)
    np.testing.assert_allclose(w, w_ref[:6], rtol=1e-6, atol=1e-8 * abs(w_ref).max())
    # eigenvectors are orthogonal to the zero modes and satisfy P H P v = w v
    assert np.max(np.abs(U.T @ v)) <= 1e-8
    R = P @ (H @ v) - v * w
    assert np.max(np.abs(R)) <= 1e-6 * abs(w_ref).max()


def test_lowest_eigenvalues_at_pole_balanced_equilibrium() -> None:
    # At an equilibrium all three zero modes are exact; the routine must skip them and
    # still see small negative eigenvalues: the stiff N = 92 shell balanced on its pole
    # is a saddle with a degenerate pair of rolling modes (about -0.027 eps/sigma^2).
    import scipy.linalg as sl

    from discrete.minimize import minimize

    mesh = geodesic_shell(92)
    e = ShellEnergy(mesh, ElasticConstants(1000.0, 1000.0))
    res = minimize(e, initial_positions(mesh), method="lbfgs")
    assert res.converged
    H = e.hessian(res.x.ravel())
    dense = np.linalg.eigvalsh(H.toarray())
    # full spectrum: the three zero modes sit at |w| < 1e-6 between the rolling pair and
    # the vertical bounce mode
    assert np.sum(np.abs(dense) < 1e-6) == 3
    Q = sl.null_space(zero_mode_basis(res.x).T)
    ref = np.linalg.eigvalsh(Q.T @ H.toarray() @ Q)
    w, v = lowest_eigenvalues(H, res.x, k=4)
    np.testing.assert_allclose(w, ref[:4], rtol=1e-6)
    assert w[0] < -1e-3 and abs(w[1] - w[0]) < 1e-4 * abs(w[0]) and w[2] > 1.0


def test_factor_shifted_inertia_and_reused_ordering() -> None:
    from discrete.hessian import factor_shifted

    mesh = geodesic_shell(92)
    kern = make_kernel(mesh, ElasticConstants(150.0, 2.0))
    x = perturbed(92, 0.1, 5)
    H = kern.hessian(x)
    w = np.linalg.eigvalsh(H.toarray())
    rng = np.random.default_rng(0)
    b = rng.standard_normal(3 * 92)
    f1 = None
    for shift in (0.3, 5.0, 1e3):
        f = factor_shifted(H, shift, order=None if f1 is None else f1.order)
        f1 = f1 or f
        assert f.n_negative == int(np.sum(w + shift < 0))
        y = f.solve(b)
        assert np.max(np.abs(H @ y + shift * y - b)) <= 1e-8 * np.max(np.abs(b)) * max(1.0, abs(w).max())
    # later matrices of the same pattern reuse the first ordering (passed back or remembered)
    assert f.prepermuted
    assert factor_shifted(H, 0.3).prepermuted


def _complement_spectrum(H, x) -> np.ndarray:
    import scipy.linalg as sl

    Q = sl.null_space(zero_mode_basis(x).T)
    return np.linalg.eigvalsh(Q.T @ H.toarray() @ Q)


@pytest.mark.parametrize("Cs,Cb", [(150.0, 9.0), (900.0, 3.0), (1000.0, 1000.0)])
def test_one_factorization_verdict_equals_ladder_and_dense(Cs: float, Cb: float) -> None:
    """At equilibria (stable and pole-balanced saddles) the verdict from one factorization
    of H + eig_tol I gives the inertia and the same lowest eigenpairs as the shift ladder
    (a factorization below the spectrum) and as a dense solver."""
    from discrete.hessian import bottom_spectrum
    from discrete.minimize import minimize

    mesh = geodesic_shell(92)
    e = ShellEnergy(mesh, ElasticConstants(Cs, Cb))
    res = minimize(e, initial_positions(mesh), method="lbfgs", gtol=1e-9)
    assert res.converged
    x = res.x.ravel()
    H = e.hessian(x)
    ref = _complement_spectrum(H, x)
    b = bottom_spectrum(H, x, k=4, eig_tol=1e-4)
    w_ladder, _ = lowest_eigenvalues(H, x, k=len(b.eigenvalues))
    assert b.factorizations == 1 and b.path == "one-factorization"
    assert b.n_negative == int(np.sum(ref < -1e-4))
    np.testing.assert_allclose(b.eigenvalues, ref[:len(b.eigenvalues)], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(b.eigenvalues, w_ladder, rtol=1e-6, atol=1e-9)
    # eigenvectors: orthogonal to the zero modes, residual of the complement problem small
    U = zero_mode_basis(x)
    v = b.eigenvectors
    assert np.abs(U.T @ v).max() < 1e-8
    R = (H @ v) - U @ (U.T @ (H @ v)) - v * b.eigenvalues
    assert np.abs(R).max() <= 1e-5 * max(1.0, abs(ref).max())
    # a warm start from these vectors reaches the same eigenvalues
    b2 = bottom_spectrum(H, x, k=4, eig_tol=1e-4, v0=v)
    np.testing.assert_allclose(b2.eigenvalues, b.eigenvalues, rtol=1e-8, atol=1e-10)


def test_verdict_falls_back_when_negative_eigenvalues_lie_far_below() -> None:
    """Far from equilibrium the negative eigenvalues spread over decades, so the ones nearest
    to -eig_tol need not include the lowest; the inertia check notices and the shift ladder
    gives the true lowest eigenvalues (compared with a dense solver)."""
    from discrete.hessian import bottom_spectrum

    N = 92
    mesh = geodesic_shell(N)
    kern = make_kernel(mesh, ElasticConstants(150.0, 2.0))
    x = perturbed(N, 0.1, 2)
    H = kern.hessian(x)
    P = np.eye(3 * N) - zero_mode_basis(x) @ zero_mode_basis(x).T
    Qe = np.linalg.eigh(P @ H.toarray() @ P)
    in_span = np.linalg.norm(zero_mode_basis(x).T @ Qe[1], axis=0) > 0.5
    ref = np.sort(Qe[0][~in_span])
    b = bottom_spectrum(H, x, k=2, eig_tol=1e-4)
    assert b.n_negative == int(np.sum(ref < -1e-4)) and b.n_negative > 2
    k = len(b.eigenvalues)
    np.testing.assert_allclose(b.eigenvalues, ref[:k], rtol=1e-6, atol=1e-8 * abs(ref).max())
    assert b.path == "ladder" and b.factorizations >= 2
