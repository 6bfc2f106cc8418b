"""The attractor engine's parts (rodsim.dynamics), each against an exact answer; the physics is in
tests/test_attractor.py (slow)."""

from __future__ import annotations

# approx(..., abs=0): every comparison here is purely relative (the guard of tests/conftest.py, issue 25)

import math

import numpy as np
import pytest

import rodsim
from rodsim.dynamics import contact as C
from rodsim.dynamics import extrapolation as X
from rodsim.dynamics.section import Observation, Section, hermite
from rodsim.params import ConfigError, Numerics
from rodsim.swimmer import SwimmerDAE


# --- reduced-rank extrapolation ---------------------------------------------------------------------------------
def test_rre_is_exact_for_a_linear_map_with_as_many_slow_modes_as_its_rank():
    rng = np.random.default_rng(0)
    n = 40
    Qm, _ = np.linalg.qr(rng.standard_normal((n, n)))
    mult = np.concatenate([[0.98, 0.5], np.zeros(n - 2)])  # two slow multipliers, the rest die in one step
    M = Qm @ np.diag(mult) @ Qm.T
    x_star = rng.standard_normal(n)
    xs = [x_star + rng.standard_normal(n)]
    for _ in range(4):
        xs.append(x_star + M @ (xs[-1] - x_star))
    x, gamma = X.rre(xs[1:], rank=2)  # after one step the fast part is gone: rank 2 is exact
    assert float(np.sum(gamma)) == pytest.approx(1.0, abs=1e-12)
    assert np.max(np.abs(x - x_star)) < 1e-9 * np.max(np.abs(xs[1] - x_star))


def test_rre_of_a_converged_sequence_is_its_limit():
    x = np.linspace(0, 1, 7)
    y, _ = X.rre([x, x + 1e-14, x, x])
    assert np.max(np.abs(y - x)) < 1e-12


def test_rre_needs_three_vectors():
    with pytest.raises(ValueError):
        X.rre([np.zeros(3), np.ones(3)])


# --- growth: Landau saturation and the jump rule -----------------------------------------------------------------
def test_landau_amplitude_recovers_the_saturation_of_a_cubic_law():
    sigma, A_sat = 26.0, 0.33
    A = np.array([0.01, 0.05, 0.07, 0.1])
    g = sigma * (1 - (A / A_sat) ** 2)
    assert X.landau_amplitude(A, g, sigma) == pytest.approx(A_sat, rel=1e-12, abs=0)
    assert X.landau_amplitude(A, sigma * (1 + A**2), sigma) == math.inf  # growth that rises: no saturation


def test_jump_factor_only_in_the_linear_regime_and_below_the_caps():
    s = 10.0
    assert X.jump_factor(s, s, 1e-4, math.inf, 0.05) == pytest.approx(X.JUMP_MAX)
    assert X.jump_factor(s, s, 0.01, math.inf, 0.05) == pytest.approx(5.0)  # the ceiling
    assert X.jump_factor(s, s, 0.01, 0.02, 0.05) == pytest.approx(X.JUMP_SATURATION_FRACTION * 2.0)
    assert X.jump_factor(0.8 * s, s, 1e-4, math.inf, 0.05) == 1.0  # growth 20 % below linear
    assert X.jump_factor(-s, -s, 1e-4, math.inf, 0.05) == 1.0  # decaying: never


