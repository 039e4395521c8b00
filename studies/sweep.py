"""Parameter sweeps over (N, C_s, C_b) that survive crashes and run in parallel.

A sweep is a list of *lines*: for each (N, C_s) a sequence of C_b values. Each point of a
discrete sweep (``model = "discrete"``, default) is a :func:`discrete.relax.relax` run;
a FEM sweep (``model = "fem"``) runs each line as a continuation along its C_b list
(:func:`run_fem_line`, pseudo-arclength through folds). Every point's record (the shared
record of :mod:`adhesion_common.record`, the same keys for both models, plus the
point's id) is appended to ``results.jsonl`` the moment it finishes (one line, flushed
and fsync'ed), so an interrupted sweep loses no finished point. Started again on the
same directory it skips every point already in the file and resumes where it stopped.

Two ways to start a point:

* ``init = "sphere"``: every point from the undeformed sphere (independent points:
  parallel over all of them);
* ``init = "chain"``: along each line every point starts from the previous point's final
  state (quasi-static sweep, for hysteresis), and the first from ``chain_start`` (the
  sphere or a ``final.vtu``); lines run in parallel, points of a line in order.

Executors: ``serial``, ``process`` (a local process pool, default) or ``dask``
(``dask.distributed``; give ``scheduler`` an address, which implies ``dask``, or none
for a local cluster), see :mod:`studies.executors`. An interrupted sweep cancels the
points not yet finished.
"""
from __future__ import annotations

import hashlib
import json
import os
from contextlib import closing
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from adhesion_common.config import load_toml
from adhesion_common.errors import ConvergenceError, ParameterError
from adhesion_common.record import TABLE_COLUMNS
from adhesion_common.record import write_table as write_records_table
from adhesion_common.spec import COMMON, MODELS, OPTIONS, OptionsAsAttributes, RunSpec, check_keys, options_of

from .executors import (  # noqa: F401  (EXECUTORS: the executor names, re-exported)
    DEFAULT_SCHEDULER_TIMEOUT, EXECUTORS, check_timeout, execute, probe_scheduler, resolve_executor)

INITS = ("sphere", "chain")
#: options of a single run that a sweep sets itself (the start state, the continuation)
SWEEP_OWNED = {"discrete": ("init",), "fem": ("continue", "arclength", "max_steps")}


def sweep_option_names(model: str) -> tuple[str, ...]:
    """The model options a sweep passes on to every point (e.g. method, gtol, bending)."""
    return tuple(o.name for o in OPTIONS[model] if o.name not in SWEEP_OWNED[model])


