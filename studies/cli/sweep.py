"""``shell-adhesion sweep``: a resumable parameter sweep of either model."""
from __future__ import annotations

import argparse

from adhesion_common.errors import ParameterError
from adhesion_common.spec import COMMON, MODELS, OPTIONS
from studies.executors import DEFAULT_SCHEDULER_TIMEOUT, check_timeout

from .outdir import prepare_out


def register(sub: argparse._SubParsersAction) -> None:
    from studies.sweep import SWEEP_OWNED

    p = sub.add_parser("sweep", help="sweep (N, C_s, C_b), resumable, on a process pool or dask",
                       description="Solve every point of a sweep; finished points go to "
                                   "OUT/results.jsonl at once, so an interrupted sweep resumes "
                                   "where it stopped when started again with the same OUT. "
                                   "--model fem continues each (N, C_s) line along the C_b list.")
    p.add_argument("--config", help="sweep TOML (keys model, N, Cs, Cb as lists or {start, stop, num, spacing}, "
                                    "L0, eps, init, chain_start, save_states, the model's options, out, "
                                    "executor, workers)")
    p.add_argument("--model", help="discrete (default) or fem")
    p.add_argument("--n", nargs="+", metavar="N", help="bead numbers N = 10*3^k+2")
    p.add_argument("--cs", nargs="+", metavar="CS", help="spring constants C_s (eps)")
    p.add_argument("--cb", nargs="+", metavar="CB", help="C_b values (eps), in sweep order")
    p.add_argument("--l0", help="mean bond length (sigma)")
    p.add_argument("--eps", help="depth scale of the wall potential (FEM)")
    p.add_argument("--init", help="discrete: sphere (every point from the sphere) or chain")
    p.add_argument("--chain-start", dest="chain_start", help="'sphere' or a final.vtu for chained lines")
    seen = set()
    for model in MODELS:
        for o in OPTIONS[model]:
            if o.name in SWEEP_OWNED[model] or o.name in seen:
                continue
            seen.add(o.name)
            p.add_argument(o.flag, dest="opt_" + o.name, default=None, metavar=o.key.upper(),
                           help=f"({model}) {o.help}")
    p.add_argument("--executor", help="serial, process (default) or dask (the default with --scheduler)")
    p.add_argument("--workers", help="processes of the local pool (integer >= 1; default: cores)")
    p.add_argument("--scheduler", help="dask scheduler address, e.g. tcp://HOST:8786 (implies --executor dask)")
    p.add_argument("--scheduler-timeout", dest="scheduler_timeout", metavar="SECONDS",
                   help=f"seconds to wait for the scheduler (default {DEFAULT_SCHEDULER_TIMEOUT:g})")
    p.add_argument("--out", help="sweep directory (a sweep of the same specification resumes there)")
    p.add_argument("--overwrite", action="store_true", help="remove the outputs of an earlier run in --out first "
                                                           "(also of an earlier sweep: start afresh)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--no-plot", action="store_true", help="skip OUT/sweep.png")
    p.set_defaults(func=run)


def overrides_from_args(args: argparse.Namespace) -> dict:
    """The sweep keys given on the command line, parsed with the spec's wording."""
    by_name = {o.name: o for o in COMMON}
    model = args.model or None
    out: dict = {}
    if model is not None:
        out["model"] = model
    for key, name in (("n", "N"), ("cs", "Cs"), ("cb", "Cb")):
        v = getattr(args, key)
        if v:
            out[name] = tuple(by_name[name].parse(t) for t in v)
    for key, name in (("l0", "L0"), ("eps", "eps")):
        v = getattr(args, key)
        if v is not None:
            out[name] = by_name[name].parse(v)
    for k in ("init", "chain_start", "out", "executor", "scheduler"):
        if getattr(args, k) is not None:
            out[k] = getattr(args, k)
    if args.scheduler_timeout is not None:
        out["scheduler_timeout"] = check_timeout(args.scheduler_timeout)
    if args.workers is not None:
        try:
            out["workers"] = int(args.workers)
        except ValueError:
            raise ParameterError(f"workers must be an integer >= 1, got {args.workers!r}") from None
    opts = {}
    for m in MODELS:
        for o in OPTIONS[m]:
            v = getattr(args, "opt_" + o.name, None)
            if v is not None:
                opts[o.name] = (o, v)
    chosen = out.get("model", "discrete")
    for name, (o, v) in opts.items():
        if name not in {x.name for x in OPTIONS.get(chosen, ())}:
            raise ParameterError(f"{o.flag} is an option of another model, not of --model {chosen}")
        out[name] = o.parse(v)
    return out


def run(args: argparse.Namespace) -> int:
    from studies.sweep import load_sweep, run_sweep, sweep_from_mapping

    over = overrides_from_args(args)
    if args.config:
        spec, opts = load_sweep(args.config, over)
    else:
        spec, opts = sweep_from_mapping({}, over)
    if "out" not in opts:
        raise ParameterError("--out is required (or give out in --config)")
    out = prepare_out(opts["out"], overwrite=args.overwrite, resume=True)
    rep = run_sweep(spec, out, executor=opts.get("executor"), workers=opts.get("workers"),
                    scheduler=opts.get("scheduler"), progress=not args.no_progress,
                    scheduler_timeout=opts.get("scheduler_timeout", DEFAULT_SCHEDULER_TIMEOUT))
    print(rep.summary())
    print(f"wrote {rep.out / 'results.jsonl'} and {rep.out / 'table.csv'}")
    if not args.no_plot:
        from studies.plots import plot_sweep
        from studies.sweep import read_results

        print(f"wrote {plot_sweep(list(read_results(rep.out).values()), rep.out / 'sweep.png')}")
    return 3 if rep.not_converged else 0
