"""Speed of the continuum shell FEM, as ratios to a baseline of the same run.

``python -m benchmarks.bench_fem [--quick] [--out DIR]`` measures

1. ``tangent``: one residual + band tangent at 200 P2 elements with our hand-derived
   pointwise Hessian and numba band scatter, against the baseline: the same tangent
   through scikit-fem's generic ``BilinearForm`` path (``ElementVector(ElementLineP2)``,
   the 6x6 pointwise Hessian passed as fields), on the same quadrature;
2. ``newton``: a full Newton solve from the sphere at (C_s, C_b) = (900, 50), N = 812, and
   the time per Newton iteration (target: milliseconds);
3. ``branch``: a pseudo-arclength branch C_b = 50 -> 1 at C_s = 900 with both folds
   located (target < 5 s), and its cost per continuation step;
4. ``cusp``: the critical point by two-parameter fold continuation (target < 60 s);
5. ``fourier``: the stability of one equilibrium against harmonics m = 0..12, as a ratio to
   a Newton iteration measured in the same run (target: a few), with the default
   eigensolver and with ARPACK on the same blocks, and their agreement; along a branch the
   warm-started analysis (previous point's modes and shift) and the verdict-only inertia
   (m >= 1 in one compiled pass; beside it the block-by-block reference), with the
   verdict's stages (Hessians, element matrices, m = 0, m = 1, m >= 2).

Timings are wall-clock medians on a shared machine; the load average is recorded beside
them. Nothing here is asserted in the tests.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

TARGETS = {"newton_iteration_s": 0.01, "branch_s": 5.0, "cusp_s": 60.0}


def _median_time(f, repeat: int = 7) -> float:
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def bench_tangent(n_el: int = 200) -> dict:
    """Our band tangent vs scikit-fem's generic BilinearForm assembly of the same Hessian."""
    from skfem import BilinearForm, CellBasis, ElementLineP2, ElementVector

    from adhesion_common.potential import Z_MIN
    from fem_shell.shell_setup import ShellSetup

    S = ShellSetup(N=812, Cs=900.0, Cb=50.0, n_el=n_el)
    P = S.problem("Cb", log=False)
    m = S.meridian()
    u = m.reference_state(Z_MIN)
    c = P.coefficients(50.0)
    model = P.model
    ours = _median_time(lambda: model.assemble(u, c, order=2))
    # baseline: pointwise Hessian (same code) assembled by scikit-fem's generic form path
    qf = m.full.fields(u[m.elem_dofs])
    _, _, Hf = model.pointwise_full(qf, c, 2)
    basis = CellBasis(m.mesh, ElementVector(ElementLineP2(), 3), intorder=7)
    fields = {f"H{i}{j}": np.ascontiguousarray(Hf[i, j]) for i in range(6) for j in range(6)}

    @BilinearForm
    def form(uu, vv, w):
        U = (uu.value[0], uu.grad[0][0], uu.value[1], uu.grad[1][0], uu.value[2], uu.grad[2][0])
        V = (vv.value[0], vv.grad[0][0], vv.value[1], vv.grad[1][0], vv.value[2], vv.grad[2][0])
        out = 0.0
        for i in range(6):
            for j in range(6):
                out = out + w[f"H{i}{j}"] * U[j] * V[i]
        return out

    def baseline():
        qf2 = m.full.fields(u[m.elem_dofs])
        _, _, H2 = model.pointwise_full(qf2, c, 2)
        return form.assemble(basis, **{f"H{i}{j}": H2[i, j] for i in range(6) for j in range(6)})

    K = form.assemble(basis, **fields)
    base = _median_time(baseline, repeat=3)
    # consistency of the two assemblies (same matrix up to dof numbering): compare spectra norms
    band = np.zeros((17, m.ndof))
    from fem_shell.energy import add_tangent_band

    add_tangent_band(np.ascontiguousarray(Hf), m.full.w, m.full.phi, m.full.dphi, band)
    same = bool(np.isclose(np.abs(band).sum(), np.abs(K.data).sum(), rtol=1e-9))
    return {"n_el": n_el, "ours_s": ours, "skfem_generic_s": base, "speedup": base / ours,
            "same_matrix_abs_sum": same}