def test_landau_jump_only_on_a_cycle_the_landau_law_describes():
    # the measured case (abf free, 98 nodes, 1.2 P_c): the Landau fit to cycles at 0.04-0.05 L put the orbit at
    # 1.28 L; at 0.051 L growing at 0.99 sigma the jump is JUMP_MAX; at 0.39 L growing at 1.58 sigma (the jump's
    # transient two cycles on) none: that second jump, by 2.6, was the one IDA failed to restart from
    s, sat, band = 42.5, 1.28, 0.5
    assert X.landau_jump_factor(0.99 * s, s, 0.0507, sat, band) == X.JUMP_MAX
    assert X.landau_jump_factor(1.58 * s, s, 0.39, sat, band) == 1.0
    assert X.landau_jump_factor(1.2 * s, s, 0.39, sat, band) == pytest.approx(X.JUMP_SATURATION_FRACTION * sat / 0.39)
    assert X.landau_jump_factor(0.4 * s, s, 0.39, sat, band) == 1.0  # slowed by more than the band
    assert X.landau_jump_factor(s, s, 0.8, sat, band) == 1.0  # the target 1.02 L is within 1.5x of 0.8 L
    assert X.landau_jump_factor(s, s, 0.05, math.inf, band) == 1.0  # no saturation predicted
    assert X.landau_jump_factor(-s, -s, 0.05, sat, band) == 1.0  # decaying: never


@pytest.mark.parametrize("law", ["supercritical", "subcritical"])
def test_far_jumps_follow_linear_growth_and_stop_where_it_slows(law):
    # a synthetic amplitude obeying a Landau law, its per-cycle rate measured with a damping bias (IDA's: the held
    # helix measured 0.962 Re lambda in its linear regime): g(A) = g_lin (1 -+ (A / A_1)^2)
    sigma, g_lin, A_1, T = 13.36, 0.962 * 13.36, 1.2, 1.76e-5
    sign = -1.0 if law == "supercritical" else 1.0

    def rate(A):
        return g_lin * (1.0 + sign * (A / A_1) ** 2)

    A, jumps, reached = 0.05, 0, []
    for _ in range(200):
        if A > 4 * A_1:
            break
        A_next = A * math.exp(rate(A) * T)  # one cycle of integration
        g = math.log(A_next / A) / T
        A = A_next
        f = X.far_jump_factor(g, g_lin, A, math.inf)
        if f > 1.0:
            assert f <= X.JUMP_MAX and f <= X.JUMP_FAR_MAX  # never more than the far cap per jump
            A, jumps = A * f, jumps + 1
        reached.append(A)
    assert jumps >= 3
    if law == "supercritical":
        # jumps while within LINEAR_BAND below the measured linear rate (not sigma, which the bias eats into), none
        # once the growth slows further: the last jump starts below sqrt(LINEAR_BAND) A_1, so nothing reaches
        # JUMP_FAR_MAX of that (0.45 A_1: below the saturation A_1)
        assert max(reached) <= X.JUMP_FAR_MAX * math.sqrt(X.LINEAR_BAND) * A_1 * (1 + 1e-9)
        assert rate(reached[-1]) / g_lin < 1 - X.LINEAR_BAND
    else:
        # a growth that speeds up has no saturation ahead to overshoot: the jumps go on (to A_1 and beyond)
        assert max(reached) > A_1 and jumps >= 5
    # the band is about the measured linear rate: 0.94 sigma (2.3 % below it) still jumps, 10 % below it does not
    assert X.far_jump_factor(rate(0.13 * A_1), g_lin, 0.13 * A_1, math.inf) > 1.0
    assert X.far_jump_factor(0.94 * sigma, g_lin, 0.1, math.inf) > 1.0
    assert X.far_jump_factor(0.9 * g_lin, g_lin, 0.1, math.inf) == 1.0
    assert X.far_jump_factor(1.3 * g_lin, g_lin, 0.1, math.inf) == pytest.approx(X.JUMP_FAR_MAX)
    assert X.far_jump_factor(g_lin, g_lin, 0.1, 0.2) == pytest.approx(X.JUMP_SATURATION_FRACTION * 2.0)


# --- jumps on the rod's edges ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_dae():
    return SwimmerDAE(rodsim.preset("abf"), Numerics(nodes=34, extrapolate=False))


def _edge_lengths(dae, y):
    return np.linalg.norm(np.diff(dae.unpack(y).X, axis=0), axis=1)


