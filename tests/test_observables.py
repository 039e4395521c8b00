"""Tests of discrete.observables: shape measures, indentation, contact geometry, regimes.

Expected values come from geometry (brute-force formulas, analytic ellipsoids, synthetic
flattened and mirror-inverted spheres), never from a previous run.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from adhesion_common.contact import CONTACT_TOLERANCE_IN_L0
from adhesion_common.potential import Z_MIN
from adhesion_common.regime import ANISOTROPY_THRESHOLD, REGIMES, classify
from discrete.energy import bending_energy, adhesion_energy
from discrete.mesh import geodesic_shell, initial_positions
from discrete.geometry import (_CERTIFICATE_HEIGHTS, _faces_cross, asphericities, inertia_tensor, radial_graph,
                               self_intersecting)
from discrete.observables import (OBSERVABLE_KEYS, angular_modes, indentation_lengths, measure, per_bead_adhesion,
                                  per_face_bending)

REPO = Path(__file__).resolve().parent.parent


# ---------------------------------------------------------------- synthetic shapes
def rotation(theta: float, axis) -> np.ndarray:
    """Rotation matrix by ``theta`` (rad) about ``axis`` (Rodrigues)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(theta) * K + (1.0 - math.cos(theta)) * K @ K


def _rotated_sphere(mesh, rot):
    x = np.array(mesh.positions)
    return x if rot is None else x @ rot.T


def flattened(mesh, depth, rot=None):
    """Sphere (optionally rolled: the material rotated first) with every bead below the
    plane ``depth`` above its bottom projected onto that plane, placed on the substrate."""
    x = _rotated_sphere(mesh, rot)
    cut = x[:, 2].min() + depth
    x[x[:, 2] < cut, 2] = cut
    x[:, 2] += Z_MIN - cut
    return x


def inverted(mesh, depth, rot=None):
    """Sphere with the cap below the plane ``depth`` above its bottom mirrored in that plane."""
    x = _rotated_sphere(mesh, rot)
    cut = x[:, 2].min() + depth
    below = x[:, 2] < cut
    x[below, 2] = 2.0 * cut - x[below, 2]
    x[:, 2] += Z_MIN - x[:, 2].min()
    return x


def doubly_inverted(mesh, depth, depth2):
    """Mirror-inverted cap whose central part (within ``depth2`` of the inverted pole) is
    mirrored back down: a second inversion inside the first. The pole ends at
    ``depth - 2 depth2`` above the ring, the second fold ``depth - depth2`` above it."""
    x = np.array(mesh.positions)
    cut1 = x[:, 2].min() + depth
    first = x[:, 2] < cut1
    x[first, 2] = 2.0 * cut1 - x[first, 2]
    cut2 = cut1 + depth - depth2
    second = first & (x[:, 2] > cut2)
    x[second, 2] = 2.0 * cut2 - x[second, 2]
    x[:, 2] += Z_MIN - x[:, 2].min()
    return x


ROLLS = [None, rotation(0.6, [1.0, 0.3, 0.0]), rotation(1.1, [0.2, 1.0, 0.0])]
ROLL_IDS = ["pole", "rolled34deg", "rolled63deg"]


def disk_radius(R, depth):
    """Radius of the circle cut from a sphere of radius R by a plane ``depth`` above its bottom."""
    return math.sqrt(2.0 * R * depth - depth * depth)


# ---------------------------------------------------------------- inertia tensor and asphericities
def brute_force_inertia(x):
    """The double sum of docs/observables.md, literally."""
    d = x[:, None, :] - x[None, :, :]
    return np.einsum("ija,ijb->ab", d, d) / (2.0 * len(x) ** 2)


def brute_force_delta(x):
    l1, l2, l3 = np.sort(np.linalg.eigvals(brute_force_inertia(x)).real)
    return (l1**2 + l2**2 + l3**2 - (l1 * l2 + l2 * l3 + l3 * l1)) / (l1 + l2 + l3) ** 2


