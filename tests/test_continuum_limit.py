"""The continuum-limit rescaling keeps the shell's continuum constants and its energies
per reference area fixed while the lattice is refined at fixed R."""
from __future__ import annotations

import numpy as np
import pytest

from adhesion_common.errors import ParameterError
from adhesion_common.mapping import discrete_to_continuum
from studies.continuum_limit import rescaled_spec, rescaling_exponents, sphere_energies_per_area

NS = (812, 2432, 7292)


@pytest.mark.parametrize("mapping", ["lattice", "measured"])
def test_rescaling_keeps_continuum_constants(mapping):
    ref = discrete_to_continuum(900.0, 5.0, 0.1, N=812, R=rescaled_spec(812, 900.0, 5.0).R, mapping=mapping)
    for N in NS:
        s = rescaled_spec(N, 900.0, 5.0, mapping=mapping)
        c = discrete_to_continuum(s.Cs, s.Cb, s.L0, N=N, R=s.R, mapping=mapping)
        assert s.R == pytest.approx(ref.R, rel=1e-12)
        assert (c.Yh, c.kappa, c.h) == pytest.approx((ref.Yh, ref.kappa, ref.h), rel=1e-12)
        assert c.bead_density * s.eps == pytest.approx(ref.bead_density, rel=1e-12)


def test_rescaling_power_laws():
    s = [rescaled_spec(N, 900.0, 5.0) for N in NS]
    lnN = np.log(NS)
    for key, b in rescaling_exponents().items():
        v = np.array([getattr(x, key) for x in s])
        slope = np.polyfit(lnN, np.log(v), 1)[0]
        assert slope == pytest.approx(b, abs=0.01)  # exact up to the mesh's R(N) at fixed L0


def test_sphere_energies_per_area_are_fixed():
    """Bending energy of the sphere, stretching energy of a uniform inflation and the wall
    energy of the resting sphere, per reference area: the same within 0.3 % from N = 812
    to 7292, with successive changes shrinking (convergence of the lattice sums)."""
    E = [sphere_energies_per_area(rescaled_spec(N, 900.0, 5.0)) for N in NS]
    for k in ("E_b", "E_s_inflated", "W"):
        v = np.array([e[k] for e in E])
        assert np.all(np.abs(v / v[-1] - 1) < 3e-3), k
        d = np.abs(np.diff(v))
        assert d[1] < d[0], k


def test_continuum_transition_fem_folds_do_not_move_with_N():
    """At fixed continuum constants the smeared FEM is one shell for every N: its folds and
    Maxwell point, converted back to the reference shell's C_b, are the same at N = 92 and
    272 (a wrong C_b conversion moves them by the factor N / N_ref = 2.96). The bead-sampled
    FEM at N = 92 is the reference lattice's own adhesion: it must differ from the smeared one."""
    from studies.continuum_limit import continuum_transition

    rows = {N: continuum_transition(N, "five-fold", 60.0, (), (), N_ref=92, n_el=60, Cb_start_ref=1.0,
                                    discrete=False)[0] for N in (92, 272)}
    fem = {N: next(r for r in rs if r["variant"] == "fem") for N, rs in rows.items()}
    assert fem[92]["Cb_low"] is not None and fem[92]["Cb_low"] < fem[92]["Cb_high"]
    for k in ("Cb_low", "Cb_high", "Cb_inflection"):
        assert fem[272][k] == pytest.approx(fem[92][k], rel=1e-3), k
    sampled = next(r for r in rows[92] if r["variant"] == "fem-bead-sampled")
    assert abs(sampled["Cb_low"] - fem[92]["Cb_low"]) > 1e-3 * fem[92]["Cb_low"]


def test_continuum_transition_lattice_states_are_converged_and_labelled(tmp_path):
    from studies.compare_report import _render_continuum_transition, plot_continuum_transition
    from studies.continuum_limit import continuum_transition

    summary, states = continuum_transition(32, "five-fold", 40.0, (2.0, 1.0), (1.5,), N_ref=32, n_el=40,
                                           Cb_start_ref=3.0)
    assert [s["branch"] for s in states] == ["down", "down", "up"]
    assert [s["Cb_ref"] for s in states] == pytest.approx([2.0, 1.0, 1.5], rel=1e-12)
    assert all(s["converged"] and s["grad_norm"] <= 1e-7 for s in states)
    lattice = next(r for r in summary if r["model"] == "discrete")
    assert lattice["all_converged"] and lattice["N"] == 32
    # the report's table has one row per variant and the figure is written
    lines: list = []
    _render_continuum_transition(lines, {"continuum_transition": {"summary": summary, "states": states}})
    table = [ln for ln in lines if ln.startswith("| 40 |")]
    assert sorted(ln.split("|")[5].strip() for ln in table) == ["discrete", "fem", "fem-bead-sampled"]
    png = plot_continuum_transition(tmp_path / "ct.png", {"summary": summary, "states": states})
    assert png.stat().st_size > 5000


def test_continuum_transition_records_the_minimizer_that_ran():
    from studies.compare_report import _render_continuum_transition
    from studies.continuum_limit import TRANSITION_COLUMNS, continuum_transition

    summary, states = continuum_transition(32, "five-fold", 40.0, (2.0,), (2.5,), N_ref=32, n_el=40,
                                           Cb_start_ref=3.0, method="lbfgs-pre")
    assert [s["method"] for s in states] == ["lbfgs-pre", "lbfgs-pre"]
    lattice = next(r for r in summary if r["model"] == "discrete")
    assert lattice["method"] == "lbfgs-pre" and "method" in TRANSITION_COLUMNS
    lines: list = []
    _render_continuum_transition(lines, {"continuum_transition": {"summary": summary, "states": states}})
    assert any("lbfgs-pre" in ln for ln in lines)


