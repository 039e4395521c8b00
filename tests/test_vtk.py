"""VTU round trips, restart validation and PVD collections (discrete.vtk)."""
from __future__ import annotations

import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from adhesion_common.errors import ParameterError
from discrete.energy import adhesion_energy, bending_energy, stretching_energy
from discrete.mesh import geodesic_shell, initial_positions
from discrete.vtk import (load_restart, read_field_data, read_shell_vtu, shell_fields, write_pvd,
                          write_shell_vtu)
from tests.conftest import perturbed


# ---------------------------------------------------------------- fields
def test_shell_fields_sum_to_energies(small_mesh):
    x = perturbed(small_mesh, amplitude=0.2, seed=3)
    pd, cd = shell_fields(x, small_mesh, Cb=2.5, Cs=150.0)
    Eb = bending_energy(x, small_mesh.faces, small_mesh.hinges, 2.5)
    assert cd["bending_energy"].shape == (small_mesh.n_faces,)
    assert cd["bending_energy"].sum() == pytest.approx(Eb, rel=1e-12)
    assert pd["bead_bending_energy"].sum() == pytest.approx(Eb, rel=1e-12)
    assert pd["adhesion_energy"].sum() == pytest.approx(adhesion_energy(x), rel=1e-12)
    Es = stretching_energy(x, small_mesh.edges, small_mesh.rest_lengths, 150.0)
    assert pd["bead_stretching_energy"].sum() == pytest.approx(Es, rel=1e-12)
    np.testing.assert_array_equal(pd["height"], x[:, 2])
    assert np.all(cd["bending_energy"] >= 0.0)


def test_shell_fields_locate_bending_energy(mesh812):
    """A crease raises the bending energy of exactly the triangles next to it."""
    x = initial_positions(mesh812)
    z0 = x[:, 2].min()
    xf = x.copy()
    xf[:, 2] = np.maximum(xf[:, 2], z0 + 0.3)            # flatten the bottom cap
    _, cd0 = shell_fields(x, mesh812, Cb=1.0)
    _, cd1 = shell_fields(xf, mesh812, Cb=1.0)
    fz = xf[mesh812.faces, 2]
    flat = np.all(np.isclose(fz, z0 + 0.3), axis=1)     # triangles in the flat disk
    h = mesh812.hinges
    inner_hinge = flat[h[:, 0]] & flat[h[:, 1]]
    n_inner = np.bincount(h[inner_hinge].ravel(), minlength=mesh812.n_faces)
    interior = n_inner == 3                               # all three neighbours flat too
    assert interior.sum() > 10
    assert cd1["bending_energy"][interior].max() < 1e-12  # coplanar neighbours: no bending
    rim = flat & ~interior                                # flat, but next to the crease
    assert cd1["bending_energy"][rim].min() > 2 * cd0["bending_energy"].max()
    assert cd1["bending_energy"].max() > 5 * cd0["bending_energy"].max()


# ---------------------------------------------------------------- round trip
def test_vtu_round_trip(tmp_path, small_mesh):
    x = perturbed(small_mesh, amplitude=0.5, seed=1)
    pd, cd = shell_fields(x, small_mesh, Cb=2.0)
    pd["vector"] = x - small_mesh.positions
    path = write_shell_vtu(tmp_path / "out" / "final.vtu", small_mesh, x, pd, cd,
                           field_data={"Cs": 150.0, "Cb": 2.0, "flags": np.array([1, 2, 3])},
                           metadata={"protocol": "pole-balanced", "init": "sphere"})
    assert path.is_file()
    assert not list(tmp_path.rglob("*.tmp"))             # written atomically
    points, faces, pd2, cd2 = read_shell_vtu(path)
    np.testing.assert_array_equal(points, x)             # binary float64: bit-exact
    np.testing.assert_array_equal(faces, small_mesh.faces)
    assert set(pd2) == set(pd) and set(cd2) == set(cd)
    for k in pd:
        np.testing.assert_array_equal(pd2[k], pd[k])
    for k in cd:
        np.testing.assert_array_equal(cd2[k], cd[k])
    fd = read_field_data(path)
    assert fd["N"] == small_mesh.N and fd["k"] == small_mesh.k and fd["L0"] == small_mesh.L0
    assert fd["Cs"] == 150.0 and fd["Cb"] == 2.0
    np.testing.assert_array_equal(fd["flags"], [1, 2, 3])
    assert fd["metadata"] == {"protocol": "pole-balanced", "init": "sphere"}


