"""The performance suite: every number as a ratio to a baseline measured in the same run.

Baseline: the plain numpy energy of :mod:`discrete.energy` (``backend="numpy"``) with
scipy's CG (``method="scipy-cg"``), the way a user would script this model without our
kernels. Sections:

1. ``eval``: energy+gradient calls per second at N = 812, 2432, 7292, 21872 (median of
   repeats; numpy reference vs compiled kernel), plus the Hessian assembly time;
2. ``minimize``: time to a converged minimum from the sphere at (C_s, C_b) = (150, 9),
   (150, 2), (900, 3) for N = 812 and 2432, per method, with the final E_tot, max|g|,
   whether the state is the same as the publication's CG (``same_state_as_cg``);
3. ``memory``: peak resident memory of a fresh process at N = 21872 (mesh, kernel,
   Hessian, 200 L-BFGS iterations) against the baseline doing the same with numpy;
4. ``scaling``: time to solution against N (272 .. 21872) and the fitted exponent;
5. ``sweep``: wall time of the 200-point C_b sweep at N = 812 (C_s in {100, 300, 500,
   700, 900}, 40 values of C_b from 50 to 1, geometric, each from the sphere), over a
   process pool on all cores.

Timings are wall-clock medians on a shared machine: the load average at the start is
recorded beside them. No timing is asserted anywhere in the tests.
"""
from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .previous_kernel import REFERENCE_812_US

#: targets of the first performance round (seconds)
TARGETS = {
    "eval_812_us": 25.0,
    "eval_2432_us": 75.0,
    "minimize_812_s": 0.05,
    "minimize_2432_s": 0.3,
    "scaling_exponent": 1.3,
    "sweep_s": 60.0,
}
POINTS = ((150.0, 9.0), (150.0, 2.0), (900.0, 3.0))
#: every section; the round-two product paths come from :mod:`benchmarks.bench_product`
SECTIONS = ("eval", "minimize", "memory", "scaling", "sweep", "relax", "true_minimum", "fresh", "large",
            "large_fixed_R", "sweep_states", "sweep_cli", "fem_branch", "baseline")
REPO = Path(__file__).resolve().parent.parent