def test_guard_rest_site_drops_ends_reached_off_the_site():
    from studies.continuum_limit import guard_rest_site

    # up sweep leaves the site at 3.0 and its buckled branch ends at 4.7: not this site's end
    row = guard_rest_site({"Cb_low": 1.5, "Cb_low_err": 0.1, "Cb_high": 4.7, "Cb_high_err": 0.1},
                          [6.0, 3.0, 1.4], [True, True, True], [1.4, 3.0, 4.6, 4.8], [True, False, False, False])
    assert row["Cb_high"] is None and row["Cb_high_err"] is None and row["left_site_up"] == 3.0
    assert row["Cb_low"] == 1.5 and row["left_site_down"] is None
    # leaving the site after the branch ended keeps the end
    row = guard_rest_site({"Cb_low": 3.3, "Cb_low_err": 0.1, "Cb_high": 4.7, "Cb_high_err": 0.1},
                          [6.0, 3.4, 3.2, 2.0], [True, True, True, False], [2.0, 4.6, 4.8], [False, False, False])
    assert row["Cb_low"] == 3.3 and row["left_site_down"] == 2.0
    assert row["Cb_high"] is None   # the up sweep started off the site


def test_shape_energies_profiles_add_up_to_the_totals():
    """The same deformation under both functionals: each cumulative bending profile ends at
    its model's total (for the FEM this checks the local density kappa/2 (k_s + k_p)^2
    against the assembled one, whose linear term is integrated by parts), the profiles
    start at zero at the pole, and the ratios are the totals' quotients."""
    from studies.continuum_limit import continuum_shape_energies

    e = continuum_shape_energies(812, "five-fold", 900.0, 3.4, n_el=100)
    assert e["converged"]
    assert e["profile_s_over_R"][-1] == pytest.approx(np.pi)
    assert e["fem_dE_b_within"][-1] == pytest.approx(e["fem_dE_b"], rel=1e-6, abs=1e-9)
    assert e["lattice_dE_b_within"][-1] == pytest.approx(e["lattice_dE_b"], rel=1e-9, abs=1e-12)
    assert abs(e["fem_dE_b_within"][0]) < abs(e["fem_dE_b"])
    assert e["bending_ratio"] == pytest.approx(e["lattice_dE_b"] / e["fem_dE_b"])
    from studies.compare_report import _render_shape_energies

    lines: list = []
    _render_shape_energies(lines, {"summary": [], "shape": [e]})
    row = next(ln for ln in lines if ln.startswith("| 900, 3.4 | five-fold | 812 |"))
    assert f"{e['bending_ratio']:.3f}" in row
    assert any(ln.startswith("| FEM | ") for ln in lines) and any(ln.startswith("| lattice, five-fold") for ln in lines)


def test_lattice_energies_of_a_shape_converge_to_their_local_forms(tmp_path):
    """Two computations of the lattice's energies of the FEM's buckled shape: the hinges'
    and springs' exact energies on the mapped bead positions, and the hinges' leading-order
    curvature forms fed the FEM's curvatures, the bonds strained affinely by its stretches.
    They differ by the lattice's resolution of the rim, which must shrink under refinement
    at fixed R (here by more than 2x per sqrt(3) in L0); the section 6d table renders from
    the records."""
    from discrete.elastic_constants import bond_meridian_directions
    from discrete.mesh import geodesic_shell
    from studies.compare_report import _render_local_forms
    from studies.continuum_limit import continuum_shape_energies, local_form_energies

    _, t_s, t_p = bond_meridian_directions(geodesic_shell(272), "six-fold")
    assert np.allclose(t_s**2 + t_p**2, 1.0)     # a dilation strains every bond alike
    assert abs(np.mean(t_s**2) - 0.5) < 0.05      # no preferred direction on average

    exact, form = [], []
    for N in (272, 812, 2432):
        e = continuum_shape_energies(N, "five-fold", 900.0, 3.7)
        f = local_form_energies(N, "five-fold", 900.0, 3.7)
        assert e["converged"] and f["converged"]
        exact.append(e)
        form.append(f)
    for key, local in (("bending_ratio", "form_bending_ratio"), ("stretching_ratio", "affine_stretching_ratio")):
        gaps = [abs(e[key] - f[local]) for e, f in zip(exact, form)]
        assert gaps[1] < gaps[0] / 2 and gaps[2] < gaps[1] / 2, key
    lines: list = []
    _render_local_forms(lines, {"form": form, "shape": exact, "rings": []})
    text = "\n".join(lines)
    assert "6d." in text and f"{form[-1]['form_bending_ratio']:.3f}" in text


def test_the_fold_from_a_softening_eigenvalue_recovers_a_saddle_node():
    """lambda = sqrt(a (p - p*)) (a saddle-node's normal form) gives p* exactly; a curved
    lambda^2 gives an error that covers the shift."""
    from studies.transitions import fold_from_soft_eigenvalue

    p = np.array([1.7, 1.65, 1.62, 1.6])
    root, err = fold_from_soft_eigenvalue(p, np.sqrt(3e5 * (p - 1.5841)))
    assert root == pytest.approx(1.5841, abs=1e-12) and err < 1e-9
    lam = np.sqrt(3e5 * (p - 1.5841) * (1 + 2.0 * (p - 1.5841)))
    root, err = fold_from_soft_eigenvalue(p, lam)
    assert abs(root - 1.5841) <= err + 1e-12 and err < 0.01