def test_inertia_tensor_equals_double_sum(mesh92):
    rng = np.random.default_rng(1)
    x = initial_positions(mesh92) + 0.05 * rng.standard_normal((mesh92.N, 3))
    assert np.allclose(inertia_tensor(x), brute_force_inertia(x), rtol=1e-12, atol=1e-15)


def test_sphere_is_isotropic_and_delta_matches_brute_force(mesh92):
    x = initial_positions(mesh92)
    g1, delta, S = asphericities(x)
    assert g1 == pytest.approx(1.0, abs=1e-9)
    assert delta == pytest.approx(brute_force_delta(x), abs=1e-12)
    assert delta < 1e-9 and abs(S) < 1e-9
    # a perturbed shell: Delta still equals the brute-force formula, and is now > 0
    rng = np.random.default_rng(2)
    y = x + 0.05 * rng.standard_normal(x.shape)
    assert asphericities(y)[1] == pytest.approx(brute_force_delta(y), rel=1e-9)
    assert asphericities(y)[1] > 1e-6


@pytest.mark.parametrize("N", [32, 92, 272, 812, 2432])
def test_undeformed_mesh_has_isotropic_second_moments(N):
    """The sqrt(3) geodesic keeps the icosahedral rotation group, which acts irreducibly on
    3-vectors: the inertia tensor of the undeformed mesh is a multiple of the identity, so
    Delta = 0 and S = 0 to round-off (not merely small)."""
    g1, delta, S = asphericities(initial_positions(geodesic_shell(N)))
    assert g1 == pytest.approx(1.0, abs=1e-12)
    assert delta < 1e-14 and abs(S) < 1e-14


@pytest.mark.parametrize("axes", [(1.0, 1.0, 0.6), (1.0, 1.0, 1.5), (1.3, 1.0, 0.7)])
def test_ellipsoid_asphericities(axes):
    """Affine image of the uniform bead cloud of the sphere: second moments scale as a^2.

    In the continuum limit the bead cloud of the sphere has isotropic covariance R^2/3,
    so the ellipsoid (a x, b y, c z) has eigenvalues proportional to a^2, b^2, c^2.
    """
    mesh = geodesic_shell(2432)
    x = np.array(mesh.positions) * np.asarray(axes)
    l1, l2, l3 = np.sort(np.asarray(axes, dtype=float) ** 2)
    lm = (l1 + l2 + l3) / 3.0
    g1, delta, S = asphericities(x)
    assert g1 == pytest.approx(l1 / l3, rel=1e-3)
    assert delta == pytest.approx((l1**2 + l2**2 + l3**2 - l1 * l2 - l2 * l3 - l3 * l1) / (3 * lm) ** 2, rel=1e-3)
    assert S == pytest.approx((l1 - lm) * (l2 - lm) * (l3 - lm) / (2 * lm**3), rel=1e-3, abs=1e-9)
    a, b, c = axes
    if a == b and c < a:
        assert S < 0.0      # oblate
    if a == b and c > a:
        assert S > 0.0      # prolate


# ---------------------------------------------------------------- indentation of synthetic shapes
@pytest.mark.parametrize("rot", ROLLS, ids=ROLL_IDS)
@pytest.mark.parametrize("depth", [0.1, 0.2])
def test_flattened_sphere(mesh812, rot, depth):
    x = flattened(mesh812, depth, rot)
    H1, H2, H = indentation_lengths(x, mesh812.R, mesh812.faces, mesh812.L0)
    # the flattened bottom is exactly planar: H2 = 0; the top is the untouched sphere
    assert abs(H2) < 1e-9
    assert H1 == pytest.approx(depth, abs=0.03 * depth)
    assert H == pytest.approx(H1 + H2)
    obs = measure(x, mesh812, 150.0, 9.0)
    tol = CONTACT_TOLERANCE_IN_L0 * mesh812.L0
    # the contact region is the disk plus the sphere's band within tol above it
    # (up to the piecewise-linear discretization, a tenth of a bond)
    assert disk_radius(mesh812.R, depth) - 0.1 * mesh812.L0 <= obs.d <= disk_radius(mesh812.R, depth + tol) + 0.1 * mesh812.L0
    assert obs.regime == "disk"
    assert obs.r is None and obs.w is None and obs.polygon_order is None


