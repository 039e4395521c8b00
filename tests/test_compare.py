"""The model comparison: the FEM with bead-sampled adhesion, the lattice without its
reference prestress, and the comparison rows (cheap checks at N = 92; the quick CLI run
is marked slow)."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from discrete.energy import ElasticConstants, ShellEnergy
from discrete.mesh import geodesic_shell
from discrete.prestress import ModifiedShellEnergy, reference_bending_force
from discrete.sites import resting_positions
from fem_shell.api import sphere_start
from fem_shell.bead_adhesion import BeadSampledModel, BeadSampledSetup, bead_arclengths
from fem_shell.shell_setup import ShellSetup
from studies import compare as C


# ---------------------------------------------------------------- FEM, bead-sampled adhesion
def _deformed_state(S):
    """A non-trivial state: the sphere at the wall minimum with a smooth bulge."""
    u = sphere_start(S).copy()
    m = S.meridian()
    s = m.s_nodes
    u[1::3] += 0.01 * np.cos(s / S.R) ** 2
    u[0::3] *= 1.0 + 0.02 * np.sin(s / S.R) ** 2
    return u


def test_bead_sampling_on_the_quadrature_points_is_the_smeared_model():
    """Points at the full-rule quadrature points, weighted by rho dA, reproduce the smeared
    adhesion exactly: the same integrand on the same rule."""
    S = ShellSetup(N=92, Cs=150.0, Cb=9.0, n_el=30)
    m = S.meridian()
    c = S.coefficients()
    rho = c.adhesion
    Q = m.full
    s_pts = Q.s.ravel()
    w = (rho * 2 * math.pi * Q.r0 * Q.w).ravel()
    smeared = S.model()
    sampled = BeadSampledModel(m, smeared.opt, s_pts, w, rho)
    u = _deformed_state(S)
    a, b = smeared.assemble(u, c), sampled.assemble(u, c)
    assert b.parts["W"] == pytest.approx(a.parts["W"], rel=1e-12)
    assert np.allclose(b.grad, a.grad, rtol=0, atol=1e-10 * np.abs(a.grad).max())
    assert np.allclose(b.band, a.band, rtol=0, atol=1e-10 * np.abs(a.band).max())


def test_bead_sampled_tangent_matches_finite_differences():
    N = 92
    mesh = geodesic_shell(N)
    s = tuple(bead_arclengths(resting_positions(mesh, "five-fold"), mesh.R))
    S = BeadSampledSetup(N=N, Cs=150.0, Cb=9.0, n_el=20, bead_s=s, site="five-fold")
    model, c = S.model(), S.coefficients()
    u = _deformed_state(S)
    a = model.assemble(u, c)
    rng = np.random.default_rng(3)
    v = rng.standard_normal(len(u)) * 1e-3
    v[model.fixed] = 0.0
    h = 1e-4
    fd = (model.assemble(u + h * v, c, order=1).grad - model.assemble(u - h * v, c, order=1).grad) / (2 * h)
    n = len(u)
    Kv = np.zeros(n)
    for d in range(-8, 9):
        row = a.band[8 + d]
        # band[8 + i - j, j] = K[i, j]: diagonal offset d = i - j
        j = np.arange(max(0, -d), min(n, n - d))
        Kv[j + d] += row[j] * v[j]
    assert np.linalg.norm(Kv - fd) <= 1e-6 * np.linalg.norm(fd)


def test_bead_arclengths_start_at_the_rest_site():
    mesh = geodesic_shell(92)
    for site in ("five-fold", "six-fold"):
        s = bead_arclengths(resting_positions(mesh, site), mesh.R)
        assert s.min() == pytest.approx(0.0, abs=1e-9 * mesh.R)
        assert s.max() == pytest.approx(math.pi * mesh.R, rel=1e-9)   # the antipode of a vertex is a vertex


# ---------------------------------------------------------------- lattice prestress
def test_reference_bending_force_is_balanced_and_pulls_five_fold_vertices_in():
    mesh = geodesic_shell(272)
    x0 = np.asarray(mesh.positions)
    g = reference_bending_force(mesh, x0, 1.0)
    assert np.abs(g.sum(axis=0)).max() < 1e-10 * np.abs(g).max()            # no net force
    assert np.abs(np.cross(x0, g).sum(axis=0)).max() < 1e-10 * np.abs(g).max() * mesh.R  # no torque
    five = mesh.five_fold
    radial = np.einsum("ij,ij->i", g[five], x0[five]) / mesh.R
    # the gradient points outward, so the bending force (its negative) pulls inward,
    # and at a five-fold vertex it is purely radial (five-fold symmetry)
    assert np.all(radial > 0)
    assert np.allclose(np.linalg.norm(g[five], axis=1), radial, rtol=1e-9)
    # it is the largest bending force anywhere on the reference sphere
    assert np.linalg.norm(g, axis=1).argmax() in set(five.tolist())


def test_cancelled_prestress_makes_the_free_reference_sphere_an_equilibrium():
    mesh = geodesic_shell(92)
    x0 = resting_positions(mesh, "five-fold")
    base = ShellEnergy(mesh, ElasticConstants(100.0, 50.0))
    plain = ModifiedShellEnergy(base, x0, adhesion=False)
    fixed = ModifiedShellEnergy(base, x0, adhesion=False, cancel_prestress=True)
    assert np.abs(plain.value_and_gradient(x0.ravel())[1]).max() > 1.0
    assert np.abs(fixed.value_and_gradient(x0.ravel())[1]).max() < 1e-9


def test_modified_energy_gradient_matches_finite_differences():
    mesh = geodesic_shell(92)
    x0 = resting_positions(mesh, "six-fold")
    base = ShellEnergy(mesh, ElasticConstants(100.0, 5.0))
    rng = np.random.default_rng(0)
    x = x0.ravel() + 1e-3 * rng.standard_normal(3 * mesh.N)
    v = rng.standard_normal(3 * mesh.N)
    for E in (ModifiedShellEnergy(base, x0, adhesion=False, cancel_prestress=True),
              ModifiedShellEnergy(base, x0, adhesion=True, cancel_prestress=True)):
        _, g = E.value_and_gradient(x)
        h = 1e-6
        fd = (E.value_and_gradient(x + h * v)[0] - E.value_and_gradient(x - h * v)[0]) / (2 * h)
        assert float(g @ v) == pytest.approx(fd, rel=1e-6)


# ---------------------------------------------------------------- comparison rows and physics
def test_free_shell_dimple_is_a_five_fold_effect():
    """Without the wall the lattice shortens between two five-fold poles (both sink), and
    far less between two six-fold vertices."""
    H5 = C.discrete_state(92, 150.0, 9.0, "five-fold", adhesion=False)[0]["H"]
    H6 = C.discrete_state(92, 150.0, 9.0, "six-fold", adhesion=False)[0]["H"]
    assert H5 > 0
    assert abs(H6) < 0.5 * H5


def test_prestress_free_lattice_meets_the_bead_sampled_fem():
    """Two independent computations of the same physics: the lattice without its reference
    prestress and the continuum with the lattice's bead-sampled adhesion give nearly the
    same H, while the published lattice and the smeared FEM differ by much more."""
    N, Cs, Cb = 92, 150.0, 9.0
    H_np = C.discrete_state(N, Cs, Cb, "five-fold", prestress=False, check=False)[0]["H"]
    H_d = C.discrete_state(N, Cs, Cb, "five-fold", check=False)[0]["H"]
    H_fb = C.fem_state(C.fem_setup(N, Cs, Cb, adhesion="bead-sampled", n_el=60)).observables["H"]
    H_f = C.fem_state(C.fem_setup(N, Cs, Cb, n_el=60)).observables["H"]
    assert abs(H_np - H_fb) < 0.2 * abs(H_d - H_f)


def test_sphere_rows_have_zero_bending_difference():
    mesh = geodesic_shell(92)
    rec = {"N": 92, "Cs": 100.0, "Cb": 3.0, "R": mesh.R, "E_b": C.discrete_sphere_bending(92, 3.0), "H": 0.0}
    assert C.discrete_row(rec)["dE_b"] == pytest.approx(0.0, abs=1e-12)
    S = ShellSetup(N=92, Cs=100.0, Cb=3.0, n_el=20)
    assert C.fem_sphere_bending(S) == pytest.approx(8 * math.pi * S.continuum().kappa, rel=1e-9)


def test_jump_points_bracket_the_branch_changes():
    down = [{"Cb": c, "regime": "disk" if c > 3.0 else "isotropic"} for c in (5.0, 4.0, 3.5, 3.0, 2.5)]
    up = [{"Cb": c, "regime": "isotropic" if c < 4.2 else "disk"} for c in (3.0, 3.5, 4.0, 4.5, 5.0)]
    jp = C.jump_points(down, up)
    assert jp["Cb_low"] == pytest.approx(3.25) and jp["Cb_low_err"] == pytest.approx(0.25)
    assert jp["Cb_high"] == pytest.approx(4.25) and jp["Cb_high_err"] == pytest.approx(0.25)
    assert C.jump_points(down[:2], up[:2]) == {"Cb_low": None, "Cb_low_err": None, "Cb_high": None,
                                               "Cb_high_err": None}


def test_compare_rejects_bad_input():
    from adhesion_common.errors import ParameterError

    with pytest.raises(ParameterError, match="adhesion"):
        C.fem_setup(92, 100.0, 3.0, adhesion="painted")
    with pytest.raises(ParameterError, match="rest_on"):
        C.discrete_state(92, 100.0, 3.0, "vertex")


@pytest.mark.slow
def test_compare_quick_cli(tmp_path):
    out = tmp_path / "cmp"
    r = subprocess.run([sys.executable, "-m", "studies.cli.main", "compare", "--quick", "--out", str(out)],
                       capture_output=True, text=True, timeout=3600)
    assert r.returncode in (0, 3), r.stderr[-2000:]
    for name in ("comparison.csv", "critical_points.csv", "comparison.md", "decomposition.csv"):
        assert (out / name).exists()
    import csv

    rows = list(csv.DictReader(open(out / "comparison.csv")))
    assert {r["model"] for r in rows} == {"discrete", "fem"}
    crit = list(csv.DictReader(open(out / "critical_points.csv")))
    assert crit and all(float(c["H_over_h_c"]) > 0 for c in crit if c["H_over_h_c"])