# ---------------------------------------------------------------- environment
def machine_info() -> dict:
    """Machine, versions and commit recorded beside the numbers."""
    import numba
    import scipy

    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass

    def git(*a: str) -> str | None:
        try:
            return subprocess.run(["git", *a], cwd=REPO, capture_output=True, text=True, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return None

    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "commit": git("rev-parse", "HEAD"),
        "dirty": bool(git("status", "--porcelain", "--untracked-files=no")),
        "load_average_at_start": list(os.getloadavg()),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def _median_call_seconds(f: Callable[[], object], min_time: float = 0.2, repeats: int = 7) -> float:
    """Median over ``repeats`` batches of the per-call time, batches of >= min_time/repeats s."""
    f()
    t = time.perf_counter()
    f()
    once = max(time.perf_counter() - t, 1e-7)
    number = max(1, int(min_time / repeats / once))
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(number):
            f()
        times.append((time.perf_counter() - t) / number)
    return float(np.median(times))


def _alternating_median_call_seconds(fs, min_time: float = 0.5, repeats: int = 15) -> list[float]:
    """Median per-call time of each function in ``fs``, batches of the functions alternating."""
    for f in fs:
        f()
    t = time.perf_counter()
    fs[0]()
    once = max(time.perf_counter() - t, 1e-7)
    number = max(1, int(min_time / repeats / len(fs) / once))
    times: list[list[float]] = [[] for _ in fs]
    for _ in range(repeats):
        for k, f in enumerate(fs):
            t = time.perf_counter()
            for _ in range(number):
                f()
            times[k].append((time.perf_counter() - t) / number)
    return [float(np.median(ts)) for ts in times]


# ---------------------------------------------------------------- 1. evaluations
#: the numpy reference's energy + gradient at N = 812 on the machine the targets were set on (us)
NUMPY_REFERENCE_812_US = 1002.0


def bench_eval(sizes: tuple[int, ...]) -> list[dict]:
    """Energy+gradient per second, numpy reference vs compiled kernel (and the previous,
    fourth-round kernel), and Hessian time."""
    from discrete.energy import ElasticConstants, ShellEnergy
    from discrete.kernels import energy_gradient

    from .previous_kernel import energy_gradient_round4, round4_arguments
    from discrete.mesh import geodesic_shell, initial_positions

    rows = []
    for N in sizes:
        mesh = geodesic_shell(N)
        rng = np.random.default_rng(0)
        x = (initial_positions(mesh) + rng.normal(scale=0.01 * mesh.L0, size=(N, 3))).ravel()
        c = ElasticConstants(150.0, 2.0)
        ref = ShellEnergy(mesh, c, backend="numpy")
        fast = ShellEnergy(mesh, c, backend="numba")
        kern = fast.kernel
        g, g_prev = np.empty(3 * N), np.empty(3 * N)
        args, prev_args = kern.energy_arguments(), round4_arguments(kern)
        t_ref = _median_call_seconds(lambda: ref.value_and_gradient(x), min_time=0.5)
        # the current and the previous kernel alternate batch by batch, so that both see the same load
        t_fast, t_prev = _alternating_median_call_seconds(
            (lambda: energy_gradient(x, *args, g), lambda: energy_gradient_round4(x, *prev_args, g_prev)),
            min_time=1.0)
        same_bits = bool(energy_gradient(x, *args, g) == energy_gradient_round4(x, *prev_args, g_prev)
                         and np.array_equal(g, g_prev))
        t_hess = _median_call_seconds(lambda: fast.hessian(x), min_time=0.3, repeats=5)
        rows.append(dict(N=N, baseline_us=t_ref * 1e6, kernel_us=t_fast * 1e6, previous_kernel_us=t_prev * 1e6,
                         baseline_evals_per_s=1.0 / t_ref, kernel_evals_per_s=1.0 / t_fast,
                         speedup=t_ref / t_fast, speedup_vs_previous=t_prev / t_fast,
                         same_bits_as_previous=same_bits, hessian_ms=t_hess * 1e3))
    return rows


def machine_scale(eval_rows: list[dict]) -> dict | None:
    """How much slower this machine (at this load) is than the one the targets were set on:
    the time of the unchanged fourth-round kernel at N = 812 over its 41.6 us there. A
    faster current kernel does not move this reference; "scaled" times divide by it."""
    row = next((r for r in eval_rows if r["N"] == 812 and "previous_kernel_us" in r), None)
    if row is None:
        return None
    return dict(reference="fourth-round energy kernel, N = 812 (benchmarks.previous_kernel)",
                reference_us=row["previous_kernel_us"], reference_on_target_machine_us=REFERENCE_812_US,
                factor=row["previous_kernel_us"] / REFERENCE_812_US,
                numpy_factor=row["baseline_us"] / NUMPY_REFERENCE_812_US)


# ---------------------------------------------------------------- 2. minimization
def _minimize_once(N: int, Cs: float, Cb: float, method: str, backend: str,
                   max_iterations: int = 200_000) -> dict:
    """One minimization from the sphere; wall time excludes mesh and kernel set-up."""
    from discrete.energy import ElasticConstants, ShellEnergy
    from discrete.mesh import geodesic_shell, initial_positions
    from discrete.minimize import minimize

    mesh = geodesic_shell(N)
    e = ShellEnergy(mesh, ElasticConstants(Cs, Cb), backend=backend)
    x0 = initial_positions(mesh)
    t = time.perf_counter()
    r = minimize(e, x0, method=method, max_iterations=max_iterations)
    wall = time.perf_counter() - t
    x = r.x
    c = x.mean(axis=0)
    v = x[0] - c  # bead 0 starts at the bottom pole: its angle from -z is the tilt
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, -v[2] / np.linalg.norm(v)))))
    return dict(N=N, Cs=Cs, Cb=Cb, method=method, backend=backend, seconds=wall,
                converged=bool(r.converged), reason=r.reason, grad_max=r.grad_max, E_tot=r.energy,
                iterations=r.iterations, evaluations=r.evaluations, tilt_deg=tilt)


def bench_minimize(sizes: tuple[int, ...], methods: tuple[str, ...], baseline: bool = True,
                   repeats: int = 3) -> list[dict]:
    """Time to a converged minimum from the sphere, per method (median of ``repeats``)."""
    rows = []
    for N in sizes:
        for Cs, Cb in POINTS:
            runs = []
            if baseline:
                runs.append(_minimize_once(N, Cs, Cb, "scipy-cg", "numpy"))
                runs[-1]["role"] = "baseline"
            for m in methods:
                reps = [_minimize_once(N, Cs, Cb, m, "numba") for _ in range(repeats if N <= 812 else 1)]
                best = dict(reps[0])  # state and counts of the first run; time = median
                best["seconds"] = float(np.median([r["seconds"] for r in reps]))
                best["role"] = "method"
                runs.append(best)
            ref = next((r for r in runs if r["method"] == "cg"), None)
            base = runs[0] if baseline else None
            for r in runs:
                if ref is not None and ref["converged"] and r["converged"]:
                    r["same_state_as_cg"] = bool(abs(r["E_tot"] - ref["E_tot"]) <= 1e-8 * abs(ref["E_tot"]))
                else:
                    r["same_state_as_cg"] = None
                r["speedup_vs_baseline"] = (base["seconds"] / r["seconds"]) if base else None
            rows.extend(runs)
    return rows


