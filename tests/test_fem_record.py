"""The FEM speaks the shared vocabulary: record keys, shape measures, regime, branch choice."""
import json

import numpy as np
import pytest

from adhesion_common.errors import ConvergenceError
from adhesion_common.record import RECORD_KEYS, STOP_REASONS
from adhesion_common.spec import RunSpec
from fem_shell.meridian import Meridian
from fem_shell.observables import bottom_curvature, shape
from studies.cli.main import main


def _spheroid(m: Meridian, a: float, c: float, z0: float = 1.0) -> np.ndarray:
    """The reference sphere stretched by a horizontally and c vertically (material map)."""
    v = m.reference_state(z0).reshape(-1, 3).copy()
    v[:, 0] *= a
    v[:, 1] = z0 + c * (v[:, 1] - z0)
    return v.ravel()


def test_sphere_is_isotropic_and_curved_as_a_sphere():
    m = Meridian(2.5, 60, 3.0)
    sh = shape(m, m.reference_state(1.0))
    assert sh["Delta"] == pytest.approx(0.0, abs=1e-12)
    assert sh["Gamma1"] == pytest.approx(1.0, abs=1e-6)
    assert abs(sh["S"]) < 1e-12
    assert bottom_curvature(m, m.reference_state(1.0)) == pytest.approx(1 / 2.5, rel=1e-2)


@pytest.mark.parametrize("a, c", [(1.1, 0.7), (0.9, 1.3)])
def test_spheroid_shape_matches_the_discrete_formula(a, c):
    """The area-weighted continuum tensor equals the bead tensor of a fine triangulated
    spheroid (beads: the geodesic sphere mapped the same way)."""
    from discrete.geometry import asphericities
    from discrete.mesh import geodesic_shell

    m = Meridian(2.5, 80, 3.0)
    fem = shape(m, _spheroid(m, a, c))
    x = np.array(geodesic_shell(2432).positions)
    x[:, :2] *= a
    x[:, 2] *= c
    g, d, S = asphericities(x)
    assert fem["Gamma1"] == pytest.approx(g, rel=1e-4)
    assert fem["Delta"] == pytest.approx(d, rel=1e-4)
    assert fem["S"] == pytest.approx(S, rel=1e-3)
    assert (fem["S"] < 0) == (c < a)  # oblate: S < 0, prolate: S > 0


@pytest.fixture(scope="module")
def both_records(tmp_path_factory):
    d = tmp_path_factory.mktemp("records")
    assert main(["relax", "--n", "92", "--cs", "900", "--cb", "40", "--out", str(d / "discrete"),
                 "--no-render"]) == 0
    assert main(["fem", "--n", "812", "--cs", "900", "--cb", "40", "--n-el", "40", "--out", str(d / "fem")]) == 0
    return (json.loads((d / "discrete" / "result.json").read_text()),
            json.loads((d / "fem" / "result.json").read_text()), d)


def test_both_models_write_the_same_record_keys(both_records):
    disc, fem, _ = both_records
    n = len(RECORD_KEYS)
    assert tuple(disc)[:n] == tuple(fem)[:n] == RECORD_KEYS
    assert disc["model"] == "discrete" and fem["model"] == "fem"
    for rec in (disc, fem):
        assert rec["stop_reason"] in STOP_REASONS and rec["converged"] is True
        assert rec["branch"] in ("flattened", "buckled")
        assert rec["E_tot"] == pytest.approx(rec["E_s"] + rec["E_b"] + rec["W"], rel=1e-9)
        assert rec["H"] == pytest.approx(rec["H1"] + rec["H2"], rel=1e-9, abs=1e-12)
        assert isinstance(rec["stable"], bool) and isinstance(rec["morse_index"], int)
        # undefined is null: a flattened state has no ring radius or strip width
        assert rec["r"] is None and rec["w"] is None and rec["d"] > 0
    # the discrete observables' details reach the record
    assert {"contact_ring_width", "contact_area", "n_contact"} <= set(disc)
    assert {"contact_ring_width", "bending", "mapping", "route"} <= set(fem)


def test_fem_config_reproduces_the_run(both_records, tmp_path):
    _, fem, d = both_records
    assert main(["fem", "--config", str(d / "fem" / "config.toml"), "--out", str(tmp_path)]) == 0
    again = json.loads((tmp_path / "result.json").read_text())
    assert again["E_tot"] == pytest.approx(fem["E_tot"], rel=1e-10)
    assert again["n_el"] == 40


def test_continuation_fallback_reaches_the_state_newton_reaches(monkeypatch):
    """Where Newton from the sphere fails the solve continues in C_b from a stiff shell;
    both routes give the same equilibrium (checked where both work)."""
    from fem_shell import solve as fs

    spec = RunSpec.make("fem", N=812, Cs=150, Cb=2, n_el=60)
    direct = fs.solve(spec)
    assert direct.route == "newton from the sphere"
    real = fs.solve_equilibrium

    def sphere_fails(setup, u0=None, rtol=1e-10):
        if u0 is None and setup.Cb < 10:
            raise ConvergenceError("Newton did not converge (simulated)")
        return real(setup, u0=u0, rtol=rtol)

    monkeypatch.setattr(fs, "solve_equilibrium", sphere_fails)
    cont = fs.solve(spec)
    assert cont.route.startswith("continuation in Cb")
    a, b = direct.as_dict(), cont.as_dict()
    assert b["converged"] and b["branch"] == a["branch"] == "buckled" and b["regime"] == "isotropic"
    assert b["H"] == pytest.approx(a["H"], rel=1e-7)
    assert b["E_tot"] == pytest.approx(a["E_tot"], rel=1e-9)


def test_branch_chooses_between_coexisting_states():
    """Inside the hysteresis loop (C_s = 900, C_b = 3) both branches exist; the record says
    which one it is and both are stable; outside it the missing branch is refused."""
    from fem_shell.solve import solve

    base = dict(N=812, Cs=900, Cb=3, n_el=60)
    flat = solve(RunSpec.make("fem", base, branch="flattened")).as_dict()
    buck = solve(RunSpec.make("fem", base, branch="buckled")).as_dict()
    assert flat["branch"] == "flattened" and buck["branch"] == "buckled"
    assert flat["stable"] and buck["stable"]
    assert buck["H"] > 3 * flat["H"] and buck["H2"] > 0.5 * buck["H1"]
    with pytest.raises(ConvergenceError, match="buckled"):
        solve(RunSpec.make("fem", base, Cb=6.0, branch="buckled"))


def test_missing_branch_exits_3_with_one_line(tmp_path, capsys):
    rc = main(["fem", "--cs", "150", "--cb", "2", "--n-el", "60", "--branch", "flattened", "--out",
               str(tmp_path / "o")])
    assert rc == 3
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "flattened" in err and "Traceback" not in err
