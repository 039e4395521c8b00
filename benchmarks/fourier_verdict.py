"""The FEM's harmonic verdict against the previous verdict's structure, interleaved in ONE process.

``python -m benchmarks.fourier_verdict [ROUNDS] [OUT.json]``.  On a shared machine whose
load changes by factors of 2 between runs, two processes measure different machines; here
every call is timed in rotation (a Newton solve of the same equilibrium from the previous
branch state, the verdict, the previous structure, warm and cold spectra), wall-clock and
CPU time, so that each round's ratios share its load.  The previous structure is rebuilt
from the kept pieces: the pointwise Hessians and the element matrices stored in fresh
arrays (:func:`fem_shell.fourier.harmonic_parts`), their bands scattered in upper band
storage, m = 0 from its two bands, m = 1 and the m >= 2 principal submatrices through
:func:`fem_shell.banded.quadratic_family_factor` (a factor array per m), the symmetry
modes only with negative pivots.  It shares this tree's element-matrix kernel (K0B not
accumulated again).  States C_b = 3 x 0.98^k (k = 1..3), C_s = 900, 200 elements.
"""
from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from fem_shell import api, fourier
from fem_shell.banded import principal_band, quadratic_family_factor, quadratic_family_inertias
from fem_shell.energy import pinned_key
from fem_shell.newton import newton
from fem_shell.shell_setup import ShellSetup


def previous_verdict(model, u, c, modes: int = 12) -> np.ndarray:
    """The previous verdict's structure (module docstring), from the kept pieces."""
    key = (model.m.n_nodes, model.opt.fix_bottom_z, pinned_key(model.opt.pinned_poles))
    parts = fourier.harmonic_parts(model, u, c, fourier.pointwise_hessians(model, u, c))
    total = 0
    for cls in ("A", "B"):
        Kb, Mb = parts.bands(0, cls, fourier._scatter_plan(key[0], 0, cls, *key[1:]))
        scale = float(np.max(np.abs(Kb[fourier.KU6])) / np.max(Mb[fourier.KU6]))
        n = fourier._negatives_band(Kb, Mb, -fourier._VERDICT_SHIFT * scale)
        total += fourier._default_shift_negatives(model, u, c, 0, cls, parts, n)
    bands = parts.scattered(1, "A", fourier._scatter_plan(key[0], 1, "A", *key[1:]))
    nneg = quadratic_family_factor(*bands, 1.0, fourier._VERDICT_SHIFT)[1]
    out = [total, fourier._default_shift_negatives(model, u, c, 1, "A", parts, int(nneg))]
    lo, hi = fourier._family_range(*key)
    sub = [principal_band(b, lo, hi) for b in bands]
    out.extend(int(x) for x in quadratic_family_inertias(*sub, np.arange(2, modes + 1), fourier._VERDICT_SHIFT))
    return np.array(out)


def main(argv: list[str] | None = None) -> int:
    """Run the rounds, write the JSON, print the ratios (see the module docstring)."""
    argv = sys.argv[1:] if argv is None else argv
    S = ShellSetup(N=812, Cs=900.0, Cb=3.0, n_el=200)
    P, model = S.problem("Cb", log=False), S.model()
    states, u = [], None
    for k in range(4):
        St = S.with_(Cb=3.0 * 0.98 ** k)
        u = api.solve_equilibrium(St, u0=u).u
        states.append((St.Cb, u, St.coefficients()))
    prev = fourier.analyze(model, states[0][1], states[0][2])
    fourier.harmonic_negatives(model, states[0][1], states[0][2]); previous_verdict(model, states[0][1], states[0][2])
    out = {"load_average_start": os.getloadavg(), "states": []}
    rounds = int(argv[0]) if len(argv) > 0 else 9
    for k in range(1, 4):
        Cb, u, c = states[k]
        res = {}
        calls = {
            "newton": lambda: res.__setitem__("n", newton(P, states[k - 1][1], Cb)),
            "verdict": lambda: res.__setitem__("v", fourier.harmonic_negatives(model, u, c)),
            "verdict_previous_structure": lambda: res.__setitem__("vp", previous_verdict(model, u, c)),
            "warm": lambda: res.__setitem__("w", fourier.analyze(model, u, c, previous=prev)),
            "cold": lambda: res.__setitem__("c", fourier.analyze(model, u, c)),
        }
        t = {name: {"wall": [], "cpu": []} for name in calls}
        stages = []
        for r in range(rounds):
            for name, f in calls.items():
                w0, c0 = time.perf_counter(), time.process_time()
                f()
                t[name]["wall"].append(time.perf_counter() - w0)
                t[name]["cpu"].append(time.process_time() - c0)
            stages.append({})
            fourier.harmonic_negatives(model, u, c, timings=stages[-1])
        its = res["n"].iterations
        row = {"Cb": Cb, "newton_iterations": its}
        for unit in ("wall", "cpu"):
            tn = np.array(t["newton"][unit]) / its
            row[f"newton_iteration_{unit}_s"] = {"min": float(tn.min()), "median": float(np.median(tn))}
            for name in list(calls)[1:]:
                x = np.array(t[name][unit])
                row[f"{name}_{unit}_s"] = {"min": float(x.min()), "median": float(np.median(x))}
                # per round: the call over the mean Newton iteration of the same round
                ratio = x / tn
                row[f"{name}_{unit}_newton_iterations"] = {"min": float(ratio.min()), "median": float(np.median(ratio)),
                                                            "of_minima": float(x.min() / tn.min())}
        row["verdict_stages_wall_s_median"] = {s: float(np.median([x[s] for x in stages])) for s in stages[0]}
        tn_med = row["newton_iteration_wall_s"]["median"]
        row["verdict_stages_newton_iterations_median"] = {s: v / tn_med for s, v in row["verdict_stages_wall_s_median"].items()}
        row["same_verdict"] = bool(np.array_equal(res["v"], res["vp"]) and np.array_equal(res["v"], res["c"].negatives))
        row["verdict"] = [int(x) for x in res["v"]]
        out["states"].append(row)
        prev = res["w"]
    out["load_average_end"] = os.getloadavg()
    json.dump(out, open(argv[1] if len(argv) > 1 else "fourier_verdict.json", "w"), indent=1)
    for row in out["states"]:
        print(row["Cb"], {k: round(v["median"], 2) for k, v in row.items() if k.endswith("newton_iterations") and isinstance(v, dict)},
              {k: round(v["of_minima"], 2) for k, v in row.items() if k.endswith("_cpu_newton_iterations")}, row["same_verdict"])
        print("   stages", {k: round(v, 2) for k, v in row["verdict_stages_newton_iterations_median"].items()})
    print(out["load_average_start"], out["load_average_end"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
