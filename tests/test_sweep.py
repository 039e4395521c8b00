"""Sweeps: every point recorded once, interruption loses nothing, resume skips finished points."""
import json

import pytest

from adhesion_common.errors import ParameterError
from studies.cli.main import main
from studies.sweep import SweepSpec, load_sweep, read_results, run_sweep


class Stop(Exception):
    pass


def _spec(**kw):
    base = dict(N=(32,), Cs=(150.0, 900.0), Cb=(9.0, 5.0, 2.0))
    base.update(kw)
    return SweepSpec(**base)


def test_interrupted_sweep_resumes_without_losing_points(tmp_path):
    spec = _spec()
    seen = []

    def crash_after_two(rec):
        seen.append(rec["id"])
        if len(seen) == 2:
            raise Stop

    with pytest.raises(Stop):
        run_sweep(spec, tmp_path, executor="serial", progress=False, on_record=crash_after_two)
    done = read_results(tmp_path)
    assert set(done) == set(seen)  # both finished points are on disk
    rep = run_sweep(spec, tmp_path, executor="serial", progress=False)
    assert rep.already_done == 2 and rep.computed == 4 and rep.total == 6
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    ids = [json.loads(l)["id"] for l in lines]
    assert len(ids) == len(set(ids)) == 6  # no point computed twice
    rep = run_sweep(spec, tmp_path, executor="serial", progress=False)
    assert rep.computed == 0
    table = (tmp_path / "table.csv").read_text().splitlines()
    assert len(table) == 7 and table[0].startswith("id,N,Cs,Cb")


def test_torn_last_line_is_recomputed(tmp_path):
    spec = _spec(Cs=(150.0,), Cb=(9.0, 2.0))
    run_sweep(spec, tmp_path, executor="serial", progress=False)
    path = tmp_path / "results.jsonl"
    lines = path.read_text().splitlines()
    path.write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])  # crash mid-write
    rep = run_sweep(spec, tmp_path, executor="serial", progress=False)
    assert rep.computed == 1 and len(read_results(tmp_path)) == 2


def test_process_pool_matches_serial(tmp_path):
    spec = _spec()
    run_sweep(spec, tmp_path / "a", executor="serial", progress=False)
    run_sweep(spec, tmp_path / "b", executor="process", workers=2, progress=False)
    a, b = read_results(tmp_path / "a"), read_results(tmp_path / "b")
    assert set(a) == set(b)
    for k in a:
        assert a[k]["E_tot"] == pytest.approx(b[k]["E_tot"], rel=1e-12)


def test_chained_sweep_starts_each_point_from_the_previous(tmp_path):
    spec = _spec(Cs=(150.0,), Cb=(9.0, 5.0, 2.0), init="chain")
    run_sweep(spec, tmp_path, executor="serial", progress=False)
    recs = sorted(read_results(tmp_path).values(), key=lambda r: -r["Cb"])
    assert recs[0]["init"] == "sphere"
    assert recs[1]["init"].endswith(recs[0]["state"]) and recs[2]["init"].endswith(recs[1]["state"])
    assert all(r["converged"] for r in recs)


def test_other_sweep_in_same_directory_is_refused(tmp_path):
    run_sweep(_spec(Cs=(150.0,), Cb=(9.0,)), tmp_path, executor="serial", progress=False)
    with pytest.raises(ParameterError, match="different sweep"):
        run_sweep(_spec(Cs=(300.0,), Cb=(9.0,)), tmp_path, executor="serial", progress=False)


def test_sweep_toml_and_cli(tmp_path, only_project_outputs):
    cfg = tmp_path / "s.toml"
    cfg.write_text('[sweep]\nN = [32]\nCs = [150]\nCb = {start = 9, stop = 3, num = 2, spacing = "log"}\n'
                   f'out = "{(tmp_path / "o").as_posix()}"\nexecutor = "serial"\n')
    spec, opts = load_sweep(cfg)
    assert spec.Cb == pytest.approx((9.0, 3.0))
    assert main(["sweep", "--config", str(cfg), "--no-progress"]) == 0
    assert len(read_results(tmp_path / "o")) == 2
    only_project_outputs(tmp_path / "o")
    png = tmp_path / "o" / "sweep.png"
    assert png.stat().st_size > 10_000
    cfg.write_text("[sweep]\nN = [32]\nCss = [1]\n")
    assert main(["sweep", "--config", str(cfg)]) == 2


