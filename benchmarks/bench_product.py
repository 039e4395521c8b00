"""The product's paths, timed as ratios to the previous method measured in the same run.

Sections (each a function returning plain data; :func:`benchmarks.suite.run_suite` calls them):

* ``relax`` -- ``relax(N=812, ...)`` end to end in a warm process (minimization, stability
  verdict, observables) at the three benchmark points, against the verdict of the fifth
  round (the same one-factorization verdict on SuperLU with ARPACK tolerance 1e-8,
  :func:`superlu_verdict`) and the one before it (a separate inertia factorization plus
  the shift ladder, :func:`previous_verdict`) on the same state; with the verdict's share
  of the minimization time and whether the verdicts agree (Morse index, eigenvalues);
* ``true_minimum`` -- the true-minimum protocol at N = 812, (500, 5.5): the default
  escape minimizer (``lbfgs-pre``) against the previous one (``lbfgs-jit``), same state?;
* ``fresh`` -- ``relax(N=812, Cs=150, Cb=9)`` in a fresh interpreter, as the CLI runs it, split
  into imports and the first call, against the interpreter that only imports numpy and
  scipy.sparse.linalg;
* ``large`` -- time to gtol from the sphere at (150, 9) for N = 812 ... 21872, at fixed
  L0 (the benchmark's) or at fixed R (the continuum-limit series): ``lbfgs-pre`` and
  ``lbfgs-polish`` against ``lbfgs-jit`` in the same run, the preconditioner's work
  (factorizations, solves), same state? (and the Morse index of each), growth exponents;
* ``sweep_cli`` -- the 200-point N = 812 sweep as ``shell-adhesion sweep`` runs it
  (subprocess, process pool, stability, observables, files);
* ``fem_branch`` -- the FEM branch C_b 50 -> 1 at C_s = 900 in process, and the meridian
  self-intersection test against the all-pairs test it replaced.

No timing is asserted anywhere; the load average is recorded by the suite.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
POINTS = ((150.0, 9.0), (900.0, 3.0), (150.0, 2.0))
#: targets of the second performance round (seconds unless stated)
TARGETS = {
    "relax_812_s": {"(150, 9)": 0.07, "(900, 3)": 0.12, "(150, 2)": 0.11},
    "fresh_relax_s": 0.15,
    "verdict_fraction_of_minimization": 0.30,
    "true_minimum_s": 1.0,
    "large_7292_s": 2.0,
    "large_21872_s": 8.0,
    "growth_exponent_fixed_L0": 1.5,
    "growth_exponent_fixed_R": 1.2,
    "eval_812_us": 20.0,
    "sweep_cli_s": 15.0,
    "fem_branch_s": 1.0,
}


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def previous_verdict(H, x: np.ndarray, k: int = 4, eig_tol: float = 1e-4) -> tuple[np.ndarray, int]:
    """The verdict as computed before one factorization served both: the Morse index from
    a factorization of ``H + eig_tol I``, then the shift ladder (a second factorization, and
    more at a saddle) for shift-invert Lanczos (:func:`discrete.hessian.lowest_eigenvalues`)."""
    from discrete.stability import morse_index
    from discrete.hessian import lowest_eigenvalues

    m = morse_index(H, x, eig_tol)
    w, _ = lowest_eigenvalues(H, x, k=max(k, (m or 0) + 1))
    return w, m


def superlu_verdict(H, x: np.ndarray, k: int = 4, eig_tol: float = 1e-4):
    """The verdict of the fifth round: :func:`discrete.hessian.bottom_spectrum` on SuperLU
    with ARPACK tolerance 1e-8."""
    from discrete.hessian import bottom_spectrum

    return bottom_spectrum(H, x, k=k, eig_tol=eig_tol, tol=1e-8, solver="superlu")


def _best_of(f, repeats: int) -> tuple[float, object]:
    """The shortest of ``repeats`` calls of ``f`` and that call's result (so that times
    the result carries, e.g. the minimization's, belong to the same call)."""
    best, out = math.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        res = f()
        dt = time.perf_counter() - t
        if dt < best:
            best, out = dt, res
    return best, out


#: the faster minimizer measured beside the default (``lbfgs-jit``) in ``relax`` and
#: ``sweep_states``: it follows the default's path down to max|g| = 1e-2; same state?
OPTION_METHOD = "lbfgs-polish"


def _same_state(a: dict, b: dict, rtol: float = 1e-9) -> bool:
    """Two records of the same point describe the same state: E_tot within ``rtol``
    (relative) and the same Morse index."""
    return bool(abs(a["E_tot"] - b["E_tot"]) <= rtol * abs(b["E_tot"]) and a["morse_index"] == b["morse_index"])


