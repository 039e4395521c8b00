"""``shell-adhesion bench [--quick] --out DIR``: the performance suite of :mod:`benchmarks`."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _import_benchmarks() -> None:
    """``benchmarks`` lives at the top of the repository; make it importable from an
    editable install run in any directory (it is not an installed package)."""
    try:
        import benchmarks  # noqa: F401
    except ModuleNotFoundError:
        root = Path(__file__).resolve().parents[2]
        if (root / "benchmarks" / "suite.py").exists():
            sys.path.insert(0, str(root))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run the performance benchmarks and write DIR/bench.json",
                       description="Energy evaluations, time to solution, memory, scaling with N and "
                                   "the 200-point sweep, as ratios to numpy + scipy CG measured in the same run.")
    _import_benchmarks()
    from benchmarks.__main__ import build_parser

    build_parser(p)
    p.set_defaults(func=run_bench)


def run_bench(args: argparse.Namespace) -> int:
    from benchmarks.suite import run_suite
    from studies.cli.outdir import check_writable

    check_writable(args.out)
    run_suite(args.out, quick=args.quick, sections=tuple(args.only) if args.only else None,
              large_sizes=tuple(args.large_sizes) if getattr(args, "large_sizes", None) else None,
              sweep_workers=getattr(args, "workers", 2))
    print(f"wrote {args.out}/bench.json")
    return 0