def test_scale_deviation_keeps_edge_lengths_and_is_the_linear_scaling_for_small_turns(small_dae):
    dae = small_dae
    rng = np.random.default_rng(1)
    y0 = dae.initial_state()
    d = np.zeros(dae.n)
    d[dae.pos_idx] = rng.standard_normal(dae.pos_idx.shape)
    d[dae.th_idx] = rng.standard_normal(dae.th_idx.shape)
    # a large turn: node scaling stretches, the edge rule does not
    y = X.keep_edge_lengths(dae, y0 + 2e-2 / dae.eps * d, y0)
    big = X.scale_deviation(dae, y0, y, 6.0)
    assert np.max(np.abs(_edge_lengths(dae, big) / _edge_lengths(dae, y0) - 1)) < 1e-12
    linear = y0 + 6.0 * (y - y0)
    assert np.max(np.abs(_edge_lengths(dae, linear) / _edge_lengths(dae, y0) - 1)) > 1e-4
    # a tiny one: the same as the linear scaling, to second order in the turn
    eps = 1e-7 / dae.eps
    y_small = X.keep_edge_lengths(dae, y0 + eps * d, y0)
    s1 = X.scale_deviation(dae, y0, y_small, 3.0)
    lin = y0 + 3.0 * (y_small - y0)
    dev = np.max(np.abs((s1 - y0)[dae.pos_idx]))
    e0, e1 = np.diff(dae.unpack(y0).X, axis=0), np.diff(dae.unpack(y_small).X, axis=0)
    cos = np.einsum("ij,ij->i", e0, e1) / np.linalg.norm(e0, axis=1) / np.linalg.norm(e1, axis=1)
    turn = float(np.max(np.arccos(np.clip(cos, -1, 1))))
    # second order in the turn: measured difference / (dev * 3 * turn) = 0.81 (turn 1.4e-5 rad); margin 4x
    assert np.max(np.abs((s1 - lin)[dae.pos_idx])) < 4 * 3.0 * turn * dev
    assert np.allclose(s1[dae.th_idx], lin[dae.th_idx], rtol=1e-12, atol=1e-300)


# --- the section: crossings and cycle means on an analytic orbit --------------------------------------------------
def _orbit_obs(t, w, R, U0, a, phase=0.3):
    """An end turning clockwise about (0, 0, z0) at rate w, U = U0 + a cos(w t): a synthetic Observation."""
    th = -w * t + phase
    end = np.array([R * math.cos(th), R * math.sin(th), 0.9])
    rate = np.array([R * w * math.sin(th), -R * w * math.cos(th), 0.0])
    U, Ud = U0 + a * math.cos(w * t), -a * w * math.sin(w * t)
    y = np.concatenate([end, [U]])
    yp = np.concatenate([rate, [Ud]])
    P = np.vstack([np.zeros(3), end])
    Pd = np.vstack([np.zeros(3), rate])
    return Observation(t, y, yp, end, rate, U, 2.0, Ud, 0.0, 0.0, P, Pd, np.array([0.0, R]))


@pytest.mark.parametrize("samples", [16, 32, 64])
def test_section_finds_the_period_and_the_exact_mean_of_an_analytic_orbit(samples):
    w, R, U0, a = 3.0, 0.4, 1.5, 0.7
    T = 2 * math.pi / w
    dt = T / samples
    sec = Section(min_period=T / 4)
    star = np.vstack([np.zeros(3), np.array([0.0, 0.0, 0.9])])
    o = _orbit_obs(0.0, w, R, U0, a)
    sec.define(o, star[-1], sense=-1.0)
    sec.open_cycle(o, star)
    cycles = []
    for k in range(1, 3 * samples + 3):  # past the third crossing (the last one sits on a sample)
        c = sec.add(_orbit_obs(k * dt, w, R, U0, a), star)
        if c is not None:
            cycles.append(c)
    assert len(cycles) == 3
    for c in cycles:
        assert c.period == pytest.approx(T, rel=1e-12, abs=0)
        # the mean of the cubic Hermite interpolant: error O(dt^4) of the oscillation (measured 0.7 a (w dt)^4 / 720)
        assert abs(c.U_mean - U0) < a * (w * dt) ** 4 / 500
        assert c.amplitude == pytest.approx(R, rel=2e-3, abs=0)  # the end's distance from the centre, refined
        assert c.radius == pytest.approx(R, rel=1e-12, abs=0)


