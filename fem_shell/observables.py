"""Observables of an axisymmetric equilibrium, defined as for the discrete model (SPEC 1.4).

The meridian is sampled densely (P2 interpolant, 8 points per element) and each
SPEC 1.4 quantity is taken on that sampled meridian, with the bead positions of the
discrete model replaced by material points of the continuum:

* ``z_c``: contact plane height = lowest height of the shell (min over the samples);
* ``H1 = 2R - (z_top - z_c)`` with z_top the height of the top pole (s = pi R);
* ``H2 = z_pole - z_c`` with z_pole the height of the bottom pole (s = 0, on the axis);
* ``H = H1 + H2`` (the shortening of the pole-to-pole distance);
* contact: a point is in contact when ``z - z_c <= tol`` with the shared rule of
  :mod:`adhesion_common.contact` (default tol = 0.1 L0); the edges of the contact set
  are located between samples by linear interpolation of ``z - z_c - tol``;
* flattened (unbuckled) state, the bottom pole in contact: ``d`` = radius r of the
  outer edge of the contact disk; ``r`` and ``w`` are NaN;
* buckled state, the bottom pole out of contact: the contact set is a ring around the
  lowest point; ``r`` = radius of the lowest point of the meridian (the centre of the
  contact ring), ``w`` = radial width r_outer - r_inner of that contact ring; ``d`` is NaN.
"""
from __future__ import annotations

import math

import numpy as np

from adhesion_common.contact import contact_tolerance

from .energy import Assembly
from .meridian import Meridian


def _edge(s0: float, s1: float, f0: float, f1: float) -> float:
    """Linear-interpolated zero of f between two samples."""
    if f1 == f0:
        return s0
    return s0 + (s1 - s0) * (-f0) / (f1 - f0)


def indentation(m: Meridian, u: np.ndarray, L0: float = 0.1, tol: float | None = None) -> dict:
    """H1, H2, H, d, r, w (sigma) and the contact-plane height of a state.

    Parameters
    ----------
    m : Meridian
    u : ndarray
        Unknowns.
    L0 : float
        Mean bond length of the discrete model (sets the default contact tolerance).
    tol : float, optional
        Contact tolerance (sigma); default ``adhesion_common.contact.contact_tolerance(L0)``.
    """
    tol = contact_tolerance(L0) if tol is None else tol
    s, X = m.sample(u, per_element=8)
    r, z = X[:, 0], X[:, 1]
    zc = float(z.min())
    X_n = m.nodal(u)
    z_pole, z_top = float(X_n[0, 1]), float(X_n[-1, 1])
    H1 = 2 * m.R - (z_top - zc)
    H2 = z_pole - zc
    f = z - zc - tol  # <= 0 in contact
    inside = f <= 0
    out = {"z_c": zc, "H1": H1, "H2": H2, "H": H1 + H2, "d": math.nan, "r": math.nan, "w": math.nan,
           "contact_tol": tol, "buckled": not bool(inside[0])}
    i_low = int(np.argmin(z))
    if inside[0]:
        # contact disk around the pole: its outer edge
        j = int(np.argmax(~inside)) if np.any(~inside) else len(z) - 1
        out["d"] = float(np.interp(_edge(s[j - 1], s[j], f[j - 1], f[j]), s, r))
    else:
        # contact ring around the lowest point
        j0 = i_low
        while j0 > 0 and inside[j0 - 1]:
            j0 -= 1
        j1 = i_low
        while j1 < len(z) - 1 and inside[j1 + 1]:
            j1 += 1
        s_in = _edge(s[j0 - 1], s[j0], f[j0 - 1], f[j0])
        s_out = _edge(s[j1], s[j1 + 1], f[j1], f[j1 + 1]) if j1 < len(z) - 1 else s[j1]
        r_in = float(np.interp(s_in, s, r))
        r_out = float(np.interp(s_out, s, r))
        out["r"] = float(r[i_low])
        out["w"] = abs(r_out - r_in)
    return out


def energies(a: Assembly) -> dict:
    """E_s (membrane + shear penalty), E_b, W, E_ext and E_tot (eps) of an assembly.

    ``E_tot = E_s + E_b + W`` as in the discrete model; the potential of external
    loads is reported separately as ``E_ext`` (and included in ``E_tot_with_loads``).
    """
    p = a.parts
    Es = p["E_s"] + p["E_shear"]
    out = {"E_s": Es, "E_shear": p["E_shear"], "E_b": p["E_b"], "W": p["W"], "E_ext": p["E_ext"]}
    out["E_tot"] = Es + p["E_b"] + p["W"]
    out["E_tot_with_loads"] = out["E_tot"] + p["E_ext"]
    return out