def test_the_lattice_flattened_branch_ends_at_the_fold_of_its_soft_mode():
    """N = 812 on the six-fold vertex, C_s = 900: the fold extrapolated from the softening
    eigenvalue of the flattened states lies between the last flattened state and the first
    state of the chain that has left the branch (two independent locations of the end), and
    the soft eigenvalue falls monotonically towards it."""
    from studies.continuum_limit import flattened_branch_end

    r = flattened_branch_end(812, "six-fold", 900.0, [1.8, 1.7, 1.65, 1.6, 1.55])
    soft = [s["soft_eigenvalue"] for s in r["states"]]
    assert r["Cb_left_ref"] is not None and len(soft) >= 3
    assert all(a > b > 0 for a, b in zip(soft, soft[1:]))
    last = r["states"][-1]["Cb_ref"]
    assert r["Cb_left_ref"] < r["Cb_fold_ref"] < last
    assert r["Cb_fold_err"] < last - r["Cb_left_ref"]
    assert sum(r["soft_harmonics"]) == pytest.approx(1.0)
    # the report's table carries the fold beside the FEM image's
    from studies.compare_report import _render_flattened_end

    lines = []
    fem = {"N": 812, "rest_on": "six-fold", "Cs_ref": 900.0, "ring_bonds": 2.0, "Cb_low": 0.757}
    _render_flattened_end(lines, {"flattened_end": [r], "local_moduli": [{**fem, "stretching_moduli": "lattice-local"}]},
                          [{**fem, "Cb_low": 0.771}])
    row = [line for line in lines if line.startswith("| 900 | six-fold | 812 |")]
    assert len(row) == 1 and f"{r['Cb_fold_ref']:.4f}" in row[0] and "0.771" in row[0] and "0.757" in row[0]


def test_the_lattice_buckled_branch_ends_at_the_fold_of_its_simple_soft_mode():
    """N = 812 on the five-fold vertex, C_s = 900, going up the buckled branch: the fold
    extrapolated from the softening simple eigenvalue lies between the last buckled state and
    the first state that has left the branch; the five-fold vertex's degenerate rolling pair,
    which softens too, is not taken for it."""
    import numpy as np

    from studies.continuum_limit import DEGENERATE_RTOL, buckled_branch_end

    r = buckled_branch_end(812, "five-fold", 900.0, [6.0, 2.4], [3.6, 4.0, 4.4, 4.6, 4.66, 4.68, 4.69, 4.7, 4.72])
    assert r["Cb_buckled_ref"] == 2.4 and r["buckling"][-1]["H_over_R"] > 5 * r["buckling"][0]["H_over_R"]
    assert r["Cb_left_ref"] is not None
    last = r["states"][-1]
    soft = [s["soft_eigenvalue"] for s in r["states"][-3:]]
    assert all(a > b > 0 for a, b in zip(soft, soft[1:]))
    eig = np.array(last["eigenvalues"])
    assert np.sum(np.abs(eig - soft[-1]) <= DEGENERATE_RTOL * soft[-1]) == 1
    assert r["Cb_fold_ref"] - r["Cb_fold_err"] < r["Cb_left_ref"]
    assert last["Cb_ref"] < r["Cb_fold_ref"] + r["Cb_fold_err"] and r["Cb_fold_err"] < 0.05


def test_an_interrupted_branch_chain_resumes_where_it_stopped(tmp_path, monkeypatch):
    """A chain stopped after three states and started again with its checkpoint gives the
    uninterrupted chain's record, minimizing only the states it had not reached; a finished
    file is read back without minimizing; a file of another chain or path is refused."""
    import discrete.relax as R
    from studies.continuum_limit import branch_end, buckled_branch_end, flattened_branch_end

    path = [4.0, 2.0, 1.8, 1.6, 1.4, 1.2, 1.0]
    ref = flattened_branch_end(272, "six-fold", 900.0, path)
    assert ref["Cb_left_ref"] is not None and len(ref["states"]) > 3
    calls = []
    relax = R.relax
    monkeypatch.setattr(R, "relax", lambda *a, **kw: calls.append(kw["Cb"]) or relax(*a, **kw))
    f = tmp_path / "chain.npz"
    branch_end(272, "six-fold", 900.0, path[:3], checkpoint=f)
    assert len(calls) == 3
    calls.clear()
    got = flattened_branch_end(272, "six-fold", 900.0, path, checkpoint=f)
    assert len(calls) == len(ref["states"]) + 1 - 3
    assert [s["H_over_R"] for s in got["states"]] == pytest.approx([s["H_over_R"] for s in ref["states"]],
                                                                  rel=1e-12)
    assert [s["soft_eigenvalue"] for s in got["states"]] == pytest.approx(
        [s["soft_eigenvalue"] for s in ref["states"]], rel=1e-9)
    assert got["Cb_left_ref"] == ref["Cb_left_ref"]
    assert got["Cb_fold_ref"] == pytest.approx(ref["Cb_fold_ref"], rel=1e-9)
    calls.clear()
    again = flattened_branch_end(272, "six-fold", 900.0, path, checkpoint=f)
    assert calls == [] and again["Cb_fold_ref"] == got["Cb_fold_ref"]
    with pytest.raises(ParameterError, match="another chain"):
        flattened_branch_end(272, "five-fold", 900.0, path, checkpoint=f)
    with pytest.raises(ParameterError, match="does not start"):
        flattened_branch_end(272, "six-fold", 900.0, [4.0, 1.9, 1.8], checkpoint=f)
    # the buckled chain: its first chain and the chain up resume alike
    down, up = [6.0, 2.4], [3.6, 4.0, 4.4, 4.6]
    bref = buckled_branch_end(272, "five-fold", 900.0, down, up)
    g = tmp_path / "buckled.npz"
    buckled_branch_end(272, "five-fold", 900.0, down, up[:2], checkpoint=g)
    calls.clear()
    bgot = buckled_branch_end(272, "five-fold", 900.0, down, up, checkpoint=g)
    assert len(calls) == 2 and bgot["Cb_buckled_ref"] == bref["Cb_buckled_ref"]
    assert [s["H_over_R"] for s in bgot["states"]] == pytest.approx([s["H_over_R"] for s in bref["states"]],
                                                                   rel=1e-12)


