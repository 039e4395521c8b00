"""Rest sites: the rigid rotation that puts a site at the bottom, and where states rest."""
import json

import numpy as np
import pytest

from adhesion_common.errors import ParameterError
from adhesion_common.potential import Z_MIN
from discrete.energy import ElasticConstants, ShellEnergy
from discrete.mesh import geodesic_shell, initial_positions
from discrete.relax import relax, site_observables
from discrete.sites import REST_SITES, rest_site, rotation_to_bottom
from studies.cli.main import main


def _angle_to_five_fold(mesh, p):
    f = np.asarray(mesh.positions)[mesh.five_fold]
    c = (f @ p) / (np.linalg.norm(f, axis=1) * np.linalg.norm(p))
    return np.degrees(np.arccos(np.clip(c.max(), -1, 1)))


@pytest.mark.parametrize("N", [92, 272, 812])
@pytest.mark.parametrize("site", REST_SITES)
def test_rotation_is_rigid_and_puts_the_site_lowest_on_the_axis(N, site):
    mesh = geodesic_shell(N)
    x = initial_positions(mesh, rest_on=site)
    L = np.linalg.norm(x[mesh.edges[:, 1]] - x[mesh.edges[:, 0]], axis=1)
    assert np.allclose(L, mesh.rest_lengths, rtol=1e-12, atol=0)
    s = rest_site(mesh, site)
    p = s.point(x)
    assert np.hypot(p[0], p[1]) < 1e-12 * mesh.R
    z = x[:, 2]
    assert z.min() == pytest.approx(Z_MIN, abs=1e-13)
    corners = z[list(s.vertices)]
    # the site's corners are the lowest beads (a face lies flat: all three equally low)
    assert corners.max() == pytest.approx(z.min(), abs=1e-13)
    others = np.setdiff1d(np.arange(N), s.vertices)
    assert z[others].min() > z.min() + 1e-3 * mesh.L0
    # bending and stretching do not see a rigid rotation: only the wall energy changes
    e = ShellEnergy(mesh, ElasticConstants(300.0, 5.0), backend="numpy")
    ref = initial_positions(mesh)
    ts, tr = e.terms(x.ravel()), e.terms(ref.ravel())
    assert ts.E_s == pytest.approx(0.0, abs=1e-20) and tr.E_s == pytest.approx(0.0, abs=1e-20)
    assert ts.E_b == pytest.approx(tr.E_b, rel=1e-12)


@pytest.mark.parametrize("N", [92, 812])
def test_six_fold_and_face_sites_are_farthest_from_the_five_fold_vertices(N):
    mesh = geodesic_shell(N)
    ref = np.asarray(mesh.positions)
    valence = np.bincount(mesh.edges.ravel(), minlength=N)
    six = rest_site(mesh, "six-fold").vertices[0]
    assert valence[six] == 6
    angles = [_angle_to_five_fold(mesh, ref[i]) for i in range(N)]
    assert angles[six] == pytest.approx(max(angles), abs=1e-9)
    # an icosahedral face centre: 37.38 degrees from its nearest five-fold vertex
    assert angles[six] == pytest.approx(37.3774, abs=1e-3)
    face = rest_site(mesh, "face")
    cen = ref[np.asarray(mesh.faces)].mean(axis=1)
    fa = [_angle_to_five_fold(mesh, c) for c in cen]
    assert fa[face.face] == pytest.approx(max(fa), abs=1e-9)


def test_rotation_to_bottom_is_proper():
    rng = np.random.default_rng(3)
    for d in list(rng.standard_normal((5, 3))) + [np.array([0, 0, 1.0]), np.array([0, 0, -1.0])]:
        Q = rotation_to_bottom(d)
        assert np.allclose(Q @ Q.T, np.eye(3), atol=1e-14) and np.linalg.det(Q) == pytest.approx(1.0)
        assert np.allclose(Q @ (d / np.linalg.norm(d)), [0, 0, -1], atol=1e-14)


def test_bad_site_is_a_parameter_error():
    with pytest.raises(ParameterError, match="rest_on"):
        relax(N=92, Cs=150, Cb=2, rest_on="edge")


def test_pole_balanced_state_rests_on_its_site():
    mesh = geodesic_shell(92)
    for site in ("five-fold", "six-fold"):
        r = relax(N=92, Cs=40.0, Cb=2.0, rest_on=site)
        rec = r.as_dict()
        assert rec["converged"] and rec["rest_on"] == site
        assert rec["on_site"] and rec["contact_site"] == site and rec["contact_site_distance"] < 1e-3
        # the bottom pole is the site itself: H2 is its height above the contact plane
        z_site = rest_site(mesh, site).point(r.x)[2]
        assert rec["H2"] == pytest.approx(z_site - r.x[:, 2].min(), abs=1e-9)
        assert site_observables(r.x, mesh, 40.0, 2.0, site)["H"] == pytest.approx(rec["H"], abs=1e-12)


def test_rest_on_reaches_result_json(tmp_path):
    code = main(["relax", "--n", "92", "--cs", "150", "--cb", "9", "--rest-on", "six-fold", "--out", str(tmp_path),
                 "--no-render"])
    assert code == 0
    rec = json.loads((tmp_path / "result.json").read_text())
    assert rec["rest_on"] == "six-fold" and "rest_on = \"six-fold\"" in (tmp_path / "config.toml").read_text()
    # the resolved configuration reproduces the run
    code = main(["relax", "--config", str(tmp_path / "config.toml"), "--out", str(tmp_path / "again"), "--no-render"])
    assert code == 0
    again = json.loads((tmp_path / "again" / "result.json").read_text())
    assert again["rest_on"] == "six-fold" and again["E_tot"] == pytest.approx(rec["E_tot"], rel=1e-12)
