"""One equilibrium state of the adhering shell: mesh, minimization, stability, observables.

This is the Python API behind ``shell-adhesion relax``. :func:`relax` returns a
:class:`RelaxResult` whose :meth:`RelaxResult.as_dict` is the plain-data record
written to ``result.json`` (and stored by sweeps); :func:`write_outputs` writes the
files of the output contract (result.json, config.toml, initial.vtu, final.vtu,
views.png).
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from adhesion_common.errors import ParameterError

from .energy import ElasticConstants, ShellEnergy
from .mesh import DEFAULT_L0, ShellMesh, geodesic_shell, initial_positions
from .minimize import DEFAULT_GTOL, METHODS, MinimizeResult, minimize
from .sites import DEFAULT_REST_ON, check_rest_on, contact_site, rest_site
from .stability import EIG_TOL, PROTOCOLS, StabilityReport, check_stability, escape_step

#: the compiled L-BFGS: the same algorithm, memory and line search as "lbfgs", 1.5-2.5x
#: faster; at N = 812 every method reaches the same states (docs/performance.md)
DEFAULT_METHOD = "lbfgs-jit"
#: keys of result.json that the output contract guarantees
RESULT_KEYS = (
    "N", "k", "R", "L0", "Cs", "Cb", "init", "E_s", "E_b", "W", "E_tot", "Gamma1", "Delta", "S",
    "H1", "H2", "H", "r", "d", "w", "regime", "polygon_order", "converged", "grad_norm", "protocol",
    "min_eigenvalue", "stable", "iterations", "evaluations", "wall_seconds", "self_intersecting",
    "min_height", "rest_on",
)
#: a state rests on its start site when the site lies within this distance (in L0) of the
#: contact centre horizontally; a pole-balanced state has it there to round-off, a rolled
#: one (tilted by tens of degrees) several bonds away
ON_SITE_TOLERANCE_IN_L0 = 0.5


@dataclass
class RelaxResult:
    """A minimized state with everything needed to judge and reproduce it.

    Attributes
    ----------
    mesh : ShellMesh
    constants : ElasticConstants
    x_start : (N, 3) array
        Positions the minimization started from (sigma).
    x : (N, 3) array
        Final positions (sigma).
    minimization : MinimizeResult
        The last minimization (after the last escape for ``true-minimum``).
    stability : StabilityReport or None
        None when the minimization did not converge (a Hessian test of a
        non-equilibrium would mean nothing).
    observables : dict
        SPEC 1.4 observables of the final state.
    settings : dict
        The resolved run configuration (init, protocol, method, gtol, ...).
    iterations, evaluations : int
        Totals over all minimizations of the run.
    escapes : int
        Steps taken along negative curvature (``true-minimum`` only).
    wall_seconds : float
        Solver time: mesh, minimization, stability check and observables (s).
    """

    mesh: ShellMesh
    constants: ElasticConstants
    x_start: np.ndarray
    x: np.ndarray
    minimization: MinimizeResult
    stability: StabilityReport | None
    observables: dict
    settings: dict
    iterations: int
    evaluations: int
    escapes: int
    wall_seconds: float

    @property
    def converged(self) -> bool:
        return self.minimization.converged

    def as_dict(self) -> dict[str, Any]:
        """Plain-data record (JSON-serialisable); None where a quantity is undefined."""
        m, st = self.minimization, self.stability
        d: dict[str, Any] = {
            "N": self.mesh.N, "k": self.mesh.k, "R": self.mesh.R, "L0": self.mesh.L0,
            "Cs": self.constants.Cs, "Cb": self.constants.Cb, "init": self.settings["init"],
            "rest_on": self.settings["rest_on"],
        }
        d.update(self.observables)
        d.update({
            "converged": m.converged,
            "stop_reason": m.reason,
            "grad_norm": m.grad_max,
            "gtol": m.gtol,
            "method": m.method,
            "backend": self.settings["backend"],
            "protocol": self.settings["protocol"],
            "min_eigenvalue": st.min_eigenvalue if st else None,
            "lowest_eigenvalues": list(st.eigenvalues) if st else None,
            "n_negative_eigenvalues": st.n_negative if st else None,
            "eig_tol": st.eig_tol if st else None,
            "stable": st.stable if st else None,
            "escapes": self.escapes,
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "wall_seconds": self.wall_seconds,
        })
        missing = [k for k in RESULT_KEYS if k not in d]
        if missing:  # the contract is a promise: fail loudly if observables lost a key
            raise RuntimeError(f"result record misses contract keys {missing}")
        return _plain(d)


def _plain(obj):
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def _start_positions(init: Any, mesh: ShellMesh, rest_on: str = DEFAULT_REST_ON) -> tuple[np.ndarray, str]:
    if isinstance(init, np.ndarray):
        x = np.asarray(init, dtype=float).reshape(-1, 3)
        if x.shape != (mesh.N, 3):
            raise ParameterError(f"init array has shape {x.shape}, expected ({mesh.N}, 3)")
        return x.copy(), "array"
    if init is None or init == "sphere":
        return initial_positions(mesh, rest_on=rest_on), "sphere"
    from .vtk import load_restart

    return load_restart(init, mesh), str(init)


def relax(N: int = 812, Cs: float = 150.0, Cb: float = 2.0, L0: float = DEFAULT_L0,
          init: str | Path | np.ndarray = "sphere", protocol: str = "pole-balanced",
          method: str = DEFAULT_METHOD, gtol: float = DEFAULT_GTOL, max_iterations: int = 200_000,
          backend: str = "auto", max_escapes: int = 20, eig_tol: float = EIG_TOL,
          check: bool = True, rest_on: str = DEFAULT_REST_ON) -> RelaxResult:
    """Minimize E_tot of the adhering shell and measure the equilibrium.

    Parameters
    ----------
    N : int
        Bead number, 10 * 3**k + 2.
    Cs, Cb : float
        Spring and bending constants (eps), finite and > 0.
    L0 : float
        Mean bond length (sigma).
    init : "sphere", path or (N, 3) array
        Start state: the undeformed sphere resting on the site ``rest_on`` (default), a
        previous ``final.vtu`` of the same mesh, or positions.
    protocol : {"pole-balanced", "true-minimum"}
        ``pole-balanced`` reports the state the minimizer reaches (from the symmetric
        start: the publication's protocol); ``true-minimum`` escapes along negative
        curvature and re-minimizes until the state is a local minimum.
    method : str
        Minimizer (see :data:`discrete.minimize.METHODS`).
    gtol : float
        Convergence: max |dE/dx| <= gtol (eps/sigma).
    max_iterations : int
        Per minimization.
    backend : {"auto", "numba", "numpy"}
    max_escapes : int
        Limit on negative-curvature escapes (``true-minimum``).
    eig_tol : float
        Eigenvalues above -eig_tol (eps/sigma^2) count as non-negative.
    check : bool
        Compute the lowest Hessian eigenvalues (always needed for ``true-minimum``).
    rest_on : {"five-fold", "six-fold", "face"}
        The lattice site at the bottom of the start sphere (:mod:`discrete.sites`); it is
        the bottom pole of the observables while the state rests on it. A restart keeps
        its own orientation and uses the site only as the pole.

    Returns
    -------
    RelaxResult
        ``converged`` False (and ``stop_reason``) when the minimizer did not reach gtol:
        such a state is never labelled an equilibrium.
    """
    t0 = time.perf_counter()
    if protocol not in PROTOCOLS:
        raise ParameterError(f"protocol must be one of {', '.join(PROTOCOLS)}; got {protocol!r}")
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(sorted(METHODS))}; got {method!r}")
    check_rest_on(rest_on)
    mesh = geodesic_shell(N, L0)
    constants = ElasticConstants(Cs, Cb)
    x_start, init_label = _start_positions(init, mesh, rest_on)
    energy = ShellEnergy(mesh, constants, backend=backend)

    res = minimize(energy, x_start, method=method, gtol=gtol, max_iterations=max_iterations)
    iterations, evaluations = res.iterations, res.evaluations
    report, vecs = (None, None)
    escapes = 0
    if res.converged and (check or protocol == "true-minimum"):
        report, vecs = check_stability(energy, res.x.ravel(), eig_tol=eig_tol)
        while protocol == "true-minimum" and not report.stable and escapes < max_escapes:
            x_esc = escape_step(energy, res.x.ravel(), vecs[:, 0], mesh.L0)
            res = minimize(energy, x_esc, method=method, gtol=gtol, max_iterations=max_iterations)
            iterations += res.iterations
            evaluations += res.evaluations
            escapes += 1
            if not res.converged:
                report = None
                break
            report, vecs = check_stability(energy, res.x.ravel(), eig_tol=eig_tol)
    obs = site_observables(res.x, mesh, constants.Cs, constants.Cb, rest_on)
    settings = {"init": init_label, "rest_on": rest_on, "protocol": protocol, "method": method, "gtol": gtol,
                "max_iterations": max_iterations, "backend": energy.backend, "max_escapes": max_escapes,
                "eig_tol": eig_tol}
    return RelaxResult(mesh=mesh, constants=constants, x_start=x_start, x=res.x, minimization=res,
                       stability=report, observables=obs, settings=settings, iterations=iterations,
                       evaluations=evaluations, escapes=escapes, wall_seconds=time.perf_counter() - t0)


def site_observables(x: np.ndarray, mesh: ShellMesh, Cs: float, Cb: float,
                     rest_on: str = DEFAULT_REST_ON) -> dict[str, Any]:
    """SPEC 1.4 observables with the rest site as the bottom pole, plus where the state rests.

    While the site lies within :data:`ON_SITE_TOLERANCE_IN_L0` bonds of the contact centre
    (horizontally) the vertical axis of the indentation lengths passes through the site's
    current point (a vertex, or the interpolated centre of a face); otherwise the state
    has rolled and the axis is the contact centre's, as for any state. Extra keys:
    ``pole_offset`` (horizontal distance of the site from the contact centre, sigma),
    ``on_site`` and the site under the contact centre (``contact_site``: five-fold,
    six-fold or face, ``contact_site_distance`` in L0, ``contact_angle_to_five_fold`` in
    degrees, see :func:`discrete.sites.contact_site`).
    """
    from .observables import contact_centre, measure, poles

    x = np.asarray(x, dtype=float).reshape(-1, 3)
    site = rest_site(mesh, rest_on)
    c = contact_centre(x, mesh.faces, mesh.L0)
    sp = site.point(x)[:2]
    offset = float(np.hypot(*(sp - c)))
    on_site = offset <= ON_SITE_TOLERANCE_IN_L0 * mesh.L0
    centre = sp if on_site else c
    obs = measure(x, mesh, Cs, Cb, centre=centre)
    d = obs.as_dict() if hasattr(obs, "as_dict") else dict(obs)
    bottom_face = poles(x, mesh.faces, centre).bottom_face
    cs = contact_site(x, mesh, bottom_face, centre)
    d.update({"pole_offset": offset, "on_site": bool(on_site), "contact_site": cs.kind,
              "contact_site_distance": cs.distance, "contact_angle_to_five_fold": cs.angle_to_five_fold})
    return d


def resolved_config(result: RelaxResult) -> dict[str, Any]:
    """The configuration that reproduces ``result`` (written as config.toml beside it)."""
    s = result.settings
    return {"n": result.mesh.N, "cs": result.constants.Cs, "cb": result.constants.Cb,
            "l0": result.mesh.L0, "init": s["init"], "rest_on": s["rest_on"], "protocol": s["protocol"],
            "method": s["method"],
            "gtol": s["gtol"], "max_iterations": s["max_iterations"]}


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    return json.dumps(str(v))


def write_outputs(result: RelaxResult, out_dir: str | Path, render: bool = True) -> dict[str, Path]:
    """Write result.json, config.toml, initial.vtu, final.vtu (and start.vtu for a
    restart) and views.png into ``out_dir``; return the paths by name.

    ``initial.vtu`` is the stress-free reference sphere on the substrate (its edge
    lengths are the natural lengths); ``final.vtu`` the minimized state, same point
    order and connectivity.
    """
    from .vtk import shell_fields, write_shell_vtu

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    mesh, Cb = result.mesh, result.constants.Cb
    paths: dict[str, Path] = {}
    record = result.as_dict()
    meta = {"N": mesh.N, "L0": mesh.L0, "Cs": result.constants.Cs, "Cb": Cb}

    def vtu(name: str, x: np.ndarray) -> dict:
        pd, cd = shell_fields(x, mesh, Cb)
        write_shell_vtu(out / name, mesh, x, pd, cd, meta)
        paths[name] = out / name
        return pd

    vtu("initial.vtu", initial_positions(mesh, rest_on=result.settings["rest_on"]))
    if record["init"] != "sphere":
        vtu("start.vtu", result.x_start)
    final_fields = vtu("final.vtu", result.x)
    (out / "result.json").write_text(json.dumps(record, indent=2) + "\n")
    paths["result.json"] = out / "result.json"
    cfg = "".join(f"{k} = {_toml_value(v)}\n" for k, v in resolved_config(result).items())
    (out / "config.toml").write_text("# resolved configuration: shell-adhesion relax --config config.toml\n" + cfg)
    paths["config.toml"] = out / "config.toml"
    if render:
        from .render import render_views

        title = (f"N={mesh.N} Cs={result.constants.Cs:g} Cb={Cb:g}  {record['regime']}  "
                 f"H/R={record['H'] / mesh.R:.3f}" if record.get("H") is not None else None)
        # bending energy per bead shows the flat disk (dark), the ridge of a buckled state
        # (bright) and polygon corners far better than height does
        render_views(out / "views.png", result.x, mesh.faces, final_fields["bead_bending_energy"],
                     "bending energy per bead (eps)", title=title)
        paths["views.png"] = out / "views.png"
    return paths
