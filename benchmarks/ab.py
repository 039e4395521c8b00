"""Previous against current code, alternating fresh processes: ``python -m benchmarks.ab``.

On a shared machine the load changes between two runs by factors of 2 to 3, so a ratio
of two separate runs means little. Here each measurement is a fresh interpreter, run on
the previous source tree and on the current one in turn (previous, current, previous,
...), with the same measuring code (it uses only the public API that both trees have):

* ``relax`` -- ``relax(N=812, ...)`` warm at the three benchmark points: end to end, the
  minimization, the verdict (Hessian + lowest eigenpairs + Morse index) and the
  observables of the final state; E_tot, Morse index and lowest eigenvalue, so that
  the same state is checked too;
* ``fresh`` -- ``relax(N=812, Cs=150, Cb=9)`` in a fresh interpreter (imports, call,
  process wall time) and the number of modules it imports;
* ``kernel`` -- energy + gradient per call at N = 812 and 2432;
* ``sweep`` -- the quick ``sweep_cli`` benchmark (``shell-adhesion sweep``, 40 points at
  N = 812) with ``AB_SWEEP_WORKERS`` processes (default 2): wall time, converged and
  stable counts;
* ``fourier`` -- the FEM's harmonic stability m = 0..12 (verdict, warm-started and cold
  spectra) at three branch states C_b = 3 x 0.98^k (k = 1..3, C_s = 900, 200 elements), as
  ratios to a Newton iteration of the same equilibrium in the same process (wall-clock and
  CPU time), with the verdicts and lowest eigenvalues of both trees;
* ``fem_branch`` -- the FEM branch C_b 50 -> 1 at C_s = 900 (200 elements) warm, best of
  two: wall and CPU time, points, Newton iterations, the folds, and H, E_tot and the Morse
  index at every point (the same-state check).

``python -m benchmarks.ab --previous DIR --current DIR --out ab.json [--rounds 3]``, where
DIR is a checkout of the package (e.g. ``git archive <commit> | tar -x -C DIR``).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

POINTS = ((150.0, 9.0), (900.0, 3.0), (150.0, 2.0))

_RELAX = r"""
import json, time
from discrete.relax import relax, site_observables
from discrete.stability import check_stability
from discrete.energy import ShellEnergy
out = []
for Cs, Cb in POINTS:
    relax(N=812, Cs=Cs, Cb=Cb)
    best = None
    for _ in range(3):
        t = time.perf_counter()
        r = relax(N=812, Cs=Cs, Cb=Cb)
        dt = time.perf_counter() - t
        if best is None or dt < best[0]:
            best = (dt, r)
    dt, r = best
    e = ShellEnergy(r.mesh, r.constants)
    x = r.x.ravel()
    tv = tobs = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        check_stability(e, x)
        tv = min(tv, time.perf_counter() - t)
        t = time.perf_counter()
        site_observables(r.x, r.mesh, Cs, Cb)
        tobs = min(tobs, time.perf_counter() - t)
    d = r.as_dict()
    out.append(dict(Cs=Cs, Cb=Cb, relax_s=dt, minimize_s=r.minimization.seconds, verdict_s=tv,
                    observables_s=tobs, iterations=r.iterations, E_tot=d["E_tot"],
                    morse_index=d["morse_index"], min_eigenvalue=d["min_eigenvalue"]))