# ---------------------------------------------------------------- relax end to end
def bench_relax(N: int = 812, repeats: int = 3) -> list[dict]:
    """relax() end to end (warm) vs the previous verdict on the same state."""
    from discrete.energy import ShellEnergy
    from discrete.hessian import bottom_spectrum
    from discrete.relax import relax

    rows = []
    for Cs, Cb in POINTS:
        relax(N=N, Cs=Cs, Cb=Cb)  # warm: mesh, pattern, ordering, numba
        t_relax, r = _best_of(lambda: relax(N=N, Cs=Cs, Cb=Cb), repeats)
        e = ShellEnergy(r.mesh, r.constants)
        x = r.x.ravel()
        t_hess, H = _best_of(lambda: e.hessian(x), repeats)
        t_new, b = _best_of(lambda: bottom_spectrum(H, x, k=4, eig_tol=r.stability.eig_tol), repeats)
        t_old, (w_old, m_old) = _best_of(lambda: previous_verdict(H, x, 4, r.stability.eig_tol), repeats)
        t_slu, b5 = _best_of(lambda: superlu_verdict(H, x, 4, r.stability.eig_tol), repeats)
        k5 = min(len(b5.eigenvalues), len(b.eigenvalues))
        same5 = bool(b5.n_negative == b.n_negative
                     and np.allclose(b5.eigenvalues[:k5], b.eigenvalues[:k5], rtol=1e-6, atol=1e-9))
        t_min = r.minimization.seconds
        k = min(len(w_old), len(b.eigenvalues))
        same = bool(m_old == b.n_negative and np.allclose(w_old[:k], b.eigenvalues[:k], rtol=1e-6, atol=1e-9))
        prev_total = t_relax - t_new + t_old  # the same run with the previous verdict
        # the faster option, end to end in the same process
        relax(N=N, Cs=Cs, Cb=Cb, method=OPTION_METHOD)
        t_opt, r_opt = _best_of(lambda: relax(N=N, Cs=Cs, Cb=Cb, method=OPTION_METHOD), repeats)
        d_new, d_opt = r.as_dict(), r_opt.as_dict()
        rows.append(dict(N=N, Cs=Cs, Cb=Cb, relax_s=t_relax, minimize_s=t_min, hessian_s=t_hess,
                         verdict_s=t_new, previous_verdict_s=t_old, verdict_speedup=t_old / t_new,
                         superlu_verdict_s=t_slu, superlu_verdict_speedup=t_slu / t_new,
                         superlu_verdict_solves=b5.solves, same_verdict_as_superlu=same5,
                         superlu_verdict_fraction_of_minimization=(t_slu + t_hess) / t_min,
                         verdict_fraction_of_minimization=(t_new + t_hess) / t_min,
                         previous_relax_s=prev_total, relax_speedup=prev_total / t_relax,
                         other_s=t_relax - t_min - t_new - t_hess,
                         factorizations=b.factorizations, solves=b.solves, path=b.path,
                         morse_index=b.n_negative, eigenvalues=[float(v) for v in b.eigenvalues],
                         same_verdict_as_previous=same, E_tot=d_new["E_tot"], stable=r.stability.stable,
                         method=d_new["method"], iterations=d_new["iterations"],
                         option_method=OPTION_METHOD, option_relax_s=t_opt,
                         option_minimize_s=r_opt.minimization.seconds, option_verdict_fraction=(
                             (t_new + t_hess) / r_opt.minimization.seconds),
                         option_iterations=d_opt["iterations"], option_E_tot=d_opt["E_tot"],
                         option_speedup=t_relax / t_opt, option_same_state=_same_state(d_opt, d_new),
                         target_s=TARGETS["relax_812_s"].get(f"({Cs:g}, {Cb:g})")))
    return rows


