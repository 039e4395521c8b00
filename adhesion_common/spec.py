"""The run specification: one frozen, validated description of a run of either model.

A :class:`RunSpec` holds the physical parameters both models share (N, L0, C_s, C_b,
eps) and the options of its model (``OPTIONS[model]``). It is the single home of
defaults and of validation: the command line, the TOML reader, the sweep and the
Python APIs (:func:`discrete.relax.relax`, :func:`fem_shell.api.solve`) all build one
and never check parameters themselves.

Every parameter is declared once, as an :class:`Option` in :data:`COMMON` or
:data:`OPTIONS`, with its type, default, allowed range and help text; adding a key
to a model means adding one ``Option`` there. The same declaration gives

* strict typing of TOML values: ``n = 92.7`` or ``cs = true`` is refused, naming the
  key and the expected type (a bool is not a number, a float is not an integer; an
  integer is accepted where a float is expected);
* the parsing of command-line text (``--n 92.7`` is refused in the same words);
* the range check, one message per parameter in every subcommand;
* :meth:`RunSpec.to_toml`, the ``config.toml`` written beside every result, which
  reproduces the run when given back to ``--config``.

Keys are matched without regard to case (``N`` and ``n``, ``Cs`` and ``cs`` are the
same key); TOML and the long options use the lower-case form (``max_iterations`` is
``--max-iterations``).
"""
from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping

from .config import check_keys, load_toml
from .errors import ParameterError
from .mapping import DEFAULT_MAPPING, MAPPINGS

MODELS = ("discrete", "fem")
#: largest refinement level k of the geodesic meshes (N = 10 * 3**k + 2)
MAX_LEVEL = 9
VALID_N = tuple(10 * 3**k + 2 for k in range(1, MAX_LEVEL + 1))

_REQUIRED = object()
N_EXPECT = f"an integer 10*3^k+2 with k = 1..{MAX_LEVEL} (32, 92, 272, 812, 2432, ...)"


# ------------------------------------------------------------------ validators
def check_bead_number(N: Any, name: str = "N") -> int:
    """N = 10 * 3**k + 2 with k = 1..MAX_LEVEL (the geodesic meshes); the one N check.

    Raises
    ------
    ParameterError
        Naming N, the allowed form and, for a near miss, the nearest valid values.
    """
    form = f"{name} must be {N_EXPECT}"
    if isinstance(N, bool) or not isinstance(N, numbers.Integral):
        raise ParameterError(f"{form}, got {N!r}")
    n = int(N)
    if n in VALID_N:
        return n
    below = [v for v in VALID_N if v < n]
    above = [v for v in VALID_N if v > n]
    near = ([below[-1]] if below else []) + ([above[0]] if above else [])
    raise ParameterError(f"{form}, got {n}; nearest valid: {', '.join(map(str, near))}")


def level_of_bead_number(N: int) -> int:
    """Refinement level k of a valid bead number."""
    return VALID_N.index(check_bead_number(N)) + 1


def positive(name: str, v: float) -> float:
    """``v`` if finite and > 0, else ParameterError naming ``name``."""
    if not (math.isfinite(v) and v > 0.0):
        raise ParameterError(f"{name} must be {positive.expect}, got {v!r}")
    return v


positive.expect = "a finite number > 0"


def at_least(lo: int) -> Callable[[str, int], int]:
    """Check factory: an integer >= lo."""
    def check(name: str, v: int) -> int:
        if v < lo:
            raise ParameterError(f"{name} must be {check.expect}, got {v!r}")
        return v
    check.expect = f"an integer >= {lo}"
    return check