def test_a_buckled_branch_end_needs_a_chain_that_buckles():
    from adhesion_common.errors import ConvergenceError
    from studies.continuum_limit import buckled_branch_end

    with pytest.raises(ConvergenceError, match="never buckled"):
        buckled_branch_end(92, "five-fold", 900.0, [6.0, 5.0], [5.5])


def test_the_flattened_branch_end_is_the_same_with_the_preconditioned_minimizer():
    """The chain with ``lbfgs-pre`` (the fast choice at large N) passes through the default's
    flattened states and finds the same fold: two minimizers, one branch. Two approximate
    minima of one basin lie within (|g_1| + |g_2|) / lambda_min of each other (2-norms; the
    exact zero modes do not move H), which bounds their difference in H."""
    from studies.continuum_limit import flattened_branch_end, rescaled_spec

    N, cb = 812, [1.8, 1.7, 1.65, 1.6, 1.55]
    R = rescaled_spec(N, 900.0, 1.0).R
    ref = flattened_branch_end(N, "six-fold", 900.0, cb)
    pre = flattened_branch_end(N, "six-fold", 900.0, cb, method="lbfgs-pre")
    assert pre["method"] == "lbfgs-pre" and ref["method"] == "lbfgs-jit"
    assert {s["method"] for s in pre["states"]} == {"lbfgs-pre"} and {s["method"] for s in ref["states"]} == {"lbfgs-jit"}
    assert [s["Cb_ref"] for s in pre["states"]] == [s["Cb_ref"] for s in ref["states"]]
    for a, b in zip(pre["states"], ref["states"]):
        assert a["converged"] and a["grad_norm"] <= 1e-7
        lam = min(min(a["eigenvalues"]), min(b["eigenvalues"]))
        assert lam > 0  # one stable basin
        bound = np.sqrt(3 * N) * (a["grad_norm"] + b["grad_norm"]) / lam
        assert abs(a["H_over_R"] - b["H_over_R"]) * R <= bound
        assert a["soft_eigenvalue"] == pytest.approx(b["soft_eigenvalue"], rel=1e-4)
    assert pre["Cb_left_ref"] == ref["Cb_left_ref"]
    assert pre["Cb_fold_ref"] == pytest.approx(ref["Cb_fold_ref"], abs=ref["Cb_fold_err"] + 1e-6)


def test_flattened_end_items_cover_every_site_and_level_once():
    from studies.compare_report import FULL, flattened_end_items
    from studies.continuum_limit import TRANSITION_DEFAULTS

    cfg = {**TRANSITION_DEFAULTS, **FULL.continuum_transition}
    levels = cfg["flattened_end_N_values"]
    for fem in (False, True):
        items = flattened_end_items(FULL.continuum_transition, fem=fem)
        keys = [i["key"] for i in items]
        assert len(keys) == len(set(keys)) == len(levels) * len(cfg["rest_sites"]) * len(cfg["Cs_ref"])
        assert {(i["kwargs"]["N"], i["kwargs"]["rest_on"]) for i in items} == {
            (N, site) for N in levels for site in cfg["rest_sites"]}
        for i in items:
            if not fem:  # every chain steps down
                cb = i["kwargs"]["Cb_down_ref"]
                assert all(a > b for a, b in zip(cb, cb[1:]))


def test_buckled_end_items_buckle_down_then_step_up_with_the_plan_minimizer():
    from studies.compare_report import FULL, _render_buckled_end, buckled_end_items
    from studies.continuum_limit import TRANSITION_DEFAULTS

    cfg = {**TRANSITION_DEFAULTS, **FULL.continuum_transition}
    items = buckled_end_items(FULL.continuum_transition)
    assert {(i["kwargs"]["N"], i["kwargs"]["rest_on"]) for i in items} == {
        (N, site) for N in cfg["buckled_end_N_values"] for site in cfg["buckled_end_sites"]}
    assert len({i["key"] for i in items}) == len(items)
    for i in items:
        down, up = i["kwargs"]["Cb_buckle_ref"], i["kwargs"]["Cb_up_ref"]
        assert all(a > b for a, b in zip(down, down[1:])) and all(a < b for a, b in zip(up, up[1:]))
        assert i["kwargs"]["method"] == cfg["lattice_methods"].get(i["kwargs"]["N"], "lbfgs-jit")
    # the report's row sets the lattice's fold beside the image's buckled fold
    end = {"N": 812, "rest_on": "five-fold", "Cs_ref": 900.0, "method": "lbfgs-jit", "Cb_buckled_ref": 3.0,
           "Cb_fold_ref": 4.7, "Cb_fold_err": 0.005, "Cb_left_ref": 4.7, "soft_m0": 0.5}
    image = {"N": 812, "rest_on": "five-fold", "Cs_ref": 900.0, "stretching_moduli": "lattice-local",
             "Cb_high": 4.0}
    lines: list = []
    _render_buckled_end(lines, {"buckled_end": [end], "local_moduli": [image]})
    row = [ln for ln in lines if ln.startswith("| 900 | five-fold | 812 |")]
    assert len(row) == 1 and "4.7000 +- 0.005" in row[0] and "+17.5%" in row[0]


