"""Compiled (numba) L-BFGS and Polak-Ribiere+ CG loops around the fused energy kernel.

These are the ``"lbfgs-jit"`` and ``"cg-jit"`` methods of :func:`discrete.minimize.minimize`.
Each is the Python algorithm of :mod:`discrete.minimize`, statement by statement, with
its strong-Wolfe line search, compiled as one loop around
:func:`discrete.kernels.energy_gradient`.

Units: positions sigma, energies eps, gradients eps/sigma.
"""
from __future__ import annotations

import numpy as np

from adhesion_common.jit import njit

from .kernels import ShellKernel, energy_gradient
from .minimizer_base import NonFiniteEnergy


#: stop reasons of the compiled loops, by the code they return (discrete.minimizer_base names)
REASONS = {0: "gtol", 1: "max_iterations", 2: "line_search_failure", 3: "non_finite"}


# ====================================================================== compiled L-BFGS
# The Python L-BFGS of discrete.minimize spends ~5x more time in its own loop (two-loop
# recursion over 20 pairs, line-search bookkeeping: ~40 small numpy calls) than in the
# energy at N = 812. This is the same algorithm, statement by statement (same initial
# step, same memory, same round-off-robust Wolfe line search with the same constants and
# bracketing rules), compiled as one loop around the fused energy kernel.

@njit(cache=True, fastmath=False, error_model="numpy")
def _dot(a, b):  # pragma: no cover (jit)
    # eight independent partial sums: strict IEEE forbids the compiler to reassociate a
    # single running sum, whose add latency would then bound the whole L-BFGS loop
    n = a.shape[0]
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
    n8 = n - n % 8
    for i in range(0, n8, 8):
        s0 += a[i] * b[i]
        s1 += a[i + 1] * b[i + 1]
        s2 += a[i + 2] * b[i + 2]
        s3 += a[i + 3] * b[i + 3]
        s4 += a[i + 4] * b[i + 4]
        s5 += a[i + 5] * b[i + 5]
        s6 += a[i + 6] * b[i + 6]
        s7 += a[i + 7] * b[i + 7]
    for i in range(n8, n):
        s0 += a[i] * b[i]
    return ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))


@njit(cache=True, fastmath=False, error_model="numpy")
def _absmax(a):  # pragma: no cover (jit)
    m = 0.0
    for i in range(a.shape[0]):
        v = abs(a[i])
        if v > m:
            m = v
    return m


