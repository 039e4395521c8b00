"""The reproduction studies: transition analysis, critical-point extrapolation, fits, report.

The default tests check the study functions on synthetic data with known answers and on
tiny grids at N = 92 (seconds). The physics of the publication is asserted on the quick
reproduction at N = 812 in the slow test at the end (minutes; ``pytest -m slow``).
"""
import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from scipy.stats import spearmanr

from adhesion_common.regime import INVERSION_RATIO
from studies.reproduce import MIRROR_BOUND, MIRROR_MAX_H, Plan, mirror_defect, ring_fit, reproduce, undeformed_deltas
from studies.transitions import (LineResult, PointStore, analyse_line, critical_point, equal_energy, has_jump,
                                 is_buckled, line_branches)


def _rec(cb, E, H=0.1, R=1.0):
    return {"Cb": cb, "E_tot": E, "H": H, "R": R}


def test_equal_energy_is_the_crossing_of_the_branches():
    # E linear in t = ln Cb on both branches: PCHIP reproduces lines, the root is exact
    t = np.linspace(math.log(2.0), math.log(4.0), 7)
    unb = [_rec(math.exp(x), 1.0 - 2.0 * x, H=0.05) for x in t]
    buck = [_rec(math.exp(x), 0.2 - 1.0 * x, H=0.4) for x in t[:5]]   # exists only below ~3.3
    eq = equal_energy(unb, buck)
    assert eq["Cb"] == pytest.approx(math.exp(0.8), rel=1e-9)      # 1 - 2t = 0.2 - t
    assert eq["H_over_R_buckled"] - eq["H_over_R_unbuckled"] == pytest.approx(0.35)
    # no crossing inside the common range: no equal-energy point
    assert equal_energy(unb, [_rec(r["Cb"], r["E_tot"] - 5.0) for r in unb]) is None


def _mean_field_lines(Cs_c=180.0, lncb=(1.0, 0.002), A=0.02, B=3e-4, N=812, R=0.75, L0=0.1):
    lines = []
    for cs in (100.0, 150.0, 200.0, 300.0, 500.0, 900.0):
        cb = math.exp(lncb[0] + lncb[1] * cs)
        lr = LineResult(N=N, Cs=cs, protocol="pole-balanced", rest_on="five-fold", R=R, L0=L0,
                        kind="continuous" if cs < Cs_c else "discontinuous")
        if cs > Cs_c:
            w = B * (cs - Cs_c) ** 1.5
            lr.Cb_spinodal_low, lr.Cb_spinodal_high = cb * math.exp(-w / 2), cb * math.exp(w / 2)
            lr.dH_over_R = lr.dH_over_R_equal_energy = A * math.sqrt(cs - Cs_c)
            lr.jump_persists = True
            lr.Cb_jump_from_sphere = lr.Cb_spinodal_low
            lr.Cb_equal_energy = cb
            lr.H_over_R_transition = 0.3 - 1e-4 * cs
        lines.append(lr)
    return lines


def test_critical_point_recovers_mean_field_data():
    cp = critical_point(_mean_field_lines(), fit_points=3)
    assert cp["Cs_c"] == pytest.approx(180.0, rel=1e-9) and cp["Cs_c_err"] < 1e-6
    assert cp["Cb_c"] == pytest.approx(math.exp(1.0 + 0.002 * 180.0), rel=1e-9)
    assert cp["H_over_R_c"] == pytest.approx(0.3 - 0.018, rel=1e-9)
    h = math.sqrt(8 * cp["Cb_c"] * 0.01 / cp["Cs_c"]) / 0.75      # docs/mapping.md
    assert cp["h_over_R_c"] == pytest.approx(h, rel=1e-12)
    assert cp["H_over_h_c"] == pytest.approx(cp["H_over_R_c"] / h, rel=1e-12)