# ---------------------------------------------------------------- same states over a sweep
def bench_sweep_states(N: int = 812, n_cb: int = 8) -> dict:
    """The points of the ``sweep_cli`` section (C_s in {100, ..., 900} x n_cb values of C_b
    from 50 to 1, each from the sphere, C_b rounded as the benchmark passes it) relaxed in
    this process with the default minimizer and with :data:`OPTION_METHOD`: same state at
    every point? (E_tot to 1e-9, Morse index), and the time of each (relax end to end,
    minimization alone). Rows where they differ carry the lowest eigenvalues and the pole
    offset of both states."""
    from discrete.relax import relax

    relax(N=N, Cs=150.0, Cb=9.0)
    relax(N=N, Cs=150.0, Cb=9.0, method=OPTION_METHOD)
    rows = []
    for Cs in (100.0, 300.0, 500.0, 700.0, 900.0):
        for Cb in (float(f"{v:.6g}") for v in np.geomspace(50.0, 1.0, n_cb)):
            row: dict = {"Cs": Cs, "Cb": Cb}
            for label, method in (("default", None), ("option", OPTION_METHOD)):
                t = time.perf_counter()
                r = relax(N=N, Cs=Cs, Cb=Cb, **({"method": method} if method else {}))
                d = r.as_dict()
                row[label] = dict(method=d["method"], relax_s=time.perf_counter() - t,
                                  minimize_s=r.minimization.seconds, iterations=d["iterations"],
                                  E_tot=d["E_tot"], morse_index=d["morse_index"], regime=d["regime"],
                                  converged=d["converged"], stable=d["stable"],
                                  lowest_eigenvalues=d["lowest_eigenvalues"], pole_offset=d["pole_offset"],
                                  contact_site=d["contact_site"])
            row["relative_E_difference"] = abs(row["default"]["E_tot"] - row["option"]["E_tot"]) / abs(
                row["default"]["E_tot"])
            row["same_state"] = _same_state(row["option"], row["default"])
            rows.append(row)
    tot = {k: {q: float(sum(r[k][q] for r in rows)) for q in ("relax_s", "minimize_s")} for k in ("default", "option")}
    return dict(N=N, points=len(rows), option_method=OPTION_METHOD, rows=rows, totals=tot,
                same_states=sum(r["same_state"] for r in rows),
                different=[{"Cs": r["Cs"], "Cb": r["Cb"], "default": r["default"], "option": r["option"]}
                           for r in rows if not r["same_state"]],
                max_relative_E_difference=max(r["relative_E_difference"] for r in rows),
                relax_speedup=tot["default"]["relax_s"] / tot["option"]["relax_s"],
                minimize_speedup=tot["default"]["minimize_s"] / tot["option"]["minimize_s"])


# ---------------------------------------------------------------- true minimum
def bench_true_minimum(N: int = 812, Cs: float = 500.0, Cb: float = 5.5) -> dict:
    """The true-minimum protocol with the default escape minimizer and the previous one."""
    from discrete.relax import relax

    out = {"N": N, "Cs": Cs, "Cb": Cb, "target_s": TARGETS["true_minimum_s"]}
    for label, em in (("default", None), ("previous", "lbfgs-jit")):
        t = time.perf_counter()
        r = relax(N=N, Cs=Cs, Cb=Cb, protocol="true-minimum", escape_method=em)
        d = r.as_dict()
        out[label] = dict(seconds=time.perf_counter() - t, escape_method=r.settings["escape_method"],
                          escapes=r.escapes, iterations=r.iterations, E_tot=d["E_tot"], stable=d["stable"],
                          min_eigenvalue=d["min_eigenvalue"], converged=d["converged"], grad_norm=d["grad_norm"])
    a, b = out["default"], out["previous"]
    out["same_state"] = bool(abs(a["E_tot"] - b["E_tot"]) <= 1e-9 * abs(b["E_tot"]))
    out["speedup"] = b["seconds"] / a["seconds"]
    return out


# ---------------------------------------------------------------- fresh process
_FRESH = """
import time, json
t0 = time.perf_counter()
{imports}
t1 = time.perf_counter()
{call}
t2 = time.perf_counter()
print(json.dumps(dict(imports_s=t1 - t0, call_s=t2 - t1)))
"""


def bench_fresh(repeats: int = 3) -> dict:
    """relax(N=812, Cs=150, Cb=9) in a fresh interpreter (as the CLI does), best of ``repeats``."""
    cases = {
        "relax": ("from discrete.relax import relax", "relax(N=812, Cs=150.0, Cb=9.0)"),
        "imports_only_numpy_scipy": ("import numpy, scipy.sparse.linalg", "pass"),
        "interpreter": ("pass", "pass"),
    }
    out: dict = {"target_s": TARGETS["fresh_relax_s"]}
    for name, (imp, call) in cases.items():
        best = None
        for _ in range(repeats):
            t = time.perf_counter()
            run = subprocess.run([sys.executable, "-c", _FRESH.format(imports=imp, call=call)], cwd=REPO,
                                 env=_env(), capture_output=True, text=True, timeout=600)
            wall = time.perf_counter() - t
            if run.returncode != 0:
                out[name] = {"error": run.stderr.strip().splitlines()[-1:]}
                break
            d = json.loads(run.stdout.strip().splitlines()[-1])
            d["process_wall_s"] = wall
            if best is None or wall < best["process_wall_s"]:
                best = d
        if best is not None:
            out[name] = best
    return out


# ---------------------------------------------------------------- large N
#: the minimizers of the ``large`` section; the first is the baseline of the ratios.
#: ``multilevel-pre`` / ``-polish`` (fixed R only): lbfgs-pre / lbfgs-polish on N = 92 from the sphere, prolonged and
#: refined level by level up to N (:func:`discrete.multilevel.multilevel_minimize`), all
#: levels timed (the seventh round's first fixed-R run called ``multilevel-polish``
#: ``multilevel``)
LARGE_METHODS = ("lbfgs-jit", "lbfgs-pre", "lbfgs-polish", "multilevel-pre", "multilevel-polish")
#: the two series: the benchmark's fixed bond length, and the continuum-limit series at fixed R
#: (:func:`studies.continuum_limit.rescaled_spec` of the reference point at N = 812)
LARGE_SERIES = ("fixed-L0", "fixed-R")