LEVELS = (812, 2432, 7292, 21872)


def _L0(Ns=LEVELS):
    return [rescaled_spec(N, 900.0, 5.0).L0 for N in Ns]


def test_parity_of_the_refinement_level():
    from studies.continuum_limit import refinement_parity

    assert [refinement_parity(N) for N in (32, 92, 272, 812, 2432, 7292, 21872)] == [1, 0, 1, 0, 1, 0, 1]


def test_parity_convergence_recovers_per_parity_exponents():
    """Deviations c_p L0^b_p with a different prefactor and exponent per parity: the
    per-parity rates are the exponents, and their standard errors are the two points'
    relative errors propagated."""
    from studies.continuum_limit import parity_convergence

    L0 = _L0()
    b = {0: 1.3, 1: 2.1}
    c = {0: 0.4, 1: -0.9}
    parity = [0, 1, 0, 1]
    ref = [0.02, 0.021, 0.019, 0.02]
    dev = [c[p] * x ** b[p] for p, x in zip(parity, L0)]
    val = [r * (1 + d) for r, d in zip(ref, dev)]
    res = parity_convergence(LEVELS, L0, val, ref, reference_err=[1e-6] * 4)
    for p in (0, 1):
        assert res["parity"][p]["exponent"] == pytest.approx(b[p], rel=1e-9)
        i, j = [k for k in range(4) if parity[k] == p]
        e = [res["levels"][k]["deviation_err"] for k in (i, j)]
        expect = np.hypot(e[0] / dev[i], e[1] / dev[j]) / np.log(L0[i] / L0[j])
        assert res["parity"][p]["stderr"] == pytest.approx(abs(expect), rel=1e-9)
    # opposite signs in the two parities: the even-minus-odd alternation keeps one sign
    assert not res["alternation"]["crosses_zero"]
    assert all(v > 0 for v in res["alternation"]["value"])


def test_parity_convergence_sees_a_steady_alternation_and_a_plain_power_law():
    """A constant offset of one parity (the two parities converging to different limits)
    gives an alternation whose fitted rate includes 0; one power law for all levels gives
    no steady alternation (the even-minus-odd difference changes sign) and per-parity rates
    and a mean rate equal to its exponent."""
    from studies.continuum_limit import parity_convergence

    L0 = _L0()
    ref = [1.0] * 4
    steady = [0.03 * (k % 2 == 0) + 0.2 * x**2 for k, x in enumerate(L0)]
    res = parity_convergence(LEVELS, L0, [1 + d for d in steady], ref)
    alt = res["alternation"]
    assert alt["n"] == 3 and not alt["crosses_zero"]
    assert abs(alt["exponent"]) < 0.1 and alt["ci_low"] < 0.0 < alt["ci_high"]
    for p, limit in ((0, 0.03), (1, 0.0)):  # the limit ranges (any rate >= 1) hold the true limits
        assert res["parity"][p]["limit_low"] <= limit <= res["parity"][p]["limit_high"]
    assert res["parities_separate"] is True
    plain = parity_convergence(LEVELS, L0, [1 + 0.3 * x**1.5 for x in L0], ref)
    assert plain["parities_separate"] is False
    assert plain["alternation"]["crosses_zero"] and plain["alternation"]["exponent"] is None
    for p in (0, 1):
        assert plain["parity"][p]["exponent"] == pytest.approx(1.5, rel=1e-9)
    assert plain["mean"]["ci_low"] < 1.5 < plain["mean"]["ci_high"]


def test_parity_convergence_refuses_bad_levels():
    from adhesion_common.errors import ParameterError
    from studies.continuum_limit import parity_convergence

    with pytest.raises(ParameterError, match="increase"):
        parity_convergence((2432, 812), (0.05, 0.1), (1.0, 1.0), (1.0, 1.0))
    with pytest.raises(ParameterError, match="same length"):
        parity_convergence((812, 2432), (0.1,), (1.0, 1.0), (1.0, 1.0))
    with pytest.raises(ParameterError, match="min_rate"):
        parity_convergence((812, 2432), (0.1, 0.05), (1.0, 1.0), (1.0, 1.0), min_rate=0.0)


