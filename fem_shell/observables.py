"""Observables of an axisymmetric equilibrium, defined as for the discrete model (docs/observables.md).

The meridian is sampled densely (P2 interpolant, 8 points per element) and each
quantity of docs/observables.md is taken on that sampled meridian, with the bead positions of the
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
  lowest point; ``r`` = root-mean-square radius of that contact ring weighted by its
  projected area (as the discrete ``r``: for a ring of width w_c it is the mid radius up
  to w_c^2/(8 r)); ``contact_ring_width`` = r_outer - r_inner of the ring; ``d`` is NaN;
* ``w`` (buckled states): width of the bending strip, defined as in the discrete model
  (docs/observables.md): the excess bending energy density over that of the reference
  sphere (positive part), on the lower half of the shell (z < (z_c + z_top)/2), weighted
  by reference area (material hinges), and ``w`` = twice its interquartile range in the
  radius r.  It does not depend on the contact tolerance.
"""
from __future__ import annotations

import math

import numpy as np

from adhesion_common.contact import contact_tolerance
from adhesion_common.statistics import weighted_quantiles

from .energy import Assembly
from .meridian import Meridian


def _edge(s0: float, s1: float, f0: float, f1: float) -> float:
    """Linear-interpolated zero of f between two samples."""
    if f1 == f0:
        return s0
    return s0 + (s1 - s0) * (-f0) / (f1 - f0)


def strip_width(m: Meridian, u: np.ndarray, kappa: float, bending: str, z_c: float, z_top: float) -> float:
    """Twice the energy-weighted interquartile range (in r) of the excess bending density."""
    Q = m.full
    q = Q.fields(np.asarray(u)[m.elem_dofs])
    r, z, psi, dpsi = q[0], q[2], q[4], q[5]
    if bending == "zero-spontaneous":
        e = 0.5 * kappa * (dpsi + np.sin(psi) / Q.r0) ** 2 - 0.5 * kappa * (Q.dpsi0 + np.sin(Q.psi0) / Q.r0) ** 2
    else:
        bs = dpsi - Q.dpsi0
        bp = (np.sin(psi) - np.sin(Q.psi0)) / Q.r0
        e = 0.5 * kappa * (bs + bp) ** 2  # excess over the stress-free reference (Gaussian part aside)
    wgt = np.maximum(e, 0.0) * 2 * np.pi * Q.r0 * Q.w
    wgt = np.where(z < 0.5 * (z_c + z_top), wgt, 0.0).ravel()
    if wgt.sum() <= 0:
        return math.nan
    rr = r.ravel()
    q1, q3 = weighted_quantiles(rr, wgt, (0.25, 0.75))
    return float(2.0 * (q3 - q1))


def indentation(m: Meridian, u: np.ndarray, L0: float = 0.1, tol: float | None = None,
                kappa: float | None = None, bending: str = "zero-spontaneous") -> dict:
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
           "contact_ring_width": math.nan, "contact_tol": tol, "buckled": not bool(inside[0]),
           "bottom_curvature": bottom_curvature(m, u, L0), "z_pole": z_pole, "z_top": z_top}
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
        # area-weighted RMS radius of the ring: dense resampling between its edges
        ss = np.linspace(s_in, s_out, 401)
        rs = np.interp(ss, s, r)
        wa = np.abs(np.gradient(rs)) * rs
        out["r"] = float(np.sqrt(np.sum(wa * rs * rs) / np.sum(wa))) if np.sum(wa) > 0 else float(r[i_low])
        out["contact_ring_width"] = abs(r_out - r_in)
        if kappa is not None:
            out["w"] = strip_width(m, u, kappa, bending, zc, z_top)
    return out


def deformation_zone_radius(m: Meridian, u: np.ndarray) -> float:
    """Size of the deformed zone around the bottom pole (sigma), without a contact rule.

    The deflection from the reference sphere, ``delta = R - |x - c|`` with the sphere's
    centre c placed a distance R below the top pole (the top stays spherical), is
    weighted by the reference area over the lower hemisphere; the result is the RMS
    reference radius ``(int r0^2 |delta| dA / int |delta| dA)^(1/2)``. For a shallow
    indentation of a thin shell (deflection ``H f(r / (h R)^(1/2))``) it is proportional to
    ``(h R)^(1/2)``, the case-I size of the scaling theory, and independent of H.
    """
    R = m.R
    s, X = m.sample(u, per_element=8)
    z_top = float(m.nodal(u)[-1, 1])
    delta = np.abs(R - np.hypot(X[:, 0], X[:, 1] - (z_top - R)))
    r0 = R * np.sin(s / R)
    low = s <= 0.5 * math.pi * R
    w = delta[low] * r0[low]
    return float(math.sqrt(np.trapezoid(w * r0[low] ** 2, s[low]) / np.trapezoid(w, s[low])))


