"""Newton-Krylov on a return map (rodsim.dynamics.shooting; docs/attractor.md 2.10).

Fast: a synthetic map with a known fixed point and known multipliers, one of them 0.999 (an e-folding of a
thousand iterations, as the held rotating helix's return map). Slow: abf's 50-node orbit past its loss of
stability, the search's accepted orbit against the fixed point.
"""

from __future__ import annotations

import numpy as np
import pytest

import time

from test_frames import _unstable_abf

from rodsim.dynamics.acceptance import CYCLE_TOL, TAIL_TOL
from rodsim.dynamics.attractor import _cycle_change, _level_values, hopf_multiplier
from rodsim.dynamics.orbit import periodic_orbit
from rodsim.dynamics.shooting import _gmres, fixed_point
from rodsim.dynamics.trajectory import follow

MULTIPLIERS = (0.999, 0.99, 0.6 + 0.3j, 0.6 - 0.3j, 0.1)
N = 24


def _linear_part(seed=3):
    """``A = Q B Q^T``: ``B`` holds MULTIPLIERS (a complex pair as a real 2x2 block) and 0.01 elsewhere."""
    rng = np.random.default_rng(seed)
    B = np.diag(np.full(N, 0.01))
    B[0, 0], B[1, 1], B[4, 4] = 0.999, 0.99, 0.1
    B[2:4, 2:4] = [[0.6, 0.3], [-0.3, 0.6]]
    Q, _ = np.linalg.qr(rng.standard_normal((N, N)))
    return Q @ B @ Q.T, Q


def _map():
    A, Q = _linear_part()
    x_star = np.linspace(0.5, 1.5, N)
    u, w = Q[:, 0], Q[:, 1]

    def P(x):
        d = x - x_star
        return x_star + A @ d + 0.1 * (u @ d) ** 2 * w  # a quadratic term: the map is not linear

    return P, x_star, Q


def _size(v):
    return float(np.max(np.abs(v)))


def _amplitude(x):
    return float(np.max(np.abs(x)))


def test_gmres_ritz_values_of_a_low_rank_map_are_its_eigenvalues():
    # M = A: the Krylov space of a matrix with 5 + 1 distinct eigenvalues closes in 6 products (7: the 6th
    # residual is 1e-12 of b in round-off, at the tolerance asked)
    A, _ = _linear_part()
    b = np.random.default_rng(1).standard_normal(N)
    s, ritz, m = _gmres(lambda v: A @ v - v, b, 1e-12, 20)
    assert m <= 7
    assert np.allclose((A - np.eye(N)) @ s, b, rtol=0, atol=1e-10 * np.linalg.norm(b))
    for mu in MULTIPLIERS:
        assert np.min(np.abs(ritz - mu)) < 1e-10


def test_newton_krylov_finds_a_fixed_point_whose_slowest_multiplier_is_0_999():
    P, x_star, Q = _map()
    x0 = x_star + 0.05 * Q[:, 0] + 0.02 * Q[:, 2] + 0.01 * Q[:, 7]
    calls = []

    def counted(x):
        calls.append(1)
        return P(x)

    fp = fixed_point(counted, x0, size=_size, amplitude=_amplitude)
    assert fp.converged, fp.message
    err = _size(fp.x - x_star) / _amplitude(fp.x)
    # the acceptance of plain cycles: the distance within TAIL_TOL, and the estimate does not understate it
    assert err < TAIL_TOL and err <= 2 * fp.distance + 1e-12
    # plain iteration would need ln(0.05 / 1e-4) / 1e-3 ~ 6000 maps; one Newton step is ~7 products here
    assert len(calls) < 100
    # the Ritz values carry the multipliers to the differences' truncation (0.1 x FD_STEP: 1e-4)
    for mu in (0.999, 0.99, 0.6 + 0.3j):
        assert np.min(np.abs(fp.multipliers - mu)) < 1e-3


def test_a_small_residual_near_a_slow_multiplier_is_not_taken_for_convergence():
    # 5e-3 along the 0.999 mode: |P(x) - x| = 5e-6, below CYCLE_TOL, but the orbit is 5e-3 away
    P, x_star, Q = _map()
    x0 = x_star + 5e-3 * Q[:, 0] / np.max(np.abs(Q[:, 0]))
    assert _size(P(x0) - x0) / _amplitude(x0) < CYCLE_TOL
    fp = fixed_point(P, x0, size=_size, amplitude=_amplitude)
    assert fp.converged
    assert _size(fp.x - x_star) / _amplitude(fp.x) < TAIL_TOL


def test_a_map_without_a_nearby_fixed_point_is_reported_unconverged():
    # P(x) = x + c: no fixed point; the step stays large and the result says so
    c = np.full(N, 1e-3)
    fp = fixed_point(lambda x: x + c, np.ones(N), size=_size, amplitude=_amplitude, newton_max=3)
    assert not fp.converged and "did not converge" in fp.message


# --- the rod's return map (slow) ------------------------------------------------------------------------------------
@pytest.mark.slow
def test_the_searchs_accepted_orbit_is_as_far_from_the_return_maps_fixed_point_as_its_cycles_term_says():
    # abf, 6 intervals per turn (50 nodes), P = 4.136 (past its loss of stability), the steady state continued from
    # P = 0.05 (scripts/orbit_check.py's path); one level of the search as find_attractor runs it (the Hopf floor on the tail), then Newton-Krylov
    # from its last crossing state. Measured (docs/attractor.md 2.10): accepted after 125 cycles (10 s), the fixed
    # point in 5 Newton steps, 26 cycles (5 s)
    d, nu, y_star, mode, y0 = _unstable_abf(4.136, intervals_per_turn=6)
    mu = hopf_multiplier(mode.lam.real, mode.period)
    la = follow(d, nu, y_star, y0, sigma=mode.lam.real, period=mode.period, deadline=time.perf_counter() + 300.0,
                rtol=1e-6, multiplier_prior=mu, multiplier_floor=mu)
    assert la.kind == "periodic", la.message
    sh = periodic_orbit(d, nu, y_star, la.y_cross, ref=la.ref, plane=la.plane, sigma=mode.lam.real,
                        period=la.last_cycle.period, rtol=la.rtol_used, deadline=time.perf_counter() + 300.0)
    assert sh.converged, sh.message
    # plain cycles from the fixed point agree (measured 9.9e-7, the restart's fast transient decaying at 0.14)
    assert sh.level.change < CYCLE_TOL
    # the accepted orbit's remaining distance is what its cycles term estimates (change x the tail mu/(1 - mu) of
    # the Hopf floor, 0.99833): measured |A_search - A_fixed| / term = 1.11 (1.06 at 194 nodes); a bar that
    # matches its error to a factor 3
    term = _cycle_change(d, la)["amplitude"]
    diff = abs(_level_values(d, sh.level)["amplitude"] - _level_values(d, la)["amplitude"])
    assert term / 3 < diff < 3 * term, (diff, term)