@pytest.mark.parametrize("bad", [dict(N=(100,)), dict(Cs=(-1.0,)), dict(Cb=(float("nan"),)), dict(init="x")])
def test_bad_sweep_specs(bad):
    with pytest.raises(ParameterError):
        _spec(**bad)


def test_sweep_plot_shows_every_line(tmp_path):
    """The figure is not blank and a bad (non-converged) point is drawn, not dropped."""
    import matplotlib.image as mpimg
    import numpy as np

    from studies.plots import plot_sweep

    run_sweep(_spec(), tmp_path, executor="serial", progress=False)
    recs = list(read_results(tmp_path).values())
    a = mpimg.imread(plot_sweep(recs, tmp_path / "a.png"))
    recs[0] = dict(recs[0], converged=False)
    b = mpimg.imread(plot_sweep(recs, tmp_path / "b.png"))
    assert a.std() > 0.05
    red = lambda img: np.sum((img[..., 0] > 0.9) & (img[..., 1] < 0.2) & (img[..., 2] < 0.2))
    assert red(b) > red(a)


def test_every_line_is_a_paraview_series_along_cb(tmp_path):
    """States are kept by default; each (N, C_s) line is one .pvd with C_b as timestep,
    in increasing C_b whatever the sweep order, pointing at files that exist."""
    import meshio

    spec = SweepSpec(N=(32,), Cs=(150.0, 900.0), Cb=(9.0, 2.0, 5.0))
    run_sweep(spec, tmp_path, executor="serial", progress=False)
    for Cs in (150, 900):
        pvd = (tmp_path / f"discrete_N32_Cs{Cs}.pvd").read_text()
        rows = [l for l in pvd.splitlines() if "file=" in l]
        times = [float(l.split('timestep="')[1].split('"')[0]) for l in rows]
        files = [l.split('file="')[1].split('"')[0] for l in rows]
        assert times == [2.0, 5.0, 9.0]
        recs = {r["state"]: r for r in read_results(tmp_path).values() if r["Cs"] == Cs}
        for t, f in zip(times, files):
            assert recs[f]["Cb"] == t
            assert meshio.read(tmp_path / f).points.shape == (32, 3)


def test_fem_sweep_continues_along_each_line_and_resumes(tmp_path):
    """A FEM line through the lower fold (C_s = 900: the flattened branch ends near
    C_b = 1.5) snaps onto the buckled branch, as the discrete chained sweep does; the
    table has the discrete sweep's columns; a second run computes nothing."""
    import csv

    from adhesion_common.record import RECORD_KEYS, TABLE_COLUMNS

    spec = SweepSpec.make(model="fem", N=(812,), Cs=(900.0,), Cb=(3.0, 2.0, 1.2), n_el=40)
    run_sweep(spec, tmp_path, executor="serial", progress=False)
    path = tmp_path / "results.jsonl"
    first = path.read_text().splitlines()
    path.write_text("\n".join(first[:2]) + "\n")  # as if stopped before the last point
    rep = run_sweep(spec, tmp_path, executor="serial", progress=False)
    assert rep.already_done == 2 and rep.computed == 1 and not rep.not_converged
    recs = sorted(read_results(tmp_path).values(), key=lambda r: -r["Cb"])
    assert [r["branch"] for r in recs] == ["flattened", "flattened", "buckled"]
    assert all(r["model"] == "fem" and r["converged"] and r["stable"] for r in recs)
    assert tuple(recs[0])[:len(RECORD_KEYS)] == RECORD_KEYS
    assert recs[2]["route"].startswith("continuation in Cb from the sweep point at Cb = 2")
    assert recs[2]["H"] == pytest.approx(json.loads(first[2])["H"], rel=1e-8)
    with open(tmp_path / "table.csv") as fh:
        assert tuple(next(csv.reader(fh))) == TABLE_COLUMNS
    assert run_sweep(spec, tmp_path, executor="serial", progress=False).computed == 0


def test_fem_sweep_from_the_command_line(tmp_path, only_project_outputs):
    out = tmp_path / "o"
    assert main(["sweep", "--model", "fem", "--n", "812", "--cs", "900", "--cb", "40", "--n-el", "40",
                 "--executor", "serial", "--no-progress", "--no-plot", "--out", str(out)]) == 0
    (rec,) = read_results(out).values()
    only_project_outputs(out)
    assert rec["model"] == "fem" and rec["n_el"] == 40 and rec["branch"] == "flattened"
    # an option of the other model is refused, naming it
    assert main(["sweep", "--model", "fem", "--n", "812", "--cs", "900", "--cb", "40", "--method", "cg",
                 "--out", str(tmp_path / "p")]) == 2
