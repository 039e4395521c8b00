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
