"""Small statistics shared by the observables of both models."""
from __future__ import annotations

import numpy as np


def weighted_quantiles(v: np.ndarray, w: np.ndarray, qs) -> np.ndarray:
    """Quantiles ``qs`` (in [0, 1]) of the values ``v`` with non-negative weights ``w``.

    Midpoint rule: the sorted value k sits at the cumulative weight fraction
    ``(W_k - w_k / 2) / W`` (W_k the cumulative weight through k), and the quantile is
    linearly interpolated between them, so equal weights give the usual sample quantile
    and the estimate does not shift with the sort order of tied or zero weights.
    The weights must not all be zero. Returns an array shaped like ``qs``.
    """
    v = np.asarray(v, dtype=float).ravel()
    w = np.asarray(w, dtype=float).ravel()
    o = np.argsort(v)
    cw = np.cumsum(w[o])
    total = cw[-1]
    return np.interp(qs, (cw - 0.5 * w[o]) / total, v[o])