def bench_newton(n_el: int = 200) -> dict:
    from adhesion_common.potential import Z_MIN
    from fem_shell.newton import newton
    from fem_shell.shell_setup import ShellSetup

    S = ShellSetup(N=812, Cs=900.0, Cb=50.0, n_el=n_el)
    P = S.problem("Cb", log=False)
    u0 = S.meridian().reference_state(Z_MIN)
    newton(P, u0, 50.0)  # warm-up (numba compilation, caches)
    res = {}

    def run():
        res["r"] = newton(P, u0, 50.0)

    t = _median_time(run, repeat=5)
    it = res["r"].iterations
    return {"n_el": n_el, "solve_s": t, "iterations": it, "per_iteration_s": t / max(it, 1),
            "target_per_iteration_s": TARGETS["newton_iteration_s"], "reason": res["r"].reason}


def bench_fourier(n_el: int = 200, modes: int = 12) -> dict:
    """Fourier stability (m = 0..modes) of one equilibrium, as a ratio to a Newton iteration
    of the same run (target: a few Newton iterations).

    Two flattened states at N = 812, C_s = 900: C_b = 50 and 3.
    Reported: the time of the analysis with the default eigensolver (shift-refined
    subspace iteration) and with shift-invert Lanczos (ARPACK) on the same blocks, the
    m-independent parts (pointwise Hessians, element matrices), and the largest relative
    difference of the lowest eigenvalues between the two solvers against the round-off
    floor of the eigenvalues (their change under a relative 1e-15 perturbation of K).
    """
    from adhesion_common.potential import Z_MIN
    from fem_shell import api, fourier
    from fem_shell.newton import newton
    from fem_shell.shell_setup import ShellSetup

    S = ShellSetup(N=812, Cs=900.0, Cb=50.0, n_el=n_el)
    P = S.problem("Cb", log=False)
    r = newton(P, S.meridian().reference_state(Z_MIN), 50.0)
    res = {}

    def newton_run():
        res["n"] = newton(P, S.meridian().reference_state(Z_MIN), 50.0)

    t_newton = _median_time(newton_run, repeat=3) / max(res["n"].iterations, 1)
    out = {"n_el": n_el, "modes": modes, "newton_iteration_s": t_newton, "states": []}
    model = S.model()
    for Cb, u in ((50.0, r.u), (3.0, None)):
        St = S.with_(Cb=Cb)
        if u is None:
            u = api.solve_equilibrium(St).u
        c = St.coefficients()
        fourier.analyze(model, u, c, modes=modes)  # warm-up (numba compilation)
        t_all = _median_time(lambda: fourier.analyze(model, u, c, modes=modes), repeat=3)
        t_arp = _median_time(lambda: fourier.analyze(model, u, c, modes=modes, method="arpack"), repeat=3)
        t_hess = _median_time(lambda: fourier.pointwise_hessians(model, u, c), repeat=3)
        t_parts = _median_time(lambda: fourier.harmonic_parts(model, u, c), repeat=3)
        a = fourier.analyze(model, u, c, modes=modes)
        b = fourier.analyze(model, u, c, modes=modes, method="arpack")
        diff = float(np.max(np.abs(a.lowest - b.lowest) / np.abs(b.lowest)))
        # round-off floor: the lowest eigenvalues after a relative 1e-15 perturbation of K
        parts = fourier.harmonic_parts(model, u, c)
        rng = np.random.default_rng(1)
        floor = 0.0
        for m in range(modes + 1):
            blk = fourier.harmonic_block(model, u, c, m, "A", parts=parts)
            lam0 = fourier.block_spectrum(blk, k=1).values[0]
            blk.Kb = blk.Kb * (1.0 + 1e-15 * rng.standard_normal(blk.Kb.shape))
            lam1 = fourier.block_spectrum(blk, k=1).values[0]
            floor = max(floor, abs(lam1 - lam0) / abs(lam0))
        out["states"].append({
            "Cb": Cb, "analysis_s": t_all, "analysis_arpack_s": t_arp, "pointwise_hessians_s": t_hess,
            "harmonic_parts_s": t_parts, "ratio_to_newton_iteration": t_all / t_newton,
            "ratio_arpack_to_newton_iteration": t_arp / t_newton,
            "max_rel_diff_lowest_subspace_vs_arpack": diff, "roundoff_floor_1e-15_perturbation": floor,
            "same_eigenvalues": bool(diff <= max(1e-10, 10 * floor)),
            "iterations_per_block": [s.info.get("iterations") for s in a.spectra],
            "first_unstable_m": a.first_unstable_m})
    out["branch"] = _bench_fourier_branch(S.with_(Cb=3.0), modes, t_newton)
    return out