@dataclass(frozen=True)
class SweepSpec(OptionsAsAttributes):
    """A sweep over lines (N, C_s) x sequences of C_b.

    Attributes
    ----------
    N : tuple of int
    Cs : tuple of float
    Cb : tuple of float
        Visited in the given order along every line (matters for ``init = "chain"``
        and for the FEM, which continues along it).
    L0, eps : float
    init : {"sphere", "chain"}
        Discrete model: every point from the sphere, or each from the previous point.
    chain_start : str
        "sphere" or a final.vtu to start every chained line from.
    save_states : bool
        Keep the state of every point (``points/<id>/``; default true): each line (N, C_s)
        is then also a ParaView series ordered along C_b (:func:`write_line_pvds`).
        Chained sweeps always keep them.
    model : {"discrete", "fem"}
    options : tuple of (name, value)
        The model options of every point (discrete: protocol, method, gtol, ...; FEM:
        bending, n_el, ...), validated by :class:`adhesion_common.spec.RunSpec`; also
        readable as attributes. :meth:`make` takes them as keywords.
    """

    N: tuple = (812,)
    Cs: tuple = (150.0,)
    Cb: tuple = (2.0,)
    L0: float = 0.1
    eps: float = 1.0
    init: str = "sphere"
    chain_start: str = "sphere"
    save_states: bool = True
    model: str = "discrete"
    options: tuple = ()

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ParameterError(f"model must be one of {', '.join(MODELS)}; got {self.model!r}")
        if not (self.N and self.Cs and self.Cb):
            raise ParameterError("N, Cs and Cb must each list at least one value")
        opts = dict(self.options)
        check_keys(opts, sweep_option_names(self.model), where=f"{self.model} sweep option")
        # every value through the run specification: the whole sweep is valid before it starts
        by_name = {o.name: o for o in COMMON}
        object.__setattr__(self, "N", tuple(by_name["N"].validate(n) for n in self.N))
        object.__setattr__(self, "Cs", tuple(by_name["Cs"].validate(c) for c in self.Cs))
        object.__setattr__(self, "Cb", tuple(by_name["Cb"].validate(c) for c in self.Cb))
        template = RunSpec.make(self.model, opts, N=self.N[0], Cs=self.Cs[0], Cb=self.Cb[0], L0=self.L0,
                                eps=self.eps)
        object.__setattr__(self, "L0", template.L0)
        object.__setattr__(self, "eps", template.eps)
        object.__setattr__(self, "options", tuple((k, template.get(k)) for k in sweep_option_names(self.model)))
        if self.init not in INITS:
            raise ParameterError(f"init must be one of {', '.join(INITS)}; got {self.init!r}")
        if self.model == "fem" and self.init != "sphere":
            raise ParameterError("init applies to the discrete model: a fem sweep continues along each line")
        if not isinstance(self.chain_start, str):
            raise ParameterError(f"chain_start must be a string, got {self.chain_start!r}")
        if not isinstance(self.save_states, bool):
            raise ParameterError(f"save_states must be true or false, got {self.save_states!r}")

    _described_as = "sweep specification"

    @classmethod
    def make(cls, **kw: Any) -> "SweepSpec":
        """Build from keywords: the fields, plus the model options by name."""
        fields = {f for f in cls.__dataclass_fields__}
        opts = dict(kw.pop("options", ()))
        for k in list(kw):
            if k not in fields:
                opts[k] = kw.pop(k)
        return cls(options=tuple(opts.items()), **kw)

    def run_spec(self, N: int, Cs: float, Cb: float, **kw: Any) -> RunSpec:
        """The run specification of one point."""
        return RunSpec.make(self.model, dict(self.options), N=N, Cs=Cs, Cb=Cb, L0=self.L0, eps=self.eps, **kw)

    def as_json(self) -> dict:
        d = asdict(self)
        d["options"] = dict(self.options)
        return d

    def lines(self) -> list[list[dict]]:
        """The points, grouped by line (N, C_s), C_b in sweep order."""
        out = []
        for n in self.N:
            for cs in self.Cs:
                out.append([point_params(self, n, cs, cb) for cb in self.Cb])
        return out


#: keys of a point that are not run parameters
POINT_ONLY = ("id", "model", "chain_start", "init")


def point_params(spec: SweepSpec, N: int, Cs: float, Cb: float) -> dict:
    p = {"model": spec.model, "N": int(N), "Cs": float(Cs), "Cb": float(Cb), "L0": spec.L0, "eps": spec.eps,
         "init": spec.init, "chain_start": spec.chain_start if spec.init == "chain" else None}
    p.update(dict(spec.options))
    p["id"] = point_id(p)
    return p


def point_id(p: dict) -> str:
    """Stable id of a point: a hash of everything that determines its result."""
    key = json.dumps({k: p[k] for k in sorted(p) if k != "id"}, sort_keys=True)
    return f"N{p['N']}_Cs{p['Cs']:g}_Cb{p['Cb']:g}_" + hashlib.sha1(key.encode()).hexdigest()[:8]


#: sweep-file keys besides the model options
SWEEP_KEYS = ("model", "N", "Cs", "Cb", "L0", "eps", "init", "chain_start", "save_states",
              "out", "executor", "workers", "scheduler", "scheduler_timeout")
RUN_KEYS = ("out", "executor", "workers", "scheduler", "scheduler_timeout")


def _values(name: str, v: Any) -> tuple:
    """A list, a scalar, or a range table {start, stop, num, spacing = "linear"|"log"}."""
    if isinstance(v, dict):
        check_keys(v, {"start", "stop", "num", "spacing"}, where=f"{name} range")
        num = v.get("num", 10)
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise ParameterError(f"{name}.num must be an integer >= 1, got {num!r}")
        if "start" not in v or "stop" not in v:
            raise ParameterError(f"{name} range needs start and stop")
        opt = {o.name: o for o in COMMON}[name]
        start, stop = opt.validate(v["start"]), opt.validate(v["stop"])
        spacing = v.get("spacing", "linear")
        if spacing not in ("linear", "log"):
            raise ParameterError(f"{name}.spacing must be one of linear, log; got {spacing!r}")
        if spacing == "log":
            return tuple(np.geomspace(start, stop, num).tolist())
        return tuple(np.linspace(start, stop, num).tolist())
    if isinstance(v, (list, tuple)):
        return tuple(v)
    return (v,)