def test_critical_point_error_covers_disagreeing_estimates():
    lines = _mean_field_lines()
    for lr in lines:   # the loop closes at 160, the jumps at 180
        if lr.kind == "discontinuous":
            w = 3e-4 * (lr.Cs - 160.0) ** 1.5
            cb = lr.Cb_equal_energy
            lr.Cb_spinodal_low, lr.Cb_spinodal_high = cb * math.exp(-w / 2), cb * math.exp(w / 2)
    cp = critical_point(lines, fit_points=3)
    roots = [float(e.split("=")[1].split("+-")[0]) for e in cp["estimates"].split(";")]
    assert min(roots) < cp["Cs_c"] < max(roots)
    assert cp["Cs_c_err"] >= 0.5 * (max(roots) - min(roots)) - 1e-9
    # one discontinuous line: no extrapolation, the direct bracket (150, 200) is the result
    cp = critical_point(lines[:3])
    assert (cp["Cs_c"], cp["Cs_c_err"]) == (175.0, 25.0) and cp["estimates"].startswith("bracket=")
    assert cp["rejected"].count("need 3") == 3
    # no continuous line below and too few discontinuous ones: nothing to say
    assert critical_point(lines[2:4]) is None


def _noisy(lines, rng, rel=0.03):
    for lr in lines:
        if lr.kind == "discontinuous":
            lr.dH_over_R *= 1 + rel * rng.standard_normal()
            lr.dH_over_R_equal_energy *= 1 + rel * rng.standard_normal()
            w = math.log(lr.Cb_spinodal_high / lr.Cb_spinodal_low) * (1 + rel * rng.standard_normal())
            lr.Cb_spinodal_low, lr.Cb_spinodal_high = lr.Cb_equal_energy * math.exp(-w / 2), lr.Cb_equal_energy * math.exp(w / 2)
    return lines


def _dense_mean_field_lines(Cs_c, cs_values, A=0.02, B=3e-4):
    out = []
    for cs in cs_values:
        lr = LineResult(N=812, Cs=cs, protocol="pole-balanced", rest_on="five-fold", R=0.75, L0=0.1,
                        kind="continuous" if cs < Cs_c else "discontinuous", jump_persists=False)
        cb = math.exp(1.8 - 1e-3 * cs)
        lr.Cb_jump_from_sphere, lr.H_over_R_transition = cb, 0.3 - 4e-4 * cs
        if cs > Cs_c:
            w = B * (cs - Cs_c) ** 1.5
            lr.Cb_spinodal_low, lr.Cb_spinodal_high = cb * math.exp(-w / 2), cb * math.exp(w / 2)
            lr.dH_over_R = lr.dH_over_R_equal_energy = A * math.sqrt(cs - Cs_c)
            lr.jump_persists = True
            lr.Cb_equal_energy = cb
        out.append(lr)
    return out


@pytest.mark.parametrize("Cs_c", [230.0, 265.0, 290.0])
def test_critical_point_finds_a_known_end_within_its_error(Cs_c):
    # mean-field data with 3 % noise on every jump and loop width, sampled like the runs
    rng = np.random.default_rng(int(Cs_c))
    cs = (100.0, 150.0, 200.0, 250.0, 300.0, 350.0, 400.0, 500.0, 700.0, 900.0)
    cp = critical_point(_noisy(_dense_mean_field_lines(Cs_c, cs), rng))
    assert abs(cp["Cs_c"] - Cs_c) <= cp["Cs_c_err"] < 0.25 * Cs_c, cp
    assert cp["Cs_bracket_low"] < Cs_c < cp["Cs_bracket_high"]
    # the transition line is interpolated through the critical point
    assert cp["Cb_c"] == pytest.approx(math.exp(1.8 - 1e-3 * Cs_c), abs=2 * cp["Cb_c_err"] + 1e-9)
    assert cp["H_over_R_c"] == pytest.approx(0.3 - 4e-4 * Cs_c, abs=2 * cp["H_over_R_c_err"] + 1e-9)


