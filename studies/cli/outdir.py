"""The output directory of a subcommand: checked before any computation, never mixed.

:func:`prepare_out` runs after the input has been validated and before the solver
starts. It refuses (:class:`ParameterError`, exit 2, one line)

* a path that is a file, or that cannot be created (a parent is a file or not
  writable), or an existing directory that is not writable;
* a directory that already holds outputs of a run (any of :data:`PROJECT_OUTPUTS`),
  unless ``--overwrite`` is given: then those outputs are removed first, so that no file
  of the earlier run (a views.png after ``--no-render``, ``vtu/point_*.vtu`` of a longer
  branch) is left beside the new ones. Files the project does not write are kept.

A sweep directory is the exception: a sweep resumes in its own directory (same
``sweep.json``); ``resume=True`` accepts a directory whose outputs are a sweep's.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from adhesion_common.errors import ParameterError

#: what the project writes into an output directory (glob patterns; directories too)
PROJECT_OUTPUTS = (
    "result.json", "config.toml", "run.json", "cusp.json", "sweep.json", "results.jsonl",
    "table.csv", "branch.csv", "meridian_profile.csv", "meridian_profiles.csv",
    "*.vtu", "*.pvd", "*.png", "vtu", "points", "modes", "fourier.json",
)
#: the outputs of a sweep, which a sweep of the same specification resumes
SWEEP_OUTPUTS = ("sweep.json", "results.jsonl", "table.csv", "sweep.png", "points", "*.pvd")


def project_outputs(out: Path) -> list[Path]:
    """The entries of ``out`` that the project writes (sorted)."""
    found: set[Path] = set()
    for pat in PROJECT_OUTPUTS:
        found.update(out.glob(pat))
    return sorted(found)


def _creatable(path: Path) -> None:
    parent = path.parent
    while not parent.exists():
        if parent == parent.parent:
            break
        parent = parent.parent
    if not parent.is_dir():
        raise ParameterError(f"--out {path} cannot be created: {parent} is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ParameterError(f"--out {path} cannot be created: {parent} is not writable")


def check_writable(out: str | Path) -> Path:
    """Refuse an ``out`` that is empty, a file, not writable, or cannot be created.

    The whole check of the studies that resume in their own directory (``reproduce``,
    ``compare``, ``bench``): a rerun there reuses every finished point by design.
    """
    text = str(out)
    if not text.strip():
        raise ParameterError("--out must be a directory path, got an empty value")
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ParameterError(f"--out {path} is a file, not a directory")
    if not path.exists():
        _creatable(path)
    elif not os.access(path, os.W_OK | os.X_OK):
        raise ParameterError(f"--out {path} is not writable")
    return path


def prepare_out(out: str | Path, overwrite: bool = False, resume: bool = False) -> Path:
    """Check (and with ``overwrite`` clean) the output directory ``out``; see the module
    docstring. The directory itself is created by the writers."""
    path = check_writable(out)
    if not path.exists():
        return path
    old = project_outputs(path)
    if not old:
        return path
    if overwrite:
        for p in old:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
        return path
    if resume and (path / "sweep.json").exists():
        sweep = set()
        for pat in SWEEP_OUTPUTS:
            sweep.update(path.glob(pat))
        if set(old) <= sweep:
            return path  # the sweep itself checks that it is the same specification
    names = ", ".join(p.name for p in old[:4]) + (", ..." if len(old) > 4 else "")
    raise ParameterError(f"--out {path} holds the outputs of another run ({names}); give --overwrite to "
                         "replace them, or another --out")
