"""``shell-adhesion relax`` and ``shell-adhesion demo``: one equilibrium of the discrete shell."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from adhesion_common.errors import ParameterError
from adhesion_common.spec import add_arguments, spec_from_args

from .outdir import prepare_out


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("relax", help="minimize one discrete shell and measure it",
                       description="Minimize the energy of one adhering shell (model: docs/model.md) and write "
                                   "result.json, config.toml, initial.vtu, final.vtu and views.png.")
    p.add_argument("--config", help="TOML file with any of the options below (flags override it)")
    add_arguments(p, "discrete")
    p.add_argument("--out", help="output directory (required)")
    p.add_argument("--overwrite", action="store_true", help="replace the outputs of an earlier run in --out")
    p.add_argument("--no-render", action="store_true", help="skip views.png")
    p.set_defaults(func=run_relax)

    d = sub.add_parser("demo", help="run one buckled state (N = 812) and print where its outputs are")
    d.add_argument("--out", default="shell-adhesion-demo", help="output directory (default shell-adhesion-demo)")
    d.add_argument("--overwrite", action="store_true", help="replace the outputs of an earlier demo in --out")
    d.add_argument("--no-render", action="store_true")
    d.set_defaults(func=run_demo)


def resolve(args: argparse.Namespace):
    """The run specification (defaults < --config < flags, validated by RunSpec) and
    the output directory."""
    spec, run = spec_from_args(args, "discrete", section="relax", run_keys={"out": str})
    out = args.out if args.out is not None else run.get("out")
    if out is None:
        raise ParameterError("--out is required (or give out in --config)")
    return spec, prepare_out(out, overwrite=args.overwrite)


def _report(result, paths: dict) -> int:
    rec = result.as_dict()
    m = result.minimization
    print(m.summary())
    st = result.stability
    if st is not None:
        print(f"lowest Hessian eigenvalue {st.min_eigenvalue:.6g} eps/sigma^2 -> "
              f"{'stable (local minimum)' if st.stable else 'UNSTABLE (saddle)'}; protocol {rec['protocol']}")
    H = rec.get("H")
    print(f"regime {rec['regime']}, H/R = {H / rec['R']:.4f}, E_tot = {rec['E_tot']:.10g} eps, "
          f"Delta = {rec['Delta']:.4g}" if H is not None else f"regime {rec['regime']}")
    for name, p in paths.items():
        print(f"wrote {p}")
    if not result.converged:
        print(f"WARNING: NOT CONVERGED ({m.reason}): max|g| = {m.grad_max:.3g} > gtol {m.gtol:g}; "
              "result.json says converged: false", file=sys.stderr)
        return 3
    return 0


def run_relax(args: argparse.Namespace) -> int:
    from discrete.relax import relax, write_outputs

    spec, out = resolve(args)
    result = relax(spec)
    paths = write_outputs(result, out, render=not args.no_render)
    return _report(result, paths)


def run_demo(args: argparse.Namespace) -> int:
    from discrete.relax import relax, write_outputs

    out = prepare_out(args.out, overwrite=args.overwrite)
    print("demo: N = 812, C_s = 150, C_b = 2 (isotropic buckling), from the sphere ...")
    result = relax(N=812, Cs=150.0, Cb=2.0)
    paths = write_outputs(result, out, render=not args.no_render)
    return _report(result, paths)