def test_vtu_field_data_is_valid_for_vtk(tmp_path, mesh92):
    """The hand-written FieldData block must be readable by VTK itself, not only meshio."""
    pv = pytest.importorskip("pyvista")
    x = initial_positions(mesh92)
    pd, cd = shell_fields(x, mesh92, Cb=1.0)
    path = write_shell_vtu(tmp_path / "a.vtu", mesh92, x, pd, cd, field_data={"Cs": 0.1 + 0.2})
    grid = pv.read(path)
    assert grid.n_points == 92 and grid.n_cells == mesh92.n_faces
    assert float(grid.field_data["Cs"][0]) == 0.1 + 0.2   # every digit survives
    np.testing.assert_array_equal(grid.point_data["height"], x[:, 2])
    np.testing.assert_array_equal(grid.cell_data["bending_energy"], cd["bending_energy"])


def test_write_accepts_plain_faces(tmp_path):
    x = np.array([[0.0, 0, 1], [1, 0, 1], [0, 1, 1], [0, 0, 2]])
    f = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    write_shell_vtu(tmp_path / "t.vtu", f, x, {"height": x[:, 2]}, {"bending_energy": np.zeros(4)})
    points, faces, pd, _ = read_shell_vtu(tmp_path / "t.vtu")
    np.testing.assert_array_equal(faces, f)
    np.testing.assert_array_equal(pd["height"], x[:, 2])


def test_write_rejects_mis_sized_data(tmp_path, mesh92):
    x = initial_positions(mesh92)
    with pytest.raises(ValueError, match="height"):
        write_shell_vtu(tmp_path / "b.vtu", mesh92, x, {"height": x[:10, 2]}, {})
    with pytest.raises(ValueError, match="bending_energy"):
        write_shell_vtu(tmp_path / "b.vtu", mesh92, x, {}, {"bending_energy": np.zeros(3)})
    assert not (tmp_path / "b.vtu").exists()


def test_read_refuses_non_triangle_files(tmp_path):
    pts = np.random.default_rng(0).random((4, 3))
    meshio.write(tmp_path / "lines.vtu", meshio.Mesh(pts, [("line", np.array([[0, 1], [2, 3]]))]))
    with pytest.raises(ParameterError, match="triangles"):
        read_shell_vtu(tmp_path / "lines.vtu")


# ---------------------------------------------------------------- restart
@pytest.fixture
def final812(tmp_path, mesh812):
    x = perturbed(mesh812, amplitude=0.3, seed=7)
    pd, cd = shell_fields(x, mesh812, Cb=2.0)
    return write_shell_vtu(tmp_path / "final.vtu", mesh812, x, pd, cd), x


def test_restart_reads_back(final812, mesh812):
    path, x = final812
    x2 = load_restart(path, mesh812)
    np.testing.assert_array_equal(x2, x)
    x2[0, 0] += 1.0                                       # a fresh, writable copy


def test_restart_wrong_N(tmp_path, mesh812):
    m272 = geodesic_shell(272)
    x = initial_positions(m272)
    pd, cd = shell_fields(x, m272, Cb=1.0)
    path = write_shell_vtu(tmp_path / "final.vtu", m272, x, pd, cd)
    with pytest.raises(ParameterError, match="has 272 points but N = 812") as err:
        load_restart(path, mesh812)
    assert "\n" not in str(err.value)                     # the CLI prints one line


def test_restart_permuted_connectivity(tmp_path, final812, mesh812):
    _, x = final812
    # same points, same triangles, different order of the triangle list
    faces = np.array(mesh812.faces)[np.random.default_rng(0).permutation(mesh812.n_faces)]
    p = write_shell_vtu(tmp_path / "perm.vtu", faces, x, {}, {})
    with pytest.raises(ParameterError, match="connectivity differs"):
        load_restart(p, mesh812)
    # two beads relabelled: every count matches but bead i is no longer bead i
    faces = np.array(mesh812.faces)
    a, b = faces == 5, faces == 6
    faces[a], faces[b] = 6, 5
    p = write_shell_vtu(tmp_path / "relabel.vtu", faces, x, {}, {})
    with pytest.raises(ParameterError, match="connectivity differs"):
        load_restart(p, mesh812)


def test_restart_missing_and_broken_files(tmp_path, mesh812):
    with pytest.raises(ParameterError, match="init file not found: .*nowhere.vtu"):
        load_restart(tmp_path / "nowhere.vtu", mesh812)
    bad = tmp_path / "bad.vtu"
    bad.write_text("this is not a VTU file")
    with pytest.raises(ParameterError, match="not a readable VTU file"):
        load_restart(bad, mesh812)


def test_restart_other_L0_and_bad_positions(tmp_path, mesh812):
    m = geodesic_shell(812, 0.2)
    x = initial_positions(m)
    p = write_shell_vtu(tmp_path / "l0.vtu", m, x, {}, {})
    with pytest.raises(ParameterError, match="L0 = 0.2 but this run has L0 = 0.1"):
        load_restart(p, mesh812)
    x = initial_positions(mesh812)
    x[3, 2] = -0.1
    p = write_shell_vtu(tmp_path / "below.vtu", mesh812, x, {}, {})
    with pytest.raises(ParameterError, match="z <= 0"):
        load_restart(p, mesh812)
    x[3, 2] = np.nan
    p = write_shell_vtu(tmp_path / "nan.vtu", mesh812, x, {}, {})
    with pytest.raises(ParameterError, match="non-finite"):
        load_restart(p, mesh812)


