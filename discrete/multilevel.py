"""A multilevel start on the sqrt(3) hierarchy of geodesic meshes.

Level k + 1 of :func:`discrete.mesh.geodesic_shell` keeps the N_k beads of level k (same
numbering) and adds one bead per face of level k, at the face's centroid pushed out to
the sphere (numbered ``N_k + face``). At fixed radius R (the continuum-limit series of
:func:`studies.continuum_limit.rescaled_spec`) a state of level k is therefore a coarse
image of the state of level k + 1: :func:`prolong` places the new beads on the deformed
coarse faces, each where it sat relative to its face in the reference sphere (the offset
of the bead from the face's centroid, in the face's own frame -- edge, in-plane normal to
the edge, face normal -- and in units of the face's size, the square root of its area).
A similarity (rigid motion and uniform scaling) of the reference sphere is prolonged
exactly.

Solving the coarse shell, prolonging and refining on the fine mesh starts the fine
minimization close to a minimum, where the Hessian-preconditioned minimizers take
Newton-like steps; the coarse solve costs a third of the unknowns. Which minimum is
reached is a property of the path, as from the sphere (docs/performance.md), so a
multilevel state must be compared with the one from the sphere before it replaces it.
"""
from __future__ import annotations

import numpy as np

from adhesion_common.errors import ParameterError

from .mesh import ShellMesh


def _face_frames(X: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, ...]:
    a, b, c = X[faces[:, 0]], X[faces[:, 1]], X[faces[:, 2]]
    e1 = b - a
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    n = np.cross(b - a, c - a)
    area2 = np.linalg.norm(n, axis=1)
    n /= area2[:, None]
    e2 = np.cross(n, e1)
    return (a + b + c) / 3.0, e1, e2, n, np.sqrt(area2)


def prolong(x_coarse: np.ndarray, coarse: ShellMesh, fine: ShellMesh) -> np.ndarray:
    """Positions on ``fine`` (level k + 1, same R) from positions on ``coarse`` (level k).

    Parameters
    ----------
    x_coarse : (N_k, 3) array
        Positions of the coarse beads (sigma).
    coarse, fine : ShellMesh
        Consecutive levels of the hierarchy with the same reference radius.

    Returns
    -------
    (N_{k+1}, 3) array
        The coarse beads unchanged, then one bead per coarse face (sigma).
    """
    if fine.k != coarse.k + 1 or not np.isclose(fine.R, coarse.R, rtol=1e-12, atol=0.0):
        raise ParameterError(f"prolong needs consecutive levels of one radius: got N = {coarse.N} (R = "
                             f"{coarse.R:.6g}) -> N = {fine.N} (R = {fine.R:.6g}); use L0 of "
                             "studies.continuum_limit.rescaled_spec")
    x = np.asarray(x_coarse, dtype=float).reshape(-1, 3)
    if x.shape[0] != coarse.N:
        raise ParameterError(f"x_coarse must have {coarse.N} beads, got {x.shape[0]}")
    F = np.asarray(coarse.faces)
    cr, e1r, e2r, nr, hr = _face_frames(np.asarray(coarse.positions), F)
    d = (np.asarray(fine.positions)[coarse.N:] - cr) / hr[:, None]
    u, v, w = (d * e1r).sum(axis=1), (d * e2r).sum(axis=1), (d * nr).sum(axis=1)
    c, e1, e2, n, h = _face_frames(x, F)
    new = c + h[:, None] * (u[:, None] * e1 + v[:, None] * e2 + w[:, None] * n)
    return np.vstack([x, new])


def multilevel_minimize(energies: list, x0: np.ndarray, method: str = "lbfgs-polish", gtol: float = 1e-7,
                        max_iterations: int = 200_000) -> tuple[object, list[dict]]:
    """Minimize on each level of ``energies`` (consecutive levels of one R, coarse first),
    starting each level from the prolonged state of the one before.

    Parameters
    ----------
    energies : list of ShellEnergy
        One energy per level (``energy.mesh`` its mesh), coarse to fine.
    x0 : (N_0, 3) array
        Start on the coarsest level (sigma), e.g. its sphere.
    method, gtol, max_iterations
        As :func:`discrete.minimize.minimize`, at every level.

    Returns
    -------
    result : MinimizeResult
        The finest level's minimization (its ``seconds`` that level's only).
    levels : list of dict
        Per level: N, converged, reason, iterations, grad_max, E_tot, seconds. A coarse
        level that does not converge is still prolonged (its record says so); the result
        is always the finest level's, with its own convergence flag.
    """
    from .minimize import minimize

    if not energies:
        raise ParameterError("multilevel_minimize needs at least one level")
    x = np.asarray(x0, dtype=float).reshape(-1, 3)
    levels: list[dict] = []
    res = None
    for i, e in enumerate(energies):
        if i:
            x = prolong(x, energies[i - 1].mesh, e.mesh)
        res = minimize(e, x, method=method, gtol=gtol, max_iterations=max_iterations)
        levels.append(dict(N=int(e.mesh.N), converged=bool(res.converged), reason=res.reason,
                           iterations=int(res.iterations), grad_max=float(res.grad_max), E_tot=float(res.energy),
                           seconds=float(res.seconds)))
        x = res.x
    return res, levels
