"""Axisymmetric, geometrically nonlinear continuum shell FEM with adhesion (issue 3).

Modules: :mod:`~fem_shell.meridian` (P2 mesh on scikit-fem, band layout),
:mod:`~fem_shell.energy` (Reissner energy, both bending models, hand-derived tangent),
:mod:`~fem_shell.newton` (Newton, band solves, Morse index), :mod:`~fem_shell.continuation`
(natural and pseudo-arclength continuation, folds), :mod:`~fem_shell.observables`
(SPEC 1.4 on the meridian), :mod:`~fem_shell.api` (branches, buckled branch, folds, cusp,
Maxwell), :mod:`~fem_shell.output` and :mod:`~fem_shell.vtk` (files).  See docs/fem.md.
"""