# ------------------------------------------------------------------ declarations
@dataclass(frozen=True)
class Option:
    """One parameter of a run.

    Attributes
    ----------
    name : str
        Canonical name (the record's key), e.g. ``"N"``, ``"Cs"``, ``"max_iterations"``.
    kind : type
        ``int``, ``float``, ``str`` or ``bool``.
    default : object
        Default value; ``_REQUIRED`` when it must be given.
    help : str
        Help text of the command-line option.
    check : callable, optional
        ``check(name, value) -> value``, raising :class:`ParameterError` out of range.
    choices : tuple, optional
        The allowed values (strings).
    """

    name: str
    kind: type
    default: Any
    help: str
    check: Callable[[str, Any], Any] | None = None
    choices: tuple | None = None

    @property
    def key(self) -> str:
        """TOML key (lower case)."""
        return self.name.lower()

    @property
    def flag(self) -> str:
        """Command-line option."""
        return "--" + self.key.replace("_", "-")

    @property
    def required(self) -> bool:
        return self.default is _REQUIRED

    def type_name(self) -> str:
        """What the value must be, as in the range messages (e.g. "a finite number > 0")."""
        expect = getattr(self.check, "expect", None)
        if expect:
            return expect
        return {int: "an integer", float: "a number", str: "a string", bool: "true or false"}[self.kind]

    def validate(self, value: Any) -> Any:
        """Strictly typed ``value`` (from TOML or Python) in range, or ParameterError."""
        k = self.kind
        ok = (isinstance(value, bool) if k is bool else
              isinstance(value, str) if k is str else
              (isinstance(value, int) and not isinstance(value, bool)) if k is int else
              (isinstance(value, (int, float)) and not isinstance(value, bool)))
        if not ok:
            try:  # numpy scalars are numbers too
                import numpy as np

                if k is int and isinstance(value, np.integer):
                    value, ok = int(value), True
                elif k is float and isinstance(value, (np.integer, np.floating)):
                    value, ok = float(value), True
            except ImportError:  # pragma: no cover
                pass
        if not ok:
            raise ParameterError(f"{self.name} must be {self.type_name()}, got {value!r} "
                                 f"({type(value).__name__})")
        if k is float:
            value = float(value)
        if self.choices is not None and value not in self.choices:
            raise ParameterError(f"{self.name} must be one of {', '.join(self.choices)}; got {value!r}")
        if self.check is not None:
            value = self.check(self.name, value)
        return value

    def parse(self, text: str) -> Any:
        """Value of command-line text, with the same wording as :meth:`validate`."""
        if not isinstance(text, str):
            return self.validate(text)
        if not text.strip():
            raise ParameterError(f"{self.name} must be {self.type_name()}, got an empty value")
        k = self.kind
        try:
            if k is int:
                value = int(text.strip())
            elif k is float:
                value = float(text)
            elif k is bool:
                t = text.strip().lower()
                if t not in ("true", "false"):
                    raise ValueError
                value = t == "true"
            else:
                value = text
        except ValueError:
            raise ParameterError(f"{self.name} must be {self.type_name()}, got {text!r}") from None
        return self.validate(value)


def _n_check(name: str, v: int) -> int:
    return check_bead_number(v, name)


_n_check.expect = N_EXPECT


#: parameters of every run, in record order
COMMON: tuple[Option, ...] = (
    Option("N", int, 812, "number of beads N = 10*3^k+2 (sets the radius R); default 812", _n_check),
    Option("Cs", float, _REQUIRED, "spring constant C_s (eps), > 0", positive),
    Option("Cb", float, _REQUIRED, "bending constant C_b (eps), > 0", positive),
    Option("L0", float, 0.1, "mean bond length L0 (sigma), > 0; default 0.1", positive),
    Option("eps", float, 1.0, "depth scale of the wall potential (1: docs/model.md), > 0; default 1", positive),
)