@pytest.mark.parametrize("rot", ROLLS, ids=ROLL_IDS)
@pytest.mark.parametrize("depth", [0.1, 0.2])
def test_mirror_inverted_cap(mesh812, rot, depth):
    x = inverted(mesh812, depth, rot)
    obs = measure(x, mesh812, 150.0, 2.0)
    # the lowest bead sits up to a fraction of a bond above the fold line: allow that
    assert obs.H1 == pytest.approx(depth, abs=0.1 * depth)
    assert obs.H2 == pytest.approx(depth, abs=0.1 * depth)
    assert obs.H == pytest.approx(2 * depth, abs=0.02 * depth)   # the offsets cancel in the sum
    assert obs.r == pytest.approx(disk_radius(mesh812.R, depth), abs=0.1 * mesh812.L0)
    assert obs.regime == "isotropic"
    assert obs.d is None and obs.w is not None and obs.polygon_order is None
    assert not obs.self_intersecting


@pytest.mark.parametrize("kind", [flattened, inverted])
def test_rolled_shapes_give_the_same_lengths(mesh812, kind):
    """A rolled shell (material rotated before deforming) measures like the pole-balanced one."""
    ref = measure(kind(mesh812, 0.15), mesh812, 150.0, 2.0)
    for rot in ROLLS[1:]:
        obs = measure(kind(mesh812, 0.15, rot), mesh812, 150.0, 2.0)
        assert obs.regime == ref.regime
        for key in ("H1", "H2", "H"):
            assert getattr(obs, key) == pytest.approx(getattr(ref, key), abs=0.1 * mesh812.L0)
        for key in ("r", "d"):
            a, b = getattr(obs, key), getattr(ref, key)
            assert (a is None) == (b is None)
            if a is not None:
                assert a == pytest.approx(b, abs=0.15 * mesh812.L0)


def test_contact_lengths_insensitive_to_tolerance(mesh812):
    """Halving or doubling the contact tolerance moves d and r by little (synthetic shapes)."""
    for kind, key in ((flattened, "d"), (inverted, "r")):
        x = kind(mesh812, 0.15, ROLLS[1])
        vals = [getattr(measure(x, mesh812, 150.0, 2.0, tolerance_factor=f * CONTACT_TOLERANCE_IN_L0), key)
                for f in (0.5, 1.0, 2.0)]
        assert max(vals) - min(vals) < 0.1 * vals[1]


# ---------------------------------------------------------------- invariances and contract
@pytest.mark.parametrize("kind", [flattened, inverted])
def test_invariance_under_xy_translation_and_z_rotation(mesh812, kind):
    x = kind(mesh812, 0.15, ROLLS[1])
    ref = measure(x, mesh812, 150.0, 2.0).as_dict()
    y = x @ rotation(0.7, [0, 0, 1]).T + np.array([0.37, -1.2, 0.0])
    obs = measure(y, mesh812, 150.0, 2.0).as_dict()
    for k in OBSERVABLE_KEYS:
        if isinstance(ref[k], float):
            assert obs[k] == pytest.approx(ref[k], rel=1e-7, abs=1e-9), k
        else:
            assert obs[k] == ref[k], k


