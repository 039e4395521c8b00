"""Second variation for Fourier harmonics m (fem_shell.fourier): consistency and validation.

* the m = 0 block restricted to (r, z, psi) is the axisymmetric tangent of fem_shell.energy;
* the quadratic form of every harmonic equals finite differences of the energy of the
  3-D perturbed state, evaluated with finite rotations by quadrature in theta;
* the symmetry modes (translation parallel to the wall, rotation about the axis,
  rolling) are null vectors, rolling exactly so on the stress-free sphere;
* m = 0 counts the same unstable modes as the axisymmetric Morse index;
* a sphere under external pressure buckles at the classical (Zoelly) pressure in every m.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from fem_shell import api, fourier
from fem_shell.energy import Coefficients, ShellModel, ShellModelOptions
from fem_shell.meridian import Meridian
from fem_shell.newton import newton
from fem_shell.plate import plate_compression
from fem_shell.problem import ShellProblem
from fem_shell.shell_setup import ShellSetup
from tests.conftest import band_to_dense

NU = 1.0 / 3.0


@pytest.fixture(scope="module", params=["classical", "zero-spontaneous"])
def adhering(request):
    """A flattened adhering equilibrium at N = 812, (C_s, C_b) = (900, 3), 40 elements."""
    S = ShellSetup(N=812, Cs=900.0, Cb=3.0, bending=request.param, n_el=40)
    eq = api.solve_equilibrium(S)
    model, c = S.model(), S.coefficients()
    return S, eq, model, c, fourier.pointwise_hessians(model, eq.u, c)


def test_m0_block_is_the_axisymmetric_tangent(adhering):
    S, eq, model, c, H = adhering
    blk = fourier.harmonic_block(model, eq.u, c, 0, "A", hessians=H)
    K6 = (blk.T @ blk.K @ blk.T.T).toarray()
    idx = (6 * np.arange(model.m.n_nodes)[:, None] + np.arange(3)[None, :]).ravel()
    K3 = K6[np.ix_(idx, idx)][np.ix_(model.free, model.free)]
    Kax = band_to_dense(model.assemble(eq.u, c, order=2, apply_bc=False).band)[np.ix_(model.free, model.free)]
    assert np.max(np.abs(K3 - Kax)) < 1e-12 * np.max(np.abs(Kax))


def test_3d_energy_of_an_axisymmetric_state_is_the_axisymmetric_energy(adhering):
    S, eq, model, c, H = adhering
    zero = np.zeros(6 * model.m.n_nodes)
    e3 = fourier.energy_3d(model, eq.u, c, zero, 1)
    e_ax = model.energy(eq.u, c)
    if S.bending == "classical":
        assert abs(e3 - e_ax) < 1e-12 * abs(e_ax)
    else:
        # zero-spontaneous: the linear term differs by a constant (and a discretization error)
        u2 = eq.u + 0.01 * (model.m.reference_state(1.0) - eq.u)
        d1 = e3 - e_ax
        d2 = fourier.energy_3d(model, u2, c, zero, 1) - model.energy(u2, c)
        assert abs(d1 - d2) < 1e-5 * abs(e_ax)


@pytest.fixture(scope="module")
def plate_state():
    """A shell squeezed between plate and floor (R/h = 50, 40 elements, smoothed ramp)."""
    R, Yh, h = 1.0, 1.0, 0.02
    kappa = Yh * h * h / (12 * (1 - NU * NU))
    H = np.linspace(0.01, 0.2, 6)
    pc = plate_compression(Yh, kappa, R, H, n_el=40, grading=1.0, smoothing=1e-2)
    assert pc.converged.all()
    model = ShellModel(Meridian(R, 40, 1.0), ShellModelOptions(
        nu=NU, bending="classical", plate_height=R + 2 * R - H[-1], floor_height=R, wall_smoothing=1e-2 * h))
    c = Coefficients(Yh=Yh, kappa=kappa, kappa_bar=-(1 - NU) * kappa, plate_stiffness=1e2 * Yh / (h * R * R))
    return model, pc.states[-1], c


def test_m0_block_is_the_tangent_of_a_plate_compressed_state(plate_state):
    """Plate and floor penalties with the smoothed ramp: the m = 0 block is the axisymmetric
    tangent, and the state is an equilibrium of the same model (points sit on both walls)."""
    model, u, c = plate_state
    assert np.linalg.norm(model.assemble(u, c, order=1).grad) < 1e-8
    blk = fourier.harmonic_block(model, u, c, 0, "A")
    K6 = (blk.T @ blk.K @ blk.T.T).toarray()
    idx = (6 * np.arange(model.m.n_nodes)[:, None] + np.arange(3)[None, :]).ravel()
    K3 = K6[np.ix_(idx, idx)][np.ix_(model.free, model.free)]
    Kax = band_to_dense(model.assemble(u, c, order=2, apply_bc=False).band)[np.ix_(model.free, model.free)]
    assert np.max(np.abs(K3 - Kax)) < 1e-12 * np.max(np.abs(Kax))
    z = model.m.full.fields(u[model.m.elem_dofs])[2]
    for height in (model.opt.plate_height, model.opt.floor_height):
        assert np.any(np.abs(z - height) < 5 * model.opt.wall_smoothing)


@pytest.mark.parametrize("m", [0, 2, 5])
def test_plate_quadratic_form_matches_finite_differences(plate_state, m):
    """Second differences of the 3-D energy of the plate-compressed state, all terms and
    the walls alone: O(h^2) agreement with the quadratic form of harmonic m."""
    model, u, c = plate_state
    rng = np.random.default_rng(10 + m)
    for cc in (c, Coefficients(plate_stiffness=c.plate_stiffness)):
        blk = fourier.harmonic_block(model, u, cc, m, "A")
        y = 1e-3 * rng.standard_normal(blk.K.shape[0])
        a = blk.T @ y
        q = float(y @ (blk.K @ y))
        errs = []
        for h in (0.1, 0.05):
            e = [fourier.energy_3d(model, u, cc, s * h * a, m) for s in (-1, 0, 1)]
            errs.append(abs((e[0] - 2 * e[1] + e[2]) / h ** 2 - q) / abs(q))
        assert errs[1] < 3e-2
        assert errs[1] < errs[0] / 3


@pytest.mark.parametrize("m", [1, 2, 5])
def test_quadratic_form_matches_finite_differences_of_the_3d_energy(adhering, m):
    S, eq, model, c, H = adhering
    rng = np.random.default_rng(m)
    # membrane+shear dominate a random field: check the bending and adhesion parts alone too
    parts = [c, Coefficients(kappa=c.kappa, kappa_bar=c.kappa_bar), Coefficients(adhesion=c.adhesion)]
    for cc in parts:
        Hc = fourier.pointwise_hessians(model, eq.u, cc) if cc is not c else H
        blk = fourier.harmonic_block(model, eq.u, cc, m, "A", hessians=Hc)
        y = 1e-3 * rng.standard_normal(blk.K.shape[0])
        a = blk.T @ y
        q = float(y @ (blk.K @ y))
        errs = []
        for h in (0.2, 0.1, 0.05):
            e = [fourier.energy_3d(model, eq.u, cc, s * h * a, m) for s in (-1, 0, 1)]
            errs.append(abs((e[0] - 2 * e[1] + e[2]) / h ** 2 - q) / abs(q))
        assert errs[2] < 1e-6
        # O(h^2) at the larger steps: at the smallest, the bending part alone (relative
        # errors 1e-11) reaches the round-off of the 3-D energy's quadrature sums
        assert errs[1] < errs[0] / 3


def test_structured_hessians_equal_the_taylor_arithmetic(adhering):
    """The structured pointwise Hessians equal the generic second-order Taylor arithmetic on
    the density functions (every term: membrane, drilling, shear, bending, adhesion,
    pressure, plate and floor with the sharp and the smoothed ramp)."""
    S, eq, model, c, H = adhering
    cp = Coefficients(Yh=c.Yh, kappa=c.kappa, kappa_bar=c.kappa_bar, adhesion=c.adhesion, pressure=2.0,
                      plate_stiffness=1e3)
    z = model.m.nodal(eq.u)[:, 1]
    plate = model.with_options(plate_height=float(np.max(z)) - 0.05)
    # both walls, smoothed ramp (plate compression)
    walls = model.with_options(plate_height=float(np.max(z)) - 0.05, floor_height=float(np.min(z)) + 0.05,
                               wall_smoothing=0.02)
    for mdl, cc in ((model, c), (plate, cp), (walls, cp)):
        fast = fourier.pointwise_hessians(mdl, eq.u, cc)
        ref = fourier.pointwise_hessians_reference(mdl, eq.u, cc)
        for a, b in zip(fast, ref):
            assert np.max(np.abs(a - b)) < 1e-13 * np.max(np.abs(b))


def _second_variation_of(model, u, density, m: int, a: np.ndarray) -> float:
    """Quadratic form of harmonic m (class A) of the full-rule density ``density(strains,
    base)`` for the nodal field ``a``, by second-order Taylor arithmetic."""
    from fem_shell import fourier_density as fd

    b = fd._base(model, u, "full")
    P = b.r.size
    xi = [fd.Jet.var(i, P) for i in range(fd.NLOC)]
    X, xs, xt, w, ws, wt = fd._local_vectors(b, xi)
    ez = (np.zeros(P), np.zeros(P), np.ones(P))
    d_s = tuple(ws[i] - 0.5 * fd._cross(w, ws)[i] for i in range(3))
    d_t = tuple(wt[i] - 0.5 * fd._cross(w, wt)[i] for i in range(3))
    e = fd._strains(b, fd._jet_rotated(w, xs), fd._jet_rotated(w, xt), fd._jet_rotated(w, ez), d_s, d_t)
    Q = model.m.full
    H = (density(e, b) * b.r0).hessian().reshape(Q.w.shape + (fd.NLOC, fd.NLOC))
    Tc, Ts, wc, ws_ = fourier._theta_maps(m, "A")
    Ke = fourier._element_matrices(wc * (Tc.T @ H @ Tc) + ws_ * (Ts.T @ H @ Ts), Q)
    idx = 6 * (2 * np.arange(model.m.n_el)[:, None] + np.arange(3)[None, :])
    ae = a.reshape(-1)[idx[:, :, None] + np.arange(6)[None, None, :]].reshape(model.m.n_el, 18)
    return float(np.einsum("ea,eab,eb->", ae, Ke, ae))


def test_director_gauss_bonnet_density_is_a_null_lagrangian(adhering):
    """``(b11 b22 + (K_1.a1)(K_2.a2)) r0 = n.(n_s x n_theta)`` integrates to 4 pi for every
    director field: its second variation vanishes (to the quadrature error), so the
    Gaussian term ``b11 b22 - t^2`` of the absolute curvatures and the penalty ``-ta^2``
    kept in the zero-spontaneous 3-D measure have the same second variation."""
    S, eq, model, c, H = adhering
    s = model.m.s_nodes
    a = np.stack([np.sin(np.pi * s / s[-1]) ** 2 * np.cos((f + 1) * s / S.R + 0.3 * f) for f in range(6)], axis=1)

    def curv(e, b):
        return e["B11"] + b.dpsi0, e["B22"] + np.sin(b.psi0) / b.r0, e["tw"] + e["ta"], e["ta"] - e["tw"]

    def null(e, b):
        b11, b22, K11, K22 = curv(e, b)
        return b11 * b22 + K11 * K22

    def gauss(e, b):
        b11, b22, _, _ = curv(e, b)
        return b11 * b22 - e["tw"] * e["tw"]

    def product(e, b):
        b11, b22, _, _ = curv(e, b)
        return b11 * b22

    for m in (2, 5):
        ref = abs(_second_variation_of(model, eq.u, product, m, a))
        assert abs(_second_variation_of(model, eq.u, null, m, a)) < 1e-10 * ref
        q_gauss = _second_variation_of(model, eq.u, gauss, m, a)
        q_ta = _second_variation_of(model, eq.u, lambda e, b: -1.0 * e["ta"] * e["ta"], m, a)
        assert abs(q_gauss - q_ta) < 1e-10 * ref and abs(q_ta) > 0.1 * ref


def test_director_gaussian_term_leaves_the_axisymmetric_problem(adhering):
    """The kept Gaussian term (``director_gaussian``) vanishes on every axisymmetric state:
    the 3-D energy of the state and the m = 0 axisymmetric block are the same with and
    without it, the torsion class and m >= 1 are not."""
    S, eq, model, c, H = adhering
    off = model.with_options(director_gaussian=False)
    zero = np.zeros(6 * model.m.n_nodes)
    assert fourier.energy_3d(model, eq.u, c, zero, 1) == fourier.energy_3d(off, eq.u, c, zero, 1)
    on_p, off_p = fourier.harmonic_parts(model, eq.u, c, H), fourier.harmonic_parts(off, eq.u, c)
    act = (6 * np.arange(3)[:, None] + np.arange(3)[None, :]).ravel()   # (u_r, u_z, dpsi) of the 3 nodes
    assert np.array_equal(on_p.element_matrices(0, "A")[0][:, act][:, :, act],
                          off_p.element_matrices(0, "A")[0][:, act][:, :, act])
    differs = np.max(np.abs(on_p.element_matrices(2, "A")[0] - off_p.element_matrices(2, "A")[0]))
    assert (differs > 0) == (S.bending == "zero-spontaneous")


def test_subspace_iteration_matches_lanczos(adhering):
    """Default eigensolver (shift-refined subspace iteration) vs shift-invert Lanczos (ARPACK)
    for every harmonic m = 0..12: equal to the round-off floor of the eigenvalue."""
    S, eq, model, c, H = adhering
    parts = fourier.harmonic_parts(model, eq.u, c, H)
    for m in range(13):
        for cls in (("A", "B") if m == 0 else ("A",)):
            blk = fourier.harmonic_block(model, eq.u, c, m, cls, parts=parts)
            a = fourier.block_spectrum(blk, k=2)
            b = fourier.block_spectrum(blk, k=2, method="arpack")
            assert a.info["method"] == "subspace"
            floor = max(1e-10, 100 * a.info["residual_floor"])
            assert np.all(np.abs(a.values - b.values) <= floor * np.abs(b.values))
            assert a.negatives == b.negatives


def test_harmonic_parts_reproduce_the_direct_theta_integration(adhering):
    """K(m) = pi (K0 + m K1 + m^2 K2) equals the theta integral of the pointwise form at m."""
    S, eq, model, c, H = adhering
    parts = fourier.harmonic_parts(model, eq.u, c, H)
    for m, cls in ((0, "A"), (0, "B"), (1, "A"), (7, "A")):
        Ke = 0.0
        for Hx, Q in zip(H, (model.m.full, model.m.reduced)):
            Tc, Ts, wc, ws = fourier._theta_maps(m, cls)
            Ke = Ke + fourier._element_matrices(wc * (Tc.T @ Hx @ Tc) + ws * (Ts.T @ Hx @ Ts), Q)
        K_parts = parts.element_matrices(m, cls)[0]
        if m == 0:  # only the fields of the class exist at m = 0
            f = np.array([0, 1, 2] if cls == "A" else [3, 4, 5])
            act = (6 * np.arange(3)[:, None] + f[None, :]).ravel()
            K_parts, Ke = K_parts[:, act][:, :, act], Ke[:, act][:, :, act]
        assert np.max(np.abs(K_parts - Ke)) < 1e-12 * np.max(np.abs(Ke))


def test_compiled_parts_equal_the_numpy_reference(adhering):
    """The compiled m-independent parts (pointwise Hessians, element matrices, band scatter)
    against the numpy path they replace (Taylor-arithmetic Hessians, sandwiches, bincount
    scatter): element matrices equal to round-off, the scatter of the same element matrices
    bitwise, the lowest eigenvalue of every harmonic equal to its round-off floor, the
    verdicts (negative counts) equal."""
    S, eq, model, c, H = adhering
    ref_H = fourier.pointwise_hessians_reference(model, eq.u, c)
    new, ref = fourier.harmonic_parts(model, eq.u, c), fourier.harmonic_parts_reference(model, eq.u, c, ref_H)
    for name in ("K0", "K1", "K2", "K0B", "M1"):
        a, b = getattr(new, name), getattr(ref, name)
        assert np.max(np.abs(a - b)) < 1e-14 * np.max(np.abs(b)), name
    for m, cls in ((0, "A"), (0, "B"), (1, "A"), (2, "A")):
        mk, kc = fourier._transform_key(m, cls)
        plan = fourier._scatter_plan(model.m.n_nodes, mk, kc, model.opt.fix_bottom_z)
        Ke = new.element_matrices(m, cls)[0]
        assert np.array_equal(fourier._scatter_band_compiled(Ke, plan), fourier._scatter_band(Ke, plan))
    for m in range(13):
        for cls in (("A", "B") if m == 0 else ("A",)):
            a = fourier.block_spectrum(fourier.harmonic_block(model, eq.u, c, m, cls, parts=new), k=2)
            b = fourier.block_spectrum(fourier.harmonic_block(model, eq.u, c, m, cls, parts=ref), k=2)
            floor = max(1e-10, 100 * a.info["residual_floor"], 100 * b.info["residual_floor"])
            assert np.all(np.abs(a.values - b.values) <= floor * np.abs(b.values)), (m, cls)
            assert a.negatives == b.negatives


def test_a_replaced_band_is_not_served_from_the_block_caches(adhering):
    """A block caches what it derives from its bands (sparse forms, the symmetry modes'
    quotients); replacing Kb (twice the stiffness) doubles every eigenvalue, by both solvers."""
    S, eq, model, c, H = adhering
    for m in (0, 1, 2):
        blk = fourier.harmonic_block(model, eq.u, c, m, "A", hessians=H)
        a = fourier.block_spectrum(blk, k=1)
        fourier.block_spectrum(blk, k=1, method="arpack")
        blk.Kb = 2.0 * blk.Kb
        for method in ("subspace", "arpack"):
            b = fourier.block_spectrum(blk, k=1, method=method)
            assert abs(b.values[0] - 2.0 * a.values[0]) < 1e-7 * abs(a.values[0]), (m, method)


def test_translation_and_axial_rotation_are_exact_zero_modes(adhering):
    S, eq, model, c, H = adhering
    s1 = fourier.block_spectrum(fourier.harmonic_block(model, eq.u, c, 1, "A", hessians=H), k=2)
    s0 = fourier.block_spectrum(fourier.harmonic_block(model, eq.u, c, 0, "B", hessians=H), k=2)
    assert s1.zero_residuals["translation"] < 1e-14
    assert s0.zero_residuals["rotation_z"] < 1e-9  # exact symmetry at a converged equilibrium
    # rolling is a symmetry of the continuum, broken only by the discretization: a discrete
    # near-null mode, many orders below the spectrum, that is the interpolated rolling field
    assert abs(s1.rolling_rayleigh) < 1e-6 * s1.values[0]
    assert s1.info["rolling_overlap"] > 0.99


def test_removed_modes_leave_the_rest_of_the_spectrum(adhering):
    """Deflated spectrum = dense generalized spectrum minus the near-zero eigenvalues."""
    import scipy.linalg as sl

    S, eq, model, c, H = adhering
    for m, cls in ((0, "B"), (1, "A"), (2, "A")):
        blk = fourier.harmonic_block(model, eq.u, c, m, cls, hessians=H)
        w = sl.eigh(blk.K.toarray(), blk.M.toarray(), eigvals_only=True)
        nz = len(blk.zero_names)
        sp_ = fourier.block_spectrum(blk, k=3)
        assert np.all(np.abs(w[:nz]) < 1e-8 * abs(w[nz]))
        assert np.allclose(sp_.values, w[nz:nz + 3], rtol=1e-7)


@pytest.mark.parametrize("bending", ["classical", "zero-spontaneous"])
def test_rolling_is_an_exact_zero_mode_of_the_free_sphere(bending):
    """No wall, the reference sphere: rolling on the contact point is a rigid rotation and null.

    Rolling about the bottom pole = rotation about the y axis through it = the rotation
    about the origin minus z_pole times the translation; the continuum rolling field
    (material flowing through the shape) interpolated on the mesh is that mode to O(h^2).
    """
    R, Yh = 1.0, 1.0
    h = 0.02
    kappa = Yh * h * h / (12 * (1 - NU * NU))
    model = ShellModel(Meridian(R, 30), ShellModelOptions(bending=bending))
    c = Coefficients(Yh=Yh, kappa=kappa, kappa_bar=-(1 - NU) * kappa)
    u = model.m.reference_state(0.3)
    blk = fourier.harmonic_block(model, u, c, 1, "A")
    modes = fourier.rigid_modes(model, u, 1)
    z_pole = model.m.nodal(u)[0, 1]
    roll_rigid = blk.T.T @ (modes["rotation"] - z_pole * modes["translation"])
    kn = float(np.max(np.abs(blk.K).sum(axis=1)))
    for v in (roll_rigid, blk.T.T @ modes["translation"]):
        assert np.linalg.norm(blk.K @ v) < 1e-13 * kn * np.linalg.norm(v)
    # the continuum rolling field about the centre (z = R + 0.3): minus the rigid rotation there
    about_centre = blk.T.T @ (modes["rotation"] - (R + 0.3) * modes["translation"])
    cosang = abs(blk.rolling @ about_centre) / (np.linalg.norm(blk.rolling) * np.linalg.norm(about_centre))
    assert cosang > 1 - 1e-3


def test_rolling_stiffness_vanishes_under_refinement():
    """On an adhering (deformed) state rolling costs only a discretization error."""
    vals = []
    for n_el in (20, 40):
        S = ShellSetup(N=812, Cs=900.0, Cb=3.0, n_el=n_el)
        eq = api.solve_equilibrium(S)
        sp1 = fourier.block_spectrum(fourier.harmonic_block(S.model(), eq.u, S.coefficients(), 1, "A"), k=1)
        vals.append(abs(sp1.info["rolling_interpolant_rayleigh"]) / sp1.values[0])
    assert vals[1] < vals[0] / 3  # O(h^2): 884 -> 227 -> 57 (relative 9e-3 -> 6e-4) at 20/40/80


def test_harmonic_eigenvalues_converge_under_mesh_refinement():
    """Lowest eigenvalue of every m = 0..8 at (C_s, C_b) = (900, 3) on 20, 40, 80 elements:
    the differences fall at the P2 energy rate (h^4: a factor 16; observed 15-16), and the
    least stable m >= 2 is the same on every mesh."""
    low = []
    for n_el in (20, 40, 80):
        S = ShellSetup(N=812, Cs=900.0, Cb=3.0, n_el=n_el)
        eq = api.solve_equilibrium(S)
        low.append(fourier.analyze(S.model(), eq.u, S.coefficients(), modes=8).lowest)
    low = np.array(low)
    d = np.abs(np.diff(low, axis=0))
    assert np.all(d[0] > 8.0 * d[1])  # rate > 3
    crit = [int(np.argmin(x[2:])) + 2 for x in low]
    assert len(set(crit)) == 1


def test_m0_negatives_equal_the_axisymmetric_morse_index():
    """Across the S-curve at fixed C_s (both folds): m = 0 agrees with the band Morse index."""
    S = ShellSetup(N=272, Cs=300.0, Cb=3.0, n_el=30)
    sw = api.pole_distance_sweep(S, H_end_over_R=0.5, n_steps=16)
    P = S.problem("Cb", log=True)
    model = S.model()
    seen = set()
    for u, lnCb, mi in zip(sw.states, np.log(sw.Cb), sw.morse_index):
        c = P.coefficients(lnCb)
        sp0 = fourier.block_spectrum(fourier.harmonic_block(model, u, c, 0, "A"), k=2)
        assert sp0.negatives == mi
        assert fourier.harmonic_negatives(model, u, c, modes=0)[0] == mi  # verdict-only path
        seen.add(int(mi))
    assert seen == {0, 1}  # the sweep passes the unstable middle branch


def _pressure_problem(R_over_h: float, n_el: int, bending: str = "classical"):
    R, Yh = 1.0, 1.0
    h = R / R_over_h
    kappa = Yh * h * h / (12.0 * (1.0 - NU * NU))
    pc = 2.0 * Yh * h / (R * R * math.sqrt(3.0 * (1.0 - NU * NU)))
    model = ShellModel(Meridian(R, n_el), ShellModelOptions(bending=bending, fix_bottom_z=True))
    coef = lambda x: Coefficients(Yh=Yh, kappa=kappa, kappa_bar=-(1 - NU) * kappa, pressure=x * pc)  # noqa: E731
    return model, ShellProblem(model, coef), coef


def zoelly_ratio(m: int, R_over_h: float = 100.0, n_el: int = 200) -> float:
    """Critical pressure of harmonic m over 2 Y h^2/(R^2 sqrt(3(1-nu^2))) (secant on lambda_m)."""
    model, P, coef = _pressure_problem(R_over_h, n_el)
    cache = {"u": model.m.reference_state()}
    fixed = np.zeros(model.m.ndof)

    def lam(x: float) -> float:
        # Newton at fixed pressure as a bordered system: no energy descent, so beyond the
        # first (m = 0) critical pressure it stays on the unstable spherical branch
        r = newton(P, cache["u"], x, constraint=(fixed, 1.0, x))
        cache["u"] = r.u
        return fourier.block_spectrum(fourier.harmonic_block(model, r.u, coef(x), m, "A"), k=1).values[0]

    x0, x1 = 0.9, 1.0
    f0, f1 = lam(x0), lam(x1)
    for _ in range(30):
        x2 = x1 - f1 * (x1 - x0) / (f1 - f0)
        x0, f0, x1, f1 = x1, f1, x2, lam(x2)
        if abs(x1 - x0) < 1e-7:
            break
    return x1


def test_warm_start_along_a_branch_reproduces_the_cold_spectra():
    """Harmonic spectra at C_b = 2.9 started from those at C_b = 3 (one band LDL^T per
    harmonic, its inertia the proof) equal the cold analysis; the verdict-only inertia
    count equals the negatives of the spectra."""
    S = ShellSetup(N=812, Cs=900.0, Cb=3.0, n_el=40)
    model = S.model()
    S2 = S.with_(Cb=2.9)
    u1, u2 = api.solve_equilibrium(S).u, api.solve_equilibrium(S2).u
    prev = fourier.analyze(model, u1, S.coefficients())
    cold = fourier.analyze(model, u2, S2.coefficients())
    warm = fourier.analyze(model, u2, S2.coefficients(), previous=prev)
    assert np.all(np.abs(warm.lowest - cold.lowest) <= 1e-8 * np.abs(cold.lowest))
    assert all(sp_.info["warm"] and sp_.info["factorizations"] == 1 for sp_ in warm.spectra)
    assert np.array_equal(fourier.harmonic_negatives(model, u2, S2.coefficients()), cold.negatives)


def test_verdict_counts_the_negatives_of_a_buckling_sphere():
    """Past the critical pressure (R/h = 50, 5 % above Zoelly) several harmonics are
    unstable: the inertia count equals the negatives of the computed spectra, and a warm
    start from the pressure 3 % below, where the lowest eigenvalues have crossed zero, falls
    back to the cold path (its inertia refutes the shift) with the same result."""
    model, P, coef = _pressure_problem(50.0, 60)
    fixed = np.zeros(model.m.ndof)
    u = model.m.reference_state()
    res = {}
    for x in (1.02, 1.05):
        u = newton(P, u, x, constraint=(fixed, 1.0, x)).u
        res[x] = (u, fourier.analyze(model, u, coef(x), modes=6, k=4,
                                     previous=res[1.02][1] if x == 1.05 else None))
    u, warm = res[1.05]
    cold = fourier.analyze(model, u, coef(1.05), modes=6, k=4)
    neg = fourier.harmonic_negatives(model, u, coef(1.05), modes=6)
    assert np.array_equal(neg, cold.negatives) and np.array_equal(warm.negatives, cold.negatives)
    assert np.sum(neg[1:] > 0) >= 3
    assert np.allclose(warm.lowest, cold.lowest, rtol=1e-8)
    assert any(sp_.info.get("warm") is False for sp_ in warm.spectra)


def _buckling_sphere(bending: str, n_el: int = 40):
    """A pressurized sphere 5 % above the critical pressure (R/h = 50), on its spherical
    branch: unstable in every harmonic."""
    model, P, coef = _pressure_problem(50.0, n_el, bending)
    fixed = np.zeros(model.m.ndof)
    u = model.m.reference_state()
    for x in (1.02, 1.05):
        u = newton(P, u, x, constraint=(fixed, 1.0, x)).u
    return model, u, coef(1.05)


@pytest.mark.parametrize("bending", ["classical", "zero-spontaneous"])
def test_fused_verdict_equals_the_block_by_block_reference(adhering, bending):
    """The verdict (m >= 2 in one compiled pass over the m-independent bands) counts the
    same negatives per harmonic as the block-by-block path, at a stable adhering state
    (both bending models, by the fixture) and at an unstable buckling sphere."""
    S, eq, model, c, H = adhering
    new = fourier.harmonic_negatives(model, eq.u, c)
    assert np.array_equal(new, fourier.harmonic_negatives_reference(model, eq.u, c)) and not new.any()
    model, u, c = _buckling_sphere(bending)
    new = fourier.harmonic_negatives(model, u, c, modes=8)
    assert np.array_equal(new, fourier.harmonic_negatives_reference(model, u, c, modes=8))
    assert np.all(new[2:] > 0)


def test_family_inertias_equal_the_factorizations_of_the_combined_bands(adhering):
    """quadratic_family_inertias equals combining the band of every m and factoring
    K(m) - sigma M, at shifts below the spectrum and above many eigenvalues."""
    from fem_shell.banded import quadratic_family_inertias
    from fem_shell.energy import pinned_key
    from fem_shell.fourier_kernels import combine_bands

    S, eq, model, c, H = adhering
    parts = fourier.harmonic_parts(model, eq.u, c, H)
    plan = fourier._scatter_plan(model.m.n_nodes, 2, "A", model.opt.fix_bottom_z, pinned_key(model.opt.pinned_poles))
    B0, B1, B2, Mb = parts.scattered(2, "A", plan)
    ms = np.arange(2, 9)
    seen = set()
    for rel in (1e-12, -1e-6, -1e-4):
        counts = quadratic_family_inertias(B0, B1, B2, Mb, ms, rel)
        for m, n in zip(ms, counts):
            Kb = combine_bands(B0, B1, B2, float(m))
            sigma = -rel * float(np.max(np.abs(Kb[fourier.KU6])) / np.max(Mb[fourier.KU6]))
            assert n == fourier._negatives_band(Kb, Mb, sigma)
            seen.add(int(n) > 0)
    assert seen == {False, True}


def _verdict_bands_cases(adhering, plate_state):
    """(model, u, c) of the band checks: an adhering state, the plate-compressed state
    (walls), the same with both poles pinned (other pole transforms) and a pressurized
    sphere (the volume term, the bottom pole held)."""
    S, eq, model, c, H = adhering
    pm, pu, pc = plate_state
    sm, _, coef = _pressure_problem(50.0, 20)
    return [(model, eq.u, c), (pm, pu, pc), (pm.with_options(pinned_poles="both"), pu, pc),
            (sm, sm.m.reference_state(), coef(0.9))]


def test_verdict_bands_equal_the_scattered_element_matrices(adhering, plate_state):
    """The verdict's bands, compiled straight from the pointwise Hessians element by
    element without storing element matrices (lower column storage), are bitwise the
    bands of the stored element matrices scattered per pole transform (m >= 1: B0, B1,
    B2 and the metric; m = 0 class A and B, the torsion class from its own element
    matrix K0B)."""
    from fem_shell.banded import lower_to_upper
    from fem_shell.energy import pinned_key

    for model, u, c in _verdict_bands_cases(adhering, plate_state):
        key = (model.m.n_nodes, model.opt.fix_bottom_z, pinned_key(model.opt.pinned_poles))
        parts = fourier.harmonic_parts(model, u, c)
        new = fourier.verdict_band_storage(model, u, c)
        ref = {"b1": parts.scattered(1, "A", fourier._scatter_plan(key[0], 1, "A", *key[1:])),
               "b0a": parts.bands(0, "A", fourier._scatter_plan(key[0], 0, "A", *key[1:])),
               "b0b": parts.bands(0, "B", fourier._scatter_plan(key[0], 0, "B", *key[1:]))}
        for name, bands in ref.items():
            for a, b in zip(new[name], bands):
                assert np.array_equal(lower_to_upper(a), b), name
        assert np.array_equal(fourier.harmonic_negatives(model, u, c, modes=6),
                              fourier.harmonic_negatives_reference(model, u, c, modes=6))


def test_lower_storage_inertias_equal_the_band_factorizations(adhering):
    """The verdict's factorizations from lower column storage (one reused buffer) count
    the negative pivots of the upper-storage factorizations they replace: m >= 2 on the
    principal submatrix, m = 1 on all unknowns, m = 0 with its occupied bandwidth, at
    shifts below the spectrum and above many eigenvalues."""
    from fem_shell.banded import (lower_family_negatives, lower_shifted_negatives, principal_band,
                                  quadratic_family_factor)
    from fem_shell.energy import pinned_key

    S, eq, model, c, H = adhering
    key = (model.m.n_nodes, model.opt.fix_bottom_z, pinned_key(model.opt.pinned_poles))
    parts = fourier.harmonic_parts(model, eq.u, c, H)
    b1 = parts.scattered(1, "A", fourier._scatter_plan(key[0], 1, "A", *key[1:]))
    new = fourier.verdict_band_storage(model, eq.u, c)
    lo, hi = fourier._family_range(*key)
    sub = [principal_band(b, lo, hi) for b in b1]
    buf = np.zeros(new["factor"].size)
    ms = np.arange(2.0, 9.0)
    seen = set()
    for rel in (1e-12, -1e-6, -1e-4):
        counts = lower_family_negatives(*new["b1"], ms, lo, hi, rel, buf)
        for m, n in zip(ms, counts):
            assert n == quadratic_family_factor(*sub, m, rel)[1]
            seen.add(int(n) > 0)
        assert lower_family_negatives(*new["b1"], np.ones(1), 0, b1[0].shape[1], rel, buf)[0] == \
            quadratic_family_factor(*b1, 1.0, rel)[1]
        for cls, name in (("A", "b0a"), ("B", "b0b")):
            Kb, Mb = parts.bands(0, cls, fourier._scatter_plan(key[0], 0, cls, *key[1:]))
            sigma = -rel * float(np.max(np.abs(Kb[fourier.KU6])) / np.max(Mb[fourier.KU6]))
            n = lower_shifted_negatives(*new[name], sigma, buf)
            assert n == fourier._negatives_band(Kb, Mb, sigma)
            seen.add(int(n) > 0)
    assert seen == {False, True}


def test_band_ldlt_equals_the_reference_loop_bitwise(adhering):
    """The row-wise band LDL^T (trimmed to each column's envelope) gives the factors of the
    column-by-column reference bit for bit, at definite and indefinite shifts."""
    from fem_shell.banded import _ldlt_in_place, _ldlt_in_place_reference

    S, eq, model, c, H = adhering
    parts = fourier.harmonic_parts(model, eq.u, c, H)
    for m in (0, 1, 5):
        blk = fourier.harmonic_block(model, eq.u, c, m, "A", parts=parts)
        ku = fourier.occupied_bandwidth(blk.Kb, blk.Mb)
        n = blk.Kb.shape[1]
        lam = fourier.block_spectrum(blk, k=1).values[0]
        for shift in (-abs(lam), 20.0 * abs(lam)):
            W = np.zeros((n, ku + 1))
            for k in range(ku + 1):
                W[: n - k, k] = blk.Kb[fourier.KU6 - k, k:] - shift * blk.Mb[fourier.KU6 - k, k:]
            W1, W2 = W.copy(), W.copy()
            n1, n2 = _ldlt_in_place(W1, ku), _ldlt_in_place_reference(W2, ku)
            assert n1 == n2 and np.array_equal(W1, W2)
            assert (n1 > 0) == (shift > 0)


def test_block_solve_equals_the_reference_loop_bitwise(adhering):
    """The band LDL^T block solve with the right-hand sides in registers (one or four
    columns) equals the column-entry loop bit for bit, for every block width."""
    from fem_shell.banded import band_ldlt_solve_block, band_ldlt_solve_block_reference

    S, eq, model, c, H = adhering
    blk = fourier.harmonic_block(model, eq.u, c, 3, "A", hessians=H)
    W, _ = fourier._shifted_ldlt(blk.Kb, blk.Mb, -1.0)
    rng = np.random.default_rng(3)
    for k in (1, 2, 4, 5):
        B = rng.standard_normal((W.shape[0], k))
        X = band_ldlt_solve_block(W, B)
        assert np.array_equal(X, band_ldlt_solve_block_reference(W, B))
        assert np.allclose(fourier._band_matvec(blk.Kb, X) + fourier._band_matvec(blk.Mb, X), B, rtol=0,
                           atol=1e-8 * np.abs(B).max())


def test_four_column_band_product_equals_the_diagonal_loop_bitwise(adhering):
    """The row-by-row product with four columns equals the diagonal-by-diagonal loop (the
    three-column product of the same matrix plus the fourth) bit for bit, for K and for
    the metric with its empty diagonals."""
    from fem_shell.banded import _sym_band_matmat

    S, eq, model, c, H = adhering
    blk = fourier.harmonic_block(model, eq.u, c, 1, "A", hessians=H)
    X = np.random.default_rng(5).standard_normal((blk.Kb.shape[1], 4))
    for ab in (blk.Kb, blk.Mb):
        Y = _sym_band_matmat(ab, X)
        ref = np.hstack([_sym_band_matmat(ab, np.ascontiguousarray(X[:, :3])),
                         _sym_band_matmat(ab, np.ascontiguousarray(X[:, 3:]))])
        assert np.array_equal(Y, ref)
        assert np.allclose(Y, fourier._band_to_sparse(ab) @ X, rtol=1e-12, atol=1e-12 * np.abs(Y).max())


def test_zoelly_pressure_in_a_non_axisymmetric_harmonic():
    assert abs(zoelly_ratio(3, n_el=120) - 1.0) < 0.02


@pytest.mark.slow
@pytest.mark.parametrize("m", list(range(9)))
def test_zoelly_pressure_in_every_harmonic(m):
    """Degenerate in m (R/h = 100, 200 elements): +0.25 % (m = 0), +0.63 % (m = 1..8)."""
    assert abs(zoelly_ratio(m) - 1.0) < 0.02



def _plate_onset(n_el: int, R_over_h: float = 100.0, H_max_over_h: float = 30.0) -> dict:
    from fem_shell.plate import PlateModels
    from fem_shell.plate_stability import plate_fourier

    R, Yh = 1.0, 1.0
    h = R / R_over_h
    pm = PlateModels(Yh, Yh * h * h / (12 * (1 - NU * NU)), R, nu=NU, n_el=n_el, grading=1.0, smoothing=1e-2)
    H = np.concatenate([np.geomspace(0.05, 1.0, 6)[:-1], np.linspace(1.0, H_max_over_h, 120)]) * h
    out = plate_fourier(pm, H, modes=8, every=8)
    assert np.all(out.residual_norms < 1e-8)
    return {"onset": out.onset, "crossings": out.crossings, "h": h}


@pytest.mark.slow
def test_plate_compressed_shell_loses_axial_symmetry_to_a_polygonal_mode():
    """R/h = 100 between two plates (classical): past the caps' mirror buckling, the first
    harmonic to turn unstable has m >= 2 (the polygonal rim; m = 5 observed), the same m
    on 200 and 400 elements, its indentation converged to 1 % (26.54 h and 26.35 h; 26.36 h
    on 800), and the next lobe number follows at a deeper indentation."""
    a, b = _plate_onset(200), _plate_onset(400)
    assert a["onset"] is not None and b["onset"] is not None
    assert b["onset"]["m"] >= 2 and a["onset"]["m"] == b["onset"]["m"]
    assert abs(a["onset"]["H"] - b["onset"]["H"]) < 0.01 * b["onset"]["H"]
    later = [x for x in b["crossings"] if x["m"] == b["onset"]["m"] + 1]
    assert later and later[0]["H"] > b["onset"]["H"]


def test_plate_fourier_refuses_bad_input():
    from adhesion_common.errors import ParameterError
    from fem_shell.plate import PlateModels
    from fem_shell.plate_stability import plate_fourier

    pm = PlateModels(1.0, 1e-5, 1.0, n_el=10, grading=1.0)
    for kw in ({"H_values": [0.02, 0.01]}, {"H_values": [0.01, 2.5]}, {"H_values": [0.01, 0.02], "modes": -1},
               {"H_values": [0.01, 0.02], "every": 0}):
        with pytest.raises(ParameterError):
            plate_fourier(pm, **kw)
    with pytest.raises(ParameterError):
        fourier.harmonic_negatives(pm.model(0.01), pm.start(0.01), pm.coefficients, modes=-2)


@pytest.mark.parametrize("moduli", ["uniform", "lattice-local"])
def test_the_harmonic_analysis_refuses_the_lattice_image_it_does_not_model(moduli):
    """The 3-D density has the smeared wall: a bead-sampled (or local-moduli) state would get the
    second variation of another energy, so every entry refuses it, naming the model."""
    from adhesion_common.errors import ParameterError
    from fem_shell import fourier_analysis
    from fem_shell.fourier_density import energy_3d
    from studies.compare import fem_setup

    S = fem_setup(92, 150.0, 9.0, adhesion="bead-sampled", rest_on="five-fold", bending_moduli=moduli, n_el=40)
    eq = api.solve_equilibrium(S)
    model, c = S.model(), S.coefficients()
    with pytest.raises(ParameterError, match=type(model).__name__):
        fourier.pointwise_hessians(model, eq.u, c)
    with pytest.raises(ParameterError, match="Fourier"):
        fourier.harmonic_block(model, eq.u, c, 2)
    with pytest.raises(ParameterError, match="Fourier"):
        energy_3d(model, eq.u, c, np.zeros((model.m.n_nodes, 6)), 2)
    br = api.solve_branch(S, param="Cb", stop=(9.0 * 0.999, 9.0 * 1.001), start=eq.u, method="natural", max_steps=0)
    with pytest.raises(ParameterError, match="Fourier"):
        fourier_analysis.analyze_branch(br, modes=2)
    # the smeared shell of the same constants is analysed
    smeared = fem_setup(92, 150.0, 9.0, n_el=40)
    e2 = api.solve_equilibrium(smeared)
    assert fourier.pointwise_hessians(smeared.model(), e2.u, smeared.coefficients())[0].shape[0] == 40


def test_m2_bands_are_a_principal_submatrix_of_the_m1_bands(adhering):
    """The m >= 2 unknowns are a contiguous block of the m = 1 ones: their bands are the
    m = 1 bands on those columns (bitwise), and the family factorization on that range
    is that of the separately scattered m >= 2 bands (factors, counts and shift bitwise)."""
    from fem_shell.banded import principal_band, quadratic_family_factor
    from fem_shell.energy import pinned_key

    S, eq, model, c, H = adhering
    key = (model.m.n_nodes, model.opt.fix_bottom_z, pinned_key(model.opt.pinned_poles))
    parts = fourier.harmonic_parts(model, eq.u, c, H)
    b1 = parts.scattered(1, "A", fourier._scatter_plan(key[0], 1, "A", *key[1:]))
    b2 = parts.scattered(2, "A", fourier._scatter_plan(key[0], 2, "A", *key[1:]))
    lo, hi = fourier._family_range(*key)
    ku = fourier.KU6
    j = np.arange(hi - lo)
    inside = (ku - np.arange(ku + 1))[:, None] <= j[None, :]     # row index i = j - (ku - r) >= 0
    for a, b in zip(b1, b2):
        assert np.array_equal(np.where(inside, a[:, lo:hi], 0.0), b)
        assert np.array_equal(principal_band(a, lo, hi), b)
    sub = [principal_band(a, lo, hi) for a in b1]
    for m in (2.0, 7.0):
        W1, n1, s1 = quadratic_family_factor(*sub, m, 1e-12)
        W2, n2, s2 = quadratic_family_factor(*b2, m, 1e-12)
        assert np.array_equal(W1, W2) and n1 == n2 and s1 == s2


@pytest.mark.parametrize("n_el", [10, 14, 20])
def test_verdict_at_the_default_shift_equals_the_reference_on_coarse_meshes(n_el):
    """The verdict factors every harmonic at the default shift and consults the symmetry
    modes only where that factorization has negative pivots; it equals the reference
    (the rolling near-null vector by inverse iteration, the shift from the modes'
    quotients) on coarse meshes, where the rolling quotient sets the reference's shift
    (10 and 14 elements) or lies far below zero and is subtracted (20 elements,
    C_s = 100)."""
    for Cs, Cb in ((900.0, 3.0), (100.0, 1.5), (300.0, 10.0)):
        S = ShellSetup(N=812, Cs=Cs, Cb=Cb, n_el=n_el)
        model, c = S.model(), S.coefficients()
        u = api.solve_equilibrium(S).u
        assert np.array_equal(fourier.harmonic_negatives(model, u, c, modes=3),
                              fourier.harmonic_negatives_reference(model, u, c, modes=3))


def test_verdict_equals_the_reference_along_a_branch_with_unstable_harmonics():
    """Along the buckled branch at C_s = 100 (pole-distance sweep, 30 elements), where the
    polygonal harmonics m = 4, 5, ... become unstable one after the other, the verdict
    counts the same negatives per harmonic as the block-by-block reference at every state."""
    S = ShellSetup(N=812, Cs=100.0, Cb=1.2, n_el=30)
    sw = api.pole_distance_sweep(S, H_end_over_R=1.05, n_steps=4)
    P, model = S.problem("Cb", log=True), S.model()
    unstable = set()
    for u, lnCb in zip(sw.states, np.log(sw.Cb)):
        c = P.coefficients(lnCb)
        neg = fourier.harmonic_negatives(model, u, c)
        assert np.array_equal(neg, fourier.harmonic_negatives_reference(model, u, c))
        unstable |= {int(m) for m in np.nonzero(neg)[0]}
    assert len(unstable) >= 4 and min(unstable) >= 2
