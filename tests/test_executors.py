"""Where sweep points run: executor choice, scheduler refusals, cancellation on interrupt."""
from __future__ import annotations

import importlib.util
import socket
import subprocess
import sys
import threading
import time

import pytest

from adhesion_common.errors import ParameterError
from studies.executors import check_timeout, execute, resolve_executor

HAVE_DASK = importlib.util.find_spec("distributed") is not None
needs_dask = pytest.mark.skipif(not HAVE_DASK, reason="dask.distributed not installed (optional extra)")


def test_a_scheduler_implies_dask():
    assert resolve_executor(None, "tcp://127.0.0.1:8786") == "dask"
    assert resolve_executor(None, None) == "process"
    assert resolve_executor("serial", None) == "serial"
    with pytest.raises(ParameterError, match="executor dask"):
        resolve_executor("process", "tcp://127.0.0.1:8786")
    with pytest.raises(ParameterError, match="executor"):
        resolve_executor("threads", None)


@pytest.mark.parametrize("bad", [0, -1, float("nan"), float("inf"), "ten", True])
def test_timeout_must_be_positive_seconds(bad):
    with pytest.raises(ParameterError, match="timeout"):
        check_timeout(bad)


def test_serial_and_process_yield_every_result():
    tasks = [(pow, (i, 2)) for i in range(5)]
    assert sorted(execute(tasks, "serial")) == [0, 1, 4, 9, 16]
    assert sorted(execute(tasks, "process", workers=2)) == [0, 1, 4, 9, 16]


def _sweep(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "studies.cli.main", "sweep", "--n", "92", "--cs", "150",
                           "--cb", "2", "--no-progress", "--no-plot", *args],
                          capture_output=True, text=True, timeout=timeout)


def _one_line(p, *words):
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    for w in words:
        assert w in lines[0]


@pytest.fixture
def silent_port():
    """A TCP port that accepts connections and never answers (a hung or foreign service)."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    conns = []
    stop = threading.Event()

    def accept():
        srv.settimeout(0.2)
        while not stop.is_set():
            try:
                conns.append(srv.accept()[0])
            except OSError:
                pass

    t = threading.Thread(target=accept, daemon=True)
    t.start()
    yield srv.getsockname()[1]
    stop.set()
    t.join()
    for c in conns:
        c.close()
    srv.close()


@needs_dask
@pytest.mark.parametrize("address, word", [
    ("foo:bar:baz", "malformed"),
    ("tcp://127.0.0.1:99999", "malformed"),
    ("nonsense://x", "malformed"),
    ("", "malformed"),
])
def test_malformed_scheduler_is_one_line(address, word, tmp_path):
    out = tmp_path / "o"
    _one_line(_sweep("--scheduler", address, "--out", str(out)), word, "scheduler")
    assert not out.exists()


@needs_dask
def test_unreachable_scheduler_is_one_line(tmp_path):
    with socket.socket() as s:  # a free port: nothing listens there
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "o"
    _one_line(_sweep("--scheduler", f"tcp://127.0.0.1:{port}", "--scheduler-timeout", "2", "--out", str(out)),
              "no dask scheduler", "2 s")
    assert not out.exists()


@needs_dask
def test_silent_scheduler_gives_up_after_the_timeout(silent_port, tmp_path):
    out = tmp_path / "o"
    _one_line(_sweep("--scheduler", f"tcp://127.0.0.1:{silent_port}", "--scheduler-timeout", "1",
                     "--out", str(out)), "no dask scheduler", "1 s")
    assert not out.exists()


def test_scheduler_with_another_executor_is_refused(tmp_path):
    out = tmp_path / "o"
    _one_line(_sweep("--scheduler", "tcp://127.0.0.1:8786", "--executor", "process", "--out", str(out)),
              "executor dask")
    assert not out.exists()


@pytest.mark.skipif(HAVE_DASK, reason="dask installed: the refusal for a missing extra cannot be seen")
def test_dask_missing_is_one_line(tmp_path):
    _one_line(_sweep("--scheduler", "tcp://127.0.0.1:8786", "--out", str(tmp_path / "o")), "dask")


@pytest.fixture
def cluster():
    from dask.distributed import LocalCluster

    c = LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None)
    yield c
    c.close()


def _wait_until_idle(scheduler, seconds=20.0):
    t = time.monotonic()
    while scheduler.tasks and time.monotonic() - t < seconds:
        time.sleep(0.05)
    return dict(scheduler.tasks)


@needs_dask
def test_stopping_early_cancels_the_dask_futures(cluster):
    gen = execute([(time.sleep, (0.3,)) for _ in range(8)], "dask", scheduler=cluster.scheduler_address)
    next(gen)
    assert len(cluster.scheduler.tasks) > 1  # the rest is queued or running
    gen.close()
    assert _wait_until_idle(cluster.scheduler) == {}


@needs_dask
def test_interrupted_sweep_leaves_no_tasks_on_the_scheduler(cluster, tmp_path):
    from studies.sweep import SweepSpec, read_results, run_sweep

    spec = SweepSpec(N=(32,), Cs=(150.0,), Cb=(2.0, 3.0, 4.0, 5.0, 6.0, 8.0))

    def interrupt(rec):
        raise KeyboardInterrupt

    # the traceback stays alive (as in an interactive session, sys.last_traceback): the
    # sweep itself must cancel, not rely on its frames being garbage-collected
    with pytest.raises(KeyboardInterrupt) as excinfo:
        run_sweep(spec, tmp_path, scheduler=cluster.scheduler_address, progress=False, on_record=interrupt)
    assert _wait_until_idle(cluster.scheduler) == {}
    assert excinfo.value is not None
    assert len(read_results(tmp_path)) >= 1  # the finished point was kept