@njit(cache=True, fastmath=False, error_model="numpy")
def wolfe_jit(x, f0, g0, p, alpha0, c1, c2, max_evals, eps_scale, xt, gt, gbest, gnew,
              edges, rest, inv_rest2, faces, fadj, Cs, Cb, bond_work, face_work):  # pragma: no cover (jit)
    """Strong-Wolfe line search robust to energy round-off, statement by statement
    :func:`discrete.minimizer_base.wolfe_line_search`. On success ``gnew`` holds the gradient at
    ``x + a p``. Returns (status, a, f, evaluations) with status 1 = found, 0 = not found,
    -1 = a NaN energy or slope at a trial point (``NonFiniteEnergy`` of the Python twin)."""
    n = x.shape[0]
    d0 = _dot(g0, p)
    eps_f = 1e-12 * (abs(f0) + 1.0) * eps_scale
    lo = 0.0
    dlo = d0
    hi = -1.0       # "None"
    dhi = 0.0
    dhi_set = False
    a = alpha0
    have_best = False
    best_a = 0.0
    best_f = np.inf
    ft = np.inf
    d = np.nan
    nev = 0
    for _ in range(max_evals):
        for i in range(n):
            xt[i] = x[i] + a * p[i]
        es, eb, w, ok = energy_gradient(xt, edges, rest, inv_rest2, faces, fadj, Cs, Cb, bond_work, face_work, gt)
        nev += 1
        ft = es + eb + w if ok else np.inf
        d = _dot(gt, p) if np.isfinite(ft) else np.nan
        if np.isnan(ft) or (np.isfinite(ft) and np.isnan(d)):
            return -1, a, ft, nev
        if not np.isfinite(d):  # inside the wall (ft = inf) or an overflow: back off
            hi = a
            dhi_set = False
        else:
            energy_ok = ft <= f0 + c1 * a * d0 + eps_f
            if energy_ok and abs(d) <= -c2 * d0:
                for i in range(n):
                    gnew[i] = gt[i]
                return 1, a, ft, nev
            if not energy_ok:
                hi = a
                dhi = d
                dhi_set = True
            elif d > 0:
                hi = a
                dhi = d
                dhi_set = True
                if (not have_best) or ft < best_f:
                    have_best = True
                    best_a = a
                    best_f = ft
                    for i in range(n):
                        gbest[i] = gt[i]
            else:
                lo = a
                dlo = d
                if (not have_best) or ft <= best_f:
                    have_best = True
                    best_a = a
                    best_f = ft
                    for i in range(n):
                        gbest[i] = gt[i]
        if hi < 0.0:
            a = 4.0 * a
            continue
        width = hi - lo
        if dhi_set and dhi > 0 and dlo < 0:
            a = lo - dlo * width / (dhi - dlo)
            a = min(max(a, lo + 0.05 * width), hi - 0.05 * width)
        else:
            a = lo + 0.25 * width if not np.isfinite(d) else lo + 0.5 * width
        if width <= 1e-16 * max(1.0, hi):
            break
    if have_best and best_a > 0 and best_f < f0:  # a real decrease, not round-off
        for i in range(n):
            gnew[i] = gbest[i]
        return 1, best_a, best_f, nev
    return 0, 0.0, np.inf, nev


def line_search_compiled(kernel: ShellKernel, x: np.ndarray, f0: float, g0: np.ndarray, p: np.ndarray,
                         alpha0: float, c1: float, c2: float, max_evals: int = 40):
    """One call of the compiled line search :func:`wolfe_jit` with ``kernel``'s energy, with the
    arguments and return value of :func:`discrete.minimizer_base.wolfe_line_search`."""
    x = np.ascontiguousarray(x, dtype=np.float64).ravel()
    n = x.shape[0]
    xt, gt, gbest, gnew = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    status, a, f, _ = wolfe_jit(x, float(f0), np.ascontiguousarray(g0, dtype=np.float64),
                                np.ascontiguousarray(p, dtype=np.float64), float(alpha0), float(c1), float(c2),
                                int(max_evals), max(1.0, np.sqrt(n) / 10.0), xt, gt, gbest, gnew,
                                *kernel.energy_arguments())
    if status < 0:
        raise NonFiniteEnergy("a trial point of the line search has a NaN energy or slope")
    return (float(a), float(f), gnew.copy()) if status == 1 else None