#: minimizers of the discrete model (``discrete.minimize.METHODS`` registers exactly these)
DISCRETE_METHODS = ("lbfgs-jit", "lbfgs", "cg-jit", "cg", "newton", "lbfgs-pre", "lbfgs-polish", "scipy-cg")
#: the discrete model's default minimizer. ``lbfgs-polish`` (the same path down to
#: max|g| = 1e-2, then the factorized Hessian) is about twice as fast and reaches the same
#: state at 79 of the 80 N = 812 sweep points audited, but not at all: where lbfgs-jit
#: crawls for thousands of iterations below 1e-2 it can roll on to another stable state
#: (docs/performance.md, eighth round), so it stays an explicit option
DEFAULT_DISCRETE_METHOD = "lbfgs-jit"
PROTOCOLS = ("pole-balanced", "true-minimum")
BACKENDS = ("auto", "numba", "numpy")
BENDING_MODELS = ("zero-spontaneous", "classical")
#: start sites of the discrete sphere (``discrete.sites.REST_SITES``)
REST_SITES = ("five-fold", "six-fold", "face")
REST_ON_HELP = ("lattice site resting on the substrate (the bottom pole): five-fold (a five-fold vertex, "
                "the publication's start), six-fold (the six-fold vertex farthest from the five-fold ones) "
                "or face (the face farthest from them)")
#: the FEM's adhesion and moduli: the continuum shell's, or the lattice's image (fem_shell.lattice_image)
FEM_ADHESIONS = ("smeared", "bead-sampled")
FEM_MODULI = ("uniform", "lattice-local")
FEM_BRANCHES = ("auto", "flattened", "buckled")
FEM_STARTS = ("sphere", "buckled")


def check_lattice_image(adhesion: str, rest_on: str, bending_moduli: str, stretching_moduli: str) -> None:
    """Refuse a lattice feature (a rest site, lattice-local moduli) asked of the smeared FEM.

    The choices themselves are checked by the options; this is the rule that ties them.
    """
    allowed = (("adhesion", adhesion, FEM_ADHESIONS), ("rest_on", rest_on, ("",) + REST_SITES),
               ("bending_moduli", bending_moduli, FEM_MODULI), ("stretching_moduli", stretching_moduli, FEM_MODULI))
    for name, value, choices in allowed:
        if value not in choices:
            raise ParameterError(f"{name} must be one of {', '.join(c for c in choices if c)}; got {value!r}")
    if adhesion == "smeared":
        if "lattice-local" in (bending_moduli, stretching_moduli):
            raise ParameterError("lattice-local moduli need adhesion = 'bead-sampled' (the lattice's image)")
        if rest_on:
            raise ParameterError(f"rest_on = {rest_on!r} needs adhesion = 'bead-sampled': the smeared shell "
                                 "has no lattice site")


def _continue_check(name: str, v: str) -> str:
    if v == "":
        return v
    parse_continuation(v, name)
    return v