def test_continuum_convergence_uses_converged_on_site_lattice_rows():
    """The rows of continuum_limit_rows grouped per site and point: a rolled or unconverged
    lattice state is left out, and the deviation is against the bead-sampled FEM."""
    from studies.continuum_limit import continuum_convergence

    L0 = _L0()
    rows = []
    for k, N in enumerate(LEVELS):
        base = {"N": N, "L0": L0[k], "rest_on": "six-fold", "Cs_ref": 900.0, "Cb_ref": 5.0}
        rows += [{**base, "variant": "fem", "mapping": "lattice", "H_over_R": 9.0, "d": 9.0},
                 {**base, "variant": "fem", "mapping": "measured", "H_over_R": 9.0, "d": 9.0},
                 {**base, "variant": "fem-bead-sampled", "mapping": "lattice", "H_over_R": 2.0, "d": 1.0},
                 {**base, "variant": "discrete", "mapping": "", "H_over_R": 2.0 + 0.1 * (k + 1), "d": 1.0 - L0[k],
                  "converged": True, "on_site": k != 3}]
    out = {r["key"]: r for r in continuum_convergence(rows)}
    assert out["H_over_R"]["N"] == [812, 2432, 7292]
    assert out["H_over_R"]["deviation"] == pytest.approx([0.05, 0.1, 0.15])
    assert out["d"]["parity"][0]["exponent"] == pytest.approx(1.0, rel=1e-9)
    assert 1 not in out["d"]["parity"]  # one odd level left


def test_the_full_plan_runs_the_lattice_at_21872_published_only():
    """The N = 21872 lattice states are in the full plan (cached under their own keys, so
    --resume reuses them) with the compiled minimizer only (no prestress-free diagnostic)."""
    from studies.compare_report import FULL, QUICK, continuum_items

    items = {i["key"]: i["kwargs"] for i in continuum_items(FULL.continuum)}
    for site in ("six-fold", "five-fold"):
        for pt in ("Cs900_Cb5", "Cs150_Cb9"):
            kw = items[f"N21872_{site}_{pt}_published"]
            assert kw["discrete"] and not kw["prestress_free"]
        assert not items[f"N21872_{site}_Cs1000_Cb1000_fem"]["discrete"]
    assert QUICK.continuum is None  # --quick does not run the continuum limit


def test_stretched_image_moves_H_against_the_lattice_stiffness():
    """The bead-sampled FEM with Yh times the lattice's stretching ratio of the FEM's own
    flattened shape indents less where the lattice is stiffer and more where it is softer;
    at a ratio of 1 it would be the image itself."""
    from studies.continuum_limit import stretched_image_indentation

    for N in (92, 272):
        r = stretched_image_indentation(N, "six-fold", 300.0, 5.0, N_ref=92, n_el=60)
        assert r["converged"] and r["parity"] == (0 if N == 92 else 1)
        f, h0, h1 = r["stretching_ratio"], r["H_over_R_image"], r["H_over_R_scaled"]
        assert 0.5 < f < 2.0 and abs(f - 1.0) > 1e-4
        assert (h1 - h0) * (f - 1.0) < 0.0


def test_continuum_report_renders_the_rates_and_the_parity_test():
    from studies.compare_report import _render_continuum

    L0 = _L0()
    rows = []
    for k, N in enumerate(LEVELS):
        base = {"N": N, "L0": L0[k], "rest_on": "six-fold", "Cs_ref": 900.0, "Cb_ref": 5.0,
                "local_bond_over_L0": 1.0, "local_density_ratio": 1.0}
        rows += [{**base, "variant": "fem-bead-sampled", "mapping": "lattice", "H_over_R": 0.02, "d": 0.1,
                  "converged": True},
                 {**base, "variant": "discrete", "mapping": "", "H_over_R": 0.02 * (1 + 0.05 * (k % 2 == 0) + L0[k]),
                  "d": 0.1 * (1 - L0[k]), "converged": True, "on_site": True}]
    parity = [{"N": N, "rest_on": "six-fold", "Cs_ref": 900.0, "Cb_ref": 5.0, "parity": k % 2,
               "stretching_ratio": 1.0, "H_over_R_image": 0.02, "H_over_R_scaled": 0.02, "converged": True}
              for k, N in enumerate(LEVELS)]
    lines: list = []
    _render_continuum(lines, {"continuum": rows, "continuum_parity": parity})
    conv = [ln for ln in lines if ln.startswith("| 900, 5 | six-fold | H_over_R |")]
    assert len(conv) == 1 and "812, 2432, 7292, 21872" in conv[0]
    assert len([ln for ln in lines if ln.startswith("| 900, 5 | six-fold | 21872 | odd |")]) == 1


def test_parity_scaled_lattice_indents_more_where_its_stiffness_is_lowered():
    """The lattice minimized with C_s divided by a stretching ratio f: at f = 1 it is the
    continuum-limit row's lattice, a ratio above 1 (a stiffer lattice, so a softer C_s) gives
    a deeper indentation and one below 1 a shallower one; every state converged on its site."""
    from adhesion_common.errors import ParameterError
    from studies.continuum_limit import continuum_limit_rows, parity_scaled_lattice

    row = next(r for r in continuum_limit_rows(272, "six-fold", 300.0, 5.0, N_ref=272, n_el=60, prestress_free=False)
               if r["variant"] == "discrete")
    h = {}
    for f in (0.9, 1.0, 1.1):
        r = parity_scaled_lattice(272, "six-fold", 300.0, 5.0, f, N_ref=272)
        assert r["converged"] and r["on_site"] and r["grad_norm"] < 1e-6
        assert r["Cs"] == pytest.approx(row["Cs"] / f, rel=1e-12)
        h[f] = r["H_over_R"]
    assert h[1.0] == pytest.approx(row["H_over_R"], rel=1e-6)
    assert h[0.9] < h[1.0] < h[1.1]
    pre = parity_scaled_lattice(272, "six-fold", 300.0, 5.0, 1.1, N_ref=272, method="lbfgs-pre")
    assert pre["converged"] and pre["H_over_R"] == pytest.approx(h[1.1], rel=1e-6)
    with pytest.raises(ParameterError, match="stretching_ratio"):
        parity_scaled_lattice(272, "six-fold", 300.0, 5.0, 0.0, N_ref=272)


