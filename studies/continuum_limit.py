"""Continuum-limit rescaling of the discrete shell: refine the mesh at FIXED radius.

Refining the geodesic mesh at fixed L0 grows the shell (R ~ L0 N^(1/2)). The continuum
limit instead keeps the shell (R, Yh, kappa, adhesion energy per reference area) fixed
and shrinks the lattice:

* ``L0 ~ N^(-1/2)``: ``L0 = R / R_unit(N)`` with R_unit the radius of the N-bead
  geodesic sphere of unit mean bond length;
* ``C_s ~ L0^2`` so that ``Yh = yh_factor C_s / L0^2`` stays fixed;
* ``C_b`` fixed so that ``kappa = kappa_factor C_b`` stays fixed;
* ``eps_bead ~ 1/N`` so that the bead density times the well depth,
  ``N eps_bead / (4 pi R^2)``, stays fixed (the wall's range sigma is not rescaled:
  the potential's shape in z is the same, only its depth per bead).

Under the ``lattice`` mapping these are exact power laws; under ``measured`` the
coefficients depend weakly on N and :func:`rescaled_spec` inverts the mapping at each N,
so that the continuum constants stay fixed exactly.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from adhesion_common.errors import check_positive_finite
from adhesion_common.mapping import DEFAULT_MAPPING, continuum_to_discrete, discrete_to_continuum
from adhesion_common.geodesic import DEFAULT_L0, geodesic_radius


@dataclass(frozen=True)
class RescaledSpec:
    """Discrete parameters of the N-bead shell that has the reference shell's continuum
    constants: ``N``, ``L0`` (sigma), ``Cs``, ``Cb`` (eps), ``eps`` (well depth per bead,
    in units of the reference well depth), ``R`` (sigma), ``mapping``."""

    N: int
    L0: float
    Cs: float
    Cb: float
    eps: float
    R: float
    mapping: str

    def as_dict(self) -> dict:
        return asdict(self)


def rescaled_spec(N: int, Cs_ref: float, Cb_ref: float, N_ref: int = 812, L0_ref: float = DEFAULT_L0,
                  eps_ref: float = 1.0, mapping: str = DEFAULT_MAPPING) -> RescaledSpec:
    """The N-bead discrete shell with the same R, Yh, kappa and adhesion per area as the
    reference shell (N_ref, L0_ref, Cs_ref, Cb_ref, eps_ref).

    Parameters
    ----------
    N, N_ref : int
        Bead numbers 10 * 3**k + 2.
    Cs_ref, Cb_ref : float
        Discrete constants of the reference shell (eps).
    L0_ref : float
        Mean bond length of the reference shell (sigma).
    eps_ref : float
        Well-depth scale per bead of the reference shell.
    mapping : str
        Mapping whose continuum constants are held fixed.
    """
    eps_ref = check_positive_finite("eps_ref", eps_ref)
    R = geodesic_radius(N_ref, L0_ref)
    ref = discrete_to_continuum(Cs_ref, Cb_ref, L0_ref, N=N_ref, R=R, mapping=mapping)
    L0 = R / geodesic_radius(N, 1.0)
    Cs, Cb = continuum_to_discrete(ref.Yh, ref.kappa, L0, N=N, mapping=mapping)
    return RescaledSpec(N=int(N), L0=L0, Cs=Cs, Cb=Cb, eps=eps_ref * N_ref / N, R=geodesic_radius(N, L0),
                        mapping=ref.mapping)


def rescaling_exponents() -> dict:
    """The power laws of the rescaling in N (lattice mapping): L0, Cs, Cb, eps."""
    return {"L0": -0.5, "Cs": -1.0, "Cb": 0.0, "eps": -1.0}


def sphere_energies_per_area(spec: RescaledSpec, strain: float = 1e-3) -> dict:
    """Energies per reference area (eps/sigma^2) of the undeformed discrete sphere of
    ``spec``: its bending energy, the stretching energy of a uniform inflation by
    ``strain``, and the wall energy of the sphere resting on its bottom vertex at the
    potential minimum (per-bead depth ``spec.eps``)."""
    import numpy as np

    from discrete.energy import adhesion_energy, bending_energy, stretching_energy
    from discrete.mesh import geodesic_shell, initial_positions

    m = geodesic_shell(spec.N, spec.L0)
    A = 4.0 * math.pi * m.R**2
    x = np.asarray(m.positions)
    return {
        "E_b": bending_energy(x, m.faces, m.hinges, spec.Cb) / A,
        "E_s_inflated": stretching_energy(x * (1.0 + strain), m.edges, m.rest_lengths, spec.Cs) / A,
        "W": spec.eps * adhesion_energy(initial_positions(m)) / A,
    }
