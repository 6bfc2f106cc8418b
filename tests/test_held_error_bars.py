"""The error bars of ``scripts/held_error_bars.py`` (the held helix's folded states, docs/attractor.md 4.5).

The levels there are 12, 18 and 24 intervals per turn (spacings not halving), so the observed order and the
Richardson value are those of non-uniform spacings: checked here on sequences with known expansions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import load_script

H = [1 / 12, 1 / 18, 1 / 24]


@pytest.fixture(scope="module")
def eb():
    load_script("irregular_stats.py", "irregular_stats")  # imported by name by the script
    return load_script("held_error_bars.py", "rodsim_held_error_bars")


@pytest.mark.parametrize("p", [1.3, 2.0, 3.0, 4.0])
def test_the_observed_order_of_a_pure_power_is_that_power(eb, p):
    q = [0.7 + 0.3 * h**p for h in H]
    assert eb.observed_order(H, q) == pytest.approx(p, rel=1e-8, abs=0)


def test_the_order_is_undefined_when_the_differences_change_sign(eb):
    assert math.isnan(eb.observed_order(H, [1.0, 1.1, 1.05]))


def test_richardson_removes_the_h2_term_and_its_estimate_bounds_an_h4_remainder(eb):
    q_inf, c = 1.3, -0.5
    assert eb.richardson(H, [q_inf + c * h**2 for h in H]) == pytest.approx(q_inf, rel=1e-14, abs=0)
    # with an h^4 term: R - q = -d h1^2 h2^2 (the two finest levels), R' - q = -d h0^2 h1^2, so the estimate
    # |R - R'| = |d| h1^2 (h0^2 - h2^2) is (h0^2 - h2^2)/h2^2 = 3 times the actual error at 12/18/24 per turn
    for d in (0.2, -0.2, 1.0):
        q = [q_inf + c * h**2 + d * h**4 for h in H]
        R, e, p, how = eb.levels_term(H, q)
        assert how.startswith("order 2")
        assert e == pytest.approx(3.0 * abs(R - q_inf), rel=1e-9, abs=0)


def test_levels_without_an_order_give_the_finest_with_the_largest_difference(eb):
    R, e, p, how = eb.levels_term(H, [1.0, 1.004, 1.003])
    assert (R, how) == (1.003, "finest level, largest difference")
    assert e == pytest.approx(0.004, rel=1e-12, abs=0)


def test_a_split_cycle_is_merged_with_its_shorter_neighbour_and_keeps_the_larger_maximum(eb):
    periods = [7.0, 7.1, 3.0, 4.2, 7.0, 2.0, 5.0, 7.2]
    amps = [1.30, 1.31, 1.28, 1.32, 1.30, 1.25, 1.33, 1.29]
    recs = [dict(period=t, amplitude=a) for t, a in zip(periods, amps)]
    out = eb.merged(recs)
    assert [c["period"] for c in out] == pytest.approx([7.0, 7.1, 7.2, 7.0, 7.0, 7.2], rel=1e-14, abs=0)
    assert [c["amplitude"] for c in out] == [1.30, 1.31, 1.32, 1.30, 1.33, 1.29]
    assert sum(c["period"] for c in out) == pytest.approx(sum(periods), rel=1e-14, abs=0)


def test_the_recorded_folded_orbit_converges_at_order_two_in_amplitude(eb):
    """The stored logs of the 1.1 P_c folded orbit (three levels, docs/data/held/): the amplitude's levels differ
    at the order the discretisation predicts (2), so its Richardson value is an estimate and not a guess."""
    P, runs = eb.STATES["A11"]
    lvl = {}
    for r in runs:
        if r.per_turn not in lvl or r.rtol < lvl[r.per_turn].rtol:
            lvl[r.per_turn] = r
    q = [eb.run_values(lvl[K])[0]["amplitude"][0] for K in (12, 18, 24)]
    assert abs(eb.observed_order(H, q) - 2.0) < 0.25
    assert np.all(np.diff(q) > 0)


def test_a_window_of_cycles_uses_only_those_cycles(eb, tmp_path, monkeypatch):
    """``Run.last`` cuts the log at a cycle, so that runs of different lengths are compared over one window."""
    import gzip
    import json

    recs = [dict(cycle=k, period=2.0 if k % 2 else 1.0, force_mean=0.1 * k, amplitude=1.0 + 0.01 * k)
            for k in range(1, 41)]
    with gzip.open(tmp_path / "w.jsonl.gz", "wt") as f:
        f.writelines(json.dumps(c) + "\n" for c in recs)
    monkeypatch.setattr(eb, "DATA", str(tmp_path))
    v, n = eb.run_values(eb.Run(12, 1e-9, "w", skip=10, last=30))
    assert n == 20
    w = np.array([c["period"] for c in recs[10:30]])
    f_ = np.array([c["force_mean"] for c in recs[10:30]])
    assert v["force"][0] == pytest.approx(np.sum(w * f_) / np.sum(w), rel=1e-14, abs=0)


def test_the_trend_recovers_a_linear_drift_exactly_and_finds_none_in_a_stationary_series(eb):
    """Period-weighted batch means of ``q = a + b t`` lie on the line at their weighted mean times, so the fitted
    change is ``b`` times the span of those times with no residual; a stationary series gives a change within a
    few of its standard errors, and the drift term counts only a significant change."""
    rng = np.random.default_rng(3)
    w = rng.uniform(6.0, 8.0, 400)
    t = np.cumsum(w) - 0.5 * w
    d, e = eb.trend(0.2 + 1e-4 * t, w)
    n = 40
    tc = [np.sum(t[i * n:(i + 1) * n] * w[i * n:(i + 1) * n]) / np.sum(w[i * n:(i + 1) * n]) for i in (0, 9)]
    assert d == pytest.approx(1e-4 * (tc[1] - tc[0]), rel=1e-10, abs=0)
    assert e < 1e-10 * abs(d)
    assert eb.drift_term([(d, e)]) == pytest.approx(0.5 * abs(d), rel=1e-14, abs=0)
    # white noise: change / error is Student-t with 8 degrees of freedom (std sqrt(8/6) = 1.155, P(|t| >= 3) =
    # 0.017, DRIFT_T's false-drift rate); over 1000 series the binomial sd of that count is 4.1, the bounds +-3 sd
    r = np.array([d / e for d, e in (eb.trend(rng.normal(0.0, 1.0, 400), w) for _ in range(1000))])
    assert np.std(r) == pytest.approx(math.sqrt(8 / 6), rel=0.1, abs=0)
    assert 5 <= np.sum(np.abs(r) >= eb.DRIFT_T) <= 29
    assert eb.drift_term([(0.1, 1.0)]) == 0.0


def test_the_extrapolated_value_carries_its_levels_standard_errors(eb):
    """Richardson's value is linear in the levels, ``R = (1 + c) q2 - c q1``: its standard error from independent
    levels is that combination's, checked against the spread of R over sampled levels."""
    rng = np.random.default_rng(7)
    se = [0.0, 2e-5, 1e-5]
    Rs = [eb.richardson(H, [1.0 + s * rng.normal() for s in se]) for _ in range(20000)]
    # the sample std of 20000 normal draws has a relative standard error of 1/sqrt(40000) = 0.005
    assert np.std(Rs) == pytest.approx(eb.richardson_se(H, se), rel=0.02, abs=0)
    c = H[2] ** 2 / (H[1] ** 2 - H[2] ** 2)
    assert c == pytest.approx(9 / 7, rel=1e-14, abs=0)