def test_critical_point_rejects_unphysical_extrapolations():
    lines = _dense_mean_field_lines(265.0, (100.0, 200.0, 250.0, 300.0, 350.0, 400.0, 500.0))
    disc = [lr for lr in lines if lr.kind == "discontinuous"]
    for lr in disc:
        # equal-energy jumps that shrink with Cs (no end towards small Cs), and a loop width
        # whose extrapolation lies far below every computed line
        lr.dH_over_R_equal_energy = 0.5 - 1e-3 * lr.Cs
        w = 1e-3 * (lr.Cs + 400.0) ** 1.5
        lr.Cb_spinodal_low, lr.Cb_spinodal_high = lr.Cb_equal_energy * math.exp(-w / 2), lr.Cb_equal_energy * math.exp(w / 2)
    cp = critical_point(lines)
    rejected = dict(e.split(": ", 1) for e in cp["rejected"].split(";"))
    assert set(rejected) == {"jump_equal_energy", "loop"}
    assert "slope" in rejected["jump_equal_energy"] and "not positive" in rejected["loop"]
    # the one valid extrapolation (the exact mean-field jump from the sphere) and, as it stands
    # alone, the direct bracket (250, 300)
    used = dict(e.split("=") for e in cp["estimates"].split(";"))
    assert set(used) == {"jump_sphere", "bracket"}
    assert float(used["jump_sphere"].split("+-")[0]) == pytest.approx(265.0, rel=1e-3)
    assert cp["Cs_c"] == pytest.approx(0.5 * (265.0 + 275.0), rel=1e-9)
    assert cp["Cs_c_err"] >= 0.5 * (275.0 - 265.0)
    # a root above the smallest Cs where a jump is seen is contradicted by that line
    for lr in disc:
        lr.dH_over_R = 0.02 * math.sqrt(max(lr.Cs - 320.0, 1.0))
    cp = critical_point(lines)
    assert "jump_sphere: root" in cp["rejected"] and "outside" in cp["rejected"]
    assert cp["estimates"].startswith("bracket=") and (cp["Cs_c"], cp["Cs_c_err"]) == (275.0, 25.0)
    # an extrapolation whose error exceeds half the range it must lie in says nothing more
    # (scattered jumps whose fit puts the root at 201 inside the range 100-300, +- 168)
    for lr, sign in zip(sorted(disc, key=lambda l: l.Cs), (1, -1, 1, -1, 1)):
        lr.dH_over_R = math.sqrt(4e-4 * (lr.Cs - 265.0) + 0.02 * sign)
    cp = critical_point(lines)
    rejected = dict(e.split(": ", 1) for e in cp["rejected"].split(";"))
    assert "exceeds half the Cs range" in rejected.get("jump_sphere", ""), cp["rejected"]
    assert cp["estimates"].startswith("bracket=")


def test_critical_point_adds_the_bracket_when_the_extrapolation_misses_it():
    # the data end at 180, but the line at 200 shows no jump: extrapolation and the direct
    # bracket (200, 300) disagree, and the disagreement enters the error
    lines = _mean_field_lines()
    for lr in lines:
        if lr.Cs == 200.0:
            lr.kind, lr.jump_persists = "continuous", False
            lr.dH_over_R = lr.dH_over_R_equal_energy = lr.Cb_spinodal_low = lr.Cb_spinodal_high = None
    cp = critical_point(lines)
    assert (cp["Cs_bracket_low"], cp["Cs_bracket_high"]) == (200.0, 300.0)
    names = [e.split("=")[0] for e in cp["estimates"].split(";")]
    assert "bracket" in names and len(names) >= 2
    assert 180.0 < cp["Cs_c"] < 250.0
    assert cp["Cs_c"] - cp["Cs_c_err"] <= 200.0


def test_ring_fit_finds_a_known_exponent():
    rng = np.random.default_rng(0)
    H = np.geomspace(0.1, 0.5, 25)
    r = 0.8 * H**0.5 * np.exp(0.02 * rng.standard_normal(H.size))
    recs = [{"H": h, "r": rr, "R": 1.0, "converged": True, "regime": "isotropic"} for h, rr in zip(H, r)]
    fit = ring_fit(recs)
    assert abs(fit["exponent"] - 0.5) < fit["ci95"] < 0.1
    recs[0]["regime"] = "disk"            # unbuckled states have no ring and are left out
    assert ring_fit(recs)["n"] == 24
    # beyond the shallow-cap window the exact cap geometry r^2 = H1 (2R - H1) bends the slope
    deep = [{"H": h, "r": math.sqrt(h / 2 * (2 - h / 2)), "R": 1.0, "converged": True, "regime": "isotropic"}
            for h in np.geomspace(0.6, 1.6, 10)]
    assert ring_fit(deep) is None and ring_fit(deep, H_max=None)["exponent"] < 0.45