#: the options of each model
OPTIONS: dict[str, tuple[Option, ...]] = {
    "discrete": (
        Option("init", str, "sphere", "'sphere' (default) or a previous final.vtu of the same mesh"),
        Option("rest_on", str, "five-fold", REST_ON_HELP + "; default five-fold", choices=REST_SITES),
        Option("protocol", str, "pole-balanced", "pole-balanced (default) or true-minimum", choices=PROTOCOLS),
        Option("method", str, DEFAULT_DISCRETE_METHOD,
               "minimizer: lbfgs-jit (default; compiled L-BFGS), lbfgs, cg-jit or cg (the publication's "
               "conjugate gradients), newton, lbfgs-pre (Hessian-preconditioned L-BFGS), lbfgs-polish "
               "(lbfgs-jit to max|g| = 1e-2, then lbfgs-pre: about twice as fast at N = 812, the same "
               "state at nearly every point; docs/performance.md), scipy-cg",
               choices=DISCRETE_METHODS),
        Option("gtol", float, 1e-7, "stop when max|dE/dx| <= gtol (eps/sigma); default 1e-7", positive),
        Option("max_iterations", int, 200_000, "iteration limit per minimization; default 200000", at_least(1)),
        Option("backend", str, "auto", "energy kernels: auto (default), numba or numpy", choices=BACKENDS),
    ),
    "fem": (
        Option("bending", str, "zero-spontaneous", "bending measure: zero-spontaneous (default) or classical",
               choices=BENDING_MODELS),
        Option("mapping", str, DEFAULT_MAPPING, f"discrete-to-continuum mapping: {', '.join(MAPPINGS)} "
               f"(default {DEFAULT_MAPPING}; docs/mapping.md)", choices=MAPPINGS),
        Option("n_el", int, 200, "P2 elements along the meridian, >= 8; default 200", at_least(8)),
        Option("grading", float, 3.0, "element density ratio bottom pole / far field, > 0; default 3",
               positive),
        Option("shear_penalty", float, 100.0, "transverse shear stiffness in units of Yh, > 0; default 100",
               positive),
        Option("adhesion", str, "smeared",
               "the wall smeared over the reference area (default) or bead-sampled: summed over the beads "
               "of the N-bead lattice resting on rest-on (docs/comparison.md)", choices=FEM_ADHESIONS),
        Option("rest_on", str, "", "bead-sampled adhesion only; default there five-fold. " + REST_ON_HELP,
               choices=("",) + REST_SITES),
        Option("bending_moduli", str, "uniform",
               "uniform (default) or lattice-local: the lattice's local bending moduli about rest-on "
               "(bead-sampled adhesion only)", choices=FEM_MODULI),
        Option("stretching_moduli", str, "uniform",
               "uniform (default) or lattice-local: the lattice's local membrane moduli about rest-on "
               "(bead-sampled adhesion only)", choices=FEM_MODULI),
        Option("ring_bonds", float, 2.0, "width of the rings over which the lattice-local moduli are averaged, "
               "in bond lengths, > 0; default 2", positive),
        Option("branch", str, "auto",
               "which equilibrium: flattened, buckled, or auto (default: the one Newton reaches from "
               "the sphere, else the flattened one reached by continuation)", choices=FEM_BRANCHES),
        Option("continue", str, "", "continue in cb, cs or eps from START towards END, e.g. cb:50:1",
               _continue_check),
        Option("arclength", bool, False, "pseudo-arclength continuation (passes folds)"),
        Option("max_steps", int, 400, "continuation step limit, >= 1; default 400", at_least(1)),
    ),
}

CONTINUATION_NAMES = {"cb": "Cb", "cs": "Cs", "eps": "eps"}


def parse_continuation(text: str, name: str = "continue") -> tuple[str, float, float]:
    """``PARAM:START:END`` with PARAM one of cb, cs, eps -> (record name, start, end)."""
    parts = text.split(":")
    if len(parts) != 3 or parts[0].strip().lower() not in CONTINUATION_NAMES:
        raise ParameterError(f"{name} must be PARAM:START:END with PARAM in cb, cs, eps; got {text!r}")
    pname = CONTINUATION_NAMES[parts[0].strip().lower()]
    try:
        a, b = float(parts[1]), float(parts[2])
    except ValueError:
        raise ParameterError(f"{name} START and END must be numbers, got {text!r}") from None
    positive(f"{name} {pname} START", a)
    positive(f"{name} {pname} END", b)
    if a == b:
        raise ParameterError(f"{name} START and END must differ, got {text!r}")
    return pname, a, b


def options_of(model: str) -> tuple[Option, ...]:
    """All options of ``model``: the common ones, then the model's own."""
    if model not in OPTIONS:
        raise ParameterError(f"model must be one of {', '.join(MODELS)}; got {model!r}")
    return COMMON + OPTIONS[model]


def _by_key(model: str) -> dict[str, Option]:
    return {o.key: o for o in options_of(model)}


# ------------------------------------------------------------------ the specification
class OptionsAsAttributes:
    """Mixin: the model options, stored as ``options`` (name, value) pairs so that the
    dataclass stays hashable, read as attributes (``spec.gtol``).

    The class states what it is in ``_described_as`` for the error of an unknown name.
    """

    _described_as = "specification"

    def __getattr__(self, name: str) -> Any:
        # only called for names that are not fields: the model options
        if name.startswith("__"):
            raise AttributeError(name)
        for k, v in object.__getattribute__(self, "options"):
            if k == name:
                return v
        raise AttributeError(f"{self._describe()} has no parameter {name!r}")

    def _describe(self) -> str:
        return self._described_as


