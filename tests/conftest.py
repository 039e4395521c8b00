"""Shared fixtures: a few canonical small meshes and perturbed states used by all tests."""
from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
os.environ.setdefault("MPLBACKEND", "Agg")

from discrete.mesh import geodesic_shell, initial_positions  # noqa: E402


@pytest.fixture(scope="session", params=[32, 92, 272])
def small_mesh(request):
    return geodesic_shell(request.param)


@pytest.fixture(scope="session")
def mesh92():
    return geodesic_shell(92)


@pytest.fixture(scope="session")
def mesh812():
    return geodesic_shell(812)


def perturbed(mesh, amplitude=0.02, seed=0):
    """The sphere on the substrate with random displacements of ``amplitude`` * L0."""
    rng = np.random.default_rng(seed)
    return initial_positions(mesh) + amplitude * mesh.L0 * rng.standard_normal((mesh.N, 3))


def _assert_only_project_outputs(out) -> None:
    """Every entry a subcommand wrote into ``out`` is one that ``--overwrite`` removes,
    so that no file of an earlier run can survive beside a new one."""
    from pathlib import Path

    from studies.cli.outdir import project_outputs

    out = Path(out)
    unknown = sorted(p.name for p in set(out.iterdir()) - set(project_outputs(out)))
    assert not unknown, f"outputs that --overwrite would leave behind: {unknown}"


@pytest.fixture
def only_project_outputs():
    """:func:`_assert_only_project_outputs`, for tests of the subcommands' outputs."""
    return _assert_only_project_outputs


def band_to_dense(band: np.ndarray) -> np.ndarray:
    """The dense matrix of a symmetric band tangent stored as ``band[hb + i - j, j] = K[i, j]``
    (LAPACK's general band layout, which is scipy's DIA layout with offsets hb .. -hb)."""
    from scipy.sparse import dia_matrix

    hb = (band.shape[0] - 1) // 2
    n = band.shape[1]
    return dia_matrix((band, hb - np.arange(band.shape[0])), shape=(n, n)).toarray()


def assert_fem_derivatives(model, u: np.ndarray, c, h: float = 1e-6, rtol: float = 1e-7) -> None:
    """The FEM model's gradient and band tangent at ``u`` (boundary conditions off) equal
    central differences of its energy and gradient, and the tangent is symmetric."""
    a = model.assemble(u, c, 2, apply_bc=False)
    n = len(u)
    fd_g, fd_K = np.empty(n), np.empty((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        fd_g[i] = (model.energy(u + e, c) - model.energy(u - e, c)) / (2 * h)
        fd_K[:, i] = (model.assemble(u + e, c, 1, apply_bc=False).grad
                      - model.assemble(u - e, c, 1, apply_bc=False).grad) / (2 * h)
    K = band_to_dense(a.band)
    assert np.max(np.abs(fd_g - a.grad)) <= rtol * np.max(np.abs(a.grad))
    assert np.max(np.abs(fd_K - K)) <= rtol * np.max(np.abs(K))
    assert np.max(np.abs(K - K.T)) <= 1e-12 * np.max(np.abs(K))