def check_run_options(opts: dict) -> dict:
    """Validate the run options (out, executor, workers, scheduler) of a sweep."""
    if opts.get("executor") is not None and opts["executor"] not in EXECUTORS:
        raise ParameterError(f"executor must be one of {', '.join(EXECUTORS)}; got {opts['executor']!r}")
    w = opts.get("workers")
    if w is not None and (isinstance(w, bool) or not isinstance(w, int) or w < 1):
        raise ParameterError(f"workers must be an integer >= 1, got {w!r}")
    for k in ("out", "scheduler"):
        if k in opts and opts[k] is not None and not isinstance(opts[k], str):
            raise ParameterError(f"{k} must be a string, got {opts[k]!r}")
    if opts.get("scheduler_timeout") is not None:
        opts["scheduler_timeout"] = check_timeout(opts["scheduler_timeout"])
    if opts.get("executor") is not None or opts.get("scheduler") is not None:
        resolve_executor(opts.get("executor"), opts.get("scheduler"))
    return opts


def sweep_from_mapping(data: dict, overrides: dict | None = None) -> tuple[SweepSpec, dict]:
    """A sweep spec and its run options from sweep-file keys (case of the model options
    ignored), then ``overrides`` (same keys, e.g. from the command line)."""
    data = dict(data)
    data.update(overrides or {})
    model = data.get("model", "discrete")
    if model not in MODELS:
        raise ParameterError(f"model must be one of {', '.join(MODELS)}; got {model!r}")
    allowed = {k.lower(): k for k in SWEEP_KEYS}
    opt_names = {o.key: o.name for o in OPTIONS[model] if o.name in sweep_option_names(model)}
    spec_kw: dict[str, Any] = {}
    opts: dict[str, Any] = {}
    run: dict[str, Any] = {}
    unknown = []
    for k, v in data.items():
        lk = str(k).lower()
        if lk in allowed:
            name = allowed[lk]
            if name in RUN_KEYS:
                run[name] = v
            elif name in ("N", "Cs", "Cb"):
                spec_kw[name] = _values(name, v)
            else:
                spec_kw[name] = v
        elif lk in opt_names:
            opts[opt_names[lk]] = v
        else:
            unknown.append(str(k))
    if unknown:
        raise ParameterError(f"unknown sweep config key(s) {', '.join(sorted(unknown))}; allowed keys: "
                             f"{', '.join(list(SWEEP_KEYS) + list(opt_names))}")
    return SweepSpec(options=tuple(opts.items()), **spec_kw), check_run_options(run)


def load_sweep(path: str | Path, overrides: dict | None = None) -> tuple[SweepSpec, dict]:
    """Read a sweep TOML file (keys at top level or under [sweep]); returns the spec and
    the run options (out, executor, workers, scheduler, scheduler_timeout)."""
    data = load_toml(path)
    data = data.get("sweep", data)
    return sweep_from_mapping(data, overrides)


# ------------------------------------------------------------------ running points
def run_point(p: dict, out_dir: str, start: str | None = None, save_state: bool = False) -> dict:
    """Relax one point and return its plain-data record (runs in a worker process)."""
    from discrete.relax import relax, write_outputs

    init = start if start is not None else "sphere"
    spec = RunSpec.make("discrete", {k: v for k, v in p.items() if k not in POINT_ONLY}, init=init)
    res = relax(spec)
    rec = res.as_dict()
    rec["id"] = p["id"]
    rec["sweep_init"] = p["init"]
    if save_state:
        d = Path(out_dir) / "points" / p["id"]
        write_outputs(res, d, render=False)
        rec["state"] = str(Path("points") / p["id"] / "final.vtu")
    return rec


def run_line(line: list[dict], out_dir: str, done: dict, chain_start: str, save_states: bool) -> list[dict]:
    """Run a chained line in order, each point from the previous final state; points
    already ``done`` are skipped but their saved state still seeds the next point."""
    recs = []
    start = None if chain_start == "sphere" else chain_start
    for p in line:
        if p["id"] in done:
            start = str(Path(out_dir) / done[p["id"]]["state"])
            continue
        rec = run_point(p, out_dir, start=start, save_state=True)
        _append(Path(out_dir) / "results.jsonl", rec)
        recs.append(rec)
        start = str(Path(out_dir) / rec["state"])
    return recs


