"""The lattice's energies on the local-moduli FEM's S-curve (studies.cusp_resolution): the
one-mode reduction returns the FEM's own S-curve from the FEM's energies, the mapped shapes
carry the FEM's bead-sampled adhesion, and a fold pair is seen where there is one (N = 92,
cheap); the N = 812 and 2432 cusps are slow."""
from __future__ import annotations

import numpy as np
import pytest

from studies import cusp_resolution as X

#: N = 92's critical states lie at H/R = 0.3-0.6 (docs/comparison.md, section 4)
WINDOW_92 = (0.1, 0.6)


@pytest.fixture(scope="module")
def family_92():
    S, sw = X.fem_family(92, "five-fold", 17.85, n_el=30, H_end_over_R=0.7, n_steps=40)
    return S, sw, X.path_energies(S, sw, "five-fold")


def test_reduction_with_the_fems_energies_is_the_fems_s_curve(family_92):
    """Each sweep state is a free equilibrium at its own C_b, so the energy along the family is
    stationary there and only there: C_b(H) from the FEM's energy parts is the sweep's C_b
    (to the finite differences along H)."""
    S, sw, pe = family_92
    cb = X.reduced_cb(pe["H"], *(pe["fem"][k] for k in X.PARTS), pe["Cs"])
    h = pe["H"] / pe["R"]
    m = (h > WINDOW_92[0]) & (h < WINDOW_92[1])
    assert m.sum() > 10
    dev = np.abs(cb[m] / pe["Cb"][m] - 1.0)
    # the first point sits where C_b still falls steeply from the sphere's, on a coarser step
    assert dev.max() < 3e-2 and dev[1:].max() < 5e-3


def test_mapped_shapes_carry_the_bead_sampled_adhesion(family_92):
    """The bead-sampled FEM sums the wall over the lattice's beads at their reference
    arclengths, which is where the map puts them: both models' W agree on every state."""
    _, _, pe = family_92
    assert np.abs(pe["lattice"]["W"] - pe["fem"]["W"]).max() < 1e-3 * np.abs(pe["fem"]["W"]).max()
    # the elastic energies are the two functionals' and differ
    assert not np.allclose(pe["lattice"]["e_s"], pe["fem"]["e_s"], rtol=1e-3)


def test_max_slope_sees_a_fold_pair():
    """An S-curve with a fold pair (C_b falls, rises, falls) has a positive largest slope; a
    monotone one has a negative one."""
    H = np.linspace(0.0, 1.0, 201)
    R = 1.0
    s_curve = np.exp(-2.0 * H - 0.4 * np.sin(2 * np.pi * H))
    monotone = np.exp(-2.0 * H - 0.25 * np.sin(2 * np.pi * H))
    assert X.max_slope(H, s_curve, R, (0.0, 1.0))[0] > 0
    assert X.max_slope(H, monotone, R, (0.0, 1.0))[0] < 0


@pytest.mark.slow
@pytest.mark.parametrize("site, Cs_fem, sign", [("five-fold", 338.8, -1), ("six-fold", 122.8, +1)])
def test_lattice_energies_move_the_n812_cusp_towards_the_lattice(site, Cs_fem, sign):
    """At N = 812 the lattice's own energies on the local-moduli FEM's critical states move the
    reduced cusp down on the five-fold vertex and up on the six-fold one, the directions in
    which the lattice's critical point (253 +- 13 and 173 +- 17) lies from the FEM's; the FEM's
    own energies on the same family put it back at the FEM's cusp (within 2 %)."""
    S, sw = X.fem_family(812, site, Cs_fem)
    pe = X.path_energies(S, sw, site)
    own = X.reduced_cusp(pe, "fem", "fem", "fem")
    lat = X.reduced_cusp(pe)
    assert own["Cs_c"] == pytest.approx(Cs_fem, rel=2e-2)
    assert sign * (lat["Cs_c"] - own["Cs_c"]) > 0.05 * Cs_fem


def test_full_plan_resolves_cusps_it_computes():
    """Every cusp the full plan takes apart is one of its local-moduli cusps (else the part
    would be skipped), and its lattice C_s values bracket the reproduction's pole-balanced
    critical point of that N and site from both sides (when the reproduction's file is there)."""
    from studies.compare_report import FULL, discrete_critical_rows

    known = {(r["N"], r["rest_on"]): r["Cs_c"] for r in discrete_critical_rows(FULL.discrete_critical_csv)
             if "pole-balanced" in r["method"]}
    assert FULL.critical_resolution
    for N, site, lattice_Cs in FULL.critical_resolution:
        assert N in FULL.critical_N and site in FULL.critical_local_moduli
        if lattice_Cs and (N, site) in known:
            assert min(lattice_Cs) < known[(N, site)] < max(lattice_Cs)


def test_s_curve_folds_are_the_extrema():
    """The folds of C_b(H) = exp(-2 H - 0.4 sin 2 pi H) (falls, rises, falls) are its local
    minimum and maximum, where d ln C_b/dH = -2 - 0.8 pi cos(2 pi H) vanishes."""
    H = np.linspace(0.0, 1.0, 401)
    f = lambda x: np.exp(-2.0 * x - 0.4 * np.sin(2 * np.pi * x))  # noqa: E731
    lo, hi = X.s_curve_folds(H, f(H), 1.0, (0.0, 1.0))
    h = np.arccos(-2.0 / (0.8 * np.pi)) / (2 * np.pi)  # the fold nearer H = 0
    assert lo == pytest.approx(f(h), rel=1e-5) and hi == pytest.approx(f(1.0 - h), rel=1e-5)
    assert X.s_curve_folds(H, np.exp(-2.0 * H), 1.0, (0.0, 1.0)) == (None, None)