def test_point_store_reuses_finished_points(tmp_path):
    s = PointStore(tmp_path)
    a = s.relax(32, 100.0, 2.0, "five-fold", "pole-balanced")
    b = s.relax(32, 100.0, 1.5, "five-fold", "pole-balanced", start=a)
    assert s.computed == 2 and b["sweep_init"] == "chain" and b["init"].endswith("final.vtu")
    s2 = PointStore(tmp_path)
    assert s2.relax(32, 100.0, 1.5, "five-fold", "pole-balanced", start=a) == b and s2.computed == 0
    c = s2.relax(32, 100.0, 1.5, "six-fold", "pole-balanced", start=a)  # the site is part of the id
    assert s2.computed == 1 and c["rest_on"] == "six-fold"


def test_line_analysis_is_consistent_and_resumable(tmp_path):
    # N = 92 (the smallest lattice whose inverted cap has a ring of beads inside its contact,
    # studies.transitions.RESOLVED_RING_IN_L0) and four grid points: the mechanics of the
    # analysis, not the physics
    out = tmp_path
    res = analyse_line(out, 92, 30.0, cb_max=0.5, cb_min=0.07, num=4, loop_points=1)
    assert res.kind in ("continuous", "discontinuous")
    br = line_branches(out, res)
    assert br["sphere"] and br["unbuckled"] and br["buckled"]
    assert not any(is_buckled(r) for r in br["unbuckled"]) and all(is_buckled(r) for r in br["buckled"])
    assert all(r["converged"] for v in br.values() for r in v)
    assert all(isinstance(r["stable"], bool) for v in br.values() for r in v)
    # the brackets were closed to the requested precision
    brackets = [res.sphere_brackets] + list(res.loop_brackets.get(k) for k in ("low", "high"))
    assert res.sphere_brackets
    for b in brackets:
        if b:
            assert b[0] / b[1] - 1 <= res.rel_tol / 2
    if res.kind == "discontinuous" and res.Cb_equal_energy is not None:
        assert res.Cb_spinodal_low < res.Cb_equal_energy < res.Cb_spinodal_high
    # a rerun computes nothing and gives the same answer
    store = PointStore(out)
    n = len(store.done)
    again = analyse_line(out, 92, 30.0, cb_max=0.5, cb_min=0.07, num=4, loop_points=1)
    assert len(PointStore(out).done) == n and again.row() == res.row()
    saved = json.loads((out / "line.json").read_text())
    assert saved["Cb_spinodal_low"] == res.Cb_spinodal_low


def test_undeformed_mesh_is_isotropic():
    # icosahedral symmetry forces the inertia tensor to be a multiple of the identity: its
    # eigenvalues agree to round-off, and Delta is zero up to the cancellation in its
    # numerator (~ machine epsilon)
    from discrete.mesh import geodesic_shell
    from discrete.observables import inertia_tensor

    for N, d in undeformed_deltas((32, 92, 272, 812, 2432)).items():
        w = np.linalg.eigvalsh(inertia_tensor(np.asarray(geodesic_shell(N).positions)))
        assert (w[-1] - w[0]) / w.mean() < 1e-13, N
        assert d < 1e-15, N