@dataclass(frozen=True)
class RunSpec(OptionsAsAttributes):
    """A validated, immutable run specification.

    Attributes
    ----------
    model : {"discrete", "fem"}
    N : int
    Cs, Cb : float
        eps.
    L0 : float
        sigma.
    eps : float
        Depth scale of the wall potential.
    options : tuple of (name, value)
        The model's options (all of them, defaults filled in); also readable as
        attributes (``spec.method``) or by :meth:`get`.
    """

    model: str
    N: int
    Cs: float
    Cb: float
    L0: float = 0.1
    eps: float = 1.0
    options: tuple = ()

    def __post_init__(self) -> None:
        options_of(self.model)  # refuses an unknown model
        for o in COMMON:
            object.__setattr__(self, o.name, o.validate(getattr(self, o.name)))
        given = dict(self.options)
        check_keys(given, [o.name for o in OPTIONS[self.model]], where=f"{self.model} option")
        full = []
        for o in OPTIONS[self.model]:
            v = given.get(o.name, o.default)
            full.append((o.name, o.validate(v)))
        if self.model == "fem" and dict(full)["adhesion"] == "bead-sampled" and dict(full)["rest_on"] == "":
            # the lattice's image rests where the publication's shell does unless told otherwise
            full = [(k, "five-fold" if k == "rest_on" else v) for k, v in full]
        object.__setattr__(self, "options", tuple(full))
        if self.model == "fem":
            check_lattice_image(self.adhesion, self.rest_on, self.bending_moduli, self.stretching_moduli)
        if self.model == "discrete" and self.eps != 1.0:
            raise ParameterError(f"eps must be 1 for the discrete model (its 12-3 wall potential has depth 1); "
                                 f"got {self.eps!r}")

    def _describe(self) -> str:
        return f"{self.model} run specification"

    def get(self, name: str) -> Any:
        return getattr(self, name)

    # -------------------------------------------------------------- constructors
    @classmethod
    def make(cls, model: str, values: Mapping[str, Any] | None = None, *, where: str = "parameter",
             **kw: Any) -> "RunSpec":
        """Spec of ``model`` from typed values (Python or TOML), defaults for the rest.

        Keys are matched case-insensitively; unknown keys and missing required ones
        are refused naming the allowed keys.
        """
        merged = dict(values or {})
        merged.update(kw)
        return cls._build(model, _canonical(model, merged, where), where)

    @classmethod
    def from_toml(cls, model: str, path: str, overrides: Mapping[str, Any] | None = None,
                  section: str | None = None) -> "RunSpec":
        """Spec from a TOML file (keys at top level or under ``[section]``), then
        ``overrides`` (typed values, e.g. from the command line)."""
        data = read_toml_section(path, section)
        merged = _canonical(model, data, f"{section or model} config")
        merged.update(_canonical(model, dict(overrides or {}), "option"))
        return cls._build(model, merged, "config")

    @classmethod
    def _build(cls, model: str, values: dict[str, Any], where: str) -> "RunSpec":
        common_names = {o.name for o in COMMON}
        # validate the given values in declaration order first, so that a bad value is
        # named even when another parameter is missing
        checked = {o.name: o.validate(values[o.name]) for o in options_of(model) if o.name in values}
        for o in options_of(model):
            if o.required and o.name not in checked:
                raise ParameterError(f"{o.flag} is required (or give {o.key} in --config)")
        common = {o.name: checked.get(o.name, o.default) for o in COMMON}
        opts = tuple((k, v) for k, v in checked.items() if k not in common_names)
        return cls(model=model, options=opts, **common)

    def replace(self, **kw: Any) -> "RunSpec":
        """A copy with some parameters changed (validated again)."""
        d = self.as_dict()
        d.update(_canonical(self.model, kw, "parameter"))
        return RunSpec._build(self.model, d, "parameter")

    # -------------------------------------------------------------- views
    def as_dict(self) -> dict[str, Any]:
        """All parameters by canonical name (common first, then the options)."""
        d = {o.name: getattr(self, o.name) for o in COMMON}
        d.update(self.options)
        return d

    def record(self) -> dict[str, Any]:
        """The parameters as they appear in result.json (with ``model``)."""
        return {"model": self.model, **self.as_dict()}

    def to_toml(self, section: str | None = None, header: str = "") -> str:
        """TOML text that reproduces this spec when read by :meth:`from_toml`."""
        lines = [f"# {line}" for line in header.splitlines()] if header else []
        if section:
            lines.append(f"[{section}]")
        for o in options_of(self.model):
            lines.append(f"{o.key} = {toml_value(getattr(self, o.name))}")
        return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ helpers
