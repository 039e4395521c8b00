"""Python API of the continuum shell FEM (mirrors the ``fem`` and ``fem-cusp`` CLI).

A facade: the code lives in

* :mod:`fem_shell.solve` -- :func:`solve` one equilibrium from a run specification, on
  the requested branch, with fallbacks (continuation, height control) where Newton from
  the sphere fails; its record is the one both models write;
* :mod:`fem_shell.equilibrium` -- :func:`solve_equilibrium` one equilibrium (sphere start
  by default), :class:`Equilibrium`;
* :mod:`fem_shell.branches` -- :func:`solve_branch` a branch in C_b, C_s or eps
  (pseudo-arclength or natural), with observables, Morse index and located folds at
  every point;
* :mod:`fem_shell.height_control` -- :func:`reach_buckled` the way onto the buckled
  branch (pole-distance control at fixed constants, released where the reaction force
  vanishes) and :func:`pole_distance_sweep` the equilibria at prescribed pole distance
  with C_b free (the S-curve as a graph C_b(H));
* :mod:`fem_shell.bifurcation` -- :func:`fold_pair`, :func:`locate_cusp`,
  :func:`maxwell_cb`, :func:`fold_curve`: the two folds of the hysteresis loop, the cusp
  (critical point) in (C_s, C_b), and the equal-energy C_b;
* :mod:`fem_shell.plots` -- :func:`plot_fold_curve`.

Every equilibrium carries its residual norm, tolerance, ``converged`` flag and the
Newton stopping reason; non-convergence raises ConvergenceError.
"""
from __future__ import annotations

from .bifurcation import CuspResult, FoldPair, fold_curve, fold_pair, locate_cusp, maxwell_cb
from .branches import BRANCH_COLUMNS, BranchResult, solve_branch
from .equilibrium import Equilibrium, observe, solve_equilibrium, sphere_start
from .height_control import PoleSweep, force_problem, pole_distance_sweep, reach_buckled
from .plots import plot_fold_curve
from .shell_setup import ShellSetup
from .solve import FemResult, solve

__all__ = ["BRANCH_COLUMNS", "BranchResult", "CuspResult", "Equilibrium", "FemResult", "FoldPair", "PoleSweep", "ShellSetup",
           "fold_curve", "fold_pair", "force_problem", "locate_cusp", "maxwell_cb", "observe", "plot_fold_curve",
           "pole_distance_sweep", "reach_buckled", "solve", "solve_branch", "solve_equilibrium", "sphere_start"]
