"""Mappings between discrete and continuum constants, and the lattice's measured constants."""
from __future__ import annotations

import math

import numpy as np
import pytest

from adhesion_common.errors import ParameterError
from adhesion_common.mapping import (MAPPINGS, canonical_mapping, continuum_to_discrete, discrete_to_continuum,
                                     effective_thickness, mapping_coefficients, thickness_to_discrete)
from discrete.elastic_constants import (flat_patch_moduli, measure_constants, sphere_bulk_modulus,
                                        sphere_gaussian_modulus, sphere_mode_rigidity)


@pytest.mark.parametrize("Cs, Cb, L0", [(900.0, 5.0, 0.1), (150.0, 9.0, 0.1), (3.0, 0.01, 0.37)])
def test_lattice_mapping_is_spec_formula(Cs, Cb, L0):
    c = discrete_to_continuum(Cs, Cb, L0, N=812, R=0.75)
    assert c.mapping == "lattice"
    assert c.Yh == pytest.approx(2 * Cs / (math.sqrt(3) * L0**2), rel=1e-13)
    assert c.h == pytest.approx(math.sqrt(8 * Cb * L0**2 / Cs), rel=1e-13) == effective_thickness(Cs, Cb, L0)
    assert c.Y == pytest.approx(Cs**1.5 / (math.sqrt(6) * Cb**0.5 * L0**3), rel=1e-13)
    # the two defining relations of docs/mapping.md and the thin-plate moduli of docs/fem.md
    assert Cs / L0**2 == pytest.approx(math.sqrt(3) / 2 * c.Y * c.h, rel=1e-13)
    assert Cb == pytest.approx(math.sqrt(3) / 16 * c.Y * c.h**3, rel=1e-13)
    assert c.kappa == pytest.approx(c.Y * c.h**3 / (12 * (1 - c.nu**2)), rel=1e-13)
    assert c.kappa_bar == pytest.approx(-c.Y * c.h**3 / (12 * (1 + c.nu)), rel=1e-13)
    assert c.foppl_von_karman == pytest.approx(c.Yh * 0.75**2 / c.kappa, rel=1e-13)
    assert c.bead_density == pytest.approx(812 / (4 * math.pi * 0.75**2), rel=1e-13)


@pytest.mark.parametrize("mapping", MAPPINGS)
def test_round_trips(mapping):
    rng = np.random.default_rng(3)
    for Cs, Cb, L0 in zip(10 ** rng.uniform(0, 3, 5), 10 ** rng.uniform(-2, 3, 5), rng.uniform(0.05, 1, 5)):
        c = discrete_to_continuum(Cs, Cb, L0, N=272, mapping=mapping)
        assert continuum_to_discrete(c.Yh, c.kappa, L0, N=272, mapping=mapping) == pytest.approx((Cs, Cb), rel=1e-12)
        assert thickness_to_discrete(c.h, c.Y, L0, N=272, mapping=mapping) == pytest.approx((Cs, Cb), rel=1e-12)
        # and the other way round
        Yh, kappa = 10 ** rng.uniform(1, 5), 10 ** rng.uniform(-1, 2)
        Cs2, Cb2 = continuum_to_discrete(Yh, kappa, L0, N=272, mapping=mapping)
        c2 = discrete_to_continuum(Cs2, Cb2, L0, N=272, mapping=mapping)
        assert (c2.Yh, c2.kappa) == pytest.approx((Yh, kappa), rel=1e-12)


def test_mapping_names_and_errors():
    assert canonical_mapping("seung-nelson") == "lattice"
    with pytest.raises(ParameterError, match="mapping must be one of lattice, measured"):
        discrete_to_continuum(1, 1, 0.1, mapping="nope")
    with pytest.raises(ParameterError, match="needs the bead number"):
        mapping_coefficients("measured")
    with pytest.raises(ParameterError, match="Yh"):
        continuum_to_discrete(-1.0, 1.0, 0.1)


def test_flat_patch_moduli_are_the_lattice_formulas():
    """Small stretches of the flat spring lattice (transverse strain relaxed) give
    Yh = 2 C_s/(sqrt(3) a^2), nu = 1/3 and B = Yh / (2 (1 - nu)); the affine state is
    in force balance (a Bravais lattice has no internal relaxation)."""
    for a in (0.1, 0.7):
        f = flat_patch_moduli(a)
        assert f.Yh == pytest.approx(2 / (math.sqrt(3) * a * a), rel=1e-6)
        assert f.nu == pytest.approx(1 / 3, abs=1e-6)
        assert f.B == pytest.approx(f.Yh / (2 * (1 - f.nu)), rel=1e-6)
        assert f.interior_force < 1e-6


def test_sphere_moduli_approach_the_flat_lattice_under_refinement():
    """The geodesic sphere's bulk modulus and its l = 2 bending rigidity tend to the flat
    lattice's values as the lattice gets finer relative to R (errors shrink)."""
    B_flat = math.sqrt(3) / 2
    errB = [abs(sphere_bulk_modulus(N) * 0.01 / B_flat - 1) for N in (272, 812, 2432)]
    assert errB[0] > errB[1] > errB[2] and errB[1] < 0.005
    errk = [abs(sphere_mode_rigidity(N, 2) / (math.sqrt(3) / 2) - 1) for N in (272, 812, 2432)]
    assert errk[0] > errk[1] > errk[2] and errk[1] < 0.02


def test_gaussian_modulus_is_minus_four_thirds_kappa():
    """E_b(sphere) = 4 pi (2 kappa + kappa_G) with the measured kappa gives the lattice's
    kappa_G ~ -4 kappa/3, far from the thin-plate -(1 - nu) kappa = -2 kappa/3."""
    for N in (812, 2432):
        k = sphere_mode_rigidity(N, 2)
        ratio = sphere_gaussian_modulus(N, k) / k
        assert ratio == pytest.approx(-4 / 3, abs=0.03)


def test_measured_mapping_uses_the_measurements():
    m = measure_constants(812)
    c = discrete_to_continuum(900.0, 5.0, 0.1, N=812, R=0.75, mapping="measured")
    lat = discrete_to_continuum(900.0, 5.0, 0.1, N=812, R=0.75)
    assert c.mapping == "measured"
    assert c.kappa == pytest.approx(m.kappa_factor * 5.0, rel=1e-14)
    assert c.kappa_bar / c.kappa == pytest.approx(m.gauss_ratio, rel=1e-14)
    assert c.Yh == pytest.approx(2 * m.details["sphere_B_per_Cs_L0^-2"] * (1 - m.nu) * 900 / 0.01, rel=1e-12)
    # a few per cent from the formula in kappa and Yh, a factor 2 in kappa_bar
    assert 0 < abs(c.kappa / lat.kappa - 1) < 0.03 and abs(c.Yh / lat.Yh - 1) < 0.01
    assert c.kappa_bar / lat.kappa_bar == pytest.approx(2.0, rel=0.05)


def test_fem_setup_records_its_mapping():
    from fem_shell.shell_setup import ShellSetup

    s = ShellSetup(N=812, Cs=900, Cb=5, mapping="measured")
    rec = s.record()
    assert rec["mapping"] == "measured" and rec["continuum"]["mapping"] == "measured"
    assert s.coefficients().kappa == pytest.approx(s.continuum().kappa)
    assert ShellSetup(mapping="seung-nelson").mapping == "lattice"
    with pytest.raises(ParameterError):
        ShellSetup(mapping="bogus")