def _bench_fourier_branch(S, modes: int, t_newton: float, n_points: int = 6, step: float = 0.98) -> dict:
    """Along a branch (C_b = 3 * 0.98^k, flattened, C_s = 900): per point the cold analysis,
    the warm-started one (previous point's modes and shift: one band LDL^T per harmonic),
    the verdict-only inertia count (one band LDL^T per harmonic; fused and block by
    block), the m-independent parts
    and their pieces, all as ratios to a Newton iteration OF THE SAME EQUILIBRIUM (the
    Newton solve from the previous branch point to this one, per iteration, timed in the
    same run); the warm and cold eigenvalues' agreement."""
    from fem_shell import api, fourier
    from fem_shell.newton import newton

    model = S.model()
    P = S.problem("Cb", log=False)
    states, coefs, cbs = [], [], []
    u = None
    for k in range(n_points):
        St = S.with_(Cb=S.Cb * step ** k)
        u = api.solve_equilibrium(St, u0=u).u
        states.append(u)
        coefs.append(St.coefficients())
        cbs.append(St.Cb)
    keys = ("newton_iteration", "cold", "warm", "verdict", "verdict_block_by_block", "parts", "hessians", "element_parts",
            "element_parts_numpy_reference", "blocks", "factorizations")
    t = {k: [] for k in keys}
    diff, fact, iters, nwarm, newton_its = 0.0, [], [], 0, []
    same_verdict = True
    prev = fourier.analyze(model, states[0], coefs[0], modes=modes)
    fourier.harmonic_negatives(model, states[0], coefs[0], modes=modes)  # warm-up (compilation)
    for k in range(1, n_points):
        u, c = states[k], coefs[k]
        res = {}

        def run_newton(k=k):
            res["n"] = newton(P, states[k - 1], cbs[k])

        tn = _median_time(run_newton, repeat=5) / max(res["n"].iterations, 1)
        newton_its.append(res["n"].iterations)
        t["newton_iteration"].append(tn)
        t["cold"].append(_median_time(lambda: res.__setitem__("c", fourier.analyze(model, u, c, modes=modes)),
                                      repeat=3))
        t["warm"].append(_median_time(lambda: res.__setitem__("w", fourier.analyze(model, u, c, modes=modes,
                                                                                   previous=prev)), repeat=3))
        t["verdict"].append(_median_time(lambda: res.__setitem__("v", fourier.harmonic_negatives(model, u, c,
                                                                                                 modes=modes)),
                                         repeat=5))
        stages = []
        for _ in range(5):
            stages.append({})
            fourier.harmonic_negatives(model, u, c, modes=modes, timings=stages[-1])
        for name in stages[0]:
            t.setdefault(f"verdict_stage_{name}", []).append(float(np.median([x[name] for x in stages])))
        t["verdict_block_by_block"].append(_median_time(
            lambda: res.__setitem__("vr", fourier.harmonic_negatives_reference(model, u, c, modes=modes)), repeat=5))
        t["parts"].append(_median_time(lambda: fourier.harmonic_parts(model, u, c), repeat=5))
        t["hessians"].append(_median_time(lambda: fourier.pointwise_hessians(model, u, c), repeat=5))
        H = fourier.pointwise_hessians(model, u, c)
        t["element_parts"].append(_median_time(lambda: fourier.harmonic_parts(model, u, c, H), repeat=5))
        t["element_parts_numpy_reference"].append(
            _median_time(lambda: fourier.harmonic_parts_reference(model, u, c, H), repeat=3))

        def blocks():
            parts = fourier.harmonic_parts(model, u, c, H)
            return [fourier.harmonic_block(model, u, c, m, cls, parts=parts)
                    for m in range(modes + 1) for cls in (("A", "B") if m == 0 else ("A",))]

        t["blocks"].append(_median_time(blocks, repeat=3) - t["element_parts"][-1])
        blks = blocks()
        t["factorizations"].append(_median_time(lambda: [fourier._negatives_band(b.Kb, b.Mb, -1e-9) for b in blks],
                                                repeat=5))
        diff = max(diff, float(np.max(np.abs(res["w"].lowest - res["c"].lowest) / np.abs(res["c"].lowest))))
        fact += [s.info.get("factorizations") for s in res["w"].spectra]
        iters += [s.info.get("iterations") for s in res["w"].spectra]
        nwarm += sum(bool(s.info.get("warm")) for s in res["w"].spectra)
        same_verdict = same_verdict and bool(np.array_equal(res["v"], res["c"].negatives)) and \
            bool(np.array_equal(res["v"], res["vr"]))
        prev = res["w"]
    med = lambda x: float(np.median(x))  # noqa: E731
    out = {"Cb": cbs, "newton_iteration_s": med(t["newton_iteration"]), "newton_iterations": newton_its,
           "newton_iteration_s_at_Cb50_from_the_sphere": t_newton}
    for k in keys[1:] + tuple(k for k in t if k.startswith("verdict_stage_")):
        out[f"{k}_s"] = med(t[k])
        out[f"ratio_{k}_to_newton_iteration"] = med(np.array(t[k]) / np.array(t["newton_iteration"]))
    out.update({"warm_blocks": nwarm, "blocks": len(fact), "warm_factorizations_per_block": fact,
                "warm_iterations_per_block": iters, "max_rel_diff_warm_vs_cold": diff,
                "verdict_equals_negatives_of_spectra": same_verdict})
    return out


