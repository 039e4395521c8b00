"""``shell-adhesion relax`` and ``shell-adhesion demo``: one equilibrium of the discrete shell."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from adhesion_common.config import check_keys, load_toml
from adhesion_common.errors import ParameterError

#: config-file keys of ``relax`` and their types (the same names as the long options)
RELAX_KEYS = {"n": int, "cs": float, "cb": float, "l0": float, "init": str, "rest_on": str, "protocol": str,
              "gtol": float, "method": str, "max_iterations": int, "backend": str, "out": str}
DEFAULTS = {"n": 812, "l0": 0.1, "init": "sphere", "rest_on": "five-fold", "protocol": "pole-balanced", "gtol": 1e-7,
            "method": "lbfgs-jit", "max_iterations": 200_000, "backend": "auto"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("relax", help="minimize one discrete shell and measure it",
                       description="Minimize the energy of one adhering shell (SPEC 1) and write "
                                   "result.json, config.toml, initial.vtu, final.vtu and views.png.")
    p.add_argument("--config", help="TOML file with any of the options below (flags override it)")
    p.add_argument("--n", type=int, help="number of beads, 10*3^k+2 (default 812)")
    p.add_argument("--cs", type=float, help="spring constant C_s (eps), > 0")
    p.add_argument("--cb", type=float, help="bending constant C_b (eps), > 0")
    p.add_argument("--l0", type=float, help="mean bond length (sigma), default 0.1")
    p.add_argument("--init", help="'sphere' (default) or a previous final.vtu of the same mesh")
    p.add_argument("--rest-on", dest="rest_on", choices=["five-fold", "six-fold", "face"],
                   help="lattice site resting on the substrate (the bottom pole): a five-fold vertex (default, "
                        "the publication's start), the six-fold vertex or the face farthest from the five-fold ones")
    p.add_argument("--protocol", choices=["pole-balanced", "true-minimum"], help="default pole-balanced")
    p.add_argument("--gtol", type=float, help="stop when max|dE/dx| <= gtol (eps/sigma), default 1e-7")
    p.add_argument("--method", help="minimizer: lbfgs-jit (default; compiled L-BFGS), lbfgs, cg-jit or cg (the publication's conjugate gradients), newton, scipy-cg")
    p.add_argument("--max-iterations", dest="max_iterations", type=int)
    p.add_argument("--backend", choices=["auto", "numba", "numpy"])
    p.add_argument("--out", help="output directory")
    p.add_argument("--no-render", action="store_true", help="skip views.png")
    p.set_defaults(func=run_relax)

    d = sub.add_parser("demo", help="run one buckled state (N = 812) and print where its outputs are")
    d.add_argument("--out", default="shell-adhesion-demo", help="output directory (default shell-adhesion-demo)")
    d.add_argument("--no-render", action="store_true")
    d.set_defaults(func=run_demo)


def resolve(args: argparse.Namespace) -> dict:
    """Merge defaults, the TOML file and the flags; reject unknown keys and missing ones."""
    cfg = dict(DEFAULTS)
    if args.config:
        data = load_toml(args.config)
        data = data.get("relax", data)
        check_keys(data, RELAX_KEYS, where="relax config")
        for k, v in data.items():
            try:
                cfg[k] = RELAX_KEYS[k](v)
            except (TypeError, ValueError):
                raise ParameterError(f"config key {k} must be a {RELAX_KEYS[k].__name__}, got {v!r}") from None
    for k in RELAX_KEYS:
        v = getattr(args, k, None)
        if v is not None:
            cfg[k] = v
    for k in ("cs", "cb", "out"):
        if k not in cfg:
            raise ParameterError(f"--{k} is required (or give it in --config)")
    return cfg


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

    cfg = resolve(args)
    result = relax(N=cfg["n"], Cs=cfg["cs"], Cb=cfg["cb"], L0=cfg["l0"], init=cfg["init"],
                   rest_on=cfg["rest_on"], protocol=cfg["protocol"], method=cfg["method"], gtol=cfg["gtol"],
                   max_iterations=cfg["max_iterations"], backend=cfg["backend"])
    paths = write_outputs(result, cfg["out"], render=not args.no_render)
    return _report(result, paths)


def run_demo(args: argparse.Namespace) -> int:
    from discrete.relax import relax, write_outputs

    print("demo: N = 812, C_s = 150, C_b = 2 (isotropic buckling), from the sphere ...")
    result = relax(N=812, Cs=150.0, Cb=2.0)
    paths = write_outputs(result, Path(args.out), render=not args.no_render)
    return _report(result, paths)
