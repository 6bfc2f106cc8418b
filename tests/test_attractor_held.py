"""The held rotating helix just past its loss of stability: a mode that grows by 2.3e-4 per cycle is followed, not
accepted as a periodic orbit (issue 21; docs/attractor.md 2.5).

abf's helix, mode = rotation, translation = held, no head, 12 intervals per turn (98 nodes), at P = 1.5 P_c with
P_c = 12431 (mu omega L^4/EI) measured by ``scripts/attractor_study.py --case rotation --intervals-per-turn 12``.
Before the fix IDA's damping at rtol = 1e-6 cancelled the growth (measured 0.03 Re lambda) and the run was accepted
as ``periodic`` after 9 cycles at 1.1 times the start's amplitude.
"""

from __future__ import annotations

import dataclasses
import itertools
import time

import numpy as np
import pytest

import rodsim
from rodsim.dynamics.attractor import _steady_scale
from rodsim.dynamics.mode import start_state, unstable_mode
from rodsim.dynamics.trajectory import JUMP_CEILING, START_FRACTION, follow
from rodsim.params import Numerics
from rodsim.status import PERIODIC
from rodsim.steady import newton_steady
from rodsim.steady import stability as S
from rodsim.steady.drive import from_phys, scaled, to_phys
from rodsim.swimmer import SwimmerDAE

P_C = 12431.0


@pytest.fixture(scope="module")
def held_at_1_5():
    """The held helix's unstable steady state at 1.5 P_c (continued in P), its mode and perturbed start."""
    sw0 = rodsim.preset("abf", mode="rotation", translation="held", head_radius=0.0, rotation_rate=1000.0)
    nu = Numerics(intervals_per_turn=12)
    nu = dataclasses.replace(nu, intervals_per_turn=nu.per_turn(sw0), extrapolate=False)
    nu = dataclasses.replace(nu, nodes=nu.nodes_for(sw0))
    prev = None
    for P in list(np.geomspace(50, 5e3, 12)) + list(np.geomspace(5e3, 1.5 * P_C, 24)):  # continuation
        d = SwimmerDAE(scaled(sw0, P / sw0.P), nu)
        nr = newton_steady(d, d.initial_state() if prev is None else from_phys(d, prev), max_iter=60, reuse=False)
        assert nr.converged, nr.message
        prev = to_phys(d, nr.y)
    st = S.assess(d, nr.y)
    assert st.growth_rate > 0
    mode = unstable_mode(d, nr.y, complex(st.growth_rate, st.growth_frequency) / d.scales.rate)
    y0 = start_state(d, nr.y, mode, START_FRACTION * _steady_scale(d, nr.y), sign=1.0)
    return d, nu, nr.y, mode, y0


def test_a_barely_growing_mode_of_the_held_rotating_helix_is_grown_not_accepted(held_at_1_5):
    d, nu, y_star, mode, y0 = held_at_1_5
    la = follow(d, nu, y_star, y0, sigma=mode.lam.real, period=mode.period, deadline=time.perf_counter() + 600.0,
                rtol=1e-6, max_cycles=12)
    assert la.kind != PERIODIC, la.message
    # the tolerance was tightened and the mode grew: measured 1500x the first cycle's amplitude by cycle 12
    # (0.05 L; growth 0.96-0.99 Re lambda at rtol 1e-8); 100x leaves room for a jump fewer
    assert la.tightenings >= 1 and la.rtol_used <= 1e-8
    assert la.cycles[-1].amplitude > 100 * la.cycles[0].amplitude
    assert la.growth and all(abs(g / mode.lam.real - 1) <= 0.05 for _, g in la.growth)