class _Profile:
    """Counts and times the preconditioner's work (Hessians, factorizations, solves) of
    the minimizations run inside it, by wrapping the functions ``discrete.precondition``
    calls; restores them on exit."""

    def __init__(self, energy) -> None:
        self.energy, self.work = energy, {}

    def _timed(self, name, f):
        def w(*a, **k):
            t = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                d = self.work.setdefault(name, {"calls": 0, "seconds": 0.0})
                d["calls"] += 1
                d["seconds"] += time.perf_counter() - t
        return w

    def __enter__(self) -> "_Profile":
        import discrete.precondition as pre

        self._saved = (pre.factor_shifted, pre.HessianPreconditioner.solve)
        pre.factor_shifted = self._timed("factorization", pre.factor_shifted)
        pre.HessianPreconditioner.solve = self._timed("solve", pre.HessianPreconditioner.solve)
        self.energy.hessian = self._timed("hessian", self.energy.hessian)
        return self

    def __exit__(self, *exc) -> None:
        import discrete.precondition as pre

        pre.factor_shifted, pre.HessianPreconditioner.solve = self._saved
        del self.energy.hessian  # the instance attribute: the class's method again


def large_case(N: int, point: tuple[float, float], series: str) -> tuple[float, float, float]:
    """(C_s, C_b, L0) of the N-bead shell of a ``large`` series (eps, eps, sigma)."""
    from adhesion_common.geodesic import DEFAULT_L0

    if series == "fixed-L0":
        return float(point[0]), float(point[1]), DEFAULT_L0
    if series == "fixed-R":
        from studies.continuum_limit import code_units, rescaled_spec

        spec = rescaled_spec(N, point[0], point[1])
        Cs, Cb = code_units(spec)
        return Cs, Cb, spec.L0
    raise ValueError(f"series must be one of {LARGE_SERIES}, got {series!r}")


def large_once(N: int, point: tuple[float, float], method: str, series: str = "fixed-L0",
               verdict: bool = True) -> dict:
    """One minimization from the sphere (wall time excludes mesh and kernel set-up), the
    preconditioner's work, and (``verdict``) the Morse index of the state reached."""
    from discrete.energy import ElasticConstants, ShellEnergy
    from discrete.hessian import bottom_spectrum
    from discrete.mesh import geodesic_shell, initial_positions
    from discrete.minimize import minimize

    Cs, Cb, L0 = large_case(N, point, series)
    mesh = geodesic_shell(N, L0)
    e = ShellEnergy(mesh, ElasticConstants(Cs, Cb), backend="numba")
    x0 = initial_positions(mesh)
    load = os.getloadavg()[0]
    levels = None
    multilevel = method.startswith("multilevel-")
    if multilevel:
        from discrete.multilevel import multilevel_minimize

        if series != "fixed-R":
            raise ValueError("the multilevel start needs the fixed-R series (one radius for all levels)")
        sizes = [n for n in (92, 272, 812, 2432, 7292, 21872) if n < N] + [N]
        energies = []
        for n in sizes[:-1]:
            c = large_case(n, point, series)
            energies.append(ShellEnergy(geodesic_shell(n, c[2]), ElasticConstants(c[0], c[1]), backend="numba"))
        energies.append(e)
    with _Profile(e) as prof:
        t = time.perf_counter()
        if multilevel:
            r, levels = multilevel_minimize(energies, initial_positions(energies[0].mesh),
                                            method="lbfgs-" + method[len("multilevel-"):])
        else:
            r = minimize(e, x0, method=method)
        wall = time.perf_counter() - t
    x = r.x
    v = x[0] - x.mean(axis=0)  # bead 0 starts at the bottom pole: its angle from -z is the tilt
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, -v[2] / np.linalg.norm(v)))))
    out = dict(N=N, series=series, Cs=Cs, Cb=Cb, L0=L0, method=method, seconds=wall, converged=bool(r.converged),
               reason=r.reason, grad_max=r.grad_max, E_tot=r.energy, iterations=r.iterations,
               evaluations=r.evaluations, tilt_deg=tilt, load_start=load, load_end=os.getloadavg()[0],
               work=prof.work)
    if levels is not None:
        out["levels"] = levels
    stages = [h for h in (r.history or []) if "stage" in h]
    if stages:
        out["first_stage"] = stages[0]
    if verdict and r.converged:
        t = time.perf_counter()
        b = bottom_spectrum(e.hessian(x.ravel()), x)
        out.update(morse_index=b.n_negative, lowest_eigenvalues=[float(w) for w in b.eigenvalues],
                   verdict_seconds=time.perf_counter() - t)
    return out