print(json.dumps(out))
"""

_FRESH = r"""
import time, json, sys
t0 = time.perf_counter()
from discrete.relax import relax
t1 = time.perf_counter()
relax(N=812, Cs=150.0, Cb=9.0)
t2 = time.perf_counter()
print(json.dumps(dict(imports_s=t1 - t0, call_s=t2 - t1, modules=len(sys.modules))))
"""

_KERNEL = r"""
import json, time
import numpy as np
from discrete.energy import ElasticConstants, ShellEnergy
from discrete.mesh import geodesic_shell, initial_positions
out = {}
for N in (812, 2432):
    mesh = geodesic_shell(N)
    x = (initial_positions(mesh) + np.random.default_rng(0).normal(scale=0.01 * mesh.L0, size=(N, 3))).ravel()
    e = ShellEnergy(mesh, ElasticConstants(150.0, 2.0), backend="numba")
    e.value_and_gradient(x)
    n = max(20, 400 * 812 // N)
    ts = []
    for _ in range(15):
        t = time.perf_counter()
        for _ in range(n):
            e.value_and_gradient(x)
        ts.append((time.perf_counter() - t) / n)
    out[str(N)] = dict(min_us=1e6 * min(ts), median_us=1e6 * float(np.median(ts)))
print(json.dumps(out))
"""

_FOURIER = r"""
import json, os, time
import numpy as np
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
from fem_shell import api, fourier
from fem_shell.newton import newton
from fem_shell.shell_setup import ShellSetup
S = ShellSetup(N=812, Cs=900.0, Cb=3.0, n_el=200)
P, model = S.problem("Cb", log=False), S.model()
states, u = [], None
for k in range(4):
    St = S.with_(Cb=3.0 * 0.98 ** k)
    u = api.solve_equilibrium(St, u0=u).u
    states.append((St.Cb, u, St.coefficients()))

def timed(f, repeat):
    wall, cpu = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        f()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return float(np.median(wall)), float(np.median(cpu))

prev = fourier.analyze(model, states[0][1], states[0][2])
fourier.harmonic_negatives(model, states[0][1], states[0][2])
out = []
for k in range(1, len(states)):
    Cb, u, c = states[k]
    res = {}
    def run_newton():
        res["n"] = newton(P, states[k - 1][1], Cb)
    tn = timed(run_newton, 5)
    tn = [x / max(res["n"].iterations, 1) for x in tn]
    row = dict(Cb=Cb, newton_iteration_s=tn[0], newton_iteration_cpu_s=tn[1], load_average=os.getloadavg()[0])
    for name, f, rep in (("verdict", lambda: res.__setitem__("v", fourier.harmonic_negatives(model, u, c)), 7),
                         ("warm", lambda: res.__setitem__("w", fourier.analyze(model, u, c, previous=prev)), 3),
                         ("cold", lambda: res.__setitem__("c", fourier.analyze(model, u, c)), 3)):
        w, cp = timed(f, rep)
        row.update({f"{name}_s": w, f"{name}_cpu_s": cp, f"{name}_newton_iterations": w / tn[0],
                    f"{name}_newton_iterations_cpu": cp / tn[1]})
    row.update(verdict=[int(x) for x in res["v"]], negatives=[int(x) for x in res["c"].negatives],
               lowest_cold=[float(x) for x in res["c"].lowest], lowest_warm=[float(x) for x in res["w"].lowest])
    prev = res["w"]
    out.append(row)
print(json.dumps(out))
"""

_SWEEP = r"""
import json
from benchmarks.bench_product import bench_sweep_cli
print(json.dumps(bench_sweep_cli(n_cb=8, workers=int(__import__("os").environ.get("AB_SWEEP_WORKERS", "2")))))
"""

_FEM_BRANCH = r"""
import json, os, time
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
from fem_shell import api
from fem_shell.shell_setup import ShellSetup
S = ShellSetup(N=812, Cs=900.0, Cb=50.0, n_el=200)
def branch():
    return api.solve_branch(S, param="Cb", stop=(1.0, 50.0), method="arclength")
branch()
best = None
for _ in range(2):
    t, c = time.perf_counter(), time.process_time()
    br = branch()
    dt, dc = time.perf_counter() - t, time.process_time() - c
    if best is None or dt < best[0]:
        best = (dt, dc, br)
dt, dc, br = best
col = lambda k: [float(r[k]) for r in br.rows]
print(json.dumps(dict(seconds=dt, cpu_seconds=dc, points=len(br.rows), newton_iterations=int(sum(col("newton_iterations"))),
                      folds_Cb=[br.rows[i]["Cb"] for i in br.folds], all_converged=all(r["converged"] for r in br.rows),
                      Cb=col("Cb"), H=col("H"), E_tot=col("E_tot"), morse_index=col("morse_index"),
                      load_average=os.getloadavg()[0])))
"""

SECTIONS = {"relax": _RELAX.replace("POINTS", repr(POINTS)), "fresh": _FRESH, "kernel": _KERNEL,
            "fourier": _FOURIER, "sweep": _SWEEP, "fem_branch": _FEM_BRANCH}
#: sections that a tree of the discrete model alone (no fem_shell) cannot run
FEM_SECTIONS = ("fourier", "fem_branch")


def _run(tree: Path, code: str, parse: bool = True) -> tuple[float, object]:
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS=os.environ.get("OPENBLAS_NUM_THREADS", "1"))
    t = time.perf_counter()
    run = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True,
                         timeout=3600)
    wall = time.perf_counter() - t
    if run.returncode != 0:
        raise RuntimeError(f"{tree}: {run.stderr.strip().splitlines()[-1:]}")
    return wall, json.loads(run.stdout.strip().splitlines()[-1]) if parse else None


def run_ab(previous: Path, current: Path, rounds: int = 3, sections: tuple[str, ...] = tuple(SECTIONS),
           log=print) -> dict:
    """Alternate the two trees ``rounds`` times per section; every run's numbers, in order."""
    res: dict = {"rounds": rounds, "load_average_at_start": list(os.getloadavg()),
                 "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    for name in sections:
        runs: dict[str, list] = {"previous": [], "current": []}
        for k in range(rounds):
            for label, tree in (("previous", previous), ("current", current)):
                # warm the numba cache of the tree once (compilation is not what is measured)
                if k == 0 and name == sections[0] and name not in FEM_SECTIONS:
                    _run(tree, "from discrete.relax import relax; relax(N=92, Cs=150.0, Cb=9.0)", parse=False)
                wall, out = _run(tree, SECTIONS[name])
                runs[label].append(dict(process_wall_s=wall, load_average=os.getloadavg()[0], result=out))
                log(f"{name} round {k + 1} {label}: {wall:.2f} s")
        res[name] = runs
    res["load_average_at_end"] = list(os.getloadavg())
    res["summary"] = summarize(res)
    return res


def summarize(res: dict) -> dict:
    """Best of the rounds per quantity, the ratio previous / current, and the state checks."""
    out: dict = {}
    if "relax" in res:
        rows = []
        for i, (Cs, Cb) in enumerate(POINTS):
            row: dict = {"Cs": Cs, "Cb": Cb}
            for q in ("relax_s", "minimize_s", "verdict_s", "observables_s"):
                best = {lab: min(r["result"][i][q] for r in res["relax"][lab]) for lab in ("previous", "current")}
                row[q] = best
                row[q.replace("_s", "_ratio")] = best["previous"] / best["current"]
            p, c = res["relax"]["previous"][0]["result"][i], res["relax"]["current"][0]["result"][i]
            row["same_state"] = bool(abs(p["E_tot"] - c["E_tot"]) <= 1e-9 * abs(p["E_tot"])
                                     and p["morse_index"] == c["morse_index"])
            row["E_tot"] = {"previous": p["E_tot"], "current": c["E_tot"]}
            row["morse_index"] = {"previous": p["morse_index"], "current": c["morse_index"]}
            row["iterations"] = {"previous": p["iterations"], "current": c["iterations"]}
            row["verdict_fraction_of_minimization"] = {
                lab: row["verdict_s"][lab] / row["minimize_s"][lab] for lab in ("previous", "current")}
            rows.append(row)
        out["relax"] = rows
    if "fresh" in res:
        f: dict = {}
        for q in ("imports_s", "call_s"):
            f[q] = {lab: min(r["result"][q] for r in res["fresh"][lab]) for lab in ("previous", "current")}
        f["process_wall_s"] = {lab: min(r["process_wall_s"] for r in res["fresh"][lab]) for lab in ("previous", "current")}
        f["modules"] = {lab: res["fresh"][lab][0]["result"]["modules"] for lab in ("previous", "current")}
        f["ratio"] = f["process_wall_s"]["previous"] / f["process_wall_s"]["current"]
        out["fresh"] = f
    if "kernel" in res:
        k: dict = {}
        for N in ("812", "2432"):
            best = {lab: min(r["result"][N]["min_us"] for r in res["kernel"][lab]) for lab in ("previous", "current")}
            med = {lab: float(np.median([r["result"][N]["median_us"] for r in res["kernel"][lab]]))
                   for lab in ("previous", "current")}
            k[N] = dict(min_us=best, median_us=med, ratio_min=best["previous"] / best["current"],
                        ratio_median=med["previous"] / med["current"])
        out["kernel"] = k
    if "sweep" in res:
        w = {lab: min(r["result"]["wall_seconds"] for r in res["sweep"][lab]) for lab in ("previous", "current")}
        out["sweep"] = dict(wall_seconds=w, ratio=w["previous"] / w["current"],
                            workers=res["sweep"]["current"][0]["result"]["workers"],
                            points=res["sweep"]["current"][0]["result"]["points"],
                            converged={lab: [r["result"]["converged"] for r in res["sweep"][lab]]
                                       for lab in ("previous", "current")},
                            stable={lab: [r["result"]["stable"] for r in res["sweep"][lab]]
                                    for lab in ("previous", "current")})
    if "fourier" in res:
        rows = []
        n_states = len(res["fourier"]["current"][0]["result"])
        for i in range(n_states):
            row: dict = {"Cb": res["fourier"]["current"][0]["result"][i]["Cb"]}
            for q in ("verdict", "warm", "cold"):
                for unit in ("newton_iterations", "newton_iterations_cpu"):
                    vals = {lab: [r["result"][i][f"{q}_{unit}"] for r in res["fourier"][lab]]
                            for lab in ("previous", "current")}
                    row[f"{q}_{unit}"] = {lab: [min(v), max(v)] for lab, v in vals.items()}
            p, c = res["fourier"]["previous"][0]["result"][i], res["fourier"]["current"][0]["result"][i]
            row["same_verdict"] = p["verdict"] == c["verdict"] == c["negatives"] == p["negatives"]
            row["max_rel_diff_lowest"] = max(
                float(np.max(np.abs(np.array(p[k]) - np.array(c[k])) / np.abs(np.array(p[k]))))
                for k in ("lowest_cold", "lowest_warm"))
            rows.append(row)
        out["fourier"] = rows
    if "fem_branch" in res:
        out["fem_branch"] = _summarize_branch(res["fem_branch"])
    return out


def _summarize_branch(runs: dict) -> dict:
    """Best wall and CPU time per tree, the ratio previous / current, and the same-state check:
    when both trees trace the same point sequence, H and E_tot point by point; otherwise
    the folds (the branch points themselves differ then)."""
    out: dict = {}
    for q in ("seconds", "cpu_seconds"):
        best = {lab: min(r["result"][q] for r in runs[lab]) for lab in ("previous", "current")}
        out[q] = best
        out[q.replace("seconds", "ratio")] = best["previous"] / best["current"]
    p, c = runs["previous"][0]["result"], runs["current"][0]["result"]
    for q in ("points", "newton_iterations", "folds_Cb", "all_converged"):
        out[q] = {"previous": p[q], "current": c[q]}
    out["folds_max_rel_diff"] = (max(abs(a - b) / abs(a) for a, b in zip(p["folds_Cb"], c["folds_Cb"]))
                                 if len(p["folds_Cb"]) == len(c["folds_Cb"]) else None)
    if p["points"] == c["points"] and np.array_equal(p["morse_index"], c["morse_index"]):
        out["max_rel_diff"] = {q: float(np.max(np.abs(np.array(p[q]) - np.array(c[q])) / np.abs(np.array(p[q]))))
                               for q in ("Cb", "H", "E_tot")}
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.ab", description=__doc__.splitlines()[0])
    p.add_argument("--previous", type=Path, required=True, help="source tree of the previous code")
    p.add_argument("--current", type=Path, default=Path(__file__).resolve().parent.parent,
                   help="source tree of the current code (default: this one)")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--only", nargs="+", choices=tuple(SECTIONS), default=tuple(SECTIONS))
    p.add_argument("--out", type=Path, required=True, help="JSON file to write")
    a = p.parse_args(argv)
    res = run_ab(a.previous.resolve(), a.current.resolve(), a.rounds, tuple(a.only))
    a.out.write_text(json.dumps(res, indent=1))
    print(json.dumps(res["summary"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