@njit(cache=True, fastmath=False, error_model="numpy")
def lbfgs_loop(x, edges, rest, inv_rest2, faces, fadj, Cs, Cb, bond_work, face_work,
                gtol, max_iterations, memory, L0, c1, c2, max_evals):  # pragma: no cover (jit)
    """Run L-BFGS in place on ``x`` (3N,). Returns (f, g, iterations, evaluations, reason)
    with the codes of :data:`REASONS`: 0 = gtol, 1 = max_iterations, 2 =
    line_search_failure, 3 = a non-finite energy, gradient or slope at an iterate."""
    n = x.shape[0]
    g = np.empty(n)
    es, eb, w, ok = energy_gradient(x, edges, rest, inv_rest2, faces, fadj, Cs, Cb, bond_work, face_work, g)
    f = es + eb + w if ok else np.inf
    nev = 1
    S = np.empty((memory, n))
    Y = np.empty((memory, n))
    RHO = np.empty(memory)
    alphas = np.empty(memory)
    m = 0          # stored pairs
    head = 0       # ring index of the oldest pair
    q = np.empty(n)
    p = np.empty(n)
    xt = np.empty(n)
    gt = np.empty(n)
    gbest = np.empty(n)
    gnew = np.empty(n)
    reason = 1
    it = 0
    failures = 0
    eps_scale = max(1.0, np.sqrt(n) / 10.0)
    while it < max_iterations and np.isfinite(f):
        if _absmax(g) <= gtol:
            reason = 0
            break
        if not np.isfinite(_dot(g, g)):
            reason = 3
            break
        # ---- two-loop recursion
        for i in range(n):
            q[i] = g[i]
        for jj in range(m - 1, -1, -1):
            j = (head + jj) % memory
            a_ = RHO[j] * _dot(S[j], q)
            alphas[jj] = a_
            for i in range(n):
                q[i] -= a_ * Y[j, i]
        if m > 0:
            jl = (head + m - 1) % memory
            sc = _dot(S[jl], Y[jl]) / _dot(Y[jl], Y[jl])
        else:
            sc = 0.01 * L0 / max(_absmax(g), 1e-300)
        for i in range(n):
            q[i] *= sc
        for jj in range(m):
            j = (head + jj) % memory
            b_ = RHO[j] * _dot(Y[j], q)
            coef = alphas[jj] - b_
            for i in range(n):
                q[i] += coef * S[j, i]
        for i in range(n):
            p[i] = -q[i]
        if not np.isfinite(_dot(g, p)):
            reason = 3
            break
        if _dot(g, p) >= 0.0:
            m = 0
            head = 0
            sc = 0.01 * L0 / max(_absmax(g), 1e-300)
            for i in range(n):
                p[i] = -g[i] * sc
        # ---- line search (discrete.minimizer_base.wolfe_line_search)
        found, acc_a, acc_f, nls = wolfe_jit(x, f, g, p, 1.0, c1, c2, max_evals, eps_scale, xt, gt, gbest,
                                             gnew, edges, rest, inv_rest2, faces, fadj, Cs, Cb, bond_work, face_work)
        nev += nls
        if found < 0:
            reason = 3
            break
        if found == 0:
            failures += 1
            if failures > 2 or m == 0:
                reason = 2
                break
            m = 0
            head = 0
            continue
        failures = 0
        # ---- update the pairs (only if s.y > 0, as in the Python version) and the iterate
        sy = 0.0
        for i in range(n):
            sy += (acc_a * p[i]) * (gnew[i] - g[i])
        if sy > 1e-300:
            if m == memory:      # drop the oldest pair
                j = head
                head = (head + 1) % memory
            else:
                j = (head + m) % memory
                m += 1
            for i in range(n):
                S[j, i] = acc_a * p[i]
                Y[j, i] = gnew[i] - g[i]
            RHO[j] = 1.0 / sy
        for i in range(n):
            x[i] += acc_a * p[i]
            g[i] = gnew[i]
        f = acc_f
        it += 1
    if reason == 1 and it < max_iterations:
        reason = 3  # left the loop on a non-finite energy (the start)
    return f, g, it, nev, reason


def lbfgs_compiled(kernel: ShellKernel, x0: np.ndarray, gtol: float, max_iterations: int,
                   memory: int = 20, max_evals: int = 40) -> tuple[np.ndarray, float, np.ndarray, int, int, int]:
    """Run the compiled L-BFGS from ``x0`` with ``kernel``'s energy.

    Returns
    -------
    x, f, g, iterations, evaluations, reason
        ``reason``: a key of :data:`REASONS`.
    """
    x = np.array(x0, dtype=np.float64).ravel()
    f, g, it, nev, reason = lbfgs_loop(x, *kernel.energy_arguments(), float(gtol), int(max_iterations),
                                        int(memory), float(kernel.mesh.L0), 1e-4, 0.9, int(max_evals))
    return x, float(f), g, int(it), int(nev), int(reason)