def test_local_moduli_shares_build_the_image_one_modulus_at_a_time():
    """The variants of the lattice's image are the models they name: the uniform one is the
    bead-sampled FEM of the continuum-limit rows, the local bending one the local-moduli FEM,
    'both' the local-moduli FEM with its stretching moduli; a uniform cross coefficient
    changes the local bending image; d at a larger contact tolerance is larger."""
    from studies.continuum_limit import continuum_limit_rows, local_moduli_indentation, local_moduli_shares

    kw = dict(N_ref=92, n_el=60)
    r = local_moduli_shares(272, "five-fold", 300.0, 5.0, tols=(0.005, 0.02), **kw)
    assert all(r["converged"].values())
    bead = next(x for x in continuum_limit_rows(272, "five-fold", 300.0, 5.0, discrete=False, **kw)
                if x["variant"] == "fem-bead-sampled")
    assert r["H_over_R"]["uniform"] == pytest.approx(bead["H_over_R"], rel=1e-9)
    for name, sm in (("bending", "uniform"), ("both", "lattice-local")):
        ref = local_moduli_indentation(272, "five-fold", 300.0, 5.0, stretching_moduli=sm, **kw)
        assert r["H_over_R"][name] == pytest.approx(ref["H_over_R"], rel=1e-9)
        assert r["d"][name] == pytest.approx(ref["d"], rel=1e-9)
    assert abs(r["H_over_R"]["bending-uniform-cross"] / r["H_over_R"]["bending"] - 1.0) > 1e-4
    for name in r["d_at_tol"]:
        lo, hi = r["d_at_tol"][name]
        assert lo < hi


def test_continuum_report_renders_the_direct_parity_test_and_the_local_shares():
    """A lattice whose H alternates by 5 % with the parity renders that alternation, and the
    same lattice with its stiffness matched (a steady +3 %) renders none; the local-moduli
    shares table has one row per level with the lattice against the full local image."""
    from studies.compare_report import _render_continuum

    L0 = _L0()
    rows, plat, shares = [], [], []
    for k, N in enumerate(LEVELS):
        base = {"N": N, "L0": L0[k], "rest_on": "six-fold", "Cs_ref": 900.0, "Cb_ref": 5.0,
                "local_bond_over_L0": 1.0, "local_density_ratio": 1.0}
        rows += [{**base, "variant": "fem-bead-sampled", "mapping": "lattice", "H_over_R": 0.02, "d": 0.1,
                  "converged": True},
                 {**base, "variant": "discrete", "mapping": "", "H_over_R": 0.02 * (1.03 + 0.05 * (k % 2 == 0)),
                  "d": 0.1, "converged": True, "on_site": True}]
        plat.append({**base, "parity": k % 2, "prestress": True, "H_over_R": 0.0206, "converged": True,
                     "on_site": True})
        h = {n: 0.02 for n in ("uniform", "bending", "bending-uniform-cross", "stretching", "both")}
        shares.append({**base, "ring_bonds": 2.0, "H_over_R": h, "d": {n: 0.1 for n in h}})
    lines: list = []
    _render_continuum(lines, {"continuum": rows, "continuum_parity_lattice": plat, "local_shares": shares})
    pub = [ln for ln in lines if ln.startswith("| 900, 5 | six-fold | as published |")]
    scaled = [ln for ln in lines if ln.startswith("| 900, 5 | six-fold | scaled |")]
    assert len(pub) == len(scaled) == 1
    assert pub[0].split("|")[6].strip().startswith("+5.00 %") and "+3.00 %, +3.00 %" in scaled[0]
    assert all(abs(float(v.strip(" %"))) < 0.005 for v in scaled[0].split("|")[6].split(","))
    share_rows = [ln for ln in lines if ln.startswith("| 900, 5 | six-fold | ") and ln.count("| 0.02000 |") >= 2]
    assert len(share_rows) == len(LEVELS)
    assert all(ln.split("|")[10].strip() in ("+3.00 %", "+8.00 %") for ln in share_rows)


def test_the_full_plan_rescales_the_lattice_by_a_ratio_it_computes():
    """Every directly rescaled lattice state of the full plan takes the stretching ratio of a
    parity item of the same plan (same N, site and point), the prestress-free ones only where
    the plan runs the uncompiled minimizer, and every share item has its own cache key."""
    from studies.compare_report import FULL, local_share_items, parity_items, parity_lattice_items
    from studies.continuum_limit import CONTINUUM_DEFAULTS

    ratios = {(i["kwargs"]["N"], i["kwargs"]["rest_on"], i["kwargs"]["Cs_ref"], i["kwargs"]["Cb_ref"])
              for i in parity_items(FULL.continuum)}
    items = parity_lattice_items(FULL.continuum)
    assert items and all(i["ratio_key"] in ratios for i in items)
    assert len({i["key"] for i in items}) == len(items)
    assert all(i["kwargs"]["N"] <= CONTINUUM_DEFAULTS["no_prestress_max_N"] for i in items if not i["kwargs"]["prestress"])
    shares = local_share_items(FULL.continuum)
    assert len({i["key"] for i in shares}) == len(shares) > 0