@pytest.mark.slow
def test_tiny_reproduction_writes_every_output(tmp_path):
    plan = Plan(n_main=32, groups=(("pole-balanced", "five-fold", 32),), cs_factors=(100.0, 500.0, 900.0),
                num=4, loop_points=1, multi_cs=(40.0,), multi_cb=(0.5,), workers=1)
    report, results, wall = reproduce(tmp_path, plan=plan, progress=None,
                                      studies=("sweeps", "transitions", "critical-points", "ring", "hysteresis",
                                               "regime-map"))
    text = report.read_text()
    assert "| published |" in text and "icosahedral" in text
    for f in ("transitions.csv", "critical_points.csv"):
        assert (tmp_path / f).exists()
    head = (tmp_path / "transitions.csv").read_text().splitlines()[0].split(",")
    assert head[:10] == ["N", "Cs", "protocol", "rest_on", "kind", "Cb_jump_from_sphere", "dH_over_R",
                         "Cb_spinodal_low", "Cb_spinodal_high", "Cb_equal_energy"]
    head = (tmp_path / "critical_points.csv").read_text().splitlines()[0].split(",")
    for c in ("N", "L0", "R", "R_over_L0", "Cs_c", "Cs_c_err", "Cb_c_err", "H_over_R_c_err", "h_over_R_c_err",
              "H_over_h_c_err", "protocol", "rest_on"):
        assert c in head
    for sr in results:
        for fig in sr.figures:
            assert (tmp_path / fig).exists() and (tmp_path / fig).with_suffix(".pdf").exists()


def test_mirror_defect_compares_with_the_strip_width():
    rec = {"Cs": 100.0, "Cb": 2.0, "L0": 0.1, "R": 0.75, "H1": 0.2, "H2": 0.15, "r": 0.3}
    dev, wr = mirror_defect(rec)
    assert dev == pytest.approx(0.25, rel=1e-12)
    h = math.sqrt(8 * 2.0 * 0.01 / 100.0)                       # docs/mapping.md, lattice
    assert wr == pytest.approx(math.sqrt(h * 0.75) / 0.3, rel=1e-12)
    assert mirror_defect(dict(rec, H2=0.2))[0] == 0.0            # the exact mirror image


def _state(cs, cb, regime, E, on_site=True, site="five-fold", stable=True):
    return {"Cs": cs, "Cb": cb, "regime": regime, "E_tot": E, "H": 0.3, "R": 0.75, "converged": True,
            "on_site": on_site, "contact_site": site, "stable": stable}


def test_protocol_differences_pairs_common_points_and_marks_rolled_ones():
    from studies.reproduce import protocol_differences

    pb = [_state(100.0, 20.0, "disk", -1.0, stable=False), _state(100.0, 3.0, "isotropic", -5.0),
          _state(900.0, 8.4, "small", -2.0, stable=False), _state(900.0, 1.0, "isotropic", -9.0)]
    tm = [_state(100.0, 20.0, "disk", -1.5, on_site=False, site="six-fold"), _state(100.0, 3.0, "isotropic", -5.0),
          _state(900.0, 8.4, "disk", -2.1, on_site=False, site="six-fold"), _state(500.0, 2.0, "isotropic", -3.0)]
    # a pole-balanced state that drifted off by round-off and is stable: the same state, not rolled
    pb.append(_state(60.0, 1.5, "anisotropic", -4.0, on_site=False, site="face"))
    tm.append(_state(60.0, 1.5, "anisotropic", -4.0, on_site=False, site="face"))
    rows = protocol_differences(pb, tm)
    assert [(r["Cs"], r["Cb"]) for r in rows] == [(60.0, 1.5), (100.0, 20.0), (100.0, 3.0), (900.0, 8.4)]
    assert [r["differs"] for r in rows] == [False, True, False, True]     # (500, 2) has no twin
    # a saddle that escapes to a deeper state on its own site differs too
    pb[1]["stable"] = False
    assert protocol_differences(pb, tm)[2]["differs"] and not protocol_differences(pb, tm)[2]["rolled"]
    rows = rows[1:]
    assert rows[0]["rolled"] and rows[0]["contact_site"] == "six-fold" and rows[0]["regime_true_minimum"] == "disk"
    assert rows[2]["regime_pole_balanced"] == "small" and rows[2]["regime_true_minimum"] == "disk"


def test_cli_rejects_a_group_outside_the_plan(tmp_path):
    for bad in ("true-minimum/face/812", "true-minimum/812"):
        p = subprocess.run([sys.executable, "-m", "studies.cli.main", "reproduce", "--group", bad, "--report-only",
                            "--out", str(tmp_path)], capture_output=True, text=True)
        assert p.returncode == 2, p.stderr
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and "group" in lines[0] and "Traceback" not in p.stderr


