"""Shape measures of docs/observables.md from the eigenvalues of the inertia (gyration) tensor.

Both models build the inertia tensor of their own material points (the beads; the
area-weighted points of the FEM surface of revolution) and pass its eigenvalues here,
so that Gamma1, Delta and S have one definition.
"""
from __future__ import annotations

import numpy as np


def shape_measures(eigenvalues) -> tuple[float, float, float]:
    """Gamma1, Delta, S of docs/observables.md from the eigenvalues of the inertia tensor (sigma^2).

    Returns
    -------
    Gamma1 : float
        l1 / l3 (1 for an isotropic shape), with l1 <= l2 <= l3.
    Delta : float
        ``(l1^2 + l2^2 + l3^2 - (l1 l2 + l2 l3 + l3 l1)) / (l1 + l2 + l3)^2`` (0..1).
    S : float
        ``(l1 - lm)(l2 - lm)(l3 - lm) / (2 lm^3)`` with ``lm`` the mean eigenvalue
        (-1/8..1; negative = oblate).
    """
    l1, l2, l3 = np.sort(np.asarray(eigenvalues, dtype=float))
    s = l1 + l2 + l3
    lm = s / 3.0
    gamma1 = l1 / l3
    delta = (l1 * l1 + l2 * l2 + l3 * l3 - (l1 * l2 + l2 * l3 + l3 * l1)) / (s * s)
    S = (l1 - lm) * (l2 - lm) * (l3 - lm) / (2.0 * lm**3)
    return float(gamma1), float(delta), float(S)
