"""The contact rule, shared by the discrete and the continuum observables (docs/observables.md).

The wall potential's range (sigma) is comparable to the shell radius, so every bead
feels the attraction and "contact" is soft. We call a material point *in contact*
when it lies within ``tolerance`` of the contact plane ``z_c`` (the lowest height of
the shell): ``z - z_c <= tolerance``. The default tolerance is a tenth of the mean
bond length; docs/observables.md shows that the conclusions do not hinge on it.

How the models apply the one rule (docs/observables.md has the details):

* discrete (``discrete.observables``): to the beads (``n_contact``) and to the
  piecewise-linear surface (each triangle clipped at ``z_c + tolerance``), whose
  contact region gives ``d`` (outer radius) and ``r`` (rms radius of the outer ring);
* continuum (``fem_shell.observables``): to the sampled meridian, edges of the contact
  set located by linear interpolation.

For an axisymmetric surface the two give the same ``d`` and, for a thin ring, the same
``r``. The contact centre and the bending-strip width ``w`` of the discrete model do not
use the tolerance.
"""
from __future__ import annotations

import numpy as np

#: default contact tolerance in units of the mean bond length L0
CONTACT_TOLERANCE_IN_L0: float = 0.1


def contact_tolerance(L0: float, factor: float = CONTACT_TOLERANCE_IN_L0) -> float:
    """Height above the contact plane (sigma) below which a point counts as in contact."""
    return factor * L0


def in_contact(z: np.ndarray, tolerance: float) -> np.ndarray:
    """Boolean mask of points within ``tolerance`` of the lowest height of ``z``."""
    z = np.asarray(z, dtype=float)
    return (z - z.min()) <= tolerance