@pytest.mark.slow
def test_the_held_helix_is_jumped_far_beyond_the_ceiling_while_its_growth_stays_near_linear(held_at_1_5):
    # docs/attractor.md 4.5: at Re lambda T = 2.3e-4 an e-folding is ~4300 cycles; the far jumps (trajectory.
    # SLOW_GROWTH) take the deviation from 0.05 L to ~0.7 L in ~30 cycles, each measured only once its transient
    # has settled, and stop where the growth slows (the Landau law)
    d, nu, y_star, mode, y0 = held_at_1_5
    sigma = mode.lam.real
    seen = []
    la = follow(d, nu, y_star, y0, sigma=sigma, period=mode.period, deadline=time.perf_counter() + 900.0,
                rtol=1e-8, max_cycles=45, on_cycle=lambda c, g, rec: seen.append((c.amplitude, g, rec.jumps)))
    assert la.kind != PERIODIC, la.message
    assert la.far_jumps >= 5
    # measured 0.71 L at cycle 45 (0.39 L at cycle 32 before the last jump): beyond 6x the ceiling
    assert la.cycles[-1].amplitude > 6 * JUMP_CEILING
    # the growth read on the cycle each jump was made from (a settled one): near linear to 0.2 L (measured 0.98,
    # 0.96, 0.94 of Re lambda at 0.05, 0.10, 0.20 L), slowed at 0.39 L: the Landau law. There the edges have turned
    # past 120 deg and the frames re-base on every sample (docs/attractor.md 2.8): the DAE then leaves out no
    # reference spin, and its linear rate is that of frames re-based at the steady state (measured 15.40 against
    # 13.36 1/s in the rest gauge), against which the growth at 0.39 L reads 0.81 (0.936 of the rest gauge's Re
    # lambda; 0.82 in the rest gauge itself before the re-based frames)
    sigma_tp = S.assess_rebased(d, y_star).growth_rate / d.scales.rate
    before = {}
    for (a0, g0, j0), (_, _, j1) in itertools.pairwise(seen):
        if j1 > j0:
            before[round(a0, 2)] = g0 / sigma
    far = {a: r for a, r in before.items() if a >= JUMP_CEILING}
    assert far, before
    assert all(r > 0.9 for a, r in far.items() if a <= 0.25), far
    assert any(0.6 < r * sigma / sigma_tp < 0.9 for a, r in far.items() if a > 0.3), (far, sigma_tp / sigma)


def test_plain_integration_makes_no_jumps_and_no_restarts(held_at_1_5):
    """``accelerate=False`` (the check that the held helix's irregular regime is not the accelerations' making,
    docs/attractor.md 4.5): the start is integrated through, nothing rescaled or extrapolated."""
    d, nu, y_star, mode, y0 = held_at_1_5
    la = follow(d, nu, y_star, y0, sigma=mode.lam.real, period=mode.period, deadline=time.perf_counter() + 600.0,
                rtol=1e-6, max_cycles=6, accelerate=False)
    assert (la.jumps, la.extrapolations, la.slow_steps, la.tightenings, la.restarts) == (0, 0, 0, 0, 1), la.message
    # the mode grows by exp(sigma T) = 1 + 2.3e-4 per cycle, so plain cycles keep the start's amplitude to 0.2%
    # over 6 cycles, where the accelerated search of the test above had it 1500x larger by cycle 12
    amps = [c.amplitude for c in la.cycles]
    assert len(amps) == 6 and max(amps) < 1.01 * amps[0], amps


def test_a_state_is_carried_to_another_drive_through_physical_units(held_at_1_5):
    """``scripts/held_orbit.py refine --P`` (the folded regime followed down in P, docs/attractor.md 4.5): the
    unknowns are displacements and twists over ``eps = P``, so a state of one drive starts another only through
    :func:`to_phys` / :func:`from_phys`. The carried state has the same shape and consistent rates at once; the
    unknowns copied as they are describe a shape 1.5/1.4 times as deformed, far from consistent."""
    d, nu, y_star, mode, y0 = held_at_1_5
    d2 = SwimmerDAE(scaled(d.swimmer, 1.4 / 1.5), d.numerics)
    assert d2.eps == pytest.approx(d.eps * 1.4 / 1.5, rel=1e-14)
    y2 = from_phys(d2, to_phys(d, y0))
    a, b = d.unpack(y0), d2.unpack(y2)
    # through the positions X = x_ref + dX (O(1) in L): a rounding of X's size, 1.1e-16 L, then two of eps's
    np.testing.assert_allclose(b.dX, a.dX, rtol=1e-15, atol=4 * np.finfo(float).eps * np.max(np.abs(d.ref.x)))
    np.testing.assert_allclose(b.th, a.th, rtol=1e-15, atol=0)

    def inconsistency(dae, y):
        yy, yp = dae.consistent_rates(y)
        return float(np.max(np.abs(dae.residual(yy, yp))))

    carried, copied = inconsistency(d2, y2), inconsistency(d2, np.array(y0))
    # measured 1.2e-15 (round-off: the residual's terms are O(1)) against 6.5 copied as they are
    assert carried < 1e-12 and copied > 1e-2, (carried, copied)
