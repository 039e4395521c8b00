"""Discrete-to-continuum mappings for the studies: tables of the measured constants
against the lattice formula of docs/mapping.md, and how far the FEM's conclusions move between mappings.

The formulas live in :mod:`adhesion_common.mapping` (shared with the FEM), the
measurements of the lattice in :mod:`discrete.elastic_constants`; this module only
combines them for reports and for the model comparison.
"""
from __future__ import annotations

from adhesion_common.mapping import (  # noqa: F401  (re-exported for the studies)
    DEFAULT_MAPPING,
    LATTICE,
    MAPPING_DESCRIPTIONS,
    MAPPING_NAME,
    MAPPINGS,
    POISSON_RATIO,
    ContinuumConstants,
    canonical_mapping,
    continuum_to_discrete,
    discrete_to_continuum,
    effective_thickness,
    mapping_coefficients,
    thickness,
    thickness_to_discrete,
)
from discrete.elastic_constants import measure_constants  # noqa: F401


def constants_table(N_values=(272, 812, 2432)) -> list[dict]:
    """Measured elastic constants of the lattice against the formula, one row per N.

    Columns (per unit of the discrete constants, ratios to the ``lattice`` formula where
    named ``*_ratio``): ``Yh_flat_ratio``, ``nu_flat``, ``B_sphere_ratio``,
    ``kappa_cyl_around_ratio``, ``kappa_cyl_along_ratio``, ``kappa_l2_ratio``,
    ``kappa_l3_ratio``, ``kappaG_over_kappa`` (expected -4/3; thin plate -2/3),
    ``E_b_sphere_per_Cb`` and the bond-length spread.
    """
    rows = []
    for N in N_values:
        m = measure_constants(int(N))
        d = m.details
        kf = LATTICE.kappa_factor
        rows.append({
            "N": int(N),
            "Yh_flat_ratio": d["flat_Yh_per_Cs_L0^-2"] / LATTICE.yh_factor,
            "nu_flat": d["flat_nu"],
            "B_sphere_ratio": d["sphere_B_per_Cs_L0^-2"] / d["flat_B_per_Cs_L0^-2"],
            "kappa_cyl_around_ratio": d["cylinder_kappa_around"] / kf,
            "kappa_cyl_along_ratio": d["cylinder_kappa_along"] / kf,
            "kappa_l2_ratio": d["sphere_kappa_l2"] / kf,
            "kappa_l3_ratio": d["sphere_kappa_l3"] / kf,
            "kappaG_over_kappa": m.gauss_ratio,
            "E_b_sphere_per_Cb": d["sphere_E_b_per_Cb"],
            "bond_length_rel_std": d["bond_length_rel_std"],
        })
    return rows


def fem_mapping_shift(N: int = 812, Cs: float = 900.0, bending: str = "zero-spontaneous",
                      mappings=MAPPINGS, cusp: bool = True, **setup_kw) -> list[dict]:
    """The FEM's folds and Maxwell C_b at ``Cs`` and its critical point, per mapping.

    One row per mapping with ``Cb_low``, ``Cb_high``, ``maxwell_Cb`` (at C_s = Cs) and,
    with ``cusp``, ``Cs_c``, ``Cb_c``, ``H_over_R_c``, ``h_over_R_c``, ``H_over_h_c``;
    ``rel_*`` columns give the change relative to the first mapping. A few seconds per
    fold pair, 10-20 s per cusp.
    """
    from fem_shell import api
    from fem_shell.shell_setup import ShellSetup

    rows = []
    for mp in mappings:
        S = ShellSetup(N=N, Cs=Cs, Cb=40.0, bending=bending, mapping=mp, **setup_kw)
        fp = api.fold_pair(S)
        row = {"mapping": S.mapping, "bending": bending, "N": N, "Cs": Cs, "Cb_low": fp.Cb_low,
               "Cb_high": fp.Cb_high, "maxwell_Cb": api.maxwell_cb(fp)}
        if cusp:
            c = api.locate_cusp(S)
            row.update(Cs_c=c.Cs_c, Cb_c=c.Cb_c, H_over_R_c=c.H_over_R_c, h_over_R_c=c.h_over_R_c,
                       H_over_h_c=c.H_over_h_c, cusp_converged=c.converged)
        rows.append(row)
    base = rows[0]
    for row in rows:
        for k in ("Cb_low", "Cb_high", "maxwell_Cb", "Cs_c", "Cb_c", "H_over_h_c"):
            if row.get(k) is not None and base.get(k):
                row["rel_" + k] = row[k] / base[k] - 1.0
    return rows