def test_transition_items_carry_a_registered_lattice_method_per_level():
    """Every (N, site) of the transition plan once; the lattice's minimizer is the plan's
    choice for that N (a method the minimizer knows), the default elsewhere."""
    from discrete.minimize import METHODS
    from studies.compare_report import FULL, transition_items
    from studies.continuum_limit import TRANSITION_DEFAULTS

    cfg = {**TRANSITION_DEFAULTS, **FULL.continuum_transition}
    items = transition_items(FULL.continuum_transition)
    pairs = [(i["kwargs"]["N"], i["kwargs"]["rest_on"]) for i in items]
    assert len(pairs) == len(set(pairs)) == len(cfg["N_values"]) * len(cfg["rest_sites"]) * len(cfg["Cs_ref"])
    for i in items:
        N, method = i["kwargs"]["N"], i["kwargs"]["method"]
        assert method in METHODS
        assert method == cfg["lattice_methods"].get(N, "lbfgs-jit")


def _fold_records(site, Ns, dev_of, centre_of, rings=(1.0, 2.0, 4.0), ring_step=0.01):
    """Synthetic lattice folds ``centre * (1 + dev)`` and image folds at several ring
    widths, the image ``centre * (1 + ring_step * (ring - 2))`` (and a uniform-stretching
    image that must be ignored)."""
    lattice, image = [], []
    for N in Ns:
        c = centre_of(N)
        lattice.append({"N": N, "rest_on": site, "Cb_fold_ref": c * (1 + dev_of(N)), "Cb_fold_err": 1e-4})
        for rb in rings:
            image.append({"N": N, "rest_on": site, "ring_bonds": rb, "stretching_moduli": "lattice-local",
                          "Cb_low": c * (1 + ring_step * (rb - 2.0))})
            image.append({"N": N, "rest_on": site, "ring_bonds": rb, "stretching_moduli": "uniform",
                          "Cb_low": 0.5 * c})
    return lattice, image


def test_image_ring_spread_groups_by_level_site_and_stretching():
    from studies.continuum_limit import image_ring_spread

    _, image = _fold_records("six-fold", (2432, 7292), lambda N: 0.0, lambda N: 1.4, ring_step=0.02)
    rows = image_ring_spread(image)
    assert len(rows) == 4
    for r in rows:
        assert r["rings"] == [1.0, 2.0, 4.0]
        if r["stretching_moduli"] == "lattice-local":
            assert r["centre"] == pytest.approx(1.4)
            assert (r["low"], r["high"]) == (pytest.approx(1.4 * 0.98), pytest.approx(1.4 * 1.04))
            assert r["half_spread"] == pytest.approx(0.5 * 1.4 * 0.06)
            assert r["relative_spread"] == pytest.approx(0.06)
        else:
            assert r["half_spread"] == 0.0
    # a missing centre ring leaves the centre undefined, the range still measured
    no_centre = image_ring_spread([r for r in image if r["ring_bonds"] != 2.0 and r["N"] == 2432
                                   and r["stretching_moduli"] == "lattice-local"])
    assert no_centre[0]["centre"] is None and no_centre[0]["relative_spread"] is None
    assert no_centre[0]["high"] > no_centre[0]["low"]


def test_fold_convergence_recovers_per_parity_rates_and_the_ring_error():
    """Lattice folds deviating from the image's by c_p L0^b_p: the per-parity rates are the
    exponents, the image's error is half its ring spread, levels below min_N and the other
    site are left out."""
    from studies.continuum_limit import fold_convergence, rescaled_spec

    Ns = (812, 2432, 7292, 21872, 65612)
    L0 = {N: rescaled_spec(N, 1.0, 1.0).L0 for N in Ns}
    b, c = {0: 2.0, 1: 1.2}, {0: 0.8, 1: -2.5}
    from studies.continuum_limit import refinement_parity

    dev = lambda N: c[refinement_parity(N)] * L0[N] ** b[refinement_parity(N)]  # noqa: E731
    lat, img = _fold_records("five-fold", Ns, dev, lambda N: 3.0 - 1e-3 * (N % 7))
    lat2, img2 = _fold_records("six-fold", Ns, lambda N: 0.5, lambda N: 1.4)
    res = fold_convergence(lat + lat2, img + img2, "five-fold")
    assert res["N"] == [2432, 7292, 21872, 65612]
    assert res["L0"] == pytest.approx([L0[N] for N in res["N"]])
    for p in (0, 1):
        assert res["parity"][p]["exponent"] == pytest.approx(b[p], rel=1e-9)
        assert res["parity"][p]["stderr"] > 0.0
    for N, d, e, im in zip(res["N"], res["difference"], res["image_err"], res["image"]):
        assert d == pytest.approx(im * dev(N))
        assert e == pytest.approx(0.5 * im * 0.03)
    # the image's ring spread dominates the deviation's error
    lv = res["levels"][0]
    assert lv["deviation_err"] == pytest.approx(
        abs(1 + lv["deviation"]) * np.hypot(1e-4 / res["lattice"][0], res["image_err"][0] / res["image"][0]))


def test_fold_convergence_needs_two_levels():
    from adhesion_common.errors import ParameterError
    from studies.continuum_limit import fold_convergence

    lat, img = _fold_records("six-fold", (812, 2432), lambda N: 0.01, lambda N: 1.4)
    with pytest.raises(ParameterError, match="two N >= 2432"):
        fold_convergence(lat, img, "six-fold")
    with pytest.raises(ParameterError, match="two N"):
        fold_convergence(lat, img, "six-fold", min_N=812, centre_ring=3.0)