def test_hermite_is_exact_for_cubics():
    f = lambda t: 1 + 2 * t - t**2 + 0.5 * t**3  # noqa: E731
    df = lambda t: 2 - 2 * t + 1.5 * t**2  # noqa: E731
    ts = np.linspace(0.2, 1.1, 7)
    assert np.allclose(hermite(0.2, 1.1, f(0.2), f(1.1), df(0.2), df(1.1), ts), f(ts), rtol=0, atol=1e-13)


# --- contact ------------------------------------------------------------------------------------------------------
def _hairpin(gap_over_2r, r=0.01, n=60):
    """Two straight legs joined by a half circle: the legs are gap_over_2r * 2 r apart (centre lines)."""
    d = gap_over_2r * 2 * r
    leg = np.linspace(0.0, 1.0, n)
    arc_t = np.linspace(0, math.pi, 30)[1:-1]
    a = np.column_stack([np.zeros(n), leg, np.zeros(n)])
    arc = np.column_stack([d / 2 - d / 2 * np.cos(arc_t), 1.0 + d / 2 * np.sin(arc_t), np.zeros(len(arc_t))])
    b = np.column_stack([np.full(n, d), leg[::-1], np.zeros(n)])
    X = np.vstack([a, arc, b])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(X, axis=0), axis=1))])
    return X, s, r


@pytest.mark.parametrize("ratio,touch", [(0.9, True), (1.1, False)])
def test_gap_of_a_hairpin(ratio, touch):
    X, s, r = _hairpin(ratio)
    g = C.gap(X, s, r)
    assert g.contact is touch
    assert g.self_gap + 2 * r == pytest.approx(ratio * 2 * r, rel=1e-9, abs=0)


def test_adjacent_segments_of_a_fine_rod_are_no_contact():
    # node spacing below 2 r everywhere: only segments far apart along the rod count
    n = 400
    X = np.column_stack([np.linspace(0, 1, n), np.zeros(n), np.zeros(n)])
    s = np.linspace(0, 1, n)
    assert not C.gap(X, s, r=0.01).contact


def test_a_pass_through_between_samples_is_caught_and_a_near_miss_is_not():
    r = 0.001
    n = 41
    t = np.linspace(-0.5, 0.5, n)
    a = np.column_stack([t, np.zeros(n), np.zeros(n)])  # along x at z = 0

    def shape(z):  # then up, across, down, and along y at height z: crossing above (z > 0) or below the first leg
        b = np.column_stack([np.zeros(n), t, np.full(n, z)])
        X = np.vstack([a, np.array([[0.5, 0.0, 1.0], [0.0, -0.5, 1.0]]), b])
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(X, axis=0), axis=1))])
        return X, s

    X0, s = shape(0.05)
    X1, _ = shape(-0.05)
    m = C.ContactMonitor(s, r)
    assert m.check(X0) is None
    msg = m.check(X1)
    assert msg is not None and "passed through" in msg
    m2 = C.ContactMonitor(s, r)
    assert m2.check(X0) is None
    assert m2.check(shape(0.04)[0]) is None  # moved, did not cross
    m2.reset()
    assert m2.check(X1) is None  # after a reset (a restart) the previous shape is forgotten


def test_the_tail_uses_the_measured_multiplier_else_the_prior():
    from rodsim.dynamics.trajectory import LevelAttractor

    la = LevelAttractor("unsettled", "", None, np.zeros(1))
    assert la.tail_factor == 1.0  # neither: no geometric tail claimed
    la.multiplier_prior = 0.98
    assert la.tail_factor == pytest.approx(0.98 / 0.02, rel=1e-12)
    la.multiplier = 0.5
    assert la.tail_factor == pytest.approx(1.0, rel=1e-12)  # its own, once measured


