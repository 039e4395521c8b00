"""Parameters of an adhering-shell run, from the discrete constants (docs/mapping.md).

:class:`ShellSetup` holds the discrete parameters (N, C_s, C_b, L0, well-depth scale),
the bending model and the discretization, and turns them into continuum coefficients
with the single shared mapping :func:`adhesion_common.mapping.discrete_to_continuum`.
The reference radius R is that of the discrete geodesic sphere with N beads and mean bond
length L0 (:func:`adhesion_common.geodesic.geodesic_radius`), so both models start from the
same sphere.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from adhesion_common.errors import ParameterError, check_positive_finite
from adhesion_common.geodesic import geodesic_radius
from adhesion_common.mapping import DEFAULT_MAPPING, canonical_mapping, discrete_to_continuum
from adhesion_common.spec import check_bead_number

from .energy import BENDING_MODELS, Coefficients, ShellModel, ShellModelOptions
from .meridian import Meridian
from .problem import ShellProblem

#: parameters a branch can be continued in
CONTINUATION_PARAMETERS = ("Cb", "Cs", "eps", "force", "pressure")


@dataclass(frozen=True)
class ShellSetup:
    """A comparison run specified by the discrete constants.

    Attributes
    ----------
    N : int
        Bead number of the discrete shell it models (sets R and the bead density).
    Cs, Cb : float
        Discrete spring and bending constants (eps).
    L0 : float
        Mean bond length (sigma).
    eps : float
        Well-depth scale of the adhesion (1 = the potential of docs/model.md).
    bending : str
        ``"classical"`` or ``"zero-spontaneous"``.
    n_el : int
        P2 elements along the meridian.
    grading : float
        Element density ratio bottom pole / far field.
    shear_penalty : float
        Transverse shear stiffness in units of Yh.
    mapping : str
        Discrete-to-continuum mapping, one of ``adhesion_common.mapping.MAPPINGS``
        (``lattice`` = the formulas of docs/mapping.md, ``measured`` = constants measured on the lattice).
    """

    N: int = 812
    Cs: float = 900.0
    Cb: float = 50.0
    L0: float = 0.1
    eps: float = 1.0
    bending: str = "zero-spontaneous"
    n_el: int = 200
    grading: float = 3.0
    shear_penalty: float = 1.0e2
    mapping: str = DEFAULT_MAPPING

    def __post_init__(self) -> None:
        object.__setattr__(self, "mapping", canonical_mapping(self.mapping))
        check_bead_number(self.N)
        for name in ("Cs", "Cb", "L0", "eps", "grading", "shear_penalty"):
            check_positive_finite(name, getattr(self, name))
        if self.bending not in BENDING_MODELS:
            raise ParameterError(f"bending must be one of {', '.join(BENDING_MODELS)}, got {self.bending!r}")
        if int(self.n_el) != self.n_el or self.n_el < 8:
            raise ParameterError(f"n_el must be an integer >= 8, got {self.n_el!r}")

    @property
    def R(self) -> float:
        return geodesic_radius(self.N, self.L0)

    def with_(self, **kw) -> "ShellSetup":
        return replace(self, **kw)

    def continuum(self, Cs: float | None = None, Cb: float | None = None):
        """Continuum constants under the setup's mapping (adhesion_common.mapping.ContinuumConstants)."""
        return discrete_to_continuum(self.Cs if Cs is None else Cs, self.Cb if Cb is None else Cb,
                                     self.L0, N=self.N, R=self.R, mapping=self.mapping)

    def coefficients(self, Cs: float | None = None, Cb: float | None = None,
                     eps: float | None = None) -> Coefficients:
        """Energy coefficients (Yh, kappa, kappa_bar, adhesion density) of the run."""
        cc = self.continuum(Cs, Cb)
        e = self.eps if eps is None else eps
        return Coefficients(Yh=cc.Yh, kappa=cc.kappa, kappa_bar=cc.kappa_bar, adhesion=cc.bead_density * e)

    def meridian(self) -> Meridian:
        return _meridian_cache(self.R, self.n_el, self.grading)

    def model(self) -> ShellModel:
        opt = ShellModelOptions(nu=self.continuum().nu, bending=self.bending, shear_penalty=self.shear_penalty)
        return _model_cache(self.meridian(), opt)

    def problem(self, param: str = "Cb", log: bool = True) -> ShellProblem:
        """One-parameter problem in ``param`` (Cb, Cs or eps).

        With ``log`` (default) the continuation variable is ln(param): these constants
        are positive and span decades, and a fold in ln(param) is a fold in param.
        ``problem.to_param`` converts the variable back.
        """
        if param not in ("Cb", "Cs", "eps"):
            raise ParameterError(f"continuation parameter must be one of Cb, Cs, eps, got {param!r}")
        tr = math.exp if log else (lambda x: x)

        def f(lam: float) -> Coefficients:
            v = tr(lam)
            if not (v > 1e-12 and math.isfinite(v)):
                # also guards Newton trials: exp(ln C) under- or overflowing is not a state
                raise ParameterError(f"{param} must be a finite number > 1e-12, got {v!r}")
            return self.coefficients(**{param: v})

        P = ShellProblem(self.model(), f, name=param)
        P.to_param = tr
        P.from_param = math.log if log else (lambda x: x)
        return P

    def value(self, param: str) -> float:
        return float(getattr(self, param))

    def record(self) -> dict:
        """Everything needed to reproduce the run, with the mapping used."""
        d = asdict(self)
        d["R"] = self.R
        d["continuum"] = self.continuum().as_dict()
        return d


_MERIDIANS: dict = {}
_MODELS: dict = {}


def _meridian_cache(R: float, n_el: int, grading: float) -> Meridian:
    key = (R, n_el, grading)
    if key not in _MERIDIANS:
        if len(_MERIDIANS) > 16:
            _MERIDIANS.clear()
        _MERIDIANS[key] = Meridian(R, n_el, grading)
    return _MERIDIANS[key]


def _model_cache(meridian: Meridian, opt: ShellModelOptions) -> ShellModel:
    """The model on ``meridian`` with options ``opt``, built once: a branch asks for
    it at every point (its observables), and building it (the fixed unknowns, the
    Dirichlet mask) costs a third of an assembly. A model holds no state that a solve
    changes, so one instance serves every caller."""
    key = (id(meridian), opt)
    hit = _MODELS.get(key)
    if hit is None or hit.m is not meridian:  # an id may be reused once a meridian is gone
        if len(_MODELS) > 16:
            _MODELS.clear()
        hit = _MODELS[key] = ShellModel(meridian, opt)
    return hit
