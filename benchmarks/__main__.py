"""``python -m benchmarks [--quick] [--only SECTION ...] --out DIR``: run the suite."""
from __future__ import annotations

import argparse
import sys

from .suite import SECTIONS, run_suite


def build_parser(p: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = p or argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    p.add_argument("--quick", action="store_true",
                   help="small sizes and a 20-point sweep projected to 200 points (about 2 minutes)")
    p.add_argument("--only", nargs="+", choices=SECTIONS, metavar="SECTION",
                   help=f"run only these sections ({', '.join(SECTIONS)})")
    p.add_argument("--large-sizes", type=int, nargs="+", metavar="N",
                   help="bead numbers of the 'large' section (default 812 2432 7292 21872)")
    p.add_argument("--large-skip", nargs="+", default=[], metavar="METHOD:N",
                   help="(method, N) pairs the large sections do not run, e.g. lbfgs-pre:7292")
    p.add_argument("--workers", type=int, default=2,
                   help="processes of the sweep_cli section (default 2, one per core of the target machine)")
    p.add_argument("--out", default="bench-out", help="output directory for bench.json (default bench-out)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    run_suite(args.out, quick=args.quick, sections=tuple(args.only) if args.only else None,
              large_sizes=tuple(args.large_sizes) if args.large_sizes else None, sweep_workers=args.workers,
              large_skip=tuple((m, int(n)) for m, n in (a.rsplit(":", 1) for a in args.large_skip)))
    print(f"wrote {args.out}/bench.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