def bench_branch(n_el: int = 200) -> dict:
    from fem_shell import api
    from fem_shell.shell_setup import ShellSetup

    S = ShellSetup(N=812, Cs=900.0, Cb=50.0, n_el=n_el)
    t = time.perf_counter()
    br = api.solve_branch(S, param="Cb", stop=(1.0, 50.0), method="arclength")
    dt = time.perf_counter() - t
    return {"n_el": n_el, "seconds": dt, "points": len(br.rows), "per_step_s": dt / len(br.rows),
            "folds_Cb": [br.rows[i]["Cb"] for i in br.folds], "target_s": TARGETS["branch_s"],
            "stop_reason": br.reason}


def bench_cusp(n_el: int = 200, bending: str = "zero-spontaneous") -> dict:
    from fem_shell import api
    from fem_shell.shell_setup import ShellSetup

    S = ShellSetup(N=812, Cs=900.0, Cb=40.0, n_el=n_el, bending=bending)
    t = time.perf_counter()
    c = api.locate_cusp(S, Cs_bracket=(100.0, 900.0))
    dt = time.perf_counter() - t
    d = {k: v for k, v in c.as_dict().items() if k != "fold_curve"}
    d.update(seconds=dt, target_s=TARGETS["cusp_s"], evaluations=len(c.fold_curve))
    return d


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.bench_fem", description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="100 elements instead of 200")
    p.add_argument("--out", default="bench-out", help="directory for bench_fem.json")
    p.add_argument("--only", choices=("tangent", "newton", "fourier", "branch", "cusp"), action="append",
                   help="run only these sections (repeatable)")
    args = p.parse_args(argv)
    n = 100 if args.quick else 200
    out = {"load_average_start": os.getloadavg(), "cpu_count": os.cpu_count()}
    for name, f in (("tangent", bench_tangent), ("newton", bench_newton), ("fourier", bench_fourier),
                    ("branch", bench_branch),
                    ("cusp", bench_cusp)):
        if args.only and name not in args.only:
            continue
        out[name] = f(n)
        print(name, json.dumps(out[name], default=float), flush=True)
    out["load_average_end"] = os.getloadavg()
    d = Path(args.out)
    d.mkdir(parents=True, exist_ok=True)
    (d / "bench_fem.json").write_text(json.dumps(out, indent=2, default=float))
    print(f"wrote {d / 'bench_fem.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
