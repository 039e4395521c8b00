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