# ---------------------------------------------------------------- 3. memory
_MEMORY_SCRIPT = """
import json, resource, sys, time
def _hwm():
    # VmHWM is this process's own peak RSS; ru_maxrss would inherit the parent's peak across fork+exec
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
import numpy as np
from discrete.energy import ElasticConstants, ShellEnergy
from discrete.mesh import geodesic_shell, initial_positions
from discrete.minimize import minimize
N, backend, method, iters = int(sys.argv[1]), sys.argv[2], sys.argv[3], int(sys.argv[4])
m = geodesic_shell(N)
e = ShellEnergy(m, ElasticConstants(150.0, 2.0), backend=backend)
x0 = initial_positions(m)
e.value_and_gradient(x0.ravel())
if backend != "numpy":
    e.hessian(x0.ravel())
t = time.perf_counter()
r = minimize(e, x0, method=method, max_iterations=iters)
print(json.dumps(dict(maxrss_mb=_hwm(),
                      seconds=time.perf_counter() - t, iterations=r.iterations)))
"""


def bench_memory(N: int, iterations: int = 200) -> list[dict]:
    """Peak RSS (MB) of fresh processes at ``N``: interpreter + libraries + run."""
    rows = []
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    for label, backend, method in (("baseline (numpy + scipy-cg)", "numpy", "scipy-cg"),
                                   ("kernel + lbfgs-jit + Hessian", "numba", "lbfgs-jit"),
                                   ("kernel + lbfgs", "numba", "lbfgs")):
        run = subprocess.run([sys.executable, "-c", _MEMORY_SCRIPT, str(N), backend, method, str(iterations)],
                             cwd=REPO, env=env, capture_output=True, text=True, timeout=3600)
        if run.returncode != 0:
            rows.append(dict(N=N, label=label, error=run.stderr.strip().splitlines()[-1:]))
            continue
        d = json.loads(run.stdout.strip().splitlines()[-1])
        rows.append(dict(N=N, label=label, backend=backend, method=method, **d))
    # the interpreter with numpy/scipy/numba imported, for reference
    run = subprocess.run([sys.executable, "-c", "import numpy, scipy.sparse, numba;"
                          "print([float(l.split()[1]) / 1024 for l in open('/proc/self/status') "
                          "if l.startswith('VmHWM:')][0])"],
                         capture_output=True, text=True, timeout=600)
    if run.returncode == 0:
        rows.append(dict(N=0, label="interpreter + numpy/scipy/numba imports", maxrss_mb=float(run.stdout)))
    return rows


# ---------------------------------------------------------------- 4. scaling
def bench_scaling(sizes: tuple[int, ...], method: str, point: tuple[float, float] = (150.0, 9.0),
                  baseline_sizes: tuple[int, ...] = ()) -> dict:
    """Time to solution against N at one parameter point; least-squares slope of log t."""
    rows = [_minimize_once(N, point[0], point[1], method, "numba") for N in sizes]
    base = [_minimize_once(N, point[0], point[1], "scipy-cg", "numpy") for N in baseline_sizes]

    def slope(rs: list[dict]) -> float | None:
        if len(rs) < 2:
            return None
        return float(np.polyfit(np.log([r["N"] for r in rs]), np.log([r["seconds"] for r in rs]), 1)[0])

    return dict(point=list(point), method=method, rows=rows, exponent=slope(rows),
                baseline_rows=base, baseline_exponent=slope(base))


# ---------------------------------------------------------------- 5. sweep
def sweep_points(n_cb: int = 40) -> list[tuple[float, float]]:
    """The (C_s, C_b) grid of the publication's main study: 5 x ``n_cb`` points."""
    cbs = np.geomspace(50.0, 1.0, n_cb)
    return [(cs, float(cb)) for cs in (100.0, 300.0, 500.0, 700.0, 900.0) for cb in cbs]


