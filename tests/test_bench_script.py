"""The helpers of ``scripts/bench.py`` (accuracy per second, PyElastica comparison).

The PyElastica checks run only where PyElastica is installed (it is never a dependency of rodsim; the
extra ``pyelastica`` installs it). CI installs it in a step of its own after the main suites and runs this
file with ``RODSIM_REQUIRE_PYELASTICA=1``, which turns the skip into a failure (``.ci/run``).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from conftest import load_script

@pytest.fixture(scope="module")
def bench():
    return load_script("benchmarks/pyelastica.py", "rodsim_bench_script")


def test_fit_limit_recovers_a_known_expansion(bench):
    # synthetic ladder with the structure PyElastica's delta z(L) shows: h, h^2 and h^4 terms
    ns = np.array([200, 400, 800, 1600, 3200])
    h = 1.0 / ns
    v = 3.0 + 0.5 * h - 2.0e3 * h**2 + 7.0e6 * h**4
    fit = bench.fit_limit(ns, v)
    assert fit["1,2,4"][0] == pytest.approx(3.0, rel=1e-12)
    assert fit["1,2,4"][2] < 1e-12
    # the fit without the h^4 term misses by a resolvable amount: that is what the uncertainty quotes
    assert abs(fit["1,2"][0] - 3.0) > 1e-9


def test_smallest_resolution_is_the_first_below_target(bench):
    calls = []

    def f(n):
        calls.append(n)
        return 100.0 / n**2  # decreasing error

    n, tried = bench.smallest_resolution(f, 10, 1000, 1e-3, lambda e: e)
    assert n == math.ceil(math.sqrt(100.0 / 1e-3)) == 317
    assert tried[n] <= 1e-3 < tried[n - 1]
    assert len(set(calls)) < 15  # bisection, not a scan
    assert bench.smallest_resolution(f, 10, 100, 1e-3, lambda e: e)[0] is None


def test_settle_time(bench):
    t = np.linspace(0.0, 10.0, 1001)
    q = 1.0 - np.exp(-t)
    assert bench.settle_time(t, q, 1e-2) == pytest.approx(math.log(100.0), abs=0.011)
    assert math.isnan(bench.settle_time(t, q, 1e-6))  # never settles within the record


def test_rotations_are_orthogonal_and_exact(bench):
    rng = np.random.default_rng(3)
    th = rng.normal(size=(3, 5))
    R = bench._rotations(th)
    for k in range(5):
        assert np.allclose(R[:, :, k] @ R[:, :, k].T, np.eye(3), atol=1e-14)
        assert np.allclose(R[:, :, k] @ th[:, k], th[:, k], atol=1e-14)  # the axis is fixed
        a = np.linalg.norm(th[:, k])
        assert np.trace(R[:, :, k]) == pytest.approx(1.0 + 2.0 * math.cos(a), abs=1e-14)


@pytest.fixture(scope="module")
def pe_model(bench):
    if os.environ.get("RODSIM_REQUIRE_PYELASTICA") == "1":
        import elastica  # noqa: F401 - required: a failure, not a skip
    pytest.importorskip("elastica")
    M, why = bench._pyelastica_model()
    assert M is not None, why
    return M


def test_pyelastica_helix_is_stress_free_at_rest(bench, pe_model):
    # omega = 0: the reference helix with its own rest curvature and twist carries no load
    sw = bench.rotation_case()
    S = bench.PESteady(pe_model, sw, 64)
    r = S.residual(S.X0, S.Q0, 0.0)
    # the floor is round-off in the strains (~1e-16) times the stiffnesses: EA eps for the forces, EI kappa0 L
    # eps for the couples. Measured: 1.5 and 9.8 of these scales; a rest curvature off by 1e-10 of kappa0
    # gives 1.1e4 of the couple scale
    eps = np.finfo(float).eps
    EA = S.rod.shear_matrix[2, 2, 0]
    EIk = S.rod.bend_matrix[0, 0, 0] * np.max(np.abs(S.rod.rest_kappa))
    assert np.max(np.abs(r[:, :3])) < 20.0 * EA * eps
    assert np.max(np.abs(r[:, 3:])) < 100.0 * EIk * eps * (sw.L / pe_model["LU"])


def test_pyelastica_steady_state_is_stationary_under_its_time_stepper(bench, pe_model):
    # the Newton steady state, turned rigidly, must stay put under PyElastica's own position Verlet
    import elastica as ea

    sw = bench.rotation_case()
    n = 48
    dens = bench.PE_DENSITY * 1e5  # larger steps; the steady state includes the inertia of this density
    S = bench.PESteady(pe_model, sw, n, density=dens)
    dz = S.solve()
    sim, rod, X0 = pe_model["simulator"](sw, n, dens)
    rod.position_collection[:] = S.X
    rod.director_collection[:] = S.Q
    rod.velocity_collection[:] = S.w * np.stack([-S.X[1], S.X[0], 0.0 * S.X[0]])
    rod.omega_collection[:] = S.w * S.Q[:, 2, :]
    dt, _ = bench.pe_stable_dt(pe_model, sw, n, density=dens, steps=1000, rel=0.1)
    st = ea.PositionVerlet()
    t = np.float64(0.0)
    for _ in range(3000):
        t = st.step(sim, t, 0.5 * dt)
    dz_t = (rod.position_collection[2, -1] - X0[2, -1]) * pe_model["LU"]
    X = rod.position_collection
    v_rigid = S.w * np.stack([-X[1], X[0], 0.0 * X[0]])
    # t is ~1e-3 T_relax: long for the stretching, shear and rotary modes (periods ~1e-10 s), short for the
    # slow bending relaxation. A residual with a wrong sign, frame or inertial term would leave the fast modes
    # off balance: they would move dz(L) and the velocities by O(1) of the deformation within t (from the rigid
    # helix dz(L) grows from 0). Measured drift: < 1e-6 relative (dz(L) = 2.7e-10 m: below approx's former
    # absolute floor, so this check could not fail until issue 25 stated abs=0).
    assert dz_t == pytest.approx(dz, rel=1e-4, abs=0)
    assert np.max(np.abs(rod.velocity_collection - v_rigid)) < 1e-3 * S.w * sw.R0 / pe_model["LU"]