def _fem_failure_record(spec: RunSpec, message: str, wall_seconds: float) -> dict:
    """The record of a FEM point where no equilibrium was reached: every state key null."""
    from adhesion_common.record import RECORD_KEYS, make_record

    values = {k: None for k in RECORD_KEYS}
    values.update(model="fem", N=spec.N, L0=spec.L0, Cs=spec.Cs, Cb=spec.Cb, eps=spec.eps, converged=False,
                  stop_reason="no_state", wall_seconds=wall_seconds)
    from fem_shell.shell_setup import sphere_radius

    values["R"] = sphere_radius(spec.N, spec.L0)
    return make_record(values, {"bending": spec.bending, "error": message})


def run_fem_line(line: list[dict], out_dir: str, done: dict) -> list[dict]:
    """A FEM line (N, C_s): the first point solved on its own (:func:`fem_shell.solve.solve`,
    the spec's branch), every next one by pseudo-arclength continuation in C_b from the
    previous state to the next C_b of the list (through folds: past a fold the line
    follows the branch it meets, as a quasi-static experiment would). Points already
    ``done`` are skipped; their saved state seeds the next point."""
    import time

    from fem_shell.output import write_state
    from fem_shell.solve import FemResult, continue_in_cb, setup_from_spec, solve

    recs = []
    prev: tuple[np.ndarray, float] | None = None
    for p in line:
        spec = RunSpec.make("fem", {k: v for k, v in p.items() if k not in POINT_ONLY})
        pdir = Path(out_dir) / "points" / p["id"]
        if p["id"] in done:
            state = pdir / "state.npy"
            prev = (np.load(state), p["Cb"]) if state.exists() and done[p["id"]]["converged"] else None
            continue
        t0 = time.perf_counter()
        res = None
        if prev is not None:
            eq = continue_in_cb(setup_from_spec(spec), prev[0], prev[1], spec.Cb, max_steps=spec.max_steps)
            if eq is not None:
                res = FemResult(spec=spec, setup=eq.setup, equilibrium=eq,
                                route=f"continuation in Cb from the sweep point at Cb = {prev[1]:g}",
                                wall_seconds=time.perf_counter() - t0)
        if res is None:
            try:
                res = solve(spec)
            except (ConvergenceError, ParameterError) as exc:
                rec = _fem_failure_record(spec, str(exc), time.perf_counter() - t0)
                prev = None
        if res is not None:
            write_state(pdir, res)
            np.save(pdir / "state.npy", res.equilibrium.u)
            rec = res.as_dict()
            rec["state"] = str(Path("points") / p["id"] / "final.vtu")
            prev = (res.equilibrium.u, spec.Cb)
        rec["id"] = p["id"]
        rec["sweep_init"] = "continuation"
        _append(Path(out_dir) / "results.jsonl", rec)
        recs.append(rec)
    return recs


def _append(path: Path, rec: dict) -> None:
    """Append one record as a JSON line and force it to disk: a crash loses no finished point."""
    line = json.dumps(rec, allow_nan=False) + "\n"
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(line)
        fh.flush()
        os.fsync(fh.fileno())


def _drop_torn_tail(path: Path) -> None:
    """Cut a partial last line (a crash while writing) so that new records start clean."""
    if not path.exists():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as fh:
            fh.truncate(data.rfind(b"\n") + 1)


def read_results(out_dir: str | Path) -> dict[str, dict]:
    """Finished points of a sweep directory by id; a torn last line (crash while writing)
    is ignored, so that point is simply run again."""
    path = Path(out_dir) / "results.jsonl"
    done: dict[str, dict] = {}
    if not path.exists():
        return done
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        done[rec["id"]] = rec
    return done


@dataclass
class SweepReport:
    """What a call of :func:`run_sweep` did."""

    out: Path
    total: int
    already_done: int
    computed: int
    not_converged: list = field(default_factory=list)

    def summary(self) -> str:
        s = (f"sweep {self.out}: {self.total} points, {self.already_done} already done, "
             f"{self.computed} computed now")
        if self.not_converged:
            s += f"; NOT CONVERGED: {len(self.not_converged)} ({', '.join(self.not_converged[:5])}...)"
        return s