def bench_large(sizes: tuple[int, ...], point: tuple[float, float] = (150.0, 9.0),
                methods: tuple[str, ...] = LARGE_METHODS, series: str = "fixed-L0",
                skip: tuple[tuple[str, int], ...] = (), verdict: bool = True, on_row=None) -> dict:
    """Time to gtol from the sphere for ``methods`` (the first is the baseline of the
    ratios, measured in the same run), whether each reaches the baseline's state (E_tot
    within 1e-9 relative; else both Morse indices are given), and the fitted growth
    exponents. ``skip``: (method, N) pairs not run (too slow to be worth the machine).
    ``on_row(partial_result)`` after every size, so that a long run is saved as it goes."""
    rows = []
    for N in sizes:
        runs = {m: large_once(N, point, m, series, verdict) for m in methods if (m, N) not in skip}
        base = runs.get(methods[0])
        row = dict(N=N, runs=runs)
        for m, r in runs.items():
            if base is not None and m != methods[0]:
                r["ratio"] = base["seconds"] / r["seconds"]
                r["same_state"] = (bool(abs(r["E_tot"] - base["E_tot"]) <= 1e-9 * abs(base["E_tot"]))
                                   if (r["converged"] and base["converged"]) else None)
        rows.append(row)
        if on_row is not None:
            on_row(_large_result(point, series, methods, rows))
    return _large_result(point, series, methods, rows)


def _large_result(point, series, methods, rows) -> dict:
    def slope(pairs):
        if len(pairs) < 2:
            return None
        n, t = zip(*pairs)
        return float(np.polyfit(np.log(n), np.log(t), 1)[0])

    exps = {m: slope([(r["N"], r["runs"][m]["seconds"]) for r in rows if m in r["runs"]]) for m in methods}
    return dict(point=list(point), series=series, methods=list(methods), baseline=methods[0], rows=list(rows),
                exponents=exps,
                targets={k: v for k, v in TARGETS.items() if k.startswith(("large", "growth"))})


# ---------------------------------------------------------------- sweep command
def bench_sweep_cli(N: int = 812, n_cb: int = 40, workers: int = 2, method: str | None = None) -> dict:
    """The sweep command in a subprocess: C_s in {100, ..., 900} x n_cb values of C_b
    (``method``: its ``--method``, default the command's)."""
    cbs = [f"{v:.6g}" for v in np.geomspace(50.0, 1.0, n_cb)]
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "studies.cli.main", "sweep", "--n", str(N), "--cs", "100", "300", "500",
               "700", "900", "--cb", *cbs, "--workers", str(workers), "--out", str(Path(tmp) / "sw"),
               "--no-progress"] + (["--method", method] if method else [])
        t = time.perf_counter()
        run = subprocess.run(cmd, cwd=REPO, env=_env(), capture_output=True, text=True, timeout=7200)
        wall = time.perf_counter() - t
        recs = []
        p = Path(tmp) / "sw" / "results.jsonl"
        if p.exists():
            recs = [json.loads(line) for line in p.read_text().splitlines() if line.strip()]
    return dict(N=N, points=5 * n_cb, workers=workers, method=method, wall_seconds=wall, returncode=run.returncode,
                converged=sum(bool(r.get("converged")) for r in recs),
                stable=sum(bool(r.get("stable")) for r in recs),
                point_seconds_sum=float(sum(r.get("wall_seconds") or 0.0 for r in recs)),
                projected_200_point_seconds=wall * 200 / (5 * n_cb), target_s=TARGETS["sweep_cli_s"],
                stderr_tail=run.stderr.strip().splitlines()[-3:] if run.returncode else [])


# ---------------------------------------------------------------- FEM branch
def _all_pairs_self_intersects(P: np.ndarray) -> bool:
    """The previous meridian self-intersection test (all n^2/2 segment pairs)."""
    a, b = P[:-1], P[1:]
    i, j = np.triu_indices(len(a), k=2)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    box = ((lo[i, 0] <= hi[j, 0]) & (lo[j, 0] <= hi[i, 0]) & (lo[i, 1] <= hi[j, 1]) & (lo[j, 1] <= hi[i, 1]))
    i, j = i[box], j[box]

    def o(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])

    return bool(np.any((o(a[i], b[i], a[j]) * o(a[i], b[i], b[j]) < 0) & (o(a[j], b[j], a[i]) * o(a[j], b[j], b[i]) < 0)))