def test_measure_contract(mesh92):
    x = initial_positions(mesh92)
    obs = measure(x, mesh92, 150.0, 2.0)
    d = obs.as_dict()
    assert tuple(d) == OBSERVABLE_KEYS
    for k, v in d.items():
        assert v is None or type(v) in (float, int, bool, str), (k, type(v))
    assert d["regime"] == "small"
    assert d["E_tot"] == pytest.approx(d["E_s"] + d["E_b"] + d["W"])
    assert d["E_s"] == pytest.approx(0.0, abs=1e-12)
    assert d["min_height"] == pytest.approx(Z_MIN)
    assert d["H1"] == pytest.approx(0.0, abs=1e-4) and d["H2"] == pytest.approx(0.0, abs=1e-12)
    assert d["n_contact"] >= 1
    # flat arrays are accepted as well (the minimizer works on (3N,) vectors)
    assert measure(x.ravel(), mesh92, 150.0, 2.0).as_dict() == d


def test_per_bead_and_per_face_fields_sum_to_energies(mesh92):
    rng = np.random.default_rng(3)
    x = initial_positions(mesh92) + 0.01 * rng.standard_normal((mesh92.N, 3))
    fb = per_face_bending(x, mesh92, 2.5)
    assert fb.shape == (len(mesh92.faces),)
    assert fb.sum() == pytest.approx(bending_energy(x, mesh92.faces, mesh92.hinges, 2.5), rel=1e-12)
    pa = per_bead_adhesion(x)
    assert pa.shape == (mesh92.N,)
    assert pa.sum() == pytest.approx(adhesion_energy(x), rel=1e-12)


def test_neighbourhood_rings_are_the_topological_rings(mesh92):
    # ring by ring: the corners of every face touching the previous set (set logic)
    from discrete.geometry import neighbourhood

    faces = np.asarray(mesh92.faces)
    for face, rings in ((0, 1), (17, 2), (len(faces) - 1, 3)):
        verts = set(faces[face].tolist())
        for _ in range(rings):
            verts = {int(v) for f in faces if verts & set(f.tolist()) for v in f}
        assert neighbourhood(faces, mesh92.N, face, rings=rings).tolist() == sorted(verts)


@pytest.mark.parametrize("kind", ["pole", "rolled"])
def test_measure_reports_the_bottom_face_of_its_poles(mesh812, kind):
    # site_observables takes the bottom face from measure instead of a second poles() pass
    from discrete.observables import contact_centre, poles

    x = flattened(mesh812, 2.0, None if kind == "pole" else ROLLS[1])
    c = contact_centre(x, mesh812.faces, mesh812.L0)
    obs = measure(x, mesh812, 150.0, 2.0, centre=c)
    assert obs.bottom_face == poles(x, mesh812.faces, c).bottom_face
    assert "bottom_face" not in obs.as_dict()


# ---------------------------------------------------------------- self-intersection
def test_sphere_and_synthetic_shapes_do_not_self_intersect(mesh812):
    assert not self_intersecting(initial_positions(mesh812), mesh812.faces)
    assert not self_intersecting(flattened(mesh812, 0.2), mesh812.faces)


def test_cap_pushed_through_the_top_self_intersects(mesh812):
    x = initial_positions(mesh812)
    cap = x[:, 2] < x[:, 2].min() + 0.3 * mesh812.R
    x[cap, 2] += 2.2 * mesh812.R       # the bottom cap now pokes out through the top
    assert self_intersecting(x, mesh812.faces)


def test_self_intersection_large_shell():
    # a timing is no pass/fail test on a shared machine (benchmarks measure speed); this
    # checks the broad phase on a large mesh: no false hit on the sphere, and a hit (in
    # bounded memory: the stretched band spans the shell) when the cap is pushed through
    mesh = geodesic_shell(21872)
    x = initial_positions(mesh)
    assert not self_intersecting(x, mesh.faces)
    cap = x[:, 2] < x[:, 2].min() + 0.3 * mesh.R
    x[cap, 2] += 2.2 * mesh.R
    assert self_intersecting(x, mesh.faces)