def test_cli_rejects_an_unknown_study(tmp_path):
    p = subprocess.run([sys.executable, "-m", "studies.cli.main", "reproduce", "bogus", "--out", str(tmp_path)],
                       capture_output=True, text=True)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "study" in lines[0] and "Traceback" not in p.stderr


# ---------------------------------------------------------------- the physics, on the quick run
@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    # one worker process: the quick mode's time budget holds on one core
    report, results, wall = reproduce(out, quick=True, progress=None, workers=1)
    from studies.reproduce import _LINES

    lines = {k: v for (o, k), v in _LINES.items() if o == str(out)}
    return out, lines


@pytest.mark.slow
def test_quick_reproduction_physics(quick_run):
    out, lines = quick_run
    five = {k[1]: v for k, v in lines.items() if k[0] == 812 and k[2] == "five-fold" and k[3] == "pole-balanced"}
    # the method of study 2 on the quick grid: discontinuous at Cs = 900, continuous at Cs = 100
    assert five[900.0].kind == "discontinuous"
    assert five[100.0].kind == "continuous"
    # the equal-energy Cb lies inside the loop wherever the transition is discontinuous
    for lr in lines.values():
        if lr.kind == "discontinuous" and lr.Cb_equal_energy is not None:
            assert lr.Cb_spinodal_low < lr.Cb_equal_energy < lr.Cb_spinodal_high, lr
    recs = [r for lr in five.values() for v in line_branches(out / "lines" / "N812" / "five-fold" /
                                                             "pole-balanced" / f"Cs{lr.Cs:g}", lr).values()
            for r in v if r["converged"]]
    # S < 0 (oblate) wherever the shell is flattened or isotropically buckled
    assert all(r["S"] < 0 for r in recs if r["regime"] in ("disk", "isotropic"))
    # mirror buckling: H2 = H1 up to the bending strip, |H1 - H2| / H1 <= MIRROR_BOUND * w / r
    # with w = (h R)^(1/2) (studies.reproduce.mirror_defect). A fixed depth does not select
    # developed buckling: a thick shell (C_s = 100, h = 0.09 R) inverts at H ~ 0.4 R with
    # w / r ~ 0.55, where H2 / H1 ~ 0.6 is the mirror image minus its strip, not a defect
    iso = [mirror_defect(r) for r in recs if r["regime"] == "isotropic" and r["H"] <= MIRROR_MAX_H * r["R"]]
    assert iso and all(dev <= MIRROR_BOUND * wr for dev, wr in iso), max(dev / wr for dev, wr in iso)
    # the bound is tighter than the label's own (H2 > H1 / 2) on developed caps, and the
    # departure from the mirror image shrinks as the strip narrows against the ring
    assert sum(1 for _, wr in iso if MIRROR_BOUND * wr < 1.0 - INVERSION_RATIO) >= 3
    assert spearmanr([wr for _, wr in iso], [dev for dev, _ in iso])[0] > 0.5
    # the ring radius grows as the square root of the indentation
    fit = json.loads((out / "ring_fit.json").read_text())
    assert abs(fit["exponent"] - 0.5) <= fit["ci95"]
    # the critical point of both starts at N = 812: the end lies between a line without a jump
    # and one with a jump of that start, and the stated error reaches that bracket
    with open(out / "critical_points.csv", newline="") as fh:
        cps = {r["rest_on"]: r for r in csv.DictReader(fh) if r["N"] == "812" and r["protocol"] == "pole-balanced"}
    assert set(cps) == {"five-fold", "six-fold"}
    for ro, cp in cps.items():
        lo, hi, cs_c, err = (float(cp[k]) for k in ("Cs_bracket_low", "Cs_bracket_high", "Cs_c", "Cs_c_err"))
        assert not has_jump(lines[(812, lo, ro, "pole-balanced")]) and has_jump(lines[(812, hi, ro, "pole-balanced")])
        assert cs_c - err <= hi and cs_c + err >= lo and err > 0


