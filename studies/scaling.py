"""Scaling theory of the adhering shell (docs/model.md, scaling theory) and fits of its exponents.

The scaling theory of the publication (S. Komura, K. Tamura, T. Kato, Eur. Phys. J. E 18,
343 (2005), eqs (48)-(63)) in the continuum variables, prefactors
omitted ("~"): Yh the two-dimensional Young's modulus, h the effective thickness
(``Y h^2 = Yh h``, ``Y h^3 ~ kappa``), R the radius, H the indentation, v the adhesion
energy per unit contact area. With the ``lattice`` mapping ``Yh ~ C_s / L0^2`` and
``h ~ (C_b L0^2 / C_s)^(1/2)`` these are the discrete forms of the scaling theory of docs/model.md.

Case I, disk formation (shallow flattening of depth H over a region of size d):

* ``E_s ~ Yh H^2 d^2 / R^2``, ``E_b ~ Yh h^2 H^2 / d^2``; balance: ``d ~ (h R)^(1/2)``,
  contact area ``S_I ~ h R``;
* ``E_e ~ Yh h H^2 / R`` and the Hookean force ``f_I ~ Yh h H / R``.

Case II, isotropic buckling (mirror-inverted cap, energy in a strip of width w at radius r):

* ``r ~ (H R)^(1/2)``; ``E_s ~ Yh w^3 r^3 / R^4``, ``E_b ~ Yh h^2 r^3 / (R^2 w)``; balance:
  ``w ~ (h R)^(1/2)``; strip area ``S_II ~ w r``;
* ``E_e ~ Yh h^(3/2) H^(3/2) / R`` and ``f_II ~ Yh h^(3/2) H^(1/2) / R`` (Pogorelov).

Adhesion, ``E_a ~ v S``: ``H_I ~ (v / Yh)^(1/2) R`` and ``H_II ~ v R^2 / (Yh h)``
(``Yh h ~ (Yh kappa)^(1/2)``); ``S_I < S_II`` once ``H > h``: the buckling criterion
``H_c = c h`` with c of order one.

The fits (:func:`fit_power_law`) give the exponent of ``y ~ x^b`` by least squares on
``log y`` against ``log x`` (``scipy.stats.linregress``) with a Student-t confidence
interval; :func:`fit_records` takes record dicts of either model.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

from adhesion_common.errors import ParameterError

#: exponents of the scaling theory (docs/model.md), by law name: (observable, variable, exponent)
EXPONENTS = {
    "disk_radius": ("d", "h R", 0.5),
    "contact_area_I": ("S_I", "h R", 1.0),
    "force_I": ("f", "H", 1.0),
    "energy_I": ("E_e", "H", 2.0),
    "ring_radius": ("r", "H R", 0.5),
    "strip_width": ("w", "h R", 0.5),
    "force_II": ("f", "H", 0.5),
    "energy_II": ("E_e", "H", 1.5),
    "indentation_I_vs_adhesion": ("H_I", "v", 0.5),
    "indentation_II_vs_adhesion": ("H_II", "v", 1.0),
    "transition": ("H_c", "h", 1.0),
}


# ---------------------------------------------------------------------------- case I
def disk_radius(h: float, R: float) -> float:
    """d ~ (h R)^(1/2): size of the flattened region (sigma)."""
    return math.sqrt(h * R)


def contact_area_I(h: float, R: float) -> float:
    """S_I ~ d^2 ~ h R (sigma^2)."""
    return h * R


def stretching_energy_I(Yh: float, H: float, d: float, R: float) -> float:
    """E_s ~ Yh H^2 d^2 / R^2 (eps)."""
    return Yh * H * H * d * d / (R * R)


def bending_energy_I(Yh: float, h: float, H: float, d: float) -> float:
    """E_b ~ Y h^3 H^2 / d^2 = Yh h^2 H^2 / d^2 (eps)."""
    return Yh * h * h * H * H / (d * d)


def elastic_energy_I(Yh: float, h: float, H: float, R: float) -> float:
    """E_e ~ Y h^2 H^2 / R = Yh h H^2 / R (eps)."""
    return Yh * h * H * H / R


def force_I(Yh: float, h: float, H: float, R: float) -> float:
    """f_I ~ Yh h H / R (eps/sigma): linear (Hookean) in H."""
    return Yh * h * H / R


# ---------------------------------------------------------------------------- case II
def ring_radius(H: float, R: float) -> float:
    """r ~ (H R)^(1/2): radius of the bending strip of a mirror-inverted cap (sigma)."""
    return math.sqrt(H * R)


def strip_width(h: float, R: float) -> float:
    """w ~ (h R)^(1/2): width of the bending strip (sigma)."""
    return math.sqrt(h * R)


def contact_area_II(h: float, H: float, R: float) -> float:
    """S_II ~ w r ~ h^(1/2) H^(1/2) R (sigma^2)."""
    return strip_width(h, R) * ring_radius(H, R)


def stretching_energy_II(Yh: float, w: float, r: float, R: float) -> float:
    """E_s ~ Yh w^3 r^3 / R^4 (eps)."""
    return Yh * w**3 * r**3 / R**4


def bending_energy_II(Yh: float, h: float, w: float, r: float, R: float) -> float:
    """E_b ~ Y h^3 r^3 / (R^2 w) = Yh h^2 r^3 / (R^2 w) (eps)."""
    return Yh * h * h * r**3 / (R * R * w)


def elastic_energy_II(Yh: float, h: float, H: float, R: float) -> float:
    """E_e ~ Y h^(5/2) H^(3/2) / R = Yh h^(3/2) H^(3/2) / R (eps)."""
    return Yh * h**1.5 * H**1.5 / R


def force_II(Yh: float, h: float, H: float, R: float) -> float:
    """f_II ~ Yh h^(3/2) H^(1/2) / R (eps/sigma): the Pogorelov square root."""
    return Yh * h**1.5 * math.sqrt(H) / R


# ---------------------------------------------------------------------------- adhesion
def indentation_I(v: float, Yh: float, R: float) -> float:
    """H_I ~ (v / Yh)^(1/2) R (sigma): E_e,I ~ v S_I."""
    return math.sqrt(v / Yh) * R


def indentation_II(v: float, Yh: float, h: float, R: float) -> float:
    """H_II ~ v R^2 / (Yh h) (sigma): E_e,II ~ v S_II."""
    return v * R * R / (Yh * h)


def transition_indentation(h: float, c: float = 1.0) -> float:
    """H_c = c h: S_I < S_II once the indentation exceeds (c times) the thickness."""
    return c * h


def adhesion_per_area(N: int, R: float, eps: float = 1.0) -> float:
    """v = eps N / (4 pi R^2): the well depth smeared over the reference area (eps/sigma^2)."""
    return eps * N / (4.0 * math.pi * R * R)


# ---------------------------------------------------------------------------- fits
@dataclass(frozen=True)
class PowerLawFit:
    """Fit of ``y = A x^b`` on log-log axes.

    Attributes
    ----------
    exponent : float
        b.
    stderr : float
        Standard error of b.
    ci_low, ci_high : float
        Two-sided confidence interval of b at ``confidence`` (Student t, n - 2 dof).
    prefactor : float
        A.
    rvalue : float
        Correlation coefficient of the log-log data.
    n : int
        Number of points.
    confidence : float
    """

    exponent: float
    stderr: float
    ci_low: float
    ci_high: float
    prefactor: float
    rvalue: float
    n: int
    confidence: float

    def contains(self, value: float) -> bool:
        """Whether ``value`` lies in the confidence interval."""
        return self.ci_low <= value <= self.ci_high

    def as_dict(self) -> dict:
        return asdict(self)


def fit_power_law(x, y, confidence: float = 0.95) -> PowerLawFit:
    """Exponent b of ``y ~ x^b`` with its t-based confidence interval.

    Parameters
    ----------
    x, y : array_like
        Positive data (at least three finite pairs are used; others are dropped).
    confidence : float
        Confidence level of the interval, in (0, 1).

    Raises
    ------
    ParameterError
        If fewer than three positive finite pairs remain, or x does not vary.
    """
    if not 0.0 < confidence < 1.0:
        raise ParameterError(f"confidence must lie in (0, 1), got {confidence!r}")
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape:
        raise ParameterError(f"x and y must have the same length, got {x.shape} and {y.shape}")
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    lx, ly = np.log(x[ok]), np.log(y[ok])
    n = int(ok.sum())
    if n < 3 or np.ptp(lx) == 0.0:
        raise ParameterError(f"a power-law fit needs at least 3 positive points with varying x, got {n}")
    r = stats.linregress(lx, ly)
    t = stats.t.ppf(0.5 + confidence / 2.0, n - 2)
    return PowerLawFit(exponent=float(r.slope), stderr=float(r.stderr), ci_low=float(r.slope - t * r.stderr),
                       ci_high=float(r.slope + t * r.stderr), prefactor=float(math.exp(r.intercept)),
                       rvalue=float(r.rvalue), n=n, confidence=confidence)


def fit_records(records, y: str, x: str, where=None, confidence: float = 0.95) -> PowerLawFit:
    """Power-law fit of record key ``y`` against key ``x`` over ``records`` (dicts).

    Works on the result records of either model (missing or None values are skipped);
    ``where`` is an optional predicate selecting records (e.g. a regime).
    """
    rows = [r for r in records if where is None or where(r)]
    xs = [r.get(x) for r in rows]
    ys = [r.get(y) for r in rows]
    xs = [np.nan if v is None else v for v in xs]
    ys = [np.nan if v is None else v for v in ys]
    return fit_power_law(xs, ys, confidence)


def local_exponents(x, y) -> np.ndarray:
    """d log y / d log x at every point (second-order finite differences)."""
    return np.gradient(np.log(np.asarray(y, dtype=float)), np.log(np.asarray(x, dtype=float)))