def _self_intersecting_all_pairs(x, faces):
    """Reference: every pair of triangles sharing no vertex, six segment tests each."""
    from discrete.geometry import _segments_hit_triangles
    tri = x[faces]
    i, j = np.triu_indices(len(faces), k=1)
    keep = ~(faces[i][:, :, None] == faces[j][:, None, :]).any(axis=(1, 2))
    i, j = i[keep], j[keep]
    return any(_segments_hit_triangles(tri[a][:, k], tri[a][:, (k + 1) % 3], tri[b][:, 0], tri[b][:, 1],
                                       tri[b][:, 2]).any() for a, b in ((i, j), (j, i)) for k in range(3))


def test_self_intersection_agrees_with_all_pairs(mesh92):
    # two methods: the bounded broad phase against every pair, on shapes with a few beads
    # pulled far across the shell (their triangles become the stretched ones) and on
    # noisy spheres near the threshold of folding over
    rng = np.random.default_rng(7)
    x0 = initial_positions(mesh92)
    verdicts = []
    for trial in range(24):
        x = x0 + rng.normal(scale=0.04 * (trial % 6), size=x0.shape) * mesh92.R
        if trial % 3 == 0:
            moved = rng.choice(mesh92.N, size=1 + trial % 4, replace=False)
            centre = x0.mean(axis=0)
            x[moved] = centre - (x[moved] - centre) * rng.uniform(0.0, 1.6)
        ref = _self_intersecting_all_pairs(x, mesh92.faces)
        assert self_intersecting(x, mesh92.faces) == ref, trial
        assert _faces_cross(x, mesh92.faces) == ref, trial    # the pair test alone, certified or not
        verdicts.append(ref)
    assert any(verdicts) and not all(verdicts)      # both outcomes were exercised


def test_radial_graph_certifies_only_shapes_without_crossings(mesh92):
    # the certificate is sufficient: whenever it holds (about any centre), no pair of faces
    # crosses (all-pairs reference); noisy spheres exercise both outcomes, and a cap pushed
    # through the top is never certified
    rng = np.random.default_rng(11)
    x0 = initial_positions(mesh92)
    outcomes = set()
    for trial in range(30):
        x = x0 + rng.normal(scale=0.03 * (trial % 6), size=x0.shape) * mesh92.R
        crossing = _self_intersecting_all_pairs(x, mesh92.faces)
        for centre in (None, x.mean(axis=0) + rng.normal(scale=0.3, size=3) * mesh92.R):
            certified = radial_graph(x, mesh92.faces, centre)
            assert not (certified and crossing), trial
            outcomes.add((certified, crossing))
    assert {(True, False), (False, False), (False, True)} <= outcomes
    x = x0.copy()
    cap = x[:, 2] < x[:, 2].min() + 0.3 * mesh92.R
    x[cap, 2] += 2.2 * mesh92.R
    m = x.mean(axis=0)
    assert not any(radial_graph(x, mesh92.faces, m + [0.0, 0.0, f * (x[:, 2].max() - m[2])])
                   for f in _CERTIFICATE_HEIGHTS)
    assert self_intersecting(x, mesh92.faces)


@pytest.mark.parametrize("depth,certified", [(0.2, True), (0.8, False)])
def test_inverted_cap_certified_or_left_to_the_pair_test(depth, certified):
    # the bottom cap mirrored upwards (a dimple; no crossing): a shallow one is a radial
    # graph about the centroid, a deep one about none of the centres tried, and the pair
    # test decides it
    mesh272 = geodesic_shell(272)
    x = initial_positions(mesh272)
    z_cut = x[:, 2].min() + depth * mesh272.R
    low = x[:, 2] < z_cut
    x[low, 2] = 2.0 * z_cut - x[low, 2]
    m = x.mean(axis=0)
    found = [radial_graph(x, mesh272.faces, m + [0.0, 0.0, f * (x[:, 2].max() - m[2])]) for f in _CERTIFICATE_HEIGHTS]
    assert found[0] == certified and any(found) == certified
    assert not self_intersecting(x, mesh272.faces) and not _self_intersecting_all_pairs(x, mesh272.faces)