def bottom_curvature(m: Meridian, u: np.ndarray, L0: float = 0.1) -> float:
    """Mean curvature at the bottom pole (1/sigma): 1/R for the sphere, 0 for a flat bottom,
    negative for an inverted cap.

    Least-squares fit of ``z - z_pole = kappa r^2 / 2`` to the nodes within two bond
    lengths L0 (reference arclength) of the pole, as the discrete model fits a quadric to
    the beads around its pole; at least two nodes besides the pole are used.
    """
    X = m.nodal(u)
    r, z = X[:, 0], X[:, 1]
    n = max(3, int(np.searchsorted(m.s_nodes, 2.0 * L0, side="right")))
    rr, dz = r[1:n], z[1:n] - z[0]
    den = float(np.sum(rr**4))
    return 2.0 * float(np.sum(dz * rr * rr)) / den if den > 0 else math.nan


def inertia_eigenvalues(m: Meridian, u: np.ndarray) -> tuple[float, float, float]:
    """Eigenvalues of the inertia tensor (docs/observables.md) of the surface of revolution (sigma^2).

    The discrete tensor averages over beads, i.e. over material points spread uniformly
    over the reference sphere (one bead per reference area 4 pi R^2 / N). Its continuum
    analogue averages over the material points of the meridian weighted by their
    reference area ``dA0 = 2 pi r0 ds`` (quadrature of the full rule):
    ``I = <(X - <X>)(X - <X>)^T>``. By symmetry it is diagonal with ``I_xx = I_yy =
    <r^2>/2`` and ``I_zz = <z^2> - <z>^2``.
    """
    Q = m.full
    q = Q.fields(np.asarray(u)[m.elem_dofs])
    r, z = q[0], q[2]
    wgt = 2.0 * np.pi * Q.r0 * Q.w
    A = float(wgt.sum())
    zbar = float((wgt * z).sum()) / A
    ixx = 0.5 * float((wgt * r * r).sum()) / A
    izz = float((wgt * (z - zbar) ** 2).sum()) / A
    return ixx, ixx, izz


def shape(m: Meridian, u: np.ndarray) -> dict:
    """Gamma1, Delta, S (docs/observables.md) of the surface of revolution, with the shared formula."""
    from adhesion_common.shape import shape_measures

    g, d, S = shape_measures(inertia_eigenvalues(m, u))
    return {"Gamma1": g, "Delta": d, "S": S}


def polyline_self_intersects(P: np.ndarray) -> bool:
    """Whether the open polyline through the points ``P`` (n, 2) has two non-adjacent
    segments that cross properly (orientation test).

    Candidate pairs come from a sweep along the first coordinate: with the segments sorted
    by their left end, those whose x-ranges overlap segment k are the next ones up to the
    first that starts right of k's right end (``searchsorted``). A smooth meridian has a
    handful of such neighbours per segment, so this is O(n log n) instead of the n^2/2
    pairs of a full test (which cost ~0.1 s per branch point at 400 segments).
    """
    a, b = P[:-1], P[1:]
    n = len(a)
    if n < 3:
        return False
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    order = np.argsort(lo[:, 0], kind="stable")
    end = np.searchsorted(lo[order, 0], hi[order, 0], side="right")
    start = np.arange(1, n + 1)
    cnt = np.maximum(end - start, 0)
    total = int(cnt.sum())
    if total == 0:
        return False
    ks = np.repeat(np.arange(n), cnt)
    js = np.repeat(start - np.cumsum(cnt) + cnt, cnt) + np.arange(total)
    i, j = order[ks], order[js]
    keep = (np.abs(i - j) >= 2) & (lo[i, 1] <= hi[j, 1]) & (lo[j, 1] <= hi[i, 1])
    i, j = i[keep], j[keep]
    if len(i) == 0:
        return False

    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])

    d1 = orient(a[i], b[i], a[j])
    d2 = orient(a[i], b[i], b[j])
    d3 = orient(a[j], b[j], a[i])
    d4 = orient(a[j], b[j], b[i])
    return bool(np.any((d1 * d2 < 0) & (d3 * d4 < 0)))


def meridian_self_intersects(m: Meridian, u: np.ndarray) -> bool:
    """Whether the meridian curve (r(s), z(s)) crosses itself (then so does the surface).

    The shell is a phantom surface (no self-avoidance, as in the discrete model); this
    reports the overlap instead of hiding it.  Segments between the nodes (vertices and
    midpoints) are tested pairwise for proper crossings (non-adjacent pairs only,
    :func:`polyline_self_intersects`), which also catches the inverted bottom passing
    through the top (z_pole > z_top).
    """
    return polyline_self_intersects(m.nodal(u)[:, :2])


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