def _canonical(model: str, values: Mapping[str, Any], where: str) -> dict[str, Any]:
    by_key = _by_key(model)
    out: dict[str, Any] = {}
    unknown = []
    for k, v in values.items():
        o = by_key.get(str(k).lower().replace("-", "_"))
        if o is None:
            unknown.append(str(k))
        else:
            out[o.name] = v
    if unknown:
        raise ParameterError(f"unknown {where} key(s) {', '.join(sorted(unknown))}; "
                             f"allowed keys: {', '.join(o.key for o in options_of(model))}")
    return out


def read_toml_section(path: str, section: str | None) -> dict[str, Any]:
    """Keys of a TOML file, under ``[section]`` when the file has that table."""
    data = load_toml(path)
    if section and isinstance(data.get(section), dict):
        data = data[section]
    return dict(data)


def toml_value(v: Any) -> str:
    """A TOML literal of a bool, int, float, str or list."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return json.dumps(str(v))


def add_arguments(parser, model: str, exclude: Iterable[str] = ()) -> None:
    """Add the long options of ``model``'s parameters to an argparse parser.

    Every option takes text (parsed and checked by the spec, so a bad value gets the
    same message as in a TOML file) and defaults to None (absent: config or default).
    Booleans are flags.
    """
    skip = set(exclude)
    for o in options_of(model):
        if o.name in skip:
            continue
        dest = "opt_" + o.name
        if o.kind is bool:
            parser.add_argument(o.flag, dest=dest, action="store_const", const=True, default=None, help=o.help)
        else:
            parser.add_argument(o.flag, dest=dest, default=None, metavar=o.key.upper(), help=o.help)


def cli_values(args: Any, model: str) -> dict[str, Any]:
    """The parameters given on the command line (parsed and checked), by canonical name."""
    out = {}
    for o in options_of(model):
        v = getattr(args, "opt_" + o.name, None)
        if v is not None:
            out[o.name] = o.parse(v)
    return out


def spec_from_args(args: Any, model: str, section: str | None = None,
                   extra: Mapping[str, Any] | None = None,
                   run_keys: Mapping[str, type] | None = None) -> tuple[RunSpec, dict[str, Any]]:
    """Spec of a subcommand: defaults < ``--config`` file < ``extra`` < flags.

    ``run_keys`` are further keys a config file may hold that are not part of the
    spec (e.g. ``out``), with their types; their values are returned separately (flags
    override them in the caller).
    """
    given = dict(extra or {})
    given.update(cli_values(args, model))
    run: dict[str, Any] = {}
    cfg = getattr(args, "config", None)
    if not cfg:
        return RunSpec.make(model, given, where="option"), run
    data = read_toml_section(cfg, section)
    for k, kind in (run_keys or {}).items():
        if k in data:
            v = data.pop(k)
            if not isinstance(v, kind) or isinstance(v, bool) and kind is not bool:
                raise ParameterError(f"{k} must be {kind.__name__}, got {v!r}")
            run[k] = v
    try:
        merged = _canonical(model, data, f"{section or model} config")
    except ParameterError as exc:
        if run_keys:
            raise ParameterError(f"{exc}, {', '.join(run_keys)}") from None
        raise
    merged.update(_canonical(model, given, "option"))
    return RunSpec._build(model, merged, "config"), run