def _sweep_worker(args: tuple[int, float, float, str]) -> dict:
    N, Cs, Cb, method = args
    r = _minimize_once(N, Cs, Cb, method, "numba")
    return {k: r[k] for k in ("Cs", "Cb", "seconds", "converged", "E_tot", "iterations", "tilt_deg")}


def bench_sweep(N: int = 812, method: str = "lbfgs-jit", points: list | None = None,
                workers: int | None = None) -> dict:
    """Wall time of the sweep over a process pool (``workers`` default: all cores)."""
    pts = sweep_points() if points is None else points
    workers = (os.cpu_count() or 1) if workers is None else workers
    t = time.perf_counter()
    if workers > 1:
        import multiprocessing as mp

        # fork: workers inherit the loaded kernels and mesh cache (no re-import, no JIT)
        ctx = mp.get_context("fork") if sys.platform.startswith("linux") else mp.get_context()
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            res = list(pool.map(_sweep_worker, [(N, cs, cb, method) for cs, cb in pts], chunksize=4))
    else:
        res = [_sweep_worker((N, cs, cb, method)) for cs, cb in pts]
    wall = time.perf_counter() - t
    return dict(N=N, method=method, workers=workers, points=len(pts), wall_seconds=wall,
                converged=sum(r["converged"] for r in res), point_seconds_sum=sum(r["seconds"] for r in res),
                rows=res)


# ---------------------------------------------------------------- driver
@dataclass
class SuiteConfig:
    """What to run. ``quick`` shrinks every section so the suite takes about a minute."""

    quick: bool = False

    @property
    def eval_sizes(self) -> tuple[int, ...]:
        return (812, 2432) if self.quick else (812, 2432, 7292, 21872)

    @property
    def minimize_sizes(self) -> tuple[int, ...]:
        return (812,) if self.quick else (812, 2432)

    @property
    def methods(self) -> tuple[str, ...]:
        return ("cg", "cg-jit", "lbfgs", "lbfgs-jit", "newton")

    @property
    def scaling_sizes(self) -> tuple[int, ...]:
        return (272, 812, 2432) if self.quick else (272, 812, 2432, 7292, 21872)

    @property
    def scaling_baseline_sizes(self) -> tuple[int, ...]:
        return () if self.quick else (272, 812, 2432)

    @property
    def large_sizes(self) -> tuple[int, ...]:
        return (812, 2432) if self.quick else (812, 2432, 7292, 21872)

    @property
    def memory_N(self) -> int:
        return 2432 if self.quick else 21872