@njit(cache=True, fastmath=False, error_model="numpy")
def cg_loop(x, edges, rest, inv_rest2, faces, fadj, Cs, Cb, bond_work, face_work,
             gtol, max_iterations, L0, c1, c2, max_evals):  # pragma: no cover (jit)
    """Polak-Ribiere+ CG in place on ``x``, statement by statement
    :func:`discrete.minimize.conjugate_gradient`. Returns (f, g, iterations, evaluations,
    reason) with the reason codes of :func:`lbfgs_loop`."""
    n = x.shape[0]
    g = np.empty(n)
    es, eb, w, ok = energy_gradient(x, edges, rest, inv_rest2, faces, fadj, Cs, Cb, bond_work, face_work, g)
    f = es + eb + w if ok else np.inf
    nev = 1
    p = np.empty(n)
    for i in range(n):
        p[i] = -g[i]
    xt = np.empty(n)
    gt = np.empty(n)
    gbest = np.empty(n)
    gnew = np.empty(n)
    eps_scale = max(1.0, np.sqrt(n) / 10.0)
    alpha = 0.01 * L0 / max(_absmax(g), 1e-300)
    reason = 1
    it = 0
    while it < max_iterations and np.isfinite(f):
        if _absmax(g) <= gtol:
            reason = 0
            break
        d = _dot(g, p)
        if not (np.isfinite(_dot(g, g)) and np.isfinite(d)):
            reason = 3
            break
        if d >= 0:
            for i in range(n):
                p[i] = -g[i]
        found, a, fn, nls = wolfe_jit(x, f, g, p, alpha, c1, c2, max_evals, eps_scale, xt, gt, gbest, gnew,
                                      edges, rest, inv_rest2, faces, fadj, Cs, Cb, bond_work, face_work)
        nev += nls
        if found < 0:
            reason = 3
            break
        if found == 0:
            steepest = True
            for i in range(n):
                if p[i] != -g[i]:
                    steepest = False
                    break
            if steepest:
                reason = 2
                break
            for i in range(n):
                p[i] = -g[i]  # restart along steepest descent once
            found, a, fn, nls = wolfe_jit(x, f, g, p, 0.01 * L0 / max(_absmax(g), 1e-300), c1, c2,
                                          max_evals, eps_scale, xt, gt, gbest, gnew, edges, rest, inv_rest2,
                                          faces, fadj, Cs, Cb, bond_work, face_work)
            nev += nls
            if found < 0:
                reason = 3
                break
            if found == 0:
                reason = 2
                break
        for i in range(n):
            x[i] += a * p[i]
        gg = _dot(g, g)
        for i in range(n):
            gt[i] = gnew[i] - g[i]  # gt is free here: y = g_new - g
        beta = max(0.0, _dot(gnew, gt) / gg)
        d_old = _dot(g, p)
        for i in range(n):
            p[i] = -gnew[i] + beta * p[i]
        d_new = _dot(gnew, p)
        alpha = a * d_old / d_new if d_new < 0 else 0.01 * L0 / max(_absmax(gnew), 1e-300)
        f = fn
        for i in range(n):
            g[i] = gnew[i]
        it += 1
    if reason == 1 and it < max_iterations:
        reason = 3
    return f, g, it, nev, reason


def cg_compiled(kernel: ShellKernel, x0: np.ndarray, gtol: float, max_iterations: int,
                max_evals: int = 40) -> tuple[np.ndarray, float, np.ndarray, int, int, int]:
    """Run the compiled Polak-Ribiere+ CG from ``x0``; returns as :func:`lbfgs_compiled`."""
    x = np.array(x0, dtype=np.float64).ravel()
    f, g, it, nev, reason = cg_loop(x, *kernel.energy_arguments(), float(gtol), int(max_iterations),
                                    float(kernel.mesh.L0), 1e-4, 0.1, int(max_evals))
    return x, float(f), g, int(it), int(nev), int(reason)