def test_a_loop_that_rolled_off_the_start_site_does_not_count():
    # the buckled branch of the line at 200 ended on another site: its loop says nothing about
    # this site, and its jump from the sphere does not persist, so the bracket is (200, 300)
    lines = _mean_field_lines()
    for lr in lines:
        if lr.Cs == 200.0:
            lr.loop_on_site, lr.jump_persists = False, False
    cp = critical_point(lines)
    assert (cp["Cs_bracket_low"], cp["Cs_bracket_high"]) == (200.0, 300.0)
    assert "bracket=" in cp["estimates"]
    on = critical_point(_mean_field_lines())
    assert (on["Cs_bracket_low"], on["Cs_bracket_high"]) == (150.0, 200.0) and "bracket" not in on["estimates"]


def test_a_dimple_of_the_pole_bead_is_not_a_buckled_cap():
    # the rule's threshold lies between the first (L0) and second (sqrt 3 L0) neighbour
    # distances of the lattice; it scales with L0 and leaves states without a ring alone
    from studies.transitions import RESOLVED_RING_IN_L0

    assert 1.0 < RESOLVED_RING_IN_L0 < math.sqrt(3.0)
    for L0 in (0.1, 0.05):
        inverted = {"regime": "anisotropic", "L0": L0, "H": 0.06, "R": 0.25}
        assert not is_buckled(dict(inverted, r=1.0 * L0))            # ring of contact = the pole's neighbours
        assert is_buckled(dict(inverted, r=math.sqrt(3.0) * L0))     # a ring of beads inside the contact
        assert is_buckled(dict(inverted, r=None))
        assert not is_buckled({"regime": "disk", "L0": L0, "r": 5 * L0})


def _step(cb_a, H_a, cb_b, H_b):
    from studies.transitions import Step

    return Step({"Cb": cb_a, "H": H_a, "R": 1.0}, {"Cb": cb_b, "H": H_b, "R": 1.0}, [], [abs(H_b - H_a)])


def test_a_loop_ends_on_the_branch_the_unbuckled_shell_snaps_into():
    from studies.transitions import same_branch

    # the unbuckled branch ends at Cb = 1.0, jumping from H = 0.2 to 0.5
    lo = _step(1.0, 0.2, 0.99, 0.5)
    hi = _step(1.2, 0.25, 1.19, 0.45)                      # the up branch ends above: an open loop
    on = [{"Cb": c, "H": 0.5 - 0.3 * (c - 0.99), "R": 1.0} for c in (0.5, 0.8, 1.1, 1.19)]
    deep = [dict(r, H=r["H"] + 0.5) for r in on]          # a deeper branch: its H is another lattice step down
    assert same_branch(lo, hi, on, rel_tol=0.01) is True
    assert same_branch(lo, hi, deep, rel_tol=0.01) is False
    # an up branch that ends below the lower spinodal (beyond the precision) is another branch
    assert same_branch(lo, _step(0.9, 0.25, 0.89, 0.45), [r for r in on if r["Cb"] <= 0.89], rel_tol=0.01) is False
    # both ends at one C_b within the precision (a continuous line): undetermined
    assert same_branch(lo, _step(1.0, 0.2, 0.995, 0.21), [r for r in on if r["Cb"] < 0.9], rel_tol=0.01) is None
    # such a loop is no loop of the transition: its line enters the critical point by its jump alone
    lines = _mean_field_lines()
    for lr in lines:
        if lr.Cs == 200.0:
            lr.loop_same_branch, lr.jump_persists = False, False
    cp = critical_point(lines)
    assert (cp["Cs_bracket_low"], cp["Cs_bracket_high"]) == (200.0, 300.0)


def test_an_isolated_jump_below_a_continuous_line_does_not_move_the_end():
    # the discontinuous run comes down from large C_s and ends between 150 and 200; a jump at
    # C_s = 100 below the continuous line at 150 belongs to something else
    lines = _mean_field_lines()
    ref = critical_point(_mean_field_lines())
    for lr in lines:
        if lr.Cs == 100.0:
            lr.kind, lr.jump_persists, lr.dH_over_R = "continuous", True, 0.3
    cp = critical_point(lines)
    assert (cp["Cs_bracket_low"], cp["Cs_bracket_high"]) == (150.0, 200.0)
    assert cp["Cs_c"] == pytest.approx(ref["Cs_c"]) and cp["n_lines"] == ref["n_lines"]