def _branch_work(S) -> dict:
    """Work per accepted point of one branch: corrector calls, Newton iterations, tangent
    assemblies (residual + tangent), residual-only assemblies, band solves, eigenvalues."""
    from fem_shell import api, continuation
    from fem_shell.problem import ShellProblem

    counts = {"residual_jacobian": 0, "residual": 0, "solve": 0, "lowest_eigenpair": 0, "morse": 0}
    saved = {k: getattr(ShellProblem, k) for k in counts}
    calls = []
    newton0 = continuation.newton

    def counting(name):
        f = saved[name]

        def g(self, *a, **k):
            counts[name] += 1
            return f(self, *a, **k)
        return g

    def newton(*a, **k):
        r = newton0(*a, **k)
        calls.append((r.iterations, r.converged))
        return r

    try:
        for k in counts:
            setattr(ShellProblem, k, counting(k))
        continuation.newton = newton
        br = api.solve_branch(S, param="Cb", stop=(1.0, 50.0), method="arclength")
    finally:
        for k, f in saved.items():
            setattr(ShellProblem, k, f)
        continuation.newton = newton0
    n = len(br.rows)
    out = {f"{k}_per_point": v / n for k, v in counts.items()}
    out.update(corrector_calls_per_point=len(calls) / n, failed_correctors=sum(not c for _, c in calls),
               newton_iterations_per_point=sum(i for i, _ in calls) / n)
    return out


def _profile_summary(f, top: int = 12) -> list[dict]:
    """cProfile of one call of ``f``: the ``top`` functions by own time (s, share)."""
    import cProfile
    import pstats

    pr = cProfile.Profile()
    pr.enable()
    f()
    pr.disable()
    st = pstats.Stats(pr)
    total = sum(v[2] for v in st.stats.values())
    rows = sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:top]
    return [dict(function=f"{Path(k[0]).name}:{k[2]}", calls=v[1], own_s=v[2], cumulative_s=v[3],
                 share=v[2] / total) for k, v in rows]


def bench_fem_branch(n_el: int = 200, repeats: int = 2, profile: bool = True) -> dict:
    """The FEM branch C_b 50 -> 1 at C_s = 900 in process (warm), both folds; its work per
    point, a profile, and the lowest tangent eigenvalue three ways on the same tangents."""
    from fem_shell import api
    from fem_shell.observables import polyline_self_intersects
    from fem_shell.shell_setup import ShellSetup

    S = ShellSetup(N=812, Cs=900.0, Cb=50.0, n_el=n_el)

    def branch():
        return api.solve_branch(S, param="Cb", stop=(1.0, 50.0), method="arclength")

    branch()
    t, br = _best_of(branch, repeats)
    m = S.meridian()
    u = m.reference_state(1.0)
    P = m.nodal(u)[:, :2]
    t_new, _ = _best_of(lambda: polyline_self_intersects(P), 20)
    t_old, _ = _best_of(lambda: _all_pairs_self_intersects(P), 20)
    # the lowest tangent eigenvalue, paid at every branch point, on the tangents of the
    # branch: warm-started inverse iteration (the default), the bisection on positive
    # definiteness (the previous method) and LAPACK's band eigenvalues (the one before)
    from scipy.linalg import eigvals_banded

    from fem_shell.banded import KU, lowest_eigenpair, lowest_eigenvalue_bisection

    prob = S.problem("Cb", log=True)
    Js = [prob.residual_jacobian(br.states[i], br.rows[i]["lam"])[1] for i in range(0, len(br.rows), 4)]

    def warm():
        g, v, out = None, None, []
        for J in Js:
            g, v = lowest_eigenpair(J, g, v)
            out.append(g)
        return np.array(out)

    t_eig, lam_new = _best_of(warm, 3)
    t_bis, lam_bis = _best_of(lambda: np.array([lowest_eigenvalue_bisection(J) for J in Js]), 3)
    t_lap, lam_lap = _best_of(lambda: np.array([eigvals_banded(J[: KU + 1], lower=False, select="i",
                                                               select_range=(0, 0), check_finite=False)[0]
                                                for J in Js]), 1)
    away = np.abs(lam_bis) > 1e-6  # at a fold the eigenvalue is zero to the resolution
    out = dict(n_el=n_el, seconds=t, points=len(br.rows), per_point_ms=1e3 * t / len(br.rows),
               folds_Cb=[br.rows[i]["Cb"] for i in br.folds], folds_E_tot=[br.rows[i]["E_tot"] for i in br.folds],
               stop_reason=br.reason, target_s=TARGETS["fem_branch_s"],
               all_converged=all(r["converged"] for r in br.rows),
               self_intersection_ms=t_new * 1e3, previous_self_intersection_ms=t_old * 1e3,
               self_intersection_speedup=t_old / t_new,
               eigen_tangents=len(Js),
               lowest_eigenvalue_ms=t_eig / len(Js) * 1e3, bisection_lowest_eigenvalue_ms=t_bis / len(Js) * 1e3,
               previous_lowest_eigenvalue_ms=t_lap / len(Js) * 1e3,
               lowest_eigenvalue_speedup=t_bis / t_eig,
               lowest_eigenvalue_relative_difference=float(np.max(np.abs(lam_new - lam_bis)[away]
                                                                  / np.abs(lam_bis[away]))),
               lapack_relative_difference=float(np.max(np.abs(lam_lap - lam_bis)[away] / np.abs(lam_bis[away]))))
    out["work"] = _branch_work(S)
    if profile:
        out["profile"] = _profile_summary(branch)
    return out


