"""``shell-adhesion sweep``: a resumable parameter sweep of the discrete shell."""
from __future__ import annotations

import argparse

from adhesion_common.errors import ParameterError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="sweep (N, C_s, C_b), resumable, on a process pool or dask",
                       description="Relax every point of a sweep; finished points go to "
                                   "OUT/results.jsonl at once, so an interrupted sweep resumes "
                                   "where it stopped when started again with the same OUT.")
    p.add_argument("--config", help="sweep TOML (keys N, Cs, Cb as lists or {start, stop, num, spacing}, "
                                    "init, chain_start, rest_on, protocol, method, gtol, out, executor, workers)")
    p.add_argument("--n", type=int, nargs="+")
    p.add_argument("--cs", type=float, nargs="+")
    p.add_argument("--cb", type=float, nargs="+", help="C_b values, in sweep order")
    p.add_argument("--init", choices=["sphere", "chain"])
    p.add_argument("--chain-start", dest="chain_start", help="'sphere' or a final.vtu for chained lines")
    p.add_argument("--rest-on", dest="rest_on", choices=["five-fold", "six-fold", "face"],
                   help="lattice site of the start sphere on the substrate (default five-fold)")
    p.add_argument("--protocol", choices=["pole-balanced", "true-minimum"])
    p.add_argument("--method")
    p.add_argument("--executor", choices=["serial", "process", "dask"])
    p.add_argument("--workers", type=int)
    p.add_argument("--scheduler", help="dask scheduler address")
    p.add_argument("--out")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--no-plot", action="store_true", help="skip OUT/sweep.png")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from studies.sweep import SweepSpec, load_sweep, run_sweep

    if args.config:
        spec, opts = load_sweep(args.config)
    else:
        spec, opts = SweepSpec(), {}
    overrides = {k: tuple(v) for k, v in (("N", args.n), ("Cs", args.cs), ("Cb", args.cb)) if v}
    for k in ("init", "chain_start", "rest_on", "protocol", "method"):
        if getattr(args, k):
            overrides[k] = getattr(args, k)
    if overrides:
        from dataclasses import replace

        spec = replace(spec, **overrides)
    for k in ("out", "executor", "workers", "scheduler"):
        if getattr(args, k) is not None:
            opts[k] = getattr(args, k)
    if "out" not in opts:
        raise ParameterError("--out is required (or give out in --config)")
    rep = run_sweep(spec, opts["out"], executor=opts.get("executor", "process"), workers=opts.get("workers"),
                    scheduler=opts.get("scheduler"), progress=not args.no_progress)
    print(rep.summary())
    print(f"wrote {rep.out / 'results.jsonl'} and {rep.out / 'table.csv'}")
    if not args.no_plot:
        from studies.plots import plot_sweep
        from studies.sweep import read_results

        print(f"wrote {plot_sweep(list(read_results(rep.out).values()), rep.out / 'sweep.png')}")
    return 3 if rep.not_converged else 0
