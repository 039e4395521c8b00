"""The 12-3 wall potential of docs/model.md, per bead, shared by both models.

``W(z) = (2**(8/3) / 3) * eps * ((sigma / z)**12 - (sigma / z)**3)`` with eps = sigma = 1.
The 1/z^3 tail is the integrated van der Waals attraction of a half-space. The
prefactor makes the minimum exactly -eps at ``z = 2**(2/9) sigma``.
The continuum model smears the same function over the reference area.
"""
from __future__ import annotations

import numpy as np

#: prefactor 2^(8/3)/3 (eps)
WALL_PREFACTOR: float = 2.0 ** (8.0 / 3.0) / 3.0
#: height of the potential minimum, 2^(2/9) (sigma)
Z_MIN: float = 2.0 ** (2.0 / 9.0)


def wall_energy_per_bead(z: np.ndarray | float) -> np.ndarray | float:
    """Wall energy of a bead at height ``z`` (sigma) above the substrate, in eps.

    Defined for z > 0; returns +inf where z <= 0 (the bead has entered the wall).
    """
    z = np.asarray(z, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv3 = 1.0 / (z * z * z)
        e = WALL_PREFACTOR * (inv3**4 - inv3)
    e = np.where(z > 0.0, e, np.inf)
    return e if e.ndim else float(e)


def wall_force_per_bead(z: np.ndarray | float) -> np.ndarray | float:
    """Derivative dW/dz (eps/sigma) of the per-bead wall energy (z > 0)."""
    z = np.asarray(z, dtype=float)
    inv = 1.0 / z
    inv3 = inv**3
    d = WALL_PREFACTOR * (-12.0 * inv3**4 + 3.0 * inv3) * inv
    return d if d.ndim else float(d)


def wall_curvature_per_bead(z: np.ndarray | float) -> np.ndarray | float:
    """Second derivative d^2W/dz^2 (eps/sigma^2) of the per-bead wall energy (z > 0)."""
    z = np.asarray(z, dtype=float)
    inv = 1.0 / z
    inv3 = inv**3
    d2 = WALL_PREFACTOR * (156.0 * inv3**4 - 12.0 * inv3) * inv * inv
    return d2 if d2.ndim else float(d2)
