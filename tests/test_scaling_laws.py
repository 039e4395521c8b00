"""Scaling laws of docs/model.md, scaling theory (studies.scaling) tested on the continuum shell.

Each test fits a log-log slope (studies.scaling.fit_power_law: least squares with a
Student-t 95 % interval) and asserts it within a stated tolerance of the theory's
exponent. Tolerances are for finite-range corrections of the asymptotic laws (stated
per test); docs/scaling.md has the numbers and the laws that fail.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from adhesion_common.errors import ParameterError
from fem_shell import api
from fem_shell.plate import plate_compression
from fem_shell.shell_setup import ShellSetup
from studies.scaling import (EXPONENTS, contact_area_I, contact_area_II, fit_power_law, fit_records,
                             force_I, force_II, indentation_I, indentation_II)

NU = 1.0 / 3.0


def test_power_law_fit_recovers_exponent_and_covers_it():
    """On noisy synthetic data the 95 % interval contains the true exponent in about 95 %
    of the trials, and the fit is exact without noise."""
    rng = np.random.default_rng(0)
    x = np.geomspace(1, 100, 12)
    assert fit_power_law(x, 3 * x**0.5).exponent == pytest.approx(0.5, abs=1e-12)
    hits = 0
    for _ in range(300):
        y = 2.0 * x**1.5 * np.exp(0.05 * rng.standard_normal(x.size))
        hits += fit_power_law(x, y).contains(1.5)
    assert 0.90 < hits / 300 < 0.99
    recs = [{"H": float(v), "r": float(math.sqrt(v)), "regime": "buckled"} for v in x] + [{"H": 1.0, "r": None}]
    assert fit_records(recs, "r", "H").exponent == pytest.approx(0.5, abs=1e-12)
    with pytest.raises(ParameterError):
        fit_power_law([1, 2], [1, 2])


def test_theory_functions_have_the_stated_exponents():
    """The closed forms obey the exponents listed in EXPONENTS (self-consistency)."""
    H = np.geomspace(1e-3, 1e-1, 5)
    assert fit_power_law(H, [force_I(1e3, 0.01, v, 1.0) for v in H]).exponent == pytest.approx(EXPONENTS["force_I"][2])
    assert fit_power_law(H, [force_II(1e3, 0.01, v, 1.0) for v in H]).exponent == pytest.approx(EXPONENTS["force_II"][2])
    v = np.geomspace(0.1, 10, 5)
    assert fit_power_law(v, [indentation_I(a, 1e3, 1.0) for a in v]).exponent == pytest.approx(0.5)
    assert fit_power_law(v, [indentation_II(a, 1e3, 0.01, 1.0) for a in v]).exponent == pytest.approx(1.0)
    # the buckling criterion: S_I = S_II exactly at H = h
    assert contact_area_I(0.01, 1.0) == pytest.approx(contact_area_II(0.01, 0.01, 1.0))


def _plate_curve(H_over_h, h=0.01, n_el=200):
    R, Yh = 1.0, 1.0
    kappa = Yh * h * h / (12 * (1 - NU * NU))
    c = plate_compression(Yh, kappa, R, h * np.asarray(H_over_h), n_el=n_el, grading=1.0, smoothing=1e-2)
    assert c.converged.all()
    assert np.allclose(c.F, c.F_floor, rtol=1e-6)  # both plates carry the same load
    return c.H / h, c.F, R, Yh, h


def test_plate_force_is_hookean_before_buckling():
    """f_I ~ Yh h H / R: slope 1 within 0.06 for H/h in [0.05, 0.5] (h/R = 0.01; the contact
    disk's growth softens and then stiffens the response at H ~ h), and the stiffness is
    Reissner's (two poles in series) within 5 %."""
    x, F, R, Yh, h = _plate_curve(np.geomspace(0.05, 0.5, 8))
    fit = fit_power_law(x, F)
    assert abs(fit.exponent - 1.0) < 0.06
    k_reissner = 4 * Yh * h / (R * math.sqrt(3 * (1 - NU * NU))) / 2
    assert F[0] / (x[0] * h) == pytest.approx(k_reissner, rel=0.05)


@pytest.mark.slow
def test_plate_force_follows_pogorelov_after_buckling():
    """f_II ~ H^(1/2) once the caps have inverted: slope within 0.06 of 1/2 over H/h in
    [20, 45] (h/R = 0.01; the local exponent falls monotonically towards 1/2 from above,
    as for the point load: the fit over [10, 45] is steeper); the slope is 1 at small H."""
    H = np.concatenate([np.geomspace(0.05, 1.0, 10), np.geomspace(1.05, 45.0, 120)])
    x, F, *_ = _plate_curve(H)
    late = fit_power_law(x[(x >= 20) & (x <= 45)], F[(x >= 20) & (x <= 45)])
    early = fit_power_law(x[(x >= 10) & (x <= 45)], F[(x >= 10) & (x <= 45)])
    assert abs(late.exponent - 0.5) < 0.06
    assert late.exponent < early.exponent  # approached from above
    assert abs(fit_power_law(x[x < 0.5], F[x < 0.5]).exponent - 1.0) < 0.06


def _buckled_states(Cs: float, n_el: int = 60, n_steps: int = 24, L0: float = 0.1):
    """Stable buckled equilibria on the S-curve at fixed C_s (pole-distance sweep, C_b free)."""
    S = ShellSetup(N=812, Cs=Cs, Cb=40.0, L0=L0, n_el=n_el)
    sw = api.pole_distance_sweep(S, H_end_over_R=0.45, n_steps=n_steps)
    R = S.R
    rows = []
    for H, Cb, m, u in zip(sw.H, sw.Cb, sw.morse_index, sw.states):
        s = S.with_(Cb=float(Cb))
        ob = api.observe(s, u, s.coefficients())
        if m == 0 and ob["buckled"] and 0.15 * R <= H <= 0.45 * R:
            rows.append({"H": H, "r": ob["r"], "w": ob["w"], "h": s.continuum().h, "R": R, "Cb": Cb})
    return rows


def test_ring_radius_grows_as_root_of_indentation():
    """r ~ (H R)^(1/2) on the stable buckled branch at the publication's parameters
    (N = 812, C_s = 900, L0 = 0.1): slope within 0.05 of 1/2 over H/R in [0.15, 0.45]
    (the mirror-inverted cap has r^2 = H R (1 - H/(4R)): -0.03 on this range)."""
    rows = _buckled_states(900.0)
    assert len(rows) >= 5
    fit = fit_records(rows, "r", "H")
    assert abs(fit.exponent - 0.5) < 0.05


@pytest.mark.slow
def test_strip_width_scales_with_root_of_thickness():
    """w ~ (h R)^(1/2) on the buckled branch: at C_s = 300, 900, 2700 (h varies 2.3x),
    H/R in [0.15, 0.45], slope of w against h R within 0.12 of 1/2 (w is a quartile width
    of a sampled density: +-5 % scatter), and w / (h R)^(1/2) of order one."""
    rows = []
    for Cs in (300.0, 900.0, 2700.0):
        rows += _buckled_states(Cs, n_el=100, n_steps=30)
    for r in rows:
        r["hR"] = r["h"] * r["R"]
    fit = fit_records(rows, "w", "hR")
    assert abs(fit.exponent - 0.5) < 0.12
    ratio = [r["w"] / math.sqrt(r["hR"]) for r in rows]
    assert 0.7 < min(ratio) and max(ratio) < 1.6


def test_soft_contact_indentation_is_linear_in_adhesion():
    """The disk-regime law H_I ~ v^(1/2) fails at the publication's parameters: the wall's
    1/z^3 tail reaches the whole shell (sigma ~ R), so adhesion acts as a distributed load
    and the flattened shell responds linearly, H ~ v (slope within 0.1 of 1, and the
    95 % interval excludes 1/2). N = 812, C_s = 900, C_b = 50, eps in [0.25, 2]."""
    eps = np.geomspace(0.25, 2.0, 5)
    H = []
    for e in eps:
        eq = api.solve_equilibrium(ShellSetup(N=812, Cs=900.0, Cb=50.0, eps=float(e), n_el=60))
        assert eq.converged and not eq.observables["buckled"]
        H.append(eq.observables["H"])
    fit = fit_power_law(eps, H)
    assert abs(fit.exponent - 1.0) < 0.1
    assert not fit.contains(0.5)


@pytest.mark.slow
def test_transition_indentation_is_proportional_to_thickness():
    """H_c = c h: the cusp for N = 92, 272, 812, 2432 (h/R from 0.15 to 0.04) gives H_c/R
    against h/R with slope within 0.15 of 1 (measured 1.10: c drifts from 2.9 to 2.5 as
    sigma/R falls with N) and c = H_c/h between 2 and 3.5. In sigma units the fit is
    ill-conditioned (h_c varies only 1.45x because R grows with N), hence R units."""
    rows = []
    brackets = {92: (5.0, 60.0), 272: (20.0, 200.0), 812: (100.0, 900.0), 2432: (200.0, 2000.0)}
    for N, bracket in brackets.items():
        c = api.locate_cusp(ShellSetup(N=N, Cs=bracket[1], Cb=40.0, n_el=100), Cs_bracket=bracket)
        assert c.converged
        rows.append({"H_c": c.H_over_R_c, "h_c": c.h_over_R_c, "c": c.H_over_h_c})
    fit = fit_records(rows, "H_c", "h_c")
    assert abs(fit.exponent - 1.0) < 0.15
    assert all(2.0 < r["c"] < 3.5 for r in rows)


def _zone_fit(L0: float, Cs: float, eps: float, Cbs=(8.0, 16.0, 32.0)):
    from fem_shell.observables import deformation_zone_radius

    hR, d, Hh = [], [], []
    for Cb in Cbs:
        S = ShellSetup(N=812, Cs=Cs, Cb=Cb, L0=L0, eps=eps, n_el=100)
        eq = api.solve_equilibrium(S)
        assert eq.converged and not eq.observables["buckled"]
        h = S.continuum().h
        hR.append(h * S.R)
        d.append(deformation_zone_radius(S.meridian(), eq.u))
        Hh.append(eq.observables["H"] / h)
    return fit_power_law(hR, d), max(Hh)


@pytest.mark.slow
def test_disk_size_law_fails_at_soft_contact_and_returns_when_sharp():
    """d ~ (h R)^(1/2) (case I), d the tolerance-free size of the deformed zone, H < h.

    At the publication's L0 = 0.1 (sigma/R = 1.3) the whole lower half is pulled by the
    wall's tail and d does not depend on h at all (slope below 0.05); with sharp contact
    (L0 = 10: sigma/R = 0.013, same FvK number and v R^2/kappa) the slope is within 0.15
    of 1/2 (measured 0.40: h/R = 0.01-0.02 is not yet thin, the zone is 0.2-0.26 R)."""
    soft, _ = _zone_fit(0.1, 1e4, 1.0)
    assert abs(soft.exponent) < 0.05
    sharp, Hh = _zone_fit(10.0, 1e4, 0.05)
    assert Hh < 0.2  # shallow: the linear (case I) regime
    assert abs(sharp.exponent - 0.5) < 0.15