def test_the_tail_never_takes_a_multiplier_below_the_hopf_floor():
    from rodsim.dynamics.trajectory import LevelAttractor

    la = LevelAttractor("unsettled", "", None, np.zeros(1), multiplier_floor=0.991)
    assert la.tail_factor == pytest.approx(0.991 / 0.009, rel=1e-12)  # nothing measured: the floor
    la.multiplier = 0.963  # abf 1.1 P_c's base level through rodsim.run (docs/attractor.md 2.7): below the floor
    assert la.tail_factor == pytest.approx(0.991 / 0.009, rel=1e-12)
    la.multiplier = 0.9931  # the study's run of the same case: above it, its own
    assert la.tail_factor == pytest.approx(0.9931 / 0.0069, rel=1e-12)


def _crossings(radii, period, sigma, start_amplitude):
    """What the acceptance sees after the last of a sequence of section radii (crossing states ``x* + r_k v``)."""
    from rodsim.dynamics.trajectory import orbit_accepted

    r = np.asarray(radii, float)
    change = abs(r[-1] - r[-2]) / r[-1]  # the max-norm change of x* + r v over its deviation
    d = np.diff(r[-4:])
    ratio = d[1:] / d[:-1]
    mu = float(np.mean(ratio)) if np.all((ratio > 0) & (ratio < 1)) else math.nan
    tail = mu / (1 - mu) if math.isfinite(mu) else 1.0
    g = math.log(r[-1] / r[-2]) / period
    return orbit_accepted(change, 0.0, tail, g, sigma, float(r[-1]), start_amplitude)


def test_a_slowly_growing_linear_mode_is_not_a_periodic_orbit():
    # the linear mode grows by exp(sigma T) per cycle: with sigma T = 5e-6 its cycles agree to 5e-6 < CYCLE_TOL,
    # and its changes grow (no geometric tail), so the test of agreeing cycles alone accepts it
    from rodsim.dynamics.trajectory import CYCLE_TOL, orbit_accepted

    T, sigma, a0 = 2 * math.pi, 5e-6 / (2 * math.pi), 3e-5
    r = a0 * np.exp(sigma * T * np.arange(10))
    ok, why = _crossings(r, T, sigma, a0)
    assert not ok and "grow" in why
    assert abs(r[-1] - r[-2]) / r[-1] < CYCLE_TOL and orbit_accepted(5e-6, 0.0, 1.0, sigma, sigma, r[-1], None)[0]
    # a mode the integration does not grow (IDA's damping: the held rotating helix at rtol 1e-6, measured growth
    # 0.03 Re lambda, amplitude 1.1 times the start's) is refused too
    r = a0 * 1.1 * np.exp(0.03 * sigma * T * np.arange(10))
    ok, why = _crossings(r, T, sigma, a0)
    assert not ok and "start's amplitude" in why


def test_a_contracting_orbit_is_accepted():
    # the return map near a limit cycle: r_k = A (1 - c mu^k), mu = exp(-2 sigma T) (the amplitude multiplier of a
    # supercritical Hopf orbit), A = 0.3 L far above a start of 3e-5 L
    T, sigma = 2 * math.pi, 0.01 / (2 * math.pi)
    mu = math.exp(-2 * sigma * T)
    k = np.arange(1, 700)
    r = 0.3 * (1 - 0.5 * mu**k)
    accepted = [n for n in range(4, len(r)) if _crossings(r[:n + 1], T, sigma, 3e-5)[0]]
    assert accepted, "a contracting sequence must be accepted"
    first = accepted[0]
    # accepted when the remaining distance change mu/(1 - mu) is below TAIL_TOL = 1e-4 of the amplitude ...
    remaining = abs(0.3 - r[first]) / r[first]
    assert remaining < 1.01e-4
    # ... and not earlier: the cycle before was still beyond it
    assert not _crossings(r[:first], T, sigma, 3e-5)[0]
    # the same sequence from a start near the attractor (a refined level) is accepted at the same cycle
    from rodsim.dynamics.trajectory import orbit_accepted

    assert orbit_accepted(abs(r[first] - r[first - 1]) / r[first], 0.0, mu / (1 - mu), 0.0, sigma, r[first], None)[0]


