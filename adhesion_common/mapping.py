"""Mappings of the discrete constants to continuum ones, and back (docs/mapping.md).

A mapping turns the discrete (C_s, C_b, L0) into the continuum constants of a thin shell
through four dimensionless coefficients (:class:`MappingCoefficients`)::

    Yh = yh_factor * C_s / L0^2        two-dimensional Young's modulus
    nu                                 Poisson ratio
    kappa = kappa_factor * C_b         bending rigidity
    kappa_bar = gauss_ratio * kappa    Gaussian modulus

from which ``h = sqrt(12 (1 - nu^2) kappa / Yh)``, ``Y = Yh / h`` and the Foppl-von Karman
number ``tau = Yh R^2 / kappa`` follow. The registered mappings (:data:`MAPPINGS`, the one
list that the FEM, its CLI ``--mapping`` and the studies use):

``lattice`` (alias ``seung-nelson``)
    The triangular-lattice formulas of Seung and Nelson: ``C_s / L0^2 = (sqrt(3)/2) Y h``,
    ``nu = 1/3``, ``C_b = (sqrt(3)/16) Y h^3``, i.e. ``yh_factor = 2/sqrt(3)``,
    ``kappa_factor = sqrt(3)/2``, hence ``h = sqrt(8 C_b L0^2 / C_s)``,
    ``Y = C_s^(3/2) / (sqrt(6) C_b^(1/2) L0^3)``; the Gaussian modulus of the thin plate,
    ``kappa_bar = -Y h^3 / (12 (1 + nu)) = -(1 - nu) kappa``.
``measured``
    The constants measured from the discrete energy of the geodesic shell with N beads
    (:func:`discrete.elastic_constants.measure_constants`): nu from small stretches of a
    flat patch, Yh from the inflation of the actual sphere (its bond lengths and area),
    kappa from an l = 2 shape mode of the sphere and kappa_bar from the sphere's bending
    energy (about ``-4 kappa / 3``). Needs N.

The lattice's own Gaussian modulus is ``-4 kappa / 3``, not the thin-plate
``-2 kappa / 3``: a triangulated sphere stores ``4 pi C_b / sqrt(3) = 4 pi (2 kappa +
kappa_G)``. For a closed shell the Gaussian term is a constant (Gauss-Bonnet) and
changes no equilibrium of the zero-spontaneous bending model; it does enter the classical
(reference-curvature) model.

Every output that uses a mapping records its name.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from .errors import ParameterError, check_positive_finite

#: the registered mappings, in the order the CLI lists them
MAPPINGS = ("lattice", "measured")
#: other accepted names (older records)
MAPPING_ALIASES = {"seung-nelson": "lattice"}
DEFAULT_MAPPING = "lattice"
#: kept for callers that record "the" mapping; the default one
MAPPING_NAME = DEFAULT_MAPPING
POISSON_RATIO = 1.0 / 3.0

MAPPING_DESCRIPTIONS = {
    "lattice": "triangular-lattice formulas (Seung and Nelson): Yh = 2 C_s/(sqrt(3) L0^2), nu = 1/3, "
               "kappa = sqrt(3) C_b/2, kappa_bar = -(1 - nu) kappa",
    "measured": "constants measured from the discrete energy of the N-bead geodesic shell: nu (flat patch), "
                "Yh (inflated sphere), kappa (l = 2 sphere mode), kappa_bar (sphere bending energy)",
}


def canonical_mapping(name: str) -> str:
    """The registered name of mapping ``name`` (aliases resolved).

    Raises
    ------
    ParameterError
        If ``name`` is not a registered mapping.
    """
    n = MAPPING_ALIASES.get(name, name)
    if n not in MAPPINGS:
        raise ParameterError(f"mapping must be one of {', '.join(MAPPINGS)}; got {name!r}")
    return n


@dataclass(frozen=True)
class MappingCoefficients:
    """Dimensionless coefficients of a mapping (see the module docstring)."""

    name: str
    yh_factor: float
    nu: float
    kappa_factor: float
    gauss_ratio: float

    def as_dict(self) -> dict:
        return asdict(self)


LATTICE = MappingCoefficients("lattice", 2.0 / math.sqrt(3.0), POISSON_RATIO, math.sqrt(3.0) / 2.0,
                              -(1.0 - POISSON_RATIO))


def mapping_coefficients(mapping: str = DEFAULT_MAPPING, N: int | None = None) -> MappingCoefficients:
    """Coefficients of ``mapping`` for the shell with N beads (N needed by ``measured``).

    The measured coefficients are scale free (independent of L0) and cached per N.
    """
    name = canonical_mapping(mapping)
    if name == "lattice":
        return LATTICE
    if N is None:
        raise ParameterError("the 'measured' mapping needs the bead number N")
    from discrete.elastic_constants import measure_constants

    m = measure_constants(int(N))
    return MappingCoefficients("measured", m.yh_factor, m.nu, m.kappa_factor, m.gauss_ratio)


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
        Effective thickness sqrt(12 (1 - nu^2) kappa / Yh) (sigma).
    Y : float
        Three-dimensional Young's modulus Yh / h (eps/sigma^3).
    kappa : float
        Bending rigidity Y h^3 / (12 (1 - nu^2)) (eps).
    kappa_bar : float
        Gaussian modulus (eps).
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
    mapping: str = DEFAULT_MAPPING

    def as_dict(self) -> dict:
        return asdict(self)


def effective_thickness(Cs: float, Cb: float, L0: float) -> float:
    """h = sqrt(8 C_b L0^2 / C_s) (sigma), the thickness of the ``lattice`` mapping."""
    return math.sqrt(8.0 * Cb * L0 * L0 / Cs)


def thickness(Yh: float, kappa: float, nu: float = POISSON_RATIO) -> float:
    """h = sqrt(12 (1 - nu^2) kappa / Yh) (sigma) of a plate with moduli Yh and kappa."""
    return math.sqrt(12.0 * (1.0 - nu * nu) * kappa / Yh)


def foppl_von_karman(Yh: float, kappa: float, R: float) -> float:
    """tau = Yh R^2 / kappa (dimensionless)."""
    return Yh * R * R / kappa


def discrete_to_continuum(Cs: float, Cb: float, L0: float, N: int | None = None,
                          R: float | None = None, mapping: str = DEFAULT_MAPPING) -> ContinuumConstants:
    """Continuum constants of the discrete shell.

    Parameters
    ----------
    Cs, Cb : float
        Spring and bending constants (eps).
    L0 : float
        Mean bond length (sigma).
    N : int, optional
        Number of beads: the smeared adhesion density (with R), and the shell that the
        ``measured`` mapping measures.
    R : float, optional
        Radius of the reference sphere (sigma).
    mapping : str
        One of :data:`MAPPINGS` (or an alias); recorded in the result.
    """
    Cs = check_positive_finite("Cs", Cs)
    Cb = check_positive_finite("Cb", Cb)
    L0 = check_positive_finite("L0", L0)
    c = mapping_coefficients(mapping, N)
    nu = c.nu
    Yh = c.yh_factor * Cs / (L0 * L0)
    kappa = c.kappa_factor * Cb
    h = thickness(Yh, kappa, nu)
    tau = foppl_von_karman(Yh, kappa, R) if R is not None else None
    rho = N / (4.0 * math.pi * R * R) if (N is not None and R is not None) else None
    return ContinuumConstants(Yh=Yh, nu=nu, h=h, Y=Yh / h, kappa=kappa, kappa_bar=c.gauss_ratio * kappa,
                              R=R, foppl_von_karman=tau, bead_density=rho, mapping=c.name)


def continuum_to_discrete(Yh: float, kappa: float, L0: float, N: int | None = None,
                          mapping: str = DEFAULT_MAPPING) -> tuple[float, float]:
    """Discrete (C_s, C_b) (eps) that ``mapping`` maps onto the moduli Yh (eps/sigma^2)
    and kappa (eps), for mean bond length L0 (sigma). Inverse of
    :func:`discrete_to_continuum`."""
    Yh = check_positive_finite("Yh", Yh)
    kappa = check_positive_finite("kappa", kappa)
    L0 = check_positive_finite("L0", L0)
    c = mapping_coefficients(mapping, N)
    return Yh * L0 * L0 / c.yh_factor, kappa / c.kappa_factor


def thickness_to_discrete(h: float, Y: float, L0: float, N: int | None = None,
                          mapping: str = DEFAULT_MAPPING) -> tuple[float, float]:
    """Discrete (C_s, C_b) of a shell of thickness h (sigma) and Young's modulus Y
    (eps/sigma^3): ``Yh = Y h``, ``kappa = Y h^3 / (12 (1 - nu^2))`` with the mapping's nu.
    For ``lattice``: ``C_s = (sqrt(3)/2) Y h L0^2``, ``C_b = (sqrt(3)/16) Y h^3``."""
    h = check_positive_finite("h", h)
    Y = check_positive_finite("Y", Y)
    nu = mapping_coefficients(mapping, N).nu
    return continuum_to_discrete(Y * h, Y * h**3 / (12.0 * (1.0 - nu * nu)), L0, N, mapping)
