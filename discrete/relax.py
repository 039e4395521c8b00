"""One equilibrium state of the adhering shell: mesh, minimization, stability, observables.

This is the Python API behind ``shell-adhesion relax``. :func:`relax` returns a
:class:`RelaxResult` whose :meth:`RelaxResult.as_dict` is the plain-data record
written to ``result.json`` (and stored by sweeps); :func:`write_outputs` writes the
files of the output contract (result.json, config.toml, initial.vtu, final.vtu,
views.png).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from adhesion_common.errors import ParameterError
from adhesion_common.regime import branch_of
from adhesion_common.record import RECORD_KEYS, make_record, write_result_json
from adhesion_common.spec import DEFAULT_DISCRETE_METHOD, RunSpec

from .energy import ElasticConstants, ShellEnergy
from .mesh import ShellMesh, geodesic_shell, initial_positions
from .sites import check_rest_on, contact_site, rest_site
from .minimize import METHODS, MinimizeResult, minimize
from .stability import EIG_TOL, StabilityReport, check_stability, escape_step

#: the compiled L-BFGS: the same algorithm, memory and line search as "lbfgs", 1.5-2.5x
#: faster; at N = 812 every method reaches the same states (docs/performance.md)
DEFAULT_METHOD = DEFAULT_DISCRETE_METHOD
#: the minimizer after a negative-curvature escape (true-minimum protocol): L-BFGS with the
#: factorized Hessian as initial inverse Hessian (discrete.precondition); same minima as
#: "lbfgs-jit" at the benchmark points, about 200 instead of 40000 iterations at N = 812
ESCAPE_METHOD = "lbfgs-pre"
#: keys of result.json that the output contract guarantees (both models)
RESULT_KEYS = RECORD_KEYS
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
        Observables (docs/observables.md) of the final state.
    settings : dict
        The resolved run configuration (init, protocol, method, gtol, ...).
    iterations, evaluations : int
        Totals over all minimizations of the run.
    escapes : int
        Steps taken along negative curvature (``true-minimum`` only).
    wall_seconds : float
        Solver time: mesh, minimization, stability check and observables (s).
    spec : RunSpec
        The validated run specification.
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
    spec: RunSpec = None

    @property
    def converged(self) -> bool:
        return self.minimization.converged

    def as_dict(self) -> dict[str, Any]:
        """The result record (:mod:`adhesion_common.record`): the contract keys, then the
        discrete extras (k, init, method, lowest eigenvalues, observables details, ...);
        plain data, None where a quantity is undefined."""
        m, st = self.minimization, self.stability
        obs = dict(self.observables)
        details = obs.pop("details", {}) or {}
        values: dict[str, Any] = {
            "model": "discrete", "N": self.mesh.N, "R": self.mesh.R, "L0": self.mesh.L0,
            "Cs": self.constants.Cs, "Cb": self.constants.Cb, "eps": self.spec.eps,
        }
        values.update(obs)
        values.update({
            "branch": branch_of(obs["regime"]),
            "converged": m.converged,
            "stop_reason": m.reason,
            "grad_norm": m.grad_max,
            "stable": st.stable if st else None,
            "min_eigenvalue": st.min_eigenvalue if st else None,
            "morse_index": st.n_negative if st else None,
            "wall_seconds": self.wall_seconds,
        })
        extras = {
            "k": self.mesh.k, "init": self.settings["init"], "rest_on": self.settings["rest_on"], "gtol": m.gtol, "method": self.settings["method"],
            "escape_method": self.settings.get("escape_method") if self.escapes else None,
            "backend": self.settings["backend"], "protocol": self.settings["protocol"],
            "lowest_eigenvalues": list(st.eigenvalues) if st else None,
            "eig_tol": st.eig_tol if st else None,
            "escapes": self.escapes, "iterations": self.iterations, "evaluations": self.evaluations,
        }
        extras.update(details)
        return make_record(values, extras)


def _start_positions(init: Any, mesh: ShellMesh, rest_on: str) -> tuple[np.ndarray, str]:
    if isinstance(init, np.ndarray):
        x = np.asarray(init, dtype=float).reshape(-1, 3)
        if x.shape != (mesh.N, 3):
            raise ParameterError(f"init array has shape {x.shape}, expected ({mesh.N}, 3)")
        return x.copy(), "array"
    if init is None or init == "sphere":
        return initial_positions(mesh, rest_on=rest_on), "sphere"
    from .vtk import load_restart

    return load_restart(init, mesh), str(init)


def relax(spec: RunSpec | None = None, *, max_escapes: int = 20, eig_tol: float = EIG_TOL,
          check: bool = True, escape_method: str | None = None, **params: Any) -> RelaxResult:
    """Minimize E_tot of the adhering shell and measure the equilibrium.

    Parameters
    ----------
    spec : RunSpec, optional
        The run (model "discrete"); or give its parameters as keywords (validated by
        :class:`adhesion_common.spec.RunSpec`, defaults from there):
    N : int
        Bead number, 10 * 3**k + 2.
    Cs, Cb : float
        Spring and bending constants (eps), finite and > 0 (required).
    L0 : float
        Mean bond length (sigma).
    init : "sphere", path or (N, 3) array
        Start state: the undeformed sphere on its five-fold pole (default), a previous
        ``final.vtu`` of the same mesh, or positions.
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
    escape_method : str, optional
        Minimizer after each negative-curvature escape (``true-minimum``). Default
        :data:`ESCAPE_METHOD` with the compiled backend (``method`` with numpy): off a
        saddle the shell rolls along a nearly flat direction where plain L-BFGS needs
        tens of thousands of iterations, the Hessian-preconditioned L-BFGS a few hundred.

    Returns
    -------
    RelaxResult
        ``converged`` False (and ``stop_reason``) when the minimizer did not reach gtol:
        such a state is never labelled an equilibrium.
    """
    t0 = time.perf_counter()
    x_init = None
    init = params.get("init")
    if isinstance(init, np.ndarray):
        x_init, params["init"] = init, "array"
    elif isinstance(init, Path):
        params["init"] = str(init)
    if spec is None:
        spec = RunSpec.make("discrete", params)
    elif params:
        spec = spec.replace(**params)
    if spec.model != "discrete":
        raise ParameterError(f"relax needs a discrete run specification, got model {spec.model!r}")
    mesh = geodesic_shell(spec.N, spec.L0)
    constants = ElasticConstants(spec.Cs, spec.Cb)
    check_rest_on(spec.rest_on)
    x_start, init_label = _start_positions(x_init if x_init is not None else spec.init, mesh, spec.rest_on)
    energy = ShellEnergy(mesh, constants, backend=spec.backend)
    method, gtol, max_iterations, protocol = spec.method, spec.gtol, spec.max_iterations, spec.protocol
    if escape_method is None:
        escape_method = ESCAPE_METHOD if energy.backend == "numba" else method
    elif escape_method not in METHODS:
        raise ParameterError(f"escape_method must be one of {', '.join(sorted(METHODS))}; got {escape_method!r}")

    res = minimize(energy, x_start, method=method, gtol=gtol, max_iterations=max_iterations)
    iterations, evaluations = res.iterations, res.evaluations
    report, vecs = (None, None)
    escapes = 0
    if res.converged and (check or protocol == "true-minimum"):
        report, vecs = check_stability(energy, res.x.ravel(), eig_tol=eig_tol)
        while protocol == "true-minimum" and not report.stable and escapes < max_escapes:
            x_esc = escape_step(energy, res.x.ravel(), vecs[:, 0], mesh.L0)
            res = minimize(energy, x_esc, method=escape_method, gtol=gtol, max_iterations=max_iterations)
            iterations += res.iterations
            evaluations += res.evaluations
            escapes += 1
            if not res.converged:
                report = None
                break
            report, vecs = check_stability(energy, res.x.ravel(), eig_tol=eig_tol, v0=vecs)
    obs = site_observables(res.x, mesh, constants.Cs, constants.Cb, spec.rest_on)
    settings = {"init": init_label, "rest_on": spec.rest_on, "protocol": protocol, "method": method, "gtol": gtol,
                "max_iterations": max_iterations, "backend": energy.backend, "max_escapes": max_escapes,
                "eig_tol": eig_tol, "escape_method": escape_method}
    return RelaxResult(mesh=mesh, constants=constants, x_start=x_start, x=res.x, minimization=res,
                       stability=report, observables=obs, settings=settings, iterations=iterations,
                       evaluations=evaluations, escapes=escapes, wall_seconds=time.perf_counter() - t0,
                       spec=spec)


def site_observables(x: np.ndarray, mesh: ShellMesh, Cs: float, Cb: float,
                     rest_on: str = "five-fold") -> dict[str, Any]:
    """Observables (docs/observables.md) with the rest site as the bottom pole, and where
    the state rests.

    While the site lies within :data:`ON_SITE_TOLERANCE_IN_L0` bonds of the contact centre
    (horizontally) the vertical axis of the indentation lengths passes through the site's
    current point (a vertex, or the interpolated centre of a face); otherwise the state
    has rolled and the axis is the contact centre's, as for any state. Extra keys:
    ``pole_offset`` (horizontal distance of the site from the contact centre, sigma),
    ``on_site`` and the site under the contact centre (``contact_site``: five-fold,
    six-fold or face, ``contact_site_distance`` in L0, ``contact_angle_to_five_fold`` in
    degrees, see :func:`discrete.sites.contact_site`); ``details``: the observables'
    diagnostic values (contact-ring width, contact area, ...).
    """
    from .observables import contact_centre, measure

    x = np.asarray(x, dtype=float).reshape(-1, 3)
    site = rest_site(mesh, rest_on)
    c = contact_centre(x, mesh.faces, mesh.L0)
    sp = site.point(x)[:2]
    offset = float(np.hypot(*(sp - c)))
    on_site = offset <= ON_SITE_TOLERANCE_IN_L0 * mesh.L0
    centre = sp if on_site else c
    obs = measure(x, mesh, Cs, Cb, centre=centre)
    d = obs.as_dict()
    d["details"] = dict(obs.details)
    cs = contact_site(x, mesh, obs.bottom_face, centre)  # measure's poles use the same axis
    d.update({"pole_offset": offset, "on_site": bool(on_site), "contact_site": cs.kind,
              "contact_site_distance": cs.distance, "contact_angle_to_five_fold": cs.angle_to_five_fold})
    return d


def resolved_config(result: RelaxResult) -> RunSpec:
    """The specification that reproduces ``result`` (written as config.toml beside it)."""
    return result.spec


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
    paths["result.json"] = write_result_json(out / "result.json", record)
    (out / "config.toml").write_text(result.spec.to_toml(
        header="resolved configuration: shell-adhesion relax --config config.toml"))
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
