"""Mapping of the discrete constants to continuum ones (SPEC 2.2, Seung and Nelson).

For a triangular lattice of springs of constant C_s (energy C_s/2 * strain^2 per bond)
with mean bond length L0 and normal-normal bending C_b:

* ``Y h = 2 C_s / (sqrt(3) L0^2)`` (two-dimensional Young's modulus), ``nu = 1/3``
* ``kappa = sqrt(3) C_b / 2`` (from ``C_b = (sqrt(3)/16) Y h^3`` and
  ``kappa = Y h^3 / (12 (1 - nu^2))``)
* ``h = sqrt(8 C_b L0^2 / C_s)``, ``Y = C_s^(3/2) / (sqrt(6) C_b^(1/2) L0^3)``

This is the single implementation used by the FEM and by the study layer; every
output that uses it records the mapping's name.

Checks of the mapping against the lattice itself (tests/test_energy.py): a triangulated
cylinder of curvature c stores ``(sqrt(3)/4) C_b c^2`` per unit area, i.e.
``kappa = sqrt(3) C_b / 2`` as above; a triangulated sphere stores ``4 pi C_b / sqrt(3)``
= ``4 pi (2 kappa + kappa_G)``, so the lattice's own Gaussian modulus is
``kappa_G = -4 kappa / 3``, not the ``-2 kappa / 3`` of the thin-plate formula. For a
closed shell the Gaussian term is a constant (Gauss-Bonnet) and does not change any
equilibrium, only the absolute bending energy.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from .errors import check_positive_finite

MAPPING_NAME = "seung-nelson"
MAPPINGS = ("seung-nelson",)
POISSON_RATIO = 1.0 / 3.0


@dataclass(frozen=True)
class ContinuumConstants:
    """Continuum constants of a discrete shell (units eps, sigma).

    Attributes
    ----------
    Yh : float
        Two-dimensional Young's modulus Y h (eps/sigma^2).
    nu : float
        Poisson ratio (1/3 for the triangular lattice).
    h : float
        Effective thickness (sigma).
    Y : float
        Three-dimensional Young's modulus (eps/sigma^3).
    kappa : float
        Bending rigidity Y h^3 / (12 (1 - nu^2)) (eps).
    kappa_bar : float
        Gaussian modulus -Y h^3 / (12 (1 + nu)) (eps).
    R : float | None
        Reference radius (sigma), when given.
    foppl_von_karman : float | None
        tau = Y h R^2 / kappa, when R is given.
    bead_density : float | None
        N / (4 pi R^2) (1/sigma^2), when N and R are given.
    mapping : str
        Name of the mapping.
    """

    Yh: float
    nu: float
    h: float
    Y: float
    kappa: float
    kappa_bar: float
    R: float | None = None
    foppl_von_karman: float | None = None
    bead_density: float | None = None
    mapping: str = MAPPING_NAME

    def as_dict(self) -> dict:
        return asdict(self)


def effective_thickness(Cs: float, Cb: float, L0: float) -> float:
    """h = sqrt(8 C_b L0^2 / C_s) (sigma)."""
    return math.sqrt(8.0 * Cb * L0 * L0 / Cs)


def discrete_to_continuum(Cs: float, Cb: float, L0: float, N: int | None = None,
                          R: float | None = None, mapping: str = MAPPING_NAME) -> ContinuumConstants:
    """Continuum constants of the discrete shell (SPEC 2.2).

    Parameters
    ----------
    Cs, Cb : float
        Spring and bending constants (eps).
    L0 : float
        Mean bond length (sigma).
    N : int, optional
        Number of beads, for the smeared adhesion density.
    R : float, optional
        Radius of the reference sphere (sigma).
    mapping : {"seung-nelson"}
        Name of the mapping (recorded in outputs; one is implemented).
    """
    from .errors import ParameterError

    if mapping not in MAPPINGS:
        raise ParameterError(f"mapping must be one of {', '.join(MAPPINGS)}; got {mapping!r}")
    Cs = check_positive_finite("Cs", Cs)
    Cb = check_positive_finite("Cb", Cb)
    L0 = check_positive_finite("L0", L0)
    nu = POISSON_RATIO
    Yh = 2.0 * Cs / (math.sqrt(3.0) * L0 * L0)
    h = effective_thickness(Cs, Cb, L0)
    Y = Cs**1.5 / (math.sqrt(6.0) * math.sqrt(Cb) * L0**3)
    kappa = Y * h**3 / (12.0 * (1.0 - nu * nu))
    kappa_bar = -Y * h**3 / (12.0 * (1.0 + nu))
    tau = Yh * R * R / kappa if R is not None else None
    rho = N / (4.0 * math.pi * R * R) if (N is not None and R is not None) else None
    return ContinuumConstants(Yh=Yh, nu=nu, h=h, Y=Y, kappa=kappa, kappa_bar=kappa_bar,
                              R=R, foppl_von_karman=tau, bead_density=rho, mapping=mapping)