def test_a_monitor_with_local_reach_flags_what_the_global_reach_flags():
    # a helix whose free half swings through its fixed half: the per-chunk reach (twice the larger motion of the
    # two chunks plus 2 r) must keep every pair the pass-through test can flag (checked against gap's global reach)
    n = 160
    t = np.linspace(0.0, 1.0, n)
    s = t.copy()
    r = 0.002

    def shape(z):
        X = np.column_stack([0.05 * np.cos(8 * np.pi * t), 0.05 * np.sin(8 * np.pi * t), 0.8 * t])
        X[n // 2:, 2] = 0.8 * t[n // 2:] - 0.8 * (t[n // 2:] - 0.5) * 2 * z  # the far half folds back
        return X

    m = C.ContactMonitor(s, r)
    msgs = [m.check(shape(z)) for z in np.linspace(0.0, 1.0, 41)]
    hit = [k for k, x in enumerate(msgs) if x is not None]
    assert hit, "the folding rod should touch or pass through itself"
    # the same shapes one by one: the static gap (global reach 2 r) sees a contact no later than the monitor
    first = next(k for k, z in enumerate(np.linspace(0.0, 1.0, 41)) if C.gap(shape(z), s, r).contact or k == 40)
    assert hit[0] <= first


def test_the_compiled_monitor_flags_and_measures_what_the_numpy_one_does():
    # the folding helix above, every sample through both implementations: the same messages (which pair, which
    # sample) and the same clearances to round-off
    from rodsim import kernels

    if not kernels.available():
        pytest.skip("numba is not installed")
    n, r = 160, 0.002
    t = np.linspace(0.0, 1.0, n)

    def fold(z):
        X = np.column_stack([0.05 * np.cos(8 * np.pi * t), 0.05 * np.sin(8 * np.pi * t), 0.8 * t])
        X[n // 2:, 2] = 0.8 * t[n // 2:] - 0.8 * (t[n // 2:] - 0.5) * 2 * z
        return X

    rng = np.random.default_rng(3)
    shapes = [fold(z) + 1e-4 * rng.standard_normal((n, 3)) for z in np.linspace(0.0, 1.0, 81)]
    out = {}
    for choice in ("numpy", "compiled"):
        with kernels.use(choice):
            m = C.ContactMonitor(t, r)
            seen = []
            for pts in shapes:
                seen.append((m.check(pts), m.closest))
                if seen[-1][0] is not None:
                    m.reset()
            out[choice] = seen
            I, J = m._pairs.I.astype(int), m._pairs.J.astype(int)
            out[choice + " distances"] = C._pair_distances(shapes[40], I, J)
    assert [x for x, _ in out["numpy"]] == [x for x, _ in out["compiled"]]
    assert sum(x is not None for x, _ in out["numpy"]) >= 2  # contacts and pass-throughs were exercised
    np.testing.assert_allclose([c for _, c in out["compiled"]], [c for _, c in out["numpy"]], rtol=1e-13, atol=0)
    # the offsets are sums of terms of the shape's size: their round-off is ~1e-16 of it (2.7e-19 measured on a
    # gap of 2.5e-6, the sums' order differing), not of the gap
    (d0, o0), (d1, o1) = out["numpy distances"], out["compiled distances"]
    size = np.max(np.abs(shapes[40]))
    np.testing.assert_allclose(d1, d0, rtol=0, atol=1e-15 * size)
    np.testing.assert_allclose(o1, o0, rtol=0, atol=1e-15 * size)

# --- configuration --------------------------------------------------------------------------------------------------
def test_numerics_attractor_values():
    assert Numerics().attractor == "on"
    assert Numerics(attractor="off").attractor == "off"
    with pytest.raises(ConfigError, match="numerics.attractor"):
        Numerics(attractor="yes")
    with pytest.raises(ConfigError, match="numerics.attractor_wall_time_max"):
        Numerics(attractor_wall_time_max=0.0)


def test_periodic_is_a_status_and_a_success():
    from rodsim import status
    from rodsim.result import Result

    assert "periodic" in status.CASE and "periodic" in status.SUCCESS
    r = Result(rodsim.preset("abf"), Numerics(), "periodic", "test")
    assert r.success


def test_json_carries_the_attractor_keys_of_the_contract():
    from rodsim.result import Result

    sw = rodsim.preset("abf")
    rec = {"attractor": "periodic", "self_contact": False, "period": 3e-4, "U_mean": 2e-3, "omega_mean": 2e4,
           "delta_U_mean": -3e-4, "amplitude": 1e-5, "amplitude_s": 1e-5, "cycles": 31, "tilt_mean_deg": 0.0,
           "lab_rate": 13.0, "error_estimate": {"period": 1e-10, "U_mean": 1e-7, "omega_mean": 1e-3,
                                                 "delta_U_mean": 1e-7, "amplitude": 1e-9, "amplitude_s": 1e-9,
                                                 "tilt_mean_deg": 0.0, "lab_rate": 1e-2}}
    d = Result(sw, Numerics(), "periodic", "m", U=2.3e-3, U0=2.35e-3, attractor=rec).to_dict()
    for k in ("attractor", "period", "U_mean", "omega_mean", "delta_U_mean", "amplitude", "cycles", "self_contact"):
        assert k in d, k
    assert d["attractor"] == "periodic" and d["status"] == "periodic" and d["success"] is True
    assert d["U_mean"] == 2e-3 and d["error_estimate"]["U_mean"] == 1e-7 and d["error_estimate"]["period"] == 1e-10
    # a steady state is its own attractor
    d = Result(sw, Numerics(), "steady", "m", U=2.3e-3, U0=2.35e-3, omega=1.0).to_dict()
    assert d["attractor"] == "steady" and d["period"] is None and d["amplitude"] == 0.0 and d["cycles"] == 0
    d = Result(sw, Numerics(), "not_steady", "m").to_dict()
    assert d["attractor"] is None
    # another steady state the swimmer settled on (polished, with the levels' bars): its U is U_mean; an unsettled
    # attractor's U_mean stays the unstable steady state's
    rec = dict(rec, attractor="steady", period=None, U_mean=1.02e-2, error_estimate=dict(rec["error_estimate"],
                                                                                          period=None, U_mean=1.2e-8))
    d = Result(sw, Numerics(), "not_steady", "m", U=1.06e-2, U0=1.04e-2, attractor=rec).to_dict()
    assert d["attractor"] == "steady" and d["status"] == "not_steady" and d["period"] is None
    assert d["U_mean"] == 1.02e-2 and d["error_estimate"]["U_mean"] == 1.2e-8
    d = Result(sw, Numerics(), "not_steady", "m", U=1.06e-2, U0=1.04e-2,
               attractor=dict(rec, attractor="unsettled", error_estimate=None)).to_dict()
    own = Result(sw, Numerics(), "not_steady", "m", U=1.06e-2, U0=1.04e-2).to_dict()
    assert d["attractor"] == "unsettled" and d["U_mean"] == own["U_mean"] != 1.02e-2


# --- the run path, end to end, in seconds ---------------------------------------------------------------------------
def test_an_unstable_run_is_followed_to_its_attractor_within_its_budget():
    """abf at 34 nodes, P = 8 (about 2 P_c): rodsim.run finds the unstable steady state, then follows it with the
    attractor's IDA stepper, section and budget (5 s: periodic or unsettled). The unstable mode the search
    refines is the stability check's eigenvalue: measured differences 9e-5 1/s (real) and 5e-5 rad/s
    (imaginary) against the refinement's own error bound 1.5e-4 1/s."""
    from rodsim.status import ATTRACTORS, NOT_STEADY, PERIODIC, UNSTABLE
    from rodsim.steady.drive import scaled

    sw0 = rodsim.preset("abf")
    r = rodsim.run(scaled(sw0, 8.0 / sw0.P), Numerics(nodes=34, extrapolate=False, attractor_wall_time_max=5.0))
    assert r.stability["verdict"] == UNSTABLE
    a = r.attractor
    assert a is not None and a["attractor"] in ATTRACTORS and a["message"]
    assert r.status == (PERIODIC if a["attractor"] == PERIODIC else NOT_STEADY)
    m = a["mode"]
    assert abs(m["growth_rate"] - r.stability["growth_rate"]) <= m["eigenvalue_error"]
    assert abs(m["frequency"] - abs(r.stability["growth_frequency"])) <= m["eigenvalue_error"]
    d = r.to_dict()
    assert d["attractor"] == a["attractor"] and d["cycles"] == a["cycles"] and d["self_contact"] is False


def test_the_lab_rate_error_is_at_least_that_of_its_two_parts():
    """lab_rate = omega_mean + sense 2 pi/T: its own Richardson and tolerance terms can cancel where the parts' errors
    do not (measured at abf 1.2 P_c against a 10x tighter run: own terms 0.0149 rad/s, actual 0.026 rad/s)."""
    from types import SimpleNamespace

    from rodsim.dynamics.attractor import QUANTITIES, _combine

    T0, w0 = 3.0e-4, 21112.0

    def level(dT):
        # omega_mean's error cancels the period's in the lab rate to first order
        v = {q: 1.0 for q in QUANTITIES}
        v.update(period=T0 + dT, omega_mean=w0 - 2 * math.pi * dT / T0**2)
        v["lab_rate"] = v["omega_mean"] - 2 * math.pi / v["period"]
        return (None, SimpleNamespace(cycles=[]), v)

    per_level = [level(16e-9), level(4e-9), level(1e-9)]  # second order in h: the levels terms vanish
    vals0 = per_level[0][2]
    tight = level(16e-9 + 1e-10)[2]  # the tolerance check moves both parts, not the lab rate
    values, err, terms = _combine(per_level, vals0, tight)
    own = terms["lab_rate"]["levels"] + terms["lab_rate"]["time_tolerance"] + terms["lab_rate"]["cycles"]
    parts = err["omega_mean"] + 2 * math.pi * err["period"] / values["period"] ** 2
    assert parts > 0
    assert own < 1e-3 * parts  # the cancellation the rule guards against (own: second order in dT)
    assert err["lab_rate"] == pytest.approx(parts, rel=1e-12, abs=0)


def test_the_hopf_multiplier_is_the_landau_amplitudes_relaxation_over_a_period():
    """The prior of the slowest multiplier, exp(-2 Re lambda T): the amplitude equation A' = sigma A - c A^3 integrated
    over one period from just off its fixed point (abf at 1.2 P_c: sigma = 25.97 1/s, T = 2.978e-4 s; its measured
    multiplier 0.9835 against 0.9847)."""
    from scipy.integrate import solve_ivp

    from rodsim.dynamics.attractor import hopf_multiplier

    sigma, T, c = 25.97, 2.978e-4, 3.0
    A_sat = math.sqrt(sigma / c)
    mus = []
    for eps in (1e-4, 2e-4):
        sol = solve_ivp(lambda t, A: sigma * A - c * A**3, (0.0, T), [A_sat * (1 + eps)], rtol=1e-12, atol=1e-15)
        mus.append((sol.y[0, -1] / A_sat - 1) / eps)
    mu = 2 * mus[0] - mus[1]  # the linear part (the deviation's quadratic term removed)
    assert hopf_multiplier(sigma, T) == pytest.approx(mu, rel=1e-8, abs=0)
    assert math.isnan(hopf_multiplier(-1.0, T)) and math.isnan(hopf_multiplier(sigma, math.inf))
