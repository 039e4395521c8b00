"""Conventions shared by the discrete and the continuum model.

Everything both models must agree on lives here exactly once: the 12-3 wall
potential, the mapping from discrete to continuum constants (docs/mapping.md), the
contact rule used by the observables, parameter validation and the error types.
"""
from .startup import defer_numpy_submodules

defer_numpy_submodules()  # before anything imports scipy: see adhesion_common.startup

from .errors import ParameterError, ConvergenceError, ShellAdhesionError
from .potential import wall_energy_per_bead, wall_force_per_bead, wall_curvature_per_bead, Z_MIN, WALL_PREFACTOR

__all__ = [
    "ParameterError",
    "ConvergenceError",
    "ShellAdhesionError",
    "wall_energy_per_bead",
    "wall_force_per_bead",
    "wall_curvature_per_bead",
    "Z_MIN",
    "WALL_PREFACTOR",
]