# ---------------------------------------------------------------- PVD
def test_pvd_lists_files(tmp_path, mesh92):
    x = initial_positions(mesh92)
    names = []
    for i, cb in enumerate([0.5, 1.0, 2.0]):
        name = f"states/cb_{i}.vtu"
        write_shell_vtu(tmp_path / name, mesh92, x * (1 + 0.01 * i), {"height": x[:, 2]}, {})
        names.append(name)
    entries = [(0.5, names[0]), {"time": 1.0, "file": tmp_path / names[1], "name": "Cb=1"},
               (2.0, tmp_path / names[2])]
    path = write_pvd(tmp_path / "sweep.pvd", entries)
    root = ET.parse(path).getroot()                       # valid XML
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    ds = root.find("Collection").findall("DataSet")
    assert [d.get("file") for d in ds] == names           # absolute paths stored relative
    assert [float(d.get("timestep")) for d in ds] == [0.5, 1.0, 2.0]
    assert ds[1].get("name") == "Cb=1"
    for d in ds:
        assert (tmp_path / d.get("file")).is_file()


def test_pvd_is_readable_by_vtk(tmp_path, mesh92):
    pv = pytest.importorskip("pyvista")
    x = initial_positions(mesh92)
    for i in range(2):
        write_shell_vtu(tmp_path / f"s{i}.vtu", mesh92, x + i, {"height": x[:, 2] + i}, {})
    path = write_pvd(tmp_path / "c.pvd", [(0.0, "s0.vtu"), (1.0, "s1.vtu")])
    reader = pv.get_reader(str(path))
    assert list(reader.time_values) == [0.0, 1.0]
    reader.set_active_time_value(1.0)
    block = reader.read()[0]
    np.testing.assert_allclose(block.points, x + 1)


def _signed_volume(points, cells) -> float:
    """Volume enclosed by a closed surface (triangles and quads), > 0 for outward normals."""
    tris = []
    for c in cells:
        d = np.asarray(c.data)
        tris += [d] if c.type == "triangle" else [d[:, [0, 1, 2]], d[:, [0, 2, 3]]]
    t = np.vstack(tris)
    a, b, c = points[t[:, 0]], points[t[:, 1]], points[t[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def test_fem_and_discrete_states_open_in_one_scene(tmp_path):
    """A FEM state, revolved to a 3-D surface and written as VTU, and the discrete state
    of the same (N, C_s, C_b) share units (sigma), the substrate plane z = 0, the axis
    (z through x = y = 0) and the orientation (outward normals): opened side by side in
    ParaView they coincide to within the models' difference."""
    import meshio

    from discrete.relax import relax, write_outputs
    from fem_shell import api
    from fem_shell.shell_setup import ShellSetup
    from fem_shell.vtk import write_vtu

    S = ShellSetup(N=92, Cs=150.0, Cb=9.0, n_el=40)
    eq = api.solve_equilibrium(S)
    assert eq.converged
    fem_path = write_vtu(tmp_path / "fem.vtu", S.meridian(), eq.u, n_phi=24)
    res = relax(N=92, Cs=150.0, Cb=9.0)
    write_outputs(res, tmp_path / "discrete", render=False)
    fem = meshio.read(fem_path)
    dis = meshio.read(tmp_path / "discrete" / "final.vtu")
    # round trip: what was written is what is read
    again = meshio.read(write_vtu(tmp_path / "fem2.vtu", S.meridian(), eq.u, n_phi=24))
    assert np.array_equal(again.points, fem.points) and np.allclose(again.point_data["height"], fem.points[:, 2])
    for m in (fem, dis):
        P = m.points
        assert P.shape[1] == 3 and np.all(P[:, 2] > 0)                  # above the substrate
        assert np.abs(P[:, :2].mean(axis=0)).max() < 1e-6 * S.R         # on the z axis
        assert _signed_volume(P, m.cells) > 0                            # outward normals
        assert "height" in m.point_data
    # the same shell: radius, resting height and top height agree to a few per cent of R
    zf, zd = fem.points[:, 2], dis.points[:, 2]
    assert abs(zf.min() - zd.min()) < 0.05 * S.R
    assert abs(zf.max() - zd.max()) < 0.1 * S.R
    rf = np.hypot(fem.points[:, 0], fem.points[:, 1]).max()
    rd = np.hypot(dis.points[:, 0], dis.points[:, 1]).max()
    assert rf == pytest.approx(rd, rel=0.05) and S.R == pytest.approx(res.mesh.R, rel=1e-12)
