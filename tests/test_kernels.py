"""The compiled kernels reproduce the numpy reference energies and gradients."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from discrete.energy import (ElasticConstants, ShellEnergy, energy_terms, total_energy_and_gradient)
from discrete.kernels import make_kernel
from discrete.mesh import geodesic_shell, initial_positions

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def perturbed(N: int, scale: float, seed: int) -> np.ndarray:
    """The resting sphere with every coordinate moved by a normal deviate of ``scale`` L0."""
    mesh = geodesic_shell(N)
    rng = np.random.default_rng(seed)
    return initial_positions(mesh) + rng.normal(scale=scale * mesh.L0, size=(N, 3))


@pytest.mark.parametrize("N", [32, 92, 272, 812, 2432])
@pytest.mark.parametrize("Cs,Cb", [(150.0, 2.0), (900.0, 3.0), (1.0, 1000.0)])
def test_kernel_matches_reference(N: int, Cs: float, Cb: float) -> None:
    mesh = geodesic_shell(N)
    c = ElasticConstants(Cs, Cb)
    kern = make_kernel(mesh, c)
    for seed, scale in ((0, 0.05), (1, 0.3)):
        x = perturbed(N, scale, seed)
        E, g = kern.value_and_gradient(x.ravel())
        E_ref, g_ref = total_energy_and_gradient(x, mesh, c)
        assert abs(E - E_ref) <= 1e-12 * abs(E_ref)
        # gradient: componentwise relative to the largest component (entries pass through 0)
        assert np.max(np.abs(g - g_ref.ravel())) <= 1e-12 * np.max(np.abs(g_ref))
        # each term separately, and the energy-only path
        t_ref = energy_terms(x, mesh, c)
        for got, ref in zip(kern.terms(x), (t_ref.E_s, t_ref.E_b, t_ref.W)):
            assert abs(got - ref) <= 1e-12 * max(abs(ref), 1e-300)
        assert abs(kern.value(x.ravel()) - E_ref) <= 1e-12 * abs(E_ref)
        g2 = np.full(3 * N, np.nan)
        assert kern.value_and_gradient_into(x.ravel(), g2) == E
        np.testing.assert_array_equal(g2, g)


@pytest.mark.parametrize("N", [32, 272, 812, 2432])
@pytest.mark.parametrize("Cs,Cb", [(150.0, 2.0), (1.0, 1000.0)])
def test_kernel_bits_equal_previous_single_pass_kernel(N: int, Cs: float, Cb: float) -> None:
    # the struct-of-arrays kernel keeps every operation and summation order of the
    # fourth-round kernel (the benchmark's baseline): equal bits, so every minimizer
    # takes the same steps and reaches the same states
    from benchmarks.previous_kernel import energy_gradient_round4, round4_arguments
    from discrete.kernels import energy_gradient

    mesh = geodesic_shell(N)
    kern = make_kernel(mesh, ElasticConstants(Cs, Cb))
    for seed, scale in ((0, 0.05), (1, 0.3)):
        x = perturbed(N, scale, seed).ravel()
        g_old, g_new = np.empty(3 * N), np.empty(3 * N)
        old = energy_gradient_round4(x, *round4_arguments(kern), g_old)
        new = energy_gradient(x, *kern.energy_arguments(), g_new)
        assert old == new
        np.testing.assert_array_equal(g_new, g_old)
    x = perturbed(N, 0.05, 2)
    x[N // 2, 2] = -0.5  # inside the wall: both refuse the same way
    g_old, g_new = np.empty(3 * N), np.empty(3 * N)
    assert energy_gradient_round4(x.ravel(), *round4_arguments(kern), g_old)[3] is False
    assert energy_gradient(x.ravel(), *kern.energy_arguments(), g_new)[3] is False
    assert not np.any(g_new) and not np.any(g_old)


def test_kernel_gradient_is_new_array_each_call() -> None:
    # minimizers keep g and g_new side by side: a shared buffer would corrupt them
    mesh = geodesic_shell(92)
    kern = make_kernel(mesh, ElasticConstants(100.0, 1.0))
    x = perturbed(92, 0.1, 3).ravel()
    _, g1 = kern.value_and_gradient(x)
    _, g2 = kern.value_and_gradient(x + 1e-3)
    assert g1 is not g2 and not np.array_equal(g1, g2)


@pytest.mark.parametrize("z", [0.0, -0.1, np.nan])
def test_bead_in_wall_gives_inf_and_zero_gradient(z: float) -> None:
    mesh = geodesic_shell(92)
    kern = make_kernel(mesh, ElasticConstants(100.0, 1.0))
    x = initial_positions(mesh)
    x[17, 2] = z
    E, g = kern.value_and_gradient(x.ravel())
    assert E == np.inf
    assert g.shape == (3 * 92,) and not np.any(g)
    assert kern.value(x.ravel()) == np.inf


def test_shell_energy_numba_backend_uses_kernel() -> None:
    mesh = geodesic_shell(272)
    c = ElasticConstants(300.0, 5.0)
    fast = ShellEnergy(mesh, c, backend="numba")
    ref = ShellEnergy(mesh, c, backend="numpy")
    assert fast.backend == "numba" and ref.backend == "numpy"
    x = perturbed(272, 0.1, 5).ravel()
    E1, g1 = fast.value_and_gradient(x)
    E0, g0 = ref.value_and_gradient(x)
    assert abs(E1 - E0) <= 1e-12 * abs(E0)
    assert np.max(np.abs(g1 - g0)) <= 1e-12 * np.max(np.abs(g0))


def test_undeformed_sphere_has_no_stretching_energy() -> None:
    mesh = geodesic_shell(812)
    kern = make_kernel(mesh, ElasticConstants(900.0, 3.0))
    E_s, E_b, W = kern.terms(initial_positions(mesh))
    assert abs(E_s) <= 1e-20
    assert E_b > 0 and W < 0


def test_fresh_process_loads_compiled_kernels_from_cache() -> None:
    # run twice: the first may compile (and write the cache), the second must not
    script = textwrap.dedent("""
        import json
        from discrete.energy import ElasticConstants
        from discrete.compiled_minimizers import lbfgs_compiled, lbfgs_loop
        from discrete.hessian_kernel import hessian_fill
        from discrete.kernels import make_kernel, energy_gradient, energy_only
        from discrete.mesh import geodesic_shell, initial_positions
        m = geodesic_shell(32)
        k = make_kernel(m, ElasticConstants(10.0, 1.0))
        x = initial_positions(m).ravel()
        k.value_and_gradient(x); k.value(x); k.hessian(x); lbfgs_compiled(k, x, 1e-3, 2)
        print(json.dumps({f.__name__: [sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values())]
                          for f in (energy_gradient, energy_only, hessian_fill, lbfgs_loop)}))
    """)
    env = dict(os.environ, PYTHONPATH=REPO)
    out = None
    for _ in range(2):
        run = subprocess.run([sys.executable, "-c", script], cwd=REPO, env=env, capture_output=True,
                             text=True, timeout=300)
        assert run.returncode == 0, run.stderr
        out = json.loads(run.stdout.strip().splitlines()[-1])
    for name, (hits, misses) in out.items():
        assert misses == 0, f"{name} was recompiled in a fresh process"
        assert hits >= 1, f"{name} did not come from the cache"


def test_benchmark_suite_smoke(tmp_path) -> None:
    # the benchmark code runs and its table reads its own JSON; no timing is asserted
    from benchmarks.suite import bench_eval, bench_minimize, format_table

    rows = bench_eval((32,))
    assert rows[0]["N"] == 32 and rows[0]["speedup"] > 0
    mins = bench_minimize((32,), ("cg", "lbfgs-jit"), repeats=1)
    assert {r["method"] for r in mins} == {"scipy-cg", "cg", "lbfgs-jit"}
    for r in mins:
        if r["method"] != "scipy-cg":
            assert r["converged"] and r["same_state_as_cg"] is True
    text = format_table({"machine": {}, "eval": rows, "minimize": mins})
    assert "energy+gradient" in text and "lbfgs-jit" in text


def test_bench_cli_registers() -> None:
    from studies.cli.main import build_parser

    args = build_parser().parse_args(["bench", "--quick", "--out", "somewhere"])
    assert args.quick and args.out == "somewhere" and callable(args.func)


def test_kernel_accepts_n_by_3_positions() -> None:
    mesh = geodesic_shell(92)
    kern = make_kernel(mesh, ElasticConstants(100.0, 1.0))
    x = perturbed(92, 0.1, 9)
    E1, g1 = kern.value_and_gradient(x)
    E2, g2 = kern.value_and_gradient(x.ravel())
    assert E1 == E2 and np.array_equal(g1, g2) and g1.shape == (3 * 92,)
    assert kern.value(x) == kern.value(x.ravel())
