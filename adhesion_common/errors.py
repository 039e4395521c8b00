"""Error types. The CLI turns these into one-line messages without a traceback."""
from __future__ import annotations

import math
from typing import Any


class ShellAdhesionError(Exception):
    """Base class of every error the package raises on purpose."""


class ParameterError(ShellAdhesionError, ValueError):
    """A parameter is missing, of the wrong kind, or outside its allowed range.

    The message always names the parameter and the allowed range.
    """


class ConvergenceError(ShellAdhesionError, RuntimeError):
    """A solver did not reach its tolerance (Newton divergence, failed continuation step)."""


def check_positive_finite(name: str, value: Any) -> float:
    """Return ``value`` as float, or raise :class:`ParameterError` naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a finite number > 0, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def check_int_range(name: str, value: Any, lo: int, hi: int | None = None) -> int:
    """Return ``value`` as int in [lo, hi], or raise :class:`ParameterError`."""
    rng = f"[{lo}, {hi}]" if hi is not None else f">= {lo}"
    try:
        v = int(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be an integer {rng}, got {value!r}") from None
    if v != value and not (isinstance(value, str) and str(v) == value.strip()):
        raise ParameterError(f"{name} must be an integer {rng}, got {value!r}")
    if v < lo or (hi is not None and v > hi):
        raise ParameterError(f"{name} must be an integer {rng}, got {value!r}")
    return v
