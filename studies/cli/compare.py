"""``shell-adhesion compare``: the discrete shell against the continuum FEM, discrepancies explained."""
from __future__ import annotations

import argparse
import sys


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="compare the discrete shell with the FEM and take the gaps apart",
                       description="Both models at the same (N, C_s, C_b); the indentation and the "
                                   "transition from each, one cause of disagreement switched off at a "
                                   "time; critical points. Writes OUT/comparison.csv, decomposition.csv, "
                                   "transitions.csv, critical_points.csv, comparison.md and figures.")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--quick", action="store_true",
                   help="N = 812: the indentation ladder at (900, 5), the transition at C_s = 900 on a coarse "
                        "C_b grid, the FEM critical point at N = 812 on one mesh (minutes)")
    p.add_argument("--resume", action="store_true",
                   help="reuse the parts already computed into OUT/cache (continue an interrupted run)")
    p.add_argument("--docs", help="also write the report and figures into this directory "
                                  "(e.g. docs/validation)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from studies.cli.outdir import check_writable
    from studies.compare_report import FULL, QUICK, run_comparison

    check_writable(args.out)
    plan = QUICK if args.quick else FULL
    res = run_comparison(args.out, plan, docs=args.docs, log=lambda m: print(m, file=sys.stderr, flush=True),
                         resume=args.resume)
    bad = [r for r in res["rows"] if not r.get("converged")]
    for name, path in res["paths"].items():
        print(f"wrote {path}")
    print(f"{len(res['rows'])} rows in {res['seconds'] / 60:.1f} min")
    if bad:
        print(f"NOT CONVERGED: {len(bad)} rows (converged = False in comparison.csv)", file=sys.stderr)
        return 3
    return 0
