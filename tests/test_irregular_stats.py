"""The statistics of ``scripts/irregular_stats.py`` on sequences whose answers are known in closed form.

They turn the per-cycle means of an irregular regime (the held helix past its buckling, docs/attractor.md 4.5)
into time averages with a standard error, and say whether the section sequence is deterministic.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import load_script

@pytest.fixture(scope="module")
def stats():
    return load_script("irregular_stats.py", "rodsim_irregular_stats")


def _ar1(phi, n, rng):
    x = np.empty(n)
    x[0] = rng.standard_normal() / math.sqrt(1 - phi**2)
    e = rng.standard_normal(n)
    for k in range(1, n):
        x[k] = phi * x[k - 1] + e[k]
    return x


def test_the_autocorrelation_time_of_an_ar1_sequence_is_one_plus_phi_over_one_minus_phi(stats):
    rng = np.random.default_rng(1)
    tau = stats.tau_int(_ar1(0.6, 20000, rng))
    # exact 4; the estimate's relative standard deviation is sqrt(2 (2M + 1) / n) = 6.4% at its window M ~ 5 tau
    assert tau == pytest.approx(4.0, rel=3 * 0.064)


def test_batch_means_give_the_standard_error_of_a_correlated_mean(stats):
    rng = np.random.default_rng(2)
    phi, n, batches = 0.6, 2000, 10
    exact = math.sqrt((1 / (1 - phi**2)) * (1 + phi) / (1 - phi) / n)  # var_x tau / n
    se = [stats.batch_means(_ar1(phi, n, rng), np.ones(n), batches)[1] for _ in range(100)]
    # each estimate scatters by 1/sqrt(2 (batches - 1)) = 24%, their mean of 100 by 2.4%; batches of 200 samples
    # against tau = 4 bias it low by ~tau/200 = 2%
    assert np.mean(se) == pytest.approx(exact, rel=3 * 0.024 + 0.02)


def test_the_forecast_error_tells_quasi_periodic_from_chaotic_from_noise(stats):
    n = 2000
    k = np.arange(n)
    torus = np.cos(2 * math.pi * k * (math.sqrt(5) - 1) / 2)  # an irrational rotation: a circle, any horizon
    logistic = np.empty(n)
    logistic[0] = 0.3
    for j in range(1, n):
        logistic[j] = 4 * logistic[j - 1] * (1 - logistic[j - 1])  # Lyapunov exponent ln 2
    noise = np.random.default_rng(3).standard_normal(n)
    h = (1, 16)
    qp, ch, nz = (stats.prediction_error(r, horizons=h) for r in (torus, logistic, noise))
    # ~1000 library points on a curve: the nearest neighbour lies ~1e-3 of the range away, so an error of ~1e-3
    # of the standard deviation for the rotation at any horizon and for the logistic map at h = 1; the latter's
    # grows by 2 per step, past the sequence's own spread (2^16 1e-3) at h = 16; noise forecasts at sqrt(2)
    assert qp[1] < 0.05 and qp[16] < 0.05
    assert ch[1] < 0.05 and ch[16] > 1.0
    # noise: sqrt(2), the rms of ~1000 errors scattering by 2.2% (0.031); 0.15 is 5 of those
    assert all(abs(e - math.sqrt(2)) < 0.15 for e in nz.values())


def test_a_quasi_periodic_sequence_puts_its_variance_in_its_lines_and_noise_does_not(stats):
    n = 2000
    k = np.arange(n)
    g1, g2 = (3 - math.sqrt(5)) / 2, math.sqrt(2) - 1  # below 1/2 per sample: no aliases
    torus = np.cos(2 * math.pi * g1 * k) + 0.5 * np.cos(2 * math.pi * g2 * k)  # two incommensurate lines
    lines = stats.spectral_peaks(torus, peaks=2)
    # the periods 1/g1 and 1/g2: a line placed between bins by the log-parabola, which is exact for a Gaussian lobe
    # and biased by a few hundredths of a bin for Hann's (measured 0.005 and 0.01 bin here); 0.1 bin allowed. The
    # Hann leakage beyond +-2 bins is ~1e-4 of a line; powers 1 : 0.25
    (T1, f1), (T2, f2) = lines
    assert T1 == pytest.approx(1 / g1, rel=0.1 / (n * g1)) and T2 == pytest.approx(1 / g2, rel=0.1 / (n * g2))
    assert f1 / f2 == pytest.approx(4.0, rel=0.01)
    assert sum(f for _, f in lines) > 0.99
    noise = stats.spectral_peaks(np.random.default_rng(4).standard_normal(n), peaks=3)
    # white noise: 5 bins of ~1000 hold 0.5% each on average; the largest of ~200 independent groups is a few times that
    assert sum(f for _, f in noise) < 0.1


def test_the_geometric_tail_recovers_the_limit_of_a_slow_approach(stats):
    j = np.arange(20)
    m = 1.29 - 0.02 * 0.85**j + 1e-5 * np.random.default_rng(5).standard_normal(20)
    a, r, rms = stats.geometric_tail(m)
    # the noise, 1e-5 a mean, reaches the limit amplified by ~1/(1 - r) = 6.7: 2e-4 is 3x that (measured 2e-5)
    assert a == pytest.approx(1.29, abs=2e-4) and r == pytest.approx(0.85, abs=5e-3) and rms < 2e-5


def test_a_locked_orbit_of_nine_crossings_spans_one_time(stats):
    """Nine cycles of a period-9 sequence of crossing times span one time (the folded held helix: 9.009 turns)."""
    per = 2 * math.pi * np.array([1.1, 0.9, 1.0, 1.05, 0.95, 1.0, 1.0, 0.92, 1.08]) * 9.009 / 9.0
    T = np.tile(per, 12)
    t0 = np.concatenate([[0.0], np.cumsum(T)[:-1]])
    recs = [dict(t0=float(a), period=float(b)) for a, b in zip(t0, T)]
    d = stats.spans(recs, 9, 36)
    assert len(d) == 36
    np.testing.assert_allclose(d, 9.009, rtol=1e-13)
    # eight cycles of it do not: their span depends on where they start
    assert np.ptp(stats.spans(recs, 8, 36)) > 0.1


def test_windows_of_one_orbit_give_its_time_average_at_any_phase(stats):
    """On a locked orbit of nine crossings every window of nine cycles is one period: its period-weighted mean is
    the orbit's time average, from whichever crossing it starts (here the sequence is entered mid-orbit); windows of
    eight are not (the folded held helix's crossings went from nine to eight per period at a tangency: the
    spans tell the two apart)."""
    per = np.array([1.1, 0.9, 1.0, 1.05, 0.95, 1.0, 1.0, 0.92, 0.35])
    force = np.array([6.4, 6.2, 6.3, 6.5, 6.45, 6.4, 6.35, 6.3, 4.5]) * 1e-3
    exact = float(np.sum(per * force) / np.sum(per))
    T, F = np.tile(per, 12)[4:], np.tile(force, 12)[4:]
    recs = [dict(period=2 * math.pi * float(a), force_mean=float(b)) for a, b in zip(T, F)]
    om = stats.orbit_means(recs, 9)
    assert len(om) == len(T) // 9
    np.testing.assert_allclose([m for _, m in om], exact, rtol=1e-14)
    np.testing.assert_allclose([a for a, _ in om], np.sum(per), rtol=1e-14)
    eight = stats.orbit_means(recs, 8)
    assert np.ptp([m for _, m in eight]) > 1e-5 and np.ptp([a for a, _ in eight]) > 0.1
