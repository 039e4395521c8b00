"""The record of one equilibrium, the same for both models.

A single solve of either model writes ``result.json`` with :data:`RECORD_KEYS`
(always present, in this order) followed by the model's own extras. Sweeps store the
same records, one JSON line each, and their ``table.csv`` has :data:`TABLE_COLUMNS`.
Undefined values are ``null`` in JSON and an empty cell in CSV for both models (a
non-finite float is undefined).

Keys (units: lengths sigma, energies eps):

* run: ``model`` ("discrete" | "fem"), ``N``, ``R``, ``L0``, ``Cs``, ``Cb``, ``eps``;
* state: ``E_s``, ``E_b``, ``W``, ``E_tot``, ``Gamma1``, ``Delta``, ``S`` (docs/observables.md
  inertia tensor), ``H1``, ``H2``, ``H``, ``r``, ``d``, ``w``, ``regime``,
  ``polygon_order``, ``branch`` ("flattened" | "buckled": whether the bottom pole has
  left the contact plane, the regime's inversion test);
* solve: ``converged``, ``stop_reason`` (one of :data:`STOP_REASONS`), ``grad_norm``
  (final max |dE/dx| of the discrete minimizer, eps/sigma; Euclidean norm of the FEM
  residual, eps/sigma), ``stable``, ``min_eigenvalue`` (lowest eigenvalue of the
  Hessian or FEM tangent), ``morse_index`` (its number of negative eigenvalues),
  ``self_intersecting``, ``min_height``, ``wall_seconds``.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, Iterable, Mapping

#: keys every result.json holds, in this order
RECORD_KEYS: tuple[str, ...] = (
    "model", "N", "R", "L0", "Cs", "Cb", "eps",
    "E_s", "E_b", "W", "E_tot", "Gamma1", "Delta", "S", "H1", "H2", "H", "r", "d", "w",
    "regime", "polygon_order", "branch",
    "converged", "stop_reason", "grad_norm", "stable", "min_eigenvalue", "morse_index",
    "self_intersecting", "min_height", "wall_seconds",
)

#: why a solve stopped, for both models
STOP_REASONS: dict[str, str] = {
    # converged
    "gtol": "converged: max |dE/dx| <= gtol (discrete minimizers)",
    "residual_tol": "converged: residual norm <= rtol x scale (FEM Newton)",
    "roundoff_floor": "converged: residual norm at the round-off floor with a negligible Newton step (FEM)",
    # not converged
    "max_iterations": "iteration limit reached",
    "line_search_failure": "the line search found no acceptable step",
    "non_finite": "energy, gradient, residual or step became non-finite",
    "bead_below_wall": "a point reached z <= 0 (inside the wall)",
    "singular_system": "singular tangent or bordered system (FEM)",
    "stagnation": "steps stopped reducing the residual (FEM Newton)",
    "detached": "the shell left the substrate (lowest point far above the wall minimum)",
    "no_state": "no equilibrium of the requested branch was found (FEM: continuation and height "
                "control failed)",
}
CONVERGED_REASONS = ("gtol", "residual_tol", "roundoff_floor")

#: columns of a sweep's table.csv (both models); extras missing from a record stay empty
TABLE_COLUMNS: tuple[str, ...] = ("id", "N", "Cs", "Cb") + tuple(
    k for k in RECORD_KEYS if k not in ("N", "Cs", "Cb")) + (
    "sweep_init", "rest_on", "contact_site", "n_contact", "contact_ring_width", "protocol", "method", "bending", "iterations",
)


def check_stop_reason(reason: str) -> str:
    if reason not in STOP_REASONS:
        raise ValueError(f"stop_reason {reason!r} is not one of {', '.join(STOP_REASONS)}")
    return reason


def plain(obj: Any) -> Any:
    """JSON-ready copy: numpy scalars and arrays to Python, non-finite floats to None."""
    if isinstance(obj, Mapping):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):
        return plain(obj.tolist())
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if hasattr(obj, "item"):  # numpy scalar
        return plain(obj.item())
    return obj


def make_record(values: Mapping[str, Any], extras: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The record: :data:`RECORD_KEYS` in order (each must be given, None if undefined),
    then ``extras``; plain data throughout.

    Raises
    ------
    KeyError
        If a contract key is missing (the contract is a promise; fail loudly).
    """
    missing = [k for k in RECORD_KEYS if k not in values]
    if missing:
        raise KeyError(f"result record misses contract keys {missing}")
    check_stop_reason(values["stop_reason"])
    rec = {k: values[k] for k in RECORD_KEYS}
    for k, v in (extras or {}).items():
        if k not in rec:
            rec[k] = v
    for k, v in values.items():
        if k not in rec:
            rec[k] = v
    return plain(rec)


def write_result_json(path: str | Path, record: Mapping[str, Any]) -> Path:
    """Write ``result.json`` (strict JSON: no NaN)."""
    path = Path(path)
    path.write_text(json.dumps(plain(record), indent=2, allow_nan=False) + "\n")
    return path


def csv_cell(v: Any) -> str:
    """A CSV cell: empty for undefined, 1/0 for booleans, 12 significant digits."""
    v = plain(v)
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.12g}"
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return str(v)


def table_row(record: Mapping[str, Any], columns: Iterable[str] = TABLE_COLUMNS) -> list[str]:
    """One table row of a record."""
    return [csv_cell(record.get(c)) for c in columns]


def write_table(path: str | Path, records: Iterable[Mapping[str, Any]],
                columns: Iterable[str] = TABLE_COLUMNS) -> Path:
    """A tidy CSV of records, one row each, with the given columns."""
    columns = tuple(columns)
    path = Path(path)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in records:
            w.writerow(table_row(r, columns))
    return path
