"""``shell-adhesion relax``: the output contract, restarts, configs and bad input."""
import json
import subprocess
import sys

import meshio
import numpy as np
import pytest

from discrete.mesh import geodesic_shell
from discrete.relax import RESULT_KEYS
from studies.cli.main import main


@pytest.fixture(scope="module")
def run92(tmp_path_factory):
    out = tmp_path_factory.mktemp("relax92")
    code = main(["relax", "--n", "92", "--cs", "150", "--cb", "2", "--out", str(out)])
    return code, out


def test_contract_files(run92, only_project_outputs):
    code, out = run92
    assert code == 0
    only_project_outputs(out)
    rec = json.loads((out / "result.json").read_text())
    assert set(RESULT_KEYS) <= set(rec)
    assert rec["N"] == 92 and rec["k"] == 2 and rec["converged"] is True
    assert rec["grad_norm"] <= 1e-7 and rec["protocol"] == "pole-balanced"
    assert rec["E_tot"] == pytest.approx(rec["E_s"] + rec["E_b"] + rec["W"], rel=1e-12)
    assert isinstance(rec["stable"], bool) and rec["min_eigenvalue"] is not None
    a, b = meshio.read(out / "initial.vtu"), meshio.read(out / "final.vtu")
    assert np.array_equal(a.cells_dict["triangle"], b.cells_dict["triangle"])
    assert a.points.shape == b.points.shape == (92, 3)
    for m in (a, b):
        assert {"height", "adhesion_energy"} <= set(m.point_data)
        assert "bending_energy" in m.cell_data
    # natural lengths are the edge lengths of initial.vtu
    mesh = geodesic_shell(92)
    L = np.linalg.norm(a.points[mesh.edges[:, 1]] - a.points[mesh.edges[:, 0]], axis=1)
    assert np.allclose(L, mesh.rest_lengths, rtol=1e-12)
    assert b.point_data["height"] == pytest.approx(b.points[:, 2])
    assert (out / "views.png").stat().st_size > 10_000
    assert "cs = 150.0" in (out / "config.toml").read_text()


def test_restart_from_final_is_already_converged(run92, tmp_path):
    _, out = run92
    code = main(["relax", "--n", "92", "--cs", "150", "--cb", "2", "--init", str(out / "final.vtu"),
                 "--out", str(tmp_path), "--no-render"])
    assert code == 0
    a = json.loads((out / "result.json").read_text())
    b = json.loads((tmp_path / "result.json").read_text())
    assert b["iterations"] <= 5 and b["E_tot"] == pytest.approx(a["E_tot"], rel=1e-10)
    assert b["init"].endswith("final.vtu") and (tmp_path / "start.vtu").exists()


def test_config_file_and_resolved_config_reproduce(run92, tmp_path):
    _, out = run92
    cfg = out / "config.toml"
    code = main(["relax", "--config", str(cfg), "--out", str(tmp_path), "--no-render"])
    assert code == 0
    a = json.loads((out / "result.json").read_text())
    b = json.loads((tmp_path / "result.json").read_text())
    assert b["E_tot"] == pytest.approx(a["E_tot"], rel=1e-12)


def test_known_saddle_is_reported_unstable(tmp_path, capsys):
    """N = 92 at (900, 3) from the symmetric start on the five-fold pole: the minimizer
    converges to the pole-balanced state, a saddle (it rolls off under true-minimum)."""
    code = main(["relax", "--n", "92", "--cs", "900", "--cb", "3", "--protocol", "pole-balanced",
                 "--out", str(tmp_path), "--no-render"])
    assert code == 0  # converged: a saddle is an equilibrium, reported as such
    rec = json.loads((tmp_path / "result.json").read_text())
    assert rec["converged"] is True
    assert rec["stable"] is False
    assert rec["min_eigenvalue"] < -rec["eig_tol"]
    assert "UNSTABLE (saddle)" in capsys.readouterr().out


def test_overflowing_constants_stop_at_once(tmp_path, capsys):
    """C_s = 1e300 overflows the gradient: no iteration, exit 3, the reason in the record."""
    code = main(["relax", "--n", "92", "--cs", "1e300", "--cb", "2", "--out", str(tmp_path), "--no-render"])
    assert code == 3
    rec = json.loads((tmp_path / "result.json").read_text())
    assert rec["converged"] is False and rec["stop_reason"] == "non_finite"
    assert rec["iterations"] == 0 and rec["stable"] is None
    assert "non_finite" in capsys.readouterr().err


def test_not_converged_exits_nonzero(tmp_path, capsys):
    code = main(["relax", "--n", "92", "--cs", "150", "--cb", "2", "--max-iterations", "3",
                 "--out", str(tmp_path), "--no-render"])
    assert code == 3
    rec = json.loads((tmp_path / "result.json").read_text())
    assert rec["converged"] is False and rec["stop_reason"] == "max_iterations"
    assert rec["stable"] is None and rec["min_eigenvalue"] is None
    assert "NOT CONVERGED" in capsys.readouterr().err


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "studies.cli.main", *args], capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("args, word", [
    (["--n", "100", "--cs", "150", "--cb", "2"], "N"),
    (["--n", "92", "--cs", "-1", "--cb", "2"], "Cs"),
    (["--n", "92", "--cs", "150", "--cb", "nan"], "Cb"),
    (["--n", "92", "--cs", "150", "--cb", "2", "--init", "no/such/final.vtu"], "not found"),
])
def test_bad_input_one_line_no_traceback(args, word, tmp_path):
    p = _cli("relax", *args, "--out", str(tmp_path / "o"), "--no-render")
    assert p.returncode != 0
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and word in lines[0] and "Traceback" not in p.stderr


def test_mismatched_restart_is_refused(run92, tmp_path, capsys):
    _, out = run92
    code = main(["relax", "--n", "272", "--cs", "150", "--cb", "2", "--init", str(out / "final.vtu"),
                 "--out", str(tmp_path), "--no-render"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "92" in err[0] and "272" in err[0]


def test_unknown_config_key(tmp_path, capsys):
    cfg = tmp_path / "p.toml"
    cfg.write_text("n = 92\ncs = 150\ncb = 2\ncbb = 3\n")
    code = main(["relax", "--config", str(cfg), "--out", str(tmp_path / "o")])
    assert code == 2
    err = capsys.readouterr().err
    assert "cbb" in err and "allowed keys" in err
    code = main(["relax", "--config", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")])
    assert code == 2


def test_fresh_process_defers_f2py_but_keeps_it_usable():
    """Importing the package skips numpy.f2py (start-up cost) yet f2py still works on use."""
    code = ("import sys, discrete.relax, scipy.sparse.linalg; "
            "print('numpy.f2py.crackfortran' in sys.modules); "
            "import numpy.f2py; print(callable(numpy.f2py.run_main))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "True"]


def test_fresh_process_defers_numpy_testing_ma_polynomial_but_keeps_them_usable():
    """scipy's clone of numpy's namespace no longer imports numpy.testing, numpy.ma and
    numpy.polynomial; each still works on first use, also as ``from ... import``."""
    code = ("import sys, discrete.relax, scipy.sparse.linalg, numpy as np; "
            "print(any(m in sys.modules for m in ('unittest', 'numpy.testing._private.utils', "
            "'numpy.ma.core', 'numpy.polynomial.polynomial'))); "
            "np.testing.assert_array_equal(np.arange(3), [0, 1, 2]); "
            "from numpy.ma import masked_array; "
            "print(int(masked_array([1, 2, 3], mask=[0, 1, 0]).sum()), "
            "float(np.polynomial.Polynomial([1, 2])(2.0)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "4", "5.0"]