# ---------------------------------------------------------------- table
def format_product(res: dict) -> list[str]:
    """Lines of the human-readable table for the sections above present in ``res``."""
    L: list[str] = []
    if "relax" in res:
        L += ["", "6. relax() end to end, warm, N = 812 (s); verdict = Hessian eigenpairs + Morse index",
              f"{'point':>10} {'relax':>7} {'target':>6} {'prev':>7} {'x prev':>6} {'minim.':>7} {'verdict':>8} "
              f"{'prev v.':>8} {'x':>5} {'v/min':>6} {'fac':>4} {'solves':>6} {'morse':>5} {'same':>5} "
              f"{'SLU v.':>7} {'x':>5} {'solves':>6} {'same':>5}"]
        for r in res["relax"]:
            label = f"({r['Cs']:g}, {r['Cb']:g})"
            L.append(f"{label:>10} {r['relax_s']:>7.3f} "
                     f"{(r['target_s'] or 0):>6.2f} {r['previous_relax_s']:>7.3f} {r['relax_speedup']:>6.2f} "
                     f"{r['minimize_s']:>7.3f} {r['verdict_s']:>8.3f} {r['previous_verdict_s']:>8.3f} "
                     f"{r['verdict_speedup']:>5.2f} {r['verdict_fraction_of_minimization']:>6.2f} "
                     f"{r['factorizations']:>4} {r['solves']:>6} {r['morse_index']:>5} "
                     f"{'yes' if r['same_verdict_as_previous'] else 'NO':>5} "
                     + (f"{r['superlu_verdict_s']:>7.3f} {r['superlu_verdict_speedup']:>5.2f} "
                        f"{r['superlu_verdict_solves']:>6} {'yes' if r['same_verdict_as_superlu'] else 'NO':>5}"
                        if "superlu_verdict_s" in r else ""))
        for r in res["relax"]:
            if "option_relax_s" in r:
                L.append(f"{'':>10} --method {r['option_method']}: relax {r['option_relax_s']:.3f} s "
                         f"(x{r['option_speedup']:.2f}), {r['option_iterations']} iterations (default "
                         f"{r['iterations']}), minimization {r['option_minimize_s']:.3f} s, v/min "
                         f"{r['option_verdict_fraction']:.2f}; same state {'yes' if r['option_same_state'] else 'NO'} "
                         f"(E_tot {r['option_E_tot']:.13g})")
    if "true_minimum" in res:
        t = res["true_minimum"]
        L += ["", f"7. true-minimum protocol, N = {t['N']}, ({t['Cs']:g}, {t['Cb']:g}), target {t['target_s']} s"]
        for k in ("default", "previous"):
            d = t[k]
            L.append(f"   {k:>8} ({d['escape_method']}): {d['seconds']:.2f} s, {d['escapes']} escapes, "
                     f"{d['iterations']} iterations, E_tot {d['E_tot']:.12f}, stable {d['stable']}, "
                     f"min eig {d['min_eigenvalue']:.4g}")
        L.append(f"   speedup {t['speedup']:.1f}x, same state: {t['same_state']}")
    if "fresh" in res:
        f = res["fresh"]
        L += ["", f"8. fresh process (s), target {f['target_s']}"]
        for k in ("relax", "imports_only_numpy_scipy", "interpreter"):
            d = f.get(k, {})
            if "error" in d:
                L.append(f"   {k}: failed {d['error']}")
            elif d:
                L.append(f"   {k:<26} process {d['process_wall_s']:.3f}  imports {d['imports_s']:.3f}  "
                         f"call {d['call_s']:.3f}")
    for key in ("large", "large_fixed_R"):
        if key not in res:
            continue
        g = res[key]
        if "rows" in g and g["rows"] and "runs" not in g["rows"][0]:  # the format of rounds 5 and 6
            continue
        L += ["", f"9. time to gtol from the sphere at {tuple(g['point'])}, {g.get('series', 'fixed-L0')}: "
              f"{', '.join(g['methods'])} (ratios to {g['baseline']}, same run)"]
        for r in g["rows"]:
            for m, o in r["runs"].items():
                s = (f"   N={r['N']:>6} {m:<17} {o['seconds']:>8.2f} s {o['iterations']:>6} it  conv {o['converged']!s:<5} "
                     f"E {o['E_tot']:.10f}  max|g| {o['grad_max']:.1e}  Morse {o.get('morse_index')}  "
                     f"tilt {o['tilt_deg']:.1f}")
                if "ratio" in o:
                    s += f"  x{o['ratio']:.2f} same {o['same_state']}"
                w = o.get("work", {})
                if w.get("factorization"):
                    s += (f"  [{w['factorization']['calls']} fact {w['factorization']['seconds']:.1f} s, "
                          f"{w.get('solve', {}).get('calls', 0)} solves {w.get('solve', {}).get('seconds', 0.0):.1f} s]")
                L.append(s)
        L.append("   growth " + ", ".join(f"{m} N^{e:.2f}" for m, e in g["exponents"].items() if e is not None))
    if "sweep_states" in res:
        s = res["sweep_states"]
        L += ["", f"10a. the sweep's {s['points']} points in process, --method {s['option_method']} vs the default: "
              f"same state at {s['same_states']} of {s['points']} (max relative E_tot difference "
              f"{s['max_relative_E_difference']:.1e}); relax {s['totals']['option']['relax_s']:.1f} s vs "
              f"{s['totals']['default']['relax_s']:.1f} s (x{s['relax_speedup']:.2f}), minimization "
              f"{s['totals']['option']['minimize_s']:.1f} s vs {s['totals']['default']['minimize_s']:.1f} s "
              f"(x{s['minimize_speedup']:.2f})"]
        for d in s.get("different", []):
            L.append(f"     differs at ({d['Cs']:g}, {d['Cb']:g}): " + "; ".join(
                f"{k} E_tot {d[k]['E_tot']:.10f}, {d[k]['iterations']} iterations, Morse {d[k]['morse_index']}, "
                f"lowest {d[k]['lowest_eigenvalues'][0]:.4g}, pole offset {d[k]['pole_offset']:.3f}"
                for k in ("default", "option")))
    for key in ("sweep_cli", "sweep_cli_option"):
        if key not in res:
            continue
        s = res[key]
        L += ["", f"10. shell-adhesion sweep{' --method ' + s['method'] if s.get('method') else ''}, "
              f"N = {s['N']}, {s['points']} points, {s['workers']} workers: "
              f"{s['wall_seconds']:.1f} s wall (projected 200: {s['projected_200_point_seconds']:.1f} s, target "
              f"{s['target_s']} s); {s['converged']} converged, {s['stable']} stable; exit {s['returncode']}"]
    if "fem_branch" in res:
        b = res["fem_branch"]
        L += ["", f"11. FEM branch C_b 50 -> 1 at C_s = 900, {b['n_el']} elements: {b['seconds']:.2f} s "
              f"(target {b['target_s']} s), {b['points']} points, folds at C_b = "
              f"{', '.join(f'{v:.3f}' for v in b['folds_Cb'])}; meridian self-intersection "
              f"{b['self_intersection_ms']:.2f} ms vs {b['previous_self_intersection_ms']:.2f} ms all pairs "
              f"(x{b['self_intersection_speedup']:.0f})"]
        if "per_point_ms" in b:
            L.append(f"    {b['per_point_ms']:.1f} ms per point; fold E_tot "
                     f"{', '.join(f'{v:.10f}' for v in b['folds_E_tot'])}; all converged: {b['all_converged']}")
        if "bisection_lowest_eigenvalue_ms" in b:
            L.append(f"    lowest tangent eigenvalue per point ({b['eigen_tangents']} tangents of the branch): "
                     f"{b['lowest_eigenvalue_ms']:.2f} ms warm-started vs {b['bisection_lowest_eigenvalue_ms']:.2f} ms "
                     f"bisection (x{b['lowest_eigenvalue_speedup']:.1f}; max relative difference "
                     f"{b['lowest_eigenvalue_relative_difference']:.1e}) vs {b['previous_lowest_eigenvalue_ms']:.1f} ms "
                     f"LAPACK band (relative error {b['lapack_relative_difference']:.1e})")
        elif "lowest_eigenvalue_ms" in b:
            L.append(f"    lowest tangent eigenvalue per point {b['lowest_eigenvalue_ms']:.1f} ms vs "
                     f"{b['previous_lowest_eigenvalue_ms']:.1f} ms LAPACK band (x{b['lowest_eigenvalue_speedup']:.1f}; "
                     f"relative difference {b['lowest_eigenvalue_relative_difference']:.1e})")
        if "work" in b:
            w = b["work"]
            L.append(f"    per point: {w['corrector_calls_per_point']:.2f} corrector calls "
                     f"({w['failed_correctors']} failed in all), {w['newton_iterations_per_point']:.2f} Newton "
                     f"iterations, {w['residual_jacobian_per_point']:.2f} tangent assemblies, "
                     f"{w['residual_per_point']:.2f} residual-only, {w['solve_per_point']:.2f} band LU solves, "
                     f"{w['morse_per_point']:.2f} inertias")
        if "profile" in b:
            L.append("    profile of one branch (own time):")
            for r in b["profile"]:
                L.append(f"      {r['function']:<44} {r['calls']:>7} calls {r['own_s']:>7.3f} s {100 * r['share']:>5.1f} %")
    return L