def run_suite(out: str | Path, quick: bool = False, sections: tuple[str, ...] | None = None,
              log: Callable[[str], None] = print, large_sizes: tuple[int, ...] | None = None,
              sweep_workers: int = 2, large_skip: tuple[tuple[str, int], ...] = ()) -> dict:
    """Run the suite, write ``out/bench.json`` and return the results.

    Parameters
    ----------
    out : directory (created)
    quick : smaller sizes and a 20-point sweep projected to 200 points
    sections : subset of :data:`SECTIONS`
    large_sizes : sizes of the ``large`` sections (default 812 ... 21872, quick 812, 2432)
    large_skip : (method, N) pairs the ``large`` sections do not run
    sweep_workers : processes of the ``sweep_cli`` section (the target is for 2, one per core)
    """
    cfg = SuiteConfig(quick)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sections = sections or SECTIONS
    res: dict = {"machine": machine_info(), "quick": quick, "targets": TARGETS,
                 "baseline": "numpy reference energy (discrete.energy, backend='numpy') + scipy.optimize CG"}
    t_all = time.perf_counter()

    def save() -> None:
        (out / "bench.json").write_text(json.dumps(res, indent=1, default=float))

    # warm the JIT cache once so no section pays compilation
    from discrete.energy import ElasticConstants, ShellEnergy
    from discrete.mesh import geodesic_shell, initial_positions
    from discrete.minimize import minimize

    m = geodesic_shell(32)
    e = ShellEnergy(m, ElasticConstants(10.0, 1.0))
    minimize(e, initial_positions(m), method="lbfgs-jit", max_iterations=3)
    e.hessian(initial_positions(m).ravel())

    if "eval" in sections:
        log("== energy + gradient evaluations")
        res["eval"] = bench_eval(cfg.eval_sizes)
        res["machine_scale"] = machine_scale(res["eval"])
        save()
    if "minimize" in sections:
        log("== time to a converged minimum from the sphere")
        res["minimize"] = bench_minimize(cfg.minimize_sizes, cfg.methods)
        save()
    if "memory" in sections:
        log(f"== peak memory at N = {cfg.memory_N}")
        res["memory"] = bench_memory(cfg.memory_N)
        save()
    if "scaling" in sections:
        log("== growth of time to solution with N")
        res["scaling"] = bench_scaling(cfg.scaling_sizes, "lbfgs-jit", baseline_sizes=cfg.scaling_baseline_sizes)
        save()
    from . import bench_product as bp

    if "relax" in sections:
        log("== relax() end to end, warm, N = 812")
        res["relax"] = bp.bench_relax()
        save()
    if "true_minimum" in sections:
        log("== true-minimum protocol, N = 812, (500, 5.5)")
        res["true_minimum"] = bp.bench_true_minimum()
        save()
    if "fresh" in sections:
        log("== relax in a fresh process")
        res["fresh"] = bp.bench_fresh()
        save()
    if "sweep_states" in sections:
        log("== the sweep's points, the default minimizer vs lbfgs-polish, N = 812")
        res["sweep_states"] = bp.bench_sweep_states(n_cb=8 if quick else 40)
        save()
    if "sweep_cli" in sections:
        log("== shell-adhesion sweep, N = 812")
        res["sweep_cli"] = bp.bench_sweep_cli(n_cb=8 if quick else 40, workers=sweep_workers)
        save()
        log(f"== shell-adhesion sweep --method {bp.OPTION_METHOD}, N = 812")
        res["sweep_cli_option"] = bp.bench_sweep_cli(n_cb=8 if quick else 40, workers=sweep_workers,
                                                     method=bp.OPTION_METHOD)
        save()
    if "fem_branch" in sections:
        log("== FEM branch C_b 50 -> 1 at C_s = 900")
        res["fem_branch"] = bp.bench_fem_branch(n_el=100 if quick else 200)
        save()
    if "baseline" in sections and "minimize" not in sections:
        # the numpy + scipy baseline beside the default and the preconditioned method, N = 812
        log("== N = 812: numpy + scipy-cg baseline, lbfgs-jit, lbfgs-pre")
        res["minimize"] = bench_minimize((812,), ("lbfgs-jit", "lbfgs-pre"), repeats=1)
        save()
    for key, series in (("large", "fixed-L0"), ("large_fixed_R", "fixed-R")):
        if key not in sections:
            continue
        log(f"== large N, {series}: {', '.join(bp.LARGE_METHODS)}")
        sizes = tuple(large_sizes) if large_sizes else cfg.large_sizes

        def partial(r: dict, key=key) -> None:
            res[key] = r
            save()

        # lbfgs-pre from the sphere at N = 21872 takes about an hour here (70 factorizations
        # at N = 7292): not worth the shared machine
        skip = (("lbfgs-pre", 21872),) + tuple(large_skip)
        methods = (bp.LARGE_METHODS if series == "fixed-R"
                   else tuple(m for m in bp.LARGE_METHODS if not m.startswith("multilevel")))
        res[key] = bp.bench_large(sizes, series=series, methods=methods, skip=skip, on_row=partial)
        save()
    if "sweep" in sections:
        log("== 200-point C_b sweep at N = 812")
        if quick:
            pts = sweep_points()[::10]
            sw = bench_sweep(points=pts)
            sw["projected_200_point_seconds"] = sw["wall_seconds"] * 200 / len(pts)
        else:
            sw = bench_sweep()
        res["sweep"] = sw
        save()
    res["suite_seconds"] = time.perf_counter() - t_all
    save()
    log(format_table(res))
    (out / "bench.txt").write_text(format_table(res) + "\n")
    return res


