"""The regime label of docs/model.md, regimes, shared by both models.

:func:`classify` takes plain numbers measured on a state (indentation lengths, the
bottom pole's curvature, the rise of a second inversion, the dominant angular mode of the
bending strip), so that the discrete model (:func:`discrete.observables.measure`) and the
axisymmetric FEM label their states with one rule. The thresholds are dimensionless; their
justification is in docs/observables.md, "Regime label".
"""
from __future__ import annotations

#: the regime labels of docs/model.md, regimes
REGIMES = ("small", "disk", "isotropic", "anisotropic", "multi")

#: the bottom is inverted when the pole is nearer the mirror-inverted position (H2 = H1)
#: than the flattened one (H2 = 0)
INVERSION_RATIO = 0.5
#: the bottom is flat (a disk) when its mean curvature is below this fraction of 1/R,
#: i.e. nearer the flat value 0 than the sphere's 1/R
FLATNESS_RATIO = 0.5
#: anisotropic when an angular Fourier mode m >= 2 of the bending-strip energy exceeds
#: this fraction of the mean (an isotropic ring on the mesh shows about 0.1 at m = 5)
ANISOTROPY_THRESHOLD = 0.2
#: a second inversion must rise above the pole by this many effective thicknesses h
MULTI_PROMINENCE_IN_H = 1.0


def classify(*, H1: float, H2: float, R: float, h: float, tolerance: float, bottom_curvature: float,
             rise: float = 0.0, dominant_mode: int | None = None,
             dominant_amplitude: float | None = None) -> tuple[str, int | None]:
    """Regime label (one of :data:`REGIMES`) and polygon order from the measured geometry.

    Decision order: a second inversion ("multi") first, since its pole may come back down
    to the plane; then an uninverted bottom is "disk" when flat, else "small"; an inverted
    one is "anisotropic" when an angular mode is strong enough, else "isotropic".

    Parameters
    ----------
    H1, H2 : float
        Indentation lengths (sigma).
    R : float
        Reference radius (sigma).
    h : float
        Effective thickness sqrt(8 Cb L0^2 / Cs) (sigma).
    tolerance : float
        Contact tolerance (sigma).
    bottom_curvature : float
        Mean curvature at the bottom pole (1/sigma): 1/R for the sphere, 0 for a flat
        bottom, negative for an inverted cap.
    rise : float
        Height by which the inverted sheet rises above the bottom pole (sigma); 0 for a
        single inverted cap and for an axisymmetric model without a second inversion.
    dominant_mode, dominant_amplitude : int and float, optional
        Angular Fourier mode m >= 2 of the bending-strip energy with the largest
        normalized amplitude, and that amplitude; None when there is no strip (or the
        model is axisymmetric).

    Returns
    -------
    (regime, polygon_order)
        ``polygon_order`` is the dominant mode for "anisotropic" states, else None.
    """
    if rise > MULTI_PROMINENCE_IN_H * h and rise > 2.0 * tolerance:
        return "multi", None
    inverted = H2 > tolerance and H2 > INVERSION_RATIO * H1
    if not inverted:
        return ("disk" if bottom_curvature * R < FLATNESS_RATIO else "small"), None
    if dominant_mode is not None and dominant_amplitude is not None and dominant_amplitude >= ANISOTROPY_THRESHOLD:
        return "anisotropic", int(dominant_mode)
    return "isotropic", None


#: regimes whose bottom has inverted (the bottom pole left the contact plane)
BUCKLED_REGIMES = ("isotropic", "anisotropic", "multi")
#: the branch labels of a record
BRANCHES = ("flattened", "buckled")


def branch_of(regime: str) -> str:
    """The branch of a state with this regime: "buckled" (inverted bottom) or "flattened"."""
    return "buckled" if regime in BUCKLED_REGIMES else "flattened"