def test_relax_of_a_certified_state_does_not_import_the_kd_tree():
    # the radial-graph certificate spares a fresh process (the CLI) importing scipy.spatial
    script = ("import sys; from discrete.relax import relax; r = relax(N=92, Cs=150.0, Cb=9.0).as_dict(); "
              "print(r['self_intersecting'], 'scipy.spatial' in sys.modules)")
    run = subprocess.run([sys.executable, "-c", script], cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)),
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split()[-2:] == ["False", "False"]


def test_spike_through_the_shell_is_found_by_the_stretched_phase(mesh812):
    # one bead pulled from the bottom pole out through the top: only its six (stretched)
    # triangles cross the shell; pulled to the centre instead, nothing crosses
    x = initial_positions(mesh812)
    pole = int(np.argmin(x[:, 2]))
    through, inside = x.copy(), x.copy()
    centre = x.mean(axis=0)
    through[pole] = centre + [0.0, 0.0, 1.5 * mesh812.R]
    inside[pole] = centre
    assert self_intersecting(through, mesh812.faces)
    assert not self_intersecting(inside, mesh812.faces)


# ---------------------------------------------------------------- regime label
def test_angular_modes():
    rng = np.random.default_rng(4)
    phi = rng.uniform(-np.pi, np.pi, 20000)
    assert np.all(angular_modes(phi, np.ones_like(phi))[1:] < 0.05)        # uniform ring
    for m in (2, 3, 5, 7):
        spikes = 0.4 + 2 * np.pi * np.arange(m) / m
        ph = np.concatenate([phi, spikes])
        w = np.concatenate([np.full(phi.size, 0.7 / phi.size), np.full(m, 0.3 / m)])
        a = angular_modes(ph, w)
        assert a[0] == pytest.approx(1.0)
        assert a[m] == pytest.approx(0.3, abs=0.03)         # the concentrated fraction
        assert a[m] > ANISOTROPY_THRESHOLD and (2 + int(np.argmax(a[2:]))) % m == 0


def test_classify_decision_order():
    R, h, tol = 0.75, 0.03, 0.01

    def label(H1, H2, curvature, strip, rise):
        mode, amp = strip if strip is not None else (None, None)
        return classify(H1=H1, H2=H2, R=R, h=h, tolerance=tol, bottom_curvature=curvature, rise=rise,
                        dominant_mode=mode, dominant_amplitude=amp)

    assert label(0.01, 0.0, 1.0 / R, (5, 0.1), 0.0) == ("small", None)
    assert label(0.1, 0.001, 0.1 / R, (5, 0.1), 0.0) == ("disk", None)
    assert label(0.3, 0.28, -1.0 / R, (5, 0.1), 0.0) == ("isotropic", None)
    assert label(0.3, 0.28, -1.0 / R, (4, 0.4), 0.0) == ("anisotropic", 4)
    assert label(0.3, 0.05, 1.0 / R, (4, 0.4), 2 * h) == ("multi", None)
    # a shallow dimple (H2 << H1) is a flattened bottom, not an inversion
    assert label(0.1, 0.01, -0.5 / R, None, 0.0)[0] == "disk"


@pytest.mark.parametrize("depth2", [0.08, 0.15])
def test_second_inversion_is_multi(depth2):
    mesh = geodesic_shell(2432)
    obs = measure(doubly_inverted(mesh, 0.3, depth2), mesh, 50.0, 1.0)
    assert obs.regime == "multi"
    assert obs.H2 == pytest.approx(0.3 - 2 * depth2, abs=0.1 * mesh.L0)
    assert obs.r == pytest.approx(disk_radius(mesh.R, 0.3), abs=0.1 * mesh.L0)
    assert obs.details["second_inversion_rise"] == pytest.approx(depth2, abs=0.1 * mesh.L0)
    # a single inversion of the same depth is not
    assert measure(inverted(mesh, 0.3), mesh, 50.0, 1.0).regime == "isotropic"


