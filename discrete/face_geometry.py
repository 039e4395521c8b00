"""Compiled per-face geometry shared by the energy and Hessian kernels of :mod:`discrete`.

Units: positions sigma; normals dimensionless.
"""
from __future__ import annotations

import numpy as np

from adhesion_common.jit import njit


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def unit_normal(x, faces, f):  # pragma: no cover (jit)
    """Unit normal (3-tuple) of face ``f`` of flat positions ``x``, oriented by its vertex order."""
    i0 = 3 * faces[f, 0]
    i1 = 3 * faces[f, 1]
    i2 = 3 * faces[f, 2]
    e1x = x[i1] - x[i0]
    e1y = x[i1 + 1] - x[i0 + 1]
    e1z = x[i1 + 2] - x[i0 + 2]
    e2x = x[i2] - x[i0]
    e2y = x[i2 + 1] - x[i0 + 1]
    e2z = x[i2 + 2] - x[i0 + 2]
    ax = e1y * e2z - e1z * e2y
    ay = e1z * e2x - e1x * e2z
    az = e1x * e2y - e1y * e2x
    r = np.sqrt(ax * ax + ay * ay + az * az)
    return (ax / r, ay / r, az / r)
