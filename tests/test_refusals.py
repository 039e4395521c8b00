"""Every refusal of the command line: exit 2, one line on stderr, no traceback, no files.

Bad input is refused before any computation and before anything is written; the same
parameter is named in the same words by every subcommand.
"""
import json
import subprocess
import sys

import pytest

from studies.cli.main import main


def _tree(path):
    return sorted(str(p.relative_to(path)) for p in path.rglob("*"))


def _refused(argv, tmp_path, capsys, word):
    before = _tree(tmp_path)
    argv = [a.replace("TMP", str(tmp_path)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err and "\n" not in err and "Traceback" not in err, err
    assert word in err, err
    assert _tree(tmp_path) == before  # nothing written, no directory created
    return err


@pytest.fixture
def a_file(tmp_path):
    f = tmp_path / "afile"
    f.write_text("not a directory\n")
    return f


RELAX = ["relax", "--n", "92", "--cs", "150", "--cb", "2", "--no-render"]
FEM = ["fem", "--n", "812", "--cs", "150", "--cb", "2", "--n-el", "40"]
SWEEP = ["sweep", "--n", "32", "--cs", "150", "--cb", "9", "--executor", "serial", "--no-progress"]


@pytest.mark.parametrize("argv, word", [
    (RELAX[:2] + ["92.7"] + RELAX[3:] + ["--out", "TMP/o"], "N must be an integer 10*3^k+2"),
    (RELAX[:2] + ["100"] + RELAX[3:] + ["--out", "TMP/o"], "nearest valid: 92, 272"),
    (["relax", "--n", "92", "--cs", "true", "--cb", "2", "--out", "TMP/o"], "Cs must be a finite number > 0"),
    (["relax", "--n", "92", "--cs", "150", "--cb", "-1", "--out", "TMP/o"], "Cb must be a finite number > 0"),
    (["relax", "--n", "92", "--cs", "150", "--out", "TMP/o"], "--cb is required"),
    (RELAX + ["--method", "lbfgs-fast", "--out", "TMP/o"], "method must be one of"),
    (RELAX + ["--protocol", "fast", "--out", "TMP/o"], "protocol must be one of"),
    (RELAX + ["--gtol", "0", "--out", "TMP/o"], "gtol must be a finite number > 0"),
    (RELAX + ["--max-iterations", "0", "--out", "TMP/o"], "max_iterations must be an integer >= 1"),
    (RELAX + ["--init", "", "--out", "TMP/o"], "init must be"),
    (RELAX + ["--eps", "2", "--out", "TMP/o"], "eps must be 1 for the discrete model"),
    (RELAX + ["--rest-on", "edge", "--out", "TMP/o"], "rest_on must be one of"),
    (RELAX, "--out is required"),
    (RELAX + ["--out", "TMP/afile"], "is a file"),
    (RELAX + ["--out", "TMP/afile/sub"], "cannot be created"),
    (RELAX + ["--out", ""], "--out must be a directory path"),
    (FEM[:2] + ["813"] + FEM[3:] + ["--out", "TMP/o"], "N must be an integer 10*3^k+2"),
    (FEM + ["--continue", "", "--out", "TMP/o"], "continue must be"),
    (FEM + ["--continue", "kappa:1:2", "--out", "TMP/o"], "PARAM:START:END"),
    (FEM + ["--continue", "cb:2:1", "--vtu-every", "0", "--out", "TMP/o"], "vtu_every must be an integer >= 1"),
    (FEM + ["--n-el", "3", "--out", "TMP/o"], "n_el must be an integer >= 8"),
    (FEM + ["--branch", "sideways", "--out", "TMP/o"], "branch must be one of"),
    (FEM + ["--bending", "helfrich", "--out", "TMP/o"], "bending must be one of"),
    (FEM + ["--eps", "-1", "--out", "TMP/o"], "eps must be a finite number > 0"),
    (FEM + ["--out", "TMP/afile"], "is a file"),
    (["fem-cusp", "--cs-min", "500", "--cs-max", "100", "--out", "TMP/o"], "cs_min must be below cs_max"),
    (["fem-cusp", "--n", "10", "--out", "TMP/o"], "N must be an integer 10*3^k+2"),
    (["fem-cusp", "--curve-points", "-1", "--out", "TMP/o"], "curve_points must be an integer >= 0"),
    (["fem-cusp", "--cs-max", "nan", "--out", "TMP/o"], "cs_max must be a finite number > 0"),
    (SWEEP + ["--workers", "0", "--out", "TMP/o"], "workers must be an integer >= 1"),
    (SWEEP + ["--workers", "-3", "--out", "TMP/o"], "workers must be an integer >= 1"),
    (SWEEP + ["--workers", "two", "--out", "TMP/o"], "workers must be an integer >= 1"),
    (SWEEP + ["--method", "lbfgs-fast", "--out", "TMP/o"], "method must be one of"),
    (SWEEP + ["--gtol", "-1", "--out", "TMP/o"], "gtol must be a finite number > 0"),
    (SWEEP + ["--executor", "threads", "--out", "TMP/o"], "executor must be one of"),
    (["sweep", "--n", "100", "--cs", "150", "--cb", "9", "--out", "TMP/o"], "N must be an integer 10*3^k+2"),
    (["sweep", "--n", "32", "--cs", "150", "--cb", "nan", "--out", "TMP/o"], "Cb must be a finite number > 0"),
    (["sweep", "--model", "shell", "--out", "TMP/o"], "model must be one of"),
    (["sweep", "--model", "fem", "--n", "812", "--cs", "900", "--cb", "40", "--method", "cg", "--out", "TMP/o"],
     "--method is an option of another model"),
    (["sweep", "--model", "fem", "--n", "812", "--cs", "900", "--cb", "40", "--init", "chain", "--out", "TMP/o"],
     "init applies to the discrete model"),
    (SWEEP + ["--out", "TMP/afile"], "is a file"),
    (SWEEP, "--out is required"),
    (["reproduce", "--quick", "--out", "TMP/afile"], "is a file"),
    (["reproduce", "--quick", "--out", "TMP/afile/sub"], "cannot be created"),
    (["compare", "--quick", "--out", "TMP/afile"], "is a file"),
    (["compare", "--quick", "--out", ""], "--out must be a directory path"),
    (["bench", "--quick", "--out", "TMP/afile"], "is a file"),
])
def test_refusal(argv, word, tmp_path, capsys, a_file):
    _refused(argv, tmp_path, capsys, word)


@pytest.mark.parametrize("text, word", [
    ("n = 92.7\ncs = 150\ncb = 2\n", "N must be an integer 10*3^k+2"),
    ("n = 92\ncs = true\ncb = 2\n", "Cs must be a finite number > 0, got True (bool)"),
    ("n = 92\ncs = 150\ncb = 2\ncbb = 1\n", "unknown relax config key(s) cbb; allowed keys"),
    ('n = 92\ncs = 150\ncb = 2\nout = 3\n', "out must be str"),
])
def test_config_refusal(text, word, tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    _refused(["relax", "--config", str(cfg), "--out", "TMP/o"], tmp_path, capsys, word)


def test_fem_config_refusal(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("cs = 150\ncb = 2\nn_el = 40.5\n")
    _refused(["fem", "--config", str(cfg), "--out", "TMP/o"], tmp_path, capsys, "n_el must be an integer >= 8")
    cfg.write_text("cs = 150\ncb = 2\nmethod = 'cg'\n")
    _refused(["fem", "--config", str(cfg), "--out", "TMP/o"], tmp_path, capsys, "unknown fem config key(s) method")


def test_sweep_typo_does_not_lock_the_directory(tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text(f'N = [32]\nCs = [150]\nCb = [9]\nmethod = "lbfgs-fats"\nout = "{(tmp_path / "o").as_posix()}"\n')
    _refused(["sweep", "--config", str(cfg)], tmp_path, capsys, "method must be one of")
    assert not (tmp_path / "o").exists()


def test_the_same_words_for_N_in_every_subcommand(tmp_path, capsys):
    msgs = []
    for argv in (["relax", "--n", "93", "--cs", "1", "--cb", "1"], ["fem", "--n", "93", "--cs", "1", "--cb", "1"],
                 ["fem-cusp", "--n", "93"], ["sweep", "--n", "93", "--cs", "1", "--cb", "1"]):
        err = _refused(argv + ["--out", "TMP/o"], tmp_path, capsys, "N must be")
        msgs.append(err.split("error: ", 1)[1])
    assert len(set(msgs)) == 1, msgs


def test_a_directory_of_another_run_is_refused_and_overwrite_cleans_it(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["relax", "--n", "32", "--cs", "150", "--cb", "9", "--out", str(out)]) == 0
    assert (out / "views.png").exists()
    (out / "notes.txt").write_text("mine\n")
    capsys.readouterr()
    before = _tree(tmp_path)
    assert main(["relax", "--n", "32", "--cs", "150", "--cb", "5", "--no-render", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--overwrite" in err and _tree(tmp_path) == before
    assert main(["relax", "--n", "32", "--cs", "150", "--cb", "5", "--no-render", "--overwrite",
                 "--out", str(out)]) == 0
    assert not (out / "views.png").exists()  # no stale picture of the earlier run
    assert (out / "notes.txt").read_text() == "mine\n"  # not an output of the project
    assert json.loads((out / "result.json").read_text())["Cb"] == 5.0


def test_overwrite_removes_stale_fem_state_files(tmp_path):
    out = tmp_path / "o"
    assert main(["fem", "--n", "812", "--cs", "900", "--cb", "40", "--n-el", "40", "--continue", "cb:40:30",
                 "--vtu-every", "1", "--modes", "-1", "--out", str(out)]) == 0
    assert list((out / "vtu").glob("point_*.vtu"))
    assert main(["fem", "--n", "812", "--cs", "900", "--cb", "40", "--n-el", "40", "--overwrite", "--modes", "-1",
                 "--out", str(out)]) == 0
    assert not (out / "vtu").exists() and not (out / "branch.csv").exists()
    assert (out / "result.json").exists()


def test_a_sweep_resumes_in_its_own_directory_but_not_in_another_runs(tmp_path):
    args = ["sweep", "--n", "32", "--cs", "150", "--cb", "9", "--executor", "serial", "--no-progress", "--no-plot"]
    assert main(args + ["--out", str(tmp_path / "s")]) == 0
    assert main(args + ["--out", str(tmp_path / "s")]) == 0  # resumes: nothing to do
    assert main(["relax", "--n", "32", "--cs", "150", "--cb", "9", "--no-render", "--out", str(tmp_path / "r")]) == 0
    assert main(args + ["--out", str(tmp_path / "r")]) == 2


def test_no_traceback_from_the_shell():
    """Through the real entry point: an unknown option and a bad value are one line."""
    for argv in (["relax", "--bogus", "1"], ["relax", "--n", "92.7", "--cs", "1", "--cb", "1", "--out", "x"]):
        p = subprocess.run([sys.executable, "-m", "studies.cli.main", *argv], capture_output=True, text=True,
                           timeout=300)
        assert p.returncode == 2
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in p.stderr