# ---------------------------------------------------------------- real minimized states
# (the four regime examples of docs/model.md take ~10 s with the compiled kernels and run by default)
REGIME_EXAMPLES = [((1000.0, 1000.0), "small"), ((150.0, 9.0), "disk"), ((150.0, 2.0), "isotropic"),
                   ((100.0, 1.0), "anisotropic")]


def _minimized(mesh, Cs, Cb, rot=None):
    from discrete.energy import ElasticConstants, ShellEnergy
    from discrete.minimize import minimize

    x0 = initial_positions(mesh) if rot is None else _rotated_sphere(mesh, rot)
    x0[:, 2] += Z_MIN - x0[:, 2].min()
    res = minimize(ShellEnergy(mesh, ElasticConstants(Cs, Cb)), x0, method="lbfgs", gtol=1e-7)
    assert res.converged, res.reason
    return np.asarray(res.x).reshape(-1, 3)


@pytest.fixture(scope="module")
def regime_states(mesh812):
    return {cc: _minimized(mesh812, *cc) for cc, _ in REGIME_EXAMPLES}


@pytest.mark.parametrize("constants,expected", REGIME_EXAMPLES, ids=[e for _, e in REGIME_EXAMPLES])
def test_regime_examples_n812(mesh812, regime_states, constants, expected):
    x = regime_states[constants]
    obs = measure(x, mesh812, *constants)
    assert obs.regime == expected
    assert not obs.self_intersecting
    # pole-balanced: the axis runs through bead 0, which is the bottom pole
    assert np.hypot(*(np.asarray(obs.details["contact_centre"]) - x[0, :2])) < 1e-6
    assert obs.details["z_pole"] == pytest.approx(x[0, 2], abs=1e-9)
    if expected in ("small", "disk"):
        assert obs.H2 < 0.1 * obs.H1 and obs.d is not None and obs.r is None
    else:
        assert obs.H2 > 0.5 * obs.H1 and obs.r is not None and obs.w is not None and obs.d is None
        # the contact ring of a mirror-inverted cap: r ~ sqrt(2 R H2 - H2^2) (scaling theory, docs/model.md: r ~ (H R)^1/2)
        assert obs.r == pytest.approx(disk_radius(mesh812.R, obs.H2), rel=0.2)
    if expected == "anisotropic":
        assert obs.polygon_order is not None and obs.polygon_order >= 2
    else:
        assert obs.polygon_order is None
    # the flattening sequence: deeper indentation as the constants soften
    order = [measure(regime_states[c], mesh812, *c).H for c, _ in REGIME_EXAMPLES]
    assert order == sorted(order)


@pytest.mark.slow
@pytest.mark.parametrize("constants,expected", REGIME_EXAMPLES, ids=[e for _, e in REGIME_EXAMPLES])
def test_real_states_insensitive_to_tolerance(mesh812, regime_states, constants, expected):
    x = regime_states[constants]
    runs = [measure(x, mesh812, *constants, tolerance_factor=f * CONTACT_TOLERANCE_IN_L0) for f in (0.5, 1.0, 2.0)]
    assert {o.regime for o in runs} == {expected}
    for key in ("H1", "H2"):        # the axis does not move with the tolerance
        vals = [getattr(o, key) for o in runs]
        assert max(vals) - min(vals) < 0.01 * mesh812.L0
    if runs[1].r is not None:
        vals = [o.r for o in runs]
        assert max(vals) - min(vals) < 0.05 * vals[1]
    if runs[1].d is not None:
        # d grows with the tolerance by about half a bond per factor 2 (the shell leaves the
        # plane tangentially); it stays ordered and within one bond of the default value
        vals = [o.d for o in runs]
        assert vals == sorted(vals) and max(vals) - min(vals) < mesh812.L0