# ---------------------------------------------------------------- table
def format_table(res: dict) -> str:
    """Human-readable table of a results dict (as written to bench.json)."""
    L: list[str] = []
    mi = res.get("machine", {})
    L.append(f"machine: {mi.get('cpu')} x{mi.get('cores')}, {mi.get('platform')}")
    L.append(f"python {mi.get('python')}, numpy {mi.get('numpy')}, scipy {mi.get('scipy')}, numba {mi.get('numba')}; "
             f"commit {str(mi.get('commit'))[:10]}{' (dirty)' if mi.get('dirty') else ''}; "
             f"load average at start {', '.join(f'{a:.2f}' for a in mi.get('load_average_at_start', []))}")
    L.append(f"baseline: {res.get('baseline')}")
    if "eval" in res:
        L.append("")
        L.append("1. energy+gradient (median per call)")
        L.append(f"{'N':>6} {'baseline us':>12} {'kernel us':>10} {'evals/s':>10} {'speedup':>8} {'prev us':>8} "
                 f"{'x prev':>7} {'bits':>5} {'Hessian ms':>11}")
        for r in res["eval"]:
            prev = (f"{r['previous_kernel_us']:>8.1f} {r['speedup_vs_previous']:>7.2f} "
                    f"{'same' if r['same_bits_as_previous'] else 'DIFF':>5}") if "previous_kernel_us" in r else " " * 22
            L.append(f"{r['N']:>6} {r['baseline_us']:>12.1f} {r['kernel_us']:>10.1f} {r['kernel_evals_per_s']:>10.0f} "
                     f"{r['speedup']:>8.1f} {prev} {r['hessian_ms']:>11.2f}")
        ms = res.get("machine_scale")
        if ms:
            L.append(f"   machine scale: the previous kernel at N = 812 took {ms['reference_us']:.1f} us against "
                     f"{ms['reference_on_target_machine_us']} us where the targets were set: x{ms['factor']:.2f} "
                     f"(numpy reference: x{ms['numpy_factor']:.2f}); scaled times divide by {ms['factor']:.2f}")
    if "minimize" in res:
        L.append("")
        L.append("2. time to converged minimum from the sphere (gtol 1e-7 eps/sigma)")
        L.append(f"{'N':>5} {'Cs':>5} {'Cb':>4} {'method':>10} {'s':>8} {'x base':>7} {'conv':>5} {'max|g|':>8} "
                 f"{'E_tot':>17} {'iter':>6} {'evals':>6} {'tilt':>6} {'=cg':>5}")
        for r in res["minimize"]:
            same = {True: "yes", False: "NO", None: "-"}[r.get("same_state_as_cg")]
            sp_ = r.get("speedup_vs_baseline")
            L.append(f"{r['N']:>5} {r['Cs']:>5.0f} {r['Cb']:>4.0f} {r['method']:>10} {r['seconds']:>8.3f} "
                     f"{(sp_ or 0):>7.1f} {str(r['converged'])[0]:>5} {r['grad_max']:>8.1e} {r['E_tot']:>17.10f} "
                     f"{r['iterations']:>6} {r['evaluations']:>6} {r['tilt_deg']:>6.2f} {same:>5}")
    if "memory" in res:
        L.append("")
        L.append("3. peak resident memory of a fresh process")
        for r in res["memory"]:
            if "error" in r:
                L.append(f"   {r['label']}: failed {r['error']}")
            else:
                L.append(f"   N={r['N']:>6} {r['label']:<42} {r['maxrss_mb']:>8.0f} MB")
    if "scaling" in res:
        sc = res["scaling"]
        L.append("")
        L.append(f"4. time to solution vs N at (Cs, Cb) = {tuple(sc['point'])}, {sc['method']}")
        for r in sc["rows"]:
            L.append(f"   N={r['N']:>6} {r['seconds']:>9.3f} s  conv={r['converged']} iter={r['iterations']} "
                     f"E={r['E_tot']:.8f}")
        L.append(f"   fitted exponent t ~ N^{sc['exponent']:.2f}" if sc["exponent"] is not None else "   (no fit)")
        for r in sc.get("baseline_rows", []):
            L.append(f"   baseline N={r['N']:>6} {r['seconds']:>9.3f} s conv={r['converged']} max|g|={r['grad_max']:.1e}")
        if sc.get("baseline_exponent") is not None:
            L.append(f"   baseline exponent N^{sc['baseline_exponent']:.2f}")
    if "sweep" in res:
        sw = res["sweep"]
        L.append("")
        L.append(f"5. C_b sweep at N = {sw['N']}: {sw['points']} points, {sw['method']}, {sw['workers']} processes: "
                 f"{sw['wall_seconds']:.1f} s wall ({sw['converged']}/{sw['points']} converged; "
                 f"sum of per-point times {sw['point_seconds_sum']:.1f} s)")
        if "projected_200_point_seconds" in sw:
            L.append(f"   projected to 200 points: {sw['projected_200_point_seconds']:.1f} s")
    from .bench_product import format_product

    L.extend(format_product(res))
    if "suite_seconds" in res:
        L.append("")
        L.append(f"suite wall time {res['suite_seconds']:.0f} s")
    return "\n".join(L)
