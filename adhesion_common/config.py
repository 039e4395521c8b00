"""TOML parameter files with strict keys.

A parameter file is a flat TOML table (or a table under a named section) whose keys
must all be known to the command reading it; an unknown key is an error that names
the key and lists the allowed ones, so a typo never silently falls back to a default.
"""
from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Iterable

from .errors import ParameterError


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file, with a clear error for a missing or malformed file."""
    p = Path(path)
    if not p.is_file():
        raise ParameterError(f"config file not found: {p}")
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"config file {p} is not valid TOML: {exc}") from None


def check_keys(params: dict[str, Any], allowed: Iterable[str], where: str = "config") -> None:
    """Raise :class:`ParameterError` if ``params`` holds a key not in ``allowed``."""
    allowed = set(allowed)
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise ParameterError(
            f"unknown {where} key(s) {', '.join(unknown)}; allowed keys: {', '.join(sorted(allowed))}"
        )
