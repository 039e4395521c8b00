"""Geodesic mesh: counts, valences, Euler, orientation, bond lengths, invalid N."""
import numpy as np
import pytest

from adhesion_common.errors import ParameterError
from adhesion_common.potential import Z_MIN
from discrete.mesh import geodesic_radius, geodesic_shell, initial_positions, level_of_bead_number


@pytest.mark.parametrize("k", range(1, 8))
def test_counts_euler_valence(k):
    N = 10 * 3**k + 2
    m = geodesic_shell(N)
    F, E = len(m.faces), len(m.edges)
    assert (F, E) == (2 * N - 4, 3 * N - 6)
    assert N - E + F == 2
    valence = np.bincount(m.edges.ravel(), minlength=N)
    assert np.sum(valence == 5) == 12 and np.all((valence == 5) | (valence == 6))
    assert m.k == k and level_of_bead_number(N) == k
    # every edge is shared by exactly two faces, with opposite orientation
    he = np.concatenate([m.faces[:, [0, 1]], m.faces[:, [1, 2]], m.faces[:, [2, 0]]])
    assert len({tuple(e) for e in he.tolist()}) == 3 * F
    assert {tuple(e) for e in he.tolist()} == {(b, a) for a, b in he.tolist()}


@pytest.mark.parametrize("N", [32, 92, 812, 2432])
def test_mean_bond_length_radius_and_sphere(N):
    m = geodesic_shell(N, L0=0.1)
    assert np.mean(m.rest_lengths) == pytest.approx(0.1, rel=1e-12)
    r = np.linalg.norm(m.positions, axis=1)
    assert np.allclose(r, m.R, rtol=1e-12)
    assert geodesic_radius(N, 0.1) == pytest.approx(m.R, rel=1e-12)
    # area relation of a triangular lattice: 4 pi R^2 ~ N * sqrt(3)/2 L0^2 (better for large N)
    assert 4 * np.pi * m.R**2 == pytest.approx(N * np.sqrt(3) / 2 * 0.01, rel=0.1)
    m2 = geodesic_shell(N, L0=0.2)
    assert m2.R == pytest.approx(2 * m.R, rel=1e-12)


def test_outward_orientation(small_mesh):
    m = small_mesh
    x = m.positions
    a = np.cross(x[m.faces[:, 1]] - x[m.faces[:, 0]], x[m.faces[:, 2]] - x[m.faces[:, 0]])
    assert np.all(np.einsum("ij,ij->i", a, x[m.faces].mean(axis=1)) > 0)
    # divergence theorem: the enclosed volume from outward faces is positive and near 4/3 pi R^3
    vol = np.einsum("ij,ij->i", x[m.faces[:, 0]], np.cross(x[m.faces[:, 1]], x[m.faces[:, 2]])).sum() / 6
    assert 0.8 * 4 / 3 * np.pi * m.R**3 < vol < 4 / 3 * np.pi * m.R**3


def test_hinges_share_their_edge(small_mesh):
    m = small_mesh
    for (fa, fb), (a, b, c, d) in zip(m.hinges, m.hinge_vertices):
        assert {a, b, c} == set(m.faces[fa]) and {a, b, d} == set(m.faces[fb])
        assert c != d


def test_initial_state_on_five_fold_pole(small_mesh):
    m = small_mesh
    x = initial_positions(m)
    assert 0 in m.five_fold
    assert np.argmin(x[:, 2]) == 0
    assert x[0, 2] == pytest.approx(Z_MIN, abs=1e-14)
    assert np.allclose(x[0, :2], 0.0, atol=1e-14)
    assert np.min(x[1:, 2]) > x[0, 2]


@pytest.mark.parametrize("bad", [100, 0, 33, -812, 2.5, "abc", 10 * 3**12 + 2])
def test_invalid_N_lists_nearest(bad):
    with pytest.raises(ParameterError) as err:
        geodesic_shell(bad)
    assert "10*3^k+2" in str(err.value)


def test_invalid_N_message_names_neighbours():
    with pytest.raises(ParameterError, match="nearest valid: 92, 272"):
        geodesic_shell(100)


@pytest.mark.parametrize("L0", [0.0, -0.1, float("nan"), float("inf")])
def test_invalid_L0(L0):
    with pytest.raises(ParameterError, match="L0"):
        geodesic_shell(92, L0)


@pytest.mark.parametrize("N", [32, 92, 272, 812, 2432, 7292])
def test_shared_radius_table_matches_the_mesh(N):
    # R = L0 / UNIT_MEAN_BOND[k] (adhesion_common.geodesic): the built mesh then has mean bond L0
    m = geodesic_shell(N, 0.37)
    assert m.R == geodesic_radius(N, 0.37)
    assert float(m.rest_lengths.mean()) == pytest.approx(0.37, rel=1e-13)


def test_fem_models_the_same_sphere_and_refuses_N_in_the_same_words():
    from fem_shell.shell_setup import ShellSetup

    assert ShellSetup(N=812, L0=0.1).R == geodesic_shell(812, 0.1).R
    with pytest.raises(ParameterError) as discrete_err:
        geodesic_shell(100)
    with pytest.raises(ParameterError) as fem_err:
        ShellSetup(N=100)
    assert str(fem_err.value) == str(discrete_err.value)
    assert "10*3^k+2 with k = 1..9" in str(fem_err.value) and "nearest valid: 92, 272" in str(fem_err.value)