def run_sweep(spec: SweepSpec, out: str | Path, executor: str | None = None, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True,
              on_record: Callable[[dict], None] | None = None,
              scheduler_timeout: float = DEFAULT_SCHEDULER_TIMEOUT) -> SweepReport:
    """Run (or resume) a sweep into directory ``out``.

    Parameters
    ----------
    spec : SweepSpec
    out : path
        Sweep directory: ``sweep.json`` (the spec), ``results.jsonl`` (one record per
        finished point), ``points/<id>/`` (saved states), ``table.csv`` (tidy table).
    executor : {"serial", "process", "dask"}, optional
        Default ``"dask"`` when a ``scheduler`` is given, else ``"process"``.
    workers : int, optional
        Processes for the local pool (default: number of cores).
    scheduler : str, optional
        Address of a dask scheduler (implies ``executor="dask"``); none starts a local
        cluster.
    progress : bool
        Show a progress bar.
    on_record : callable, optional
        Called in the parent with every new record (e.g. to stop early in tests).
    scheduler_timeout : float
        Seconds to wait for the dask scheduler (s); a malformed address or a scheduler
        that does not answer in time is a ParameterError before anything is written.
    """
    check_run_options({"executor": executor, "workers": workers, "scheduler": scheduler,
                       "scheduler_timeout": scheduler_timeout})
    executor = resolve_executor(executor, scheduler)
    if executor == "dask" and scheduler is not None:
        probe_scheduler(scheduler, scheduler_timeout)  # before anything is written
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    spec_file = out / "sweep.json"
    spec_json = json.dumps(spec.as_json(), indent=2, default=list)
    if spec_file.exists() and json.loads(spec_file.read_text()) != json.loads(spec_json):
        raise ParameterError(f"{out} holds a different sweep ({spec_file}); use another --out")
    spec_file.write_text(spec_json + "\n")
    _drop_torn_tail(out / "results.jsonl")
    done = read_results(out)
    lines = spec.lines()
    total = sum(len(l) for l in lines)
    already = sum(p["id"] in done for l in lines for p in l)
    bar = _progress(total, already, progress)
    new: list[dict] = []

    def record(rec: dict) -> None:
        new.append(rec)
        bar.update(1)
        if on_record is not None:
            on_record(rec)

    try:
        if spec.model == "fem":
            tasks = [(run_fem_line, (l, str(out), done)) for l in lines if any(p["id"] not in done for p in l)]
            with closing(execute(tasks, executor, workers, scheduler, scheduler_timeout)) as results:
                for recs in results:
                    for rec in recs:  # run_fem_line appended them as they finished
                        record(rec)
        elif spec.init == "sphere":
            todo = [p for l in lines for p in l if p["id"] not in done]
            tasks = [(run_point, (p, str(out), None, spec.save_states)) for p in todo]
            with closing(execute(tasks, executor, workers, scheduler, scheduler_timeout)) as results:
                for rec in results:
                    _append(out / "results.jsonl", rec)
                    record(rec)
        else:
            tasks = [(run_line, (l, str(out), done, spec.chain_start, True)) for l in lines
                     if any(p["id"] not in done for p in l)]
            with closing(execute(tasks, executor, workers, scheduler, scheduler_timeout)) as results:
                for recs in results:
                    for rec in recs:  # run_line appended them as they finished
                        record(rec)
    finally:
        bar.close()
        write_table(out)
        write_line_pvds(out)
    bad = [r["id"] for r in new if not r["converged"]]
    return SweepReport(out=out, total=total, already_done=already, computed=len(new), not_converged=bad)


def _progress(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, disable=not enabled, unit="pt", desc="sweep")


def write_line_pvds(out: str | Path) -> list[Path]:
    """One ParaView collection per line of a sweep directory, ``<model>_N<N>_Cs<Cs>.pvd``:
    the kept states of the line's finished points, ordered along C_b, with C_b as the
    timestep (what ParaView's time slider shows). Lines without kept states get none."""
    from discrete.vtk import write_pvd

    out = Path(out)
    lines: dict[tuple, list[dict]] = {}
    for r in read_results(out).values():
        if r.get("state") and (out / r["state"]).is_file():
            lines.setdefault((r.get("model") or "discrete", r["N"], r["Cs"]), []).append(r)
    paths = []
    for (model, N, Cs), recs in sorted(lines.items()):
        recs.sort(key=lambda r: r["Cb"])
        paths.append(write_pvd(out / f"{model}_N{N}_Cs{Cs:g}.pvd", [(r["Cb"], r["state"]) for r in recs]))
    return paths


def write_table(out: str | Path) -> Path:
    """Tidy CSV (one row per point, sorted by N, C_s, descending C_b) of a sweep
    directory, with the shared columns :data:`adhesion_common.record.TABLE_COLUMNS`."""
    out = Path(out)
    recs = sorted(read_results(out).values(), key=lambda r: (r["N"], r["Cs"], -r["Cb"]))
    return write_records_table(out / "table.csv", recs, TABLE_COLUMNS)