@pytest.mark.slow
@pytest.mark.parametrize("constants,expected", REGIME_EXAMPLES[1:], ids=[e for _, e in REGIME_EXAMPLES[1:]])
def test_rolled_real_states(mesh812, regime_states, constants, expected):
    """Minimize from the sphere with its material rotated by 34 degrees (off the five-fold
    pole). The shell may settle on another lattice site (the flattened shell at (150, 9)
    rolls onto a three-fold site, where the bottom is less pointed and H1 is smaller), so
    the state is not the pole-balanced one; the measurement must still see the same
    regime, and the buckled rings must agree up to lattice effects."""
    ref = measure(regime_states[constants], mesh812, *constants)
    obs = measure(_minimized(mesh812, *constants, rot=ROLLS[1]), mesh812, *constants)
    assert obs.regime == expected
    assert (obs.r is None) == (ref.r is None) and (obs.d is None) == (ref.d is None)
    if ref.r is not None:
        assert obs.H == pytest.approx(ref.H, rel=0.15)
        assert obs.r == pytest.approx(ref.r, rel=0.1)
    else:
        assert obs.H2 < 0.1 * obs.H1


@pytest.mark.slow
@pytest.mark.parametrize("constants", [(100.0, 0.5), (70.0, 0.7)])
def test_real_second_inversion_is_multi(mesh812, constants):
    """Strong adhesion: the inverted cap folds back down at its centre (docs/model.md, regimes)."""
    obs = measure(_minimized(mesh812, *constants), mesh812, *constants)
    assert obs.regime == "multi"
    assert not obs.self_intersecting
    assert obs.details["second_inversion_rise"] > obs.details["h"]
    assert obs.r is not None and obs.d is None


@pytest.mark.parametrize("m", [0, 2, 3, 5])
def test_mode_harmonics_find_the_order_of_an_angular_field(m):
    """A vertical displacement rho cos(m phi) about the pole has its largest share at m (and a
    uniform lift all of it at m = 0); the shares sum to 1."""
    from discrete.observables import mode_harmonics

    x = initial_positions(geodesic_shell(812, 0.1))
    centre = x[np.argmin(x[:, 2])]
    d = x - centre
    phi, rho = np.arctan2(d[:, 1], d[:, 0]), np.hypot(d[:, 0], d[:, 1])
    v = np.zeros_like(x)
    v[:, 2] = rho * np.cos(m * phi) if m else 1.0
    p = mode_harmonics(x, v, centre)
    assert p.sum() == pytest.approx(1.0)
    assert int(np.argmax(p)) == m and p[m] > 0.8
    # rotating the field about the axis does not change the shares
    v[:, 2] = rho * np.cos(m * (phi - 0.3)) if m else 1.0
    assert mode_harmonics(x, v, centre) == pytest.approx(p, abs=0.02)


def test_mode_localization_counts_the_norm_near_the_axis():
    from discrete.observables import mode_localization

    x = initial_positions(geodesic_shell(272, 0.1))
    pole = int(np.argmin(x[:, 2]))
    v = np.zeros_like(x)
    v[pole, 2] = 1.0
    assert mode_localization(x, v, x[pole], [1e-9, 0.05]) == pytest.approx([1.0, 1.0])
    v[:] = 1.0  # a translation: the share within rho is the share of the beads there
    rho = np.hypot(*(x[:, :2] - x[pole, :2]).T)
    lower = x[:, 2] <= x[:, 2].min() + 0.5 * np.ptp(x[:, 2])
    f = mode_localization(x, v, x[pole], [0.15])[0]
    assert f == pytest.approx(np.sum(lower & (rho <= 0.15)) / len(x))
