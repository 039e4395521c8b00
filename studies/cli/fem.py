"""Subcommands ``fem`` (equilibria and branches of the continuum shell) and ``fem-cusp``.

The library (:mod:`fem_shell.api`) does the work; this module parses, validates,
calls it and reports one line per result.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from adhesion_common.errors import ParameterError, check_positive_finite
from adhesion_common.mapping import DEFAULT_MAPPING, MAPPING_DESCRIPTIONS, MAPPINGS, canonical_mapping

PARAM_NAMES = {"cb": "Cb", "cs": "Cs", "eps": "eps"}


def _parse_continue(text: str) -> tuple[str, float, float]:
    """``PARAM:START:END`` with PARAM one of cb, cs, eps."""
    parts = text.split(":")
    if len(parts) != 3 or parts[0].lower() not in PARAM_NAMES:
        raise ParameterError(f"--continue must be PARAM:START:END with PARAM in cb, cs, eps; got {text!r}")
    name = PARAM_NAMES[parts[0].lower()]
    try:
        a, b = float(parts[1]), float(parts[2])
    except ValueError:
        raise ParameterError(f"--continue START and END must be numbers, got {text!r}") from None
    check_positive_finite(f"--continue {name} START", a)
    check_positive_finite(f"--continue {name} END", b)
    if a == b:
        raise ParameterError(f"--continue START and END must differ, got {text!r}")
    return name, a, b


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--n", type=int, default=812, help="bead number N = 10*3^k+2 of the discrete shell (sets R)")
    p.add_argument("--l0", type=float, default=0.1, help="mean bond length L0 (sigma)")
    p.add_argument("--eps", type=float, default=1.0, help="well-depth scale of the adhesion")
    p.add_argument("--bending", choices=("zero-spontaneous", "classical"), default="zero-spontaneous",
                   help="bending measure (recorded in every output)")
    p.add_argument("--mapping", default=DEFAULT_MAPPING, metavar="|".join(MAPPINGS),
                   help="discrete-to-continuum mapping (recorded in every output): " +
                        "; ".join(f"{k}: {v}" for k, v in MAPPING_DESCRIPTIONS.items()))
    p.add_argument("--n-el", type=int, default=200, help="P2 elements along the meridian")
    p.add_argument("--grading", type=float, default=3.0, help="element density ratio bottom pole / far field")
    p.add_argument("--shear-penalty", type=float, default=100.0, help="transverse shear stiffness / Yh")
    p.add_argument("--out", required=True, help="output directory")


def register(subparsers) -> None:
    p = subparsers.add_parser("fem", help="axisymmetric shell FEM: equilibrium or branch with folds",
                              description="Equilibria and branches of the axisymmetric continuum shell.")
    _common(p)
    p.add_argument("--cs", type=float, default=900.0, help="spring constant C_s (eps)")
    p.add_argument("--cb", type=float, default=50.0, help="bending constant C_b (eps)")
    p.add_argument("--continue", dest="cont", default=None, metavar="PARAM:START:END",
                   help="continue in cb, cs or eps from START towards END, e.g. cb:50:1")
    p.add_argument("--arclength", action="store_true", help="pseudo-arclength continuation (passes folds)")
    p.add_argument("--start", choices=("sphere", "buckled"), default="sphere",
                   help="initial state: sphere at the wall minimum, or the buckled state by pole-distance control")
    p.add_argument("--max-steps", type=int, default=400, help="continuation step limit")
    p.add_argument("--vtu-every", type=int, default=20, help="write a VTU every K points (and at folds)")
    p.add_argument("--modes", type=int, default=12, metavar="M",
                   help="stability against Fourier harmonics m = 0..M at every analysed point "
                        "(branch.csv lambda_m0..lambda_mM, first_unstable_m; -1: skip)")
    p.add_argument("--modes-every", type=int, default=1, metavar="K",
                   help="Fourier analysis at every K-th branch point (and at folds and the last point)")
    p.set_defaults(func=run_fem)

    q = subparsers.add_parser("fem-cusp", help="locate the critical point (cusp of the two folds) in (Cs, Cb)",
                              description="Two-parameter fold continuation: the cusp where the folds merge.")
    _common(q)
    q.add_argument("--cs-min", type=float, default=100.0, help="lower end of the C_s bracket")
    q.add_argument("--cs-max", type=float, default=900.0, help="upper end of the C_s bracket")
    q.add_argument("--curve-points", type=int, default=6,
                   help="C_s values (cusp .. cs-max, geometric) at which to trace both fold lines")
    q.set_defaults(func=run_fem_cusp)


def _setup(args, **kw):
    from fem_shell.shell_setup import ShellSetup, check_bead_number

    check_bead_number(args.n)
    canonical_mapping(args.mapping)
    for name in ("l0", "eps", "grading", "shear_penalty"):
        check_positive_finite("--" + name.replace("_", "-"), getattr(args, name))
    if args.n_el < 8:
        raise ParameterError(f"--n-el must be an integer >= 8, got {args.n_el}")
    return ShellSetup(N=args.n, L0=args.l0, eps=args.eps, bending=args.bending, n_el=args.n_el,
                      grading=args.grading, shear_penalty=args.shear_penalty, mapping=args.mapping, **kw)


def run_fem(args) -> int:
    from fem_shell import api
    from fem_shell.output import write_all

    check_positive_finite("--cs", args.cs)
    check_positive_finite("--cb", args.cb)
    if args.max_steps < 1:
        raise ParameterError(f"--max-steps must be >= 1, got {args.max_steps}")
    if args.vtu_every < 1:
        raise ParameterError(f"--vtu-every must be an integer >= 1, got {args.vtu_every}")
    if args.modes < -1:
        raise ParameterError(f"--modes must be an integer >= 0 (or -1 to skip), got {args.modes}")
    if args.modes_every < 1:
        raise ParameterError(f"--modes-every must be an integer >= 1, got {args.modes_every}")
    t0 = time.perf_counter()
    if args.cont is not None:  # an empty --continue "" is refused, not read as "no continuation"
        name, a, b = _parse_continue(args.cont)
        kw = {"Cs": args.cs, "Cb": args.cb}
        kw[name if name != "eps" else "Cb"] = a if name != "eps" else args.cb
        setup = _setup(args, **kw)
        if name == "eps":
            setup = setup.with_(eps=a)
        lo, hi = min(a, b), max(a, b)
        br = api.solve_branch(setup, param=name, stop=(lo, hi), start=args.start,
                              method="arclength" if args.arclength else "natural",
                              direction=1.0 if b > a else -1.0, max_steps=args.max_steps)
    else:
        setup = _setup(args, Cs=args.cs, Cb=args.cb)
        br = api.solve_branch(setup, param="Cb", stop=(args.cb * 0.999, args.cb * 1.001), start=args.start,
                              method="natural", max_steps=0)
    extra = {"command": "fem", "arguments": {k: v for k, v in vars(args).items() if k != "func"}}
    fourier_line = ""
    if args.modes >= 0:
        from fem_shell import fourier_analysis as fa

        bf = fa.analyze_branch(br, modes=args.modes, every=args.modes_every)
        fa.locate_bifurcations(br, bf)
        br.extra_columns = fa.lambda_columns(args.modes)
        extra["fourier"] = fa.write_outputs(args.out, br, bf)
        crossings = [f"m={b['m']} at {br.parameter}={b[br.parameter]:.6g}" for b in bf.bifurcations
                     if b["direction"] == "destabilizing"]
        first = br.rows[bf.points[0]]["first_unstable_m"]
        fourier_line = (f"; harmonics m=0..{args.modes}: first unstable m at the start "
                        f"{first if first != '' else 'none'}, destabilizing crossings: {', '.join(crossings) or 'none'}")
    paths = write_all(args.out, br, vtu_every=args.vtu_every, extra=extra)
    dt = time.perf_counter() - t0
    folds = ", ".join(f"{br.parameter}={br.rows[i][br.parameter]:.6g} (H/R={br.rows[i]['H'] / setup.R:.4g})"
                      for i in br.folds) or "none"
    ok = all(r["converged"] for r in br.rows)
    if args.cont is not None:
        print(f"fem: {len(br.rows)} equilibria ({'all converged' if ok else 'NOT ALL CONVERGED'}), "
              f"folds: {folds}{fourier_line}; stopped: {br.reason}; {dt:.1f} s; wrote {paths['branch_csv']}")
    else:
        r = br.rows[0]
        print(f"fem: equilibrium at Cs={setup.Cs:g} Cb={setup.Cb:g} ({setup.bending}): H/R={r['H'] / setup.R:.4g}, "
              f"Morse index {r['morse_index']}, residual {r['residual_norm']:.2e} "
              f"({'converged' if ok else 'NOT CONVERGED'}){fourier_line}; {dt:.1f} s; wrote {paths['branch_csv']}")
    return 0 if ok else 1


def run_fem_cusp(args) -> int:
    from fem_shell import api

    lo = check_positive_finite("--cs-min", args.cs_min)
    hi = check_positive_finite("--cs-max", args.cs_max)
    if not lo < hi:
        raise ParameterError(f"--cs-min must be below --cs-max, got {lo} and {hi}")
    setup = _setup(args, Cs=hi, Cb=40.0)
    t0 = time.perf_counter()
    if args.curve_points < 0:
        raise ParameterError(f"--curve-points must be >= 0, got {args.curve_points}")
    res = api.locate_cusp(setup, Cs_bracket=(lo, hi))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    curve = list(res.fold_curve)
    if args.curve_points and res.converged:
        import numpy as np

        grid = np.geomspace(res.Cs_c * 1.02, hi, args.curve_points)
        curve += api.fold_curve(setup, grid)
    curve.sort(key=lambda r: r["Cs"])
    res.fold_curve = curve
    api.plot_fold_curve(out / "fold_curve.png", res, curve)
    d = res.as_dict()
    d["setup"] = setup.record()
    d["seconds"] = time.perf_counter() - t0
    (out / "cusp.json").write_text(json.dumps(d, indent=2, default=float))
    print(f"fem-cusp: N={res.N} {res.bending}, {res.mapping} mapping: Cs_c={res.Cs_c:.5g} Cb_c={res.Cb_c:.5g} "
          f"H/R_c={res.H_over_R_c:.4g} h/R_c={res.h_over_R_c:.4g} H/h_c={res.H_over_h_c:.4g} "
          f"({'converged' if res.converged else 'NOT CONVERGED'}; {d['seconds']:.1f} s); wrote {out / 'cusp.json'}")
    return 0 if res.converged else 1
