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
                       capture_output=True, text=True, timeout=1800)
    assert r.returncode in (0, 3), r.stderr[-2000:]
    for name in ("comparison.csv", "critical_points.csv", "comparison.md", "decomposition.csv", "transitions.csv",
                 "transition_decomposition.csv"):
        assert (out / name).exists()
    import csv

    rows = list(csv.DictReader(open(out / "comparison.csv")))
    assert {r["model"] for r in rows} == {"discrete", "fem"}
    crit = list(csv.DictReader(open(out / "critical_points.csv")))
    fem = [c for c in crit if c["model"] == "fem" and c["variant"] == "fem"]
    assert fem and fem[0]["converged"] == "True" and 2.0 < float(fem[0]["H_over_h_c"]) < 3.5
    trans = list(csv.DictReader(open(out / "transitions.csv")))
    f = [t for t in trans if t["model"] == "fem" and t["variant"] == "fem"][0]
    # the loop of the FEM at C_s = 900: the flattened branch ends below the buckled one's end
    assert float(f["Cb_low"]) < float(f["maxwell_Cb"]) < float(f["Cb_high"])
    d6 = [t for t in trans if t["model"] == "discrete" and t["rest_on"] == "six-fold"][0]
    assert float(d6["Cb_low"]) < float(d6["Cb_high"])


def test_inflection_point_brackets_the_steepest_change():
    recs = [{"Cb": c, "H": 0.01 if c > 3.1 else 0.2} for c in (5.0, 4.0, 3.5, 3.2, 3.0, 2.5)]
    c, e = C.inflection_point(recs)
    assert 3.0 < c < 3.2 and e == pytest.approx(0.1)
    smooth = [{"Cb": c, "H": math.tanh(4.0 - c)} for c in np.linspace(2.0, 6.0, 21)]
    c, e = C.inflection_point(smooth)
    assert abs(c - 4.0) <= e + 1e-12


def test_gap_decomposition_adds_up_to_the_gap():
    summ = [{"model": "fem", "variant": "fem", "mapping": "lattice", "rest_on": "", "Cs": 900.0, "N": 812,
             "Cb_low": 1.5, "Cb_high": 3.8, "Cb_inflection": 2.9},
            {"model": "fem", "variant": "fem", "mapping": "measured", "rest_on": "", "Cs": 900.0, "N": 812,
             "Cb_low": 1.53, "Cb_high": 3.83, "Cb_inflection": 2.95},
            {"model": "fem", "variant": "fem-bead-sampled", "mapping": "lattice", "rest_on": "five-fold",
             "Cs": 900.0, "N": 812, "Cb_low": 2.8, "Cb_high": 4.1, "Cb_inflection": 3.3},
            {"model": "discrete", "variant": "discrete-no-prestress", "rest_on": "five-fold", "Cs": 900.0,
             "N": 812, "Cb_low": 2.75, "Cb_low_err": 0.05, "Cb_high": 4.55, "Cb_high_err": 0.05,
             "Cb_inflection": 2.8, "Cb_inflection_err": 0.05},
            {"model": "discrete", "variant": "discrete", "rest_on": "five-fold", "Cs": 900.0, "N": 812,
             "Cb_low": 3.25, "Cb_low_err": 0.05, "Cb_high": 4.65, "Cb_high_err": 0.05, "Cb_inflection": 3.3,
             "Cb_inflection_err": 0.05},
            {"model": "discrete", "variant": "discrete", "rest_on": "six-fold", "Cs": 900.0, "N": 812,
             "Cb_low": 1.55, "Cb_low_err": 0.05, "Cb_high": None, "Cb_inflection": 1.6, "Cb_inflection_err": 0.1}]
    five = C.gap_decomposition(summ, "five-fold")
    # with the FEM's hysteresis loop the folds are the transition points, not the steepest point
    assert [r["quantity"] for r in five] == ["Cb_low", "Cb_high"]
    for r in five:
        parts = r["adhesion sampling"] + r["reference prestress"] + r["residual"]
        assert parts == pytest.approx(r["gap"], abs=1e-12)
        assert r["mapping"] == pytest.approx(r["fem-measured"] - r["fem"])
    for r in summ:
        if r["model"] == "fem":
            r["Cb_low"] = r["Cb_high"] = None   # below the cusp: a continuous transition
    assert [r["quantity"] for r in C.gap_decomposition(summ, "five-fold")] == ["Cb_inflection"]
    six = C.gap_decomposition(summ, "six-fold")
    # no bead-sampled FEM and no prestress-free lattice on the six-fold site: the residual is the gap
    assert [r["quantity"] for r in six] == ["Cb_inflection"]
    assert all(r["reference prestress"] is None and r["residual"] == pytest.approx(r["gap"]) for r in six)


def test_discrete_critical_rows_change_only_h_with_the_mapping(tmp_path):
    from studies.compare_report import discrete_critical_rows

    assert discrete_critical_rows(tmp_path / "absent.csv") == []
    p = tmp_path / "critical_points.csv"
    p.write_text("N,L0,Cs_c,Cs_c_err,Cb_c,Cb_c_err,H_over_R_c,H_over_R_c_err,h_over_R_c,h_over_R_c_err,"
                 "H_over_h_c,H_over_h_c_err,protocol,rest_on\n"
                 "92,0.1,30,3,5.5,0.1,0.15,0.01,0.055,0.002,2.7,0.2,pole-balanced,five-fold\n")
    lat, mea = discrete_critical_rows(p, ("lattice", "measured"))
    assert (lat["Cs_c"], lat["Cb_c"], lat["H_over_R_c"]) == (mea["Cs_c"], mea["Cb_c"], mea["H_over_R_c"])
    assert lat["h_over_R_c"] == pytest.approx(0.055) and lat["H_over_h_c"] == pytest.approx(2.7)
    # H/h times h/R is H/R under either mapping
    assert mea["H_over_h_c"] * mea["h_over_R_c"] == pytest.approx(lat["H_over_h_c"] * lat["h_over_R_c"])
    assert mea["h_over_R_c"] != pytest.approx(lat["h_over_R_c"], rel=1e-4)


def test_cached_parts_are_reused_only_on_resume(tmp_path):
    from studies.compare_report import cached

    calls = []

    def compute():
        calls.append(1)
        return {"x": np.float64(1.5), "ok": np.bool_(True), "a": np.arange(2)}

    assert cached(tmp_path, "k", compute) == {"x": 1.5, "ok": True, "a": [0, 1]}
    assert cached(tmp_path, "k", compute, resume=True) == {"x": 1.5, "ok": True, "a": [0, 1]}
    cached(tmp_path, "k", compute)
    assert len(calls) == 2
