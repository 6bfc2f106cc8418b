"""abf in free motion past its loss of stability (issue 21, docs/attractor.md 4.1): a slowly converging cycle.

At 1.2 P_c (P = 14.52; the default resolution's base level, 194 nodes) the whirling orbit attracts along one real multiplier near the Hopf normal
form's ``exp(-2 Re lambda T)`` = 0.9929, on which the rank-2 RRE fails; the search reaches it along that
multiplier (``slowmode.slow_step``). About 150 cycles, ~3 min on an idle core. At 12 intervals per turn (98 nodes)
IDA used to stop during the growth, at the restart after a Landau jump made on an earlier jump's transient
(``extrapolation.landau_jump_factor``); the coarse test checks that level reaches its orbit (~2 min).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest

import rodsim
from rodsim.dynamics import find_attractor
from rodsim.dynamics import returnmap as rm
from rodsim.dynamics import trajectory as tr
from rodsim.params import Numerics

from test_attractor import _continued

pytestmark = pytest.mark.slow

P = 14.52  # 1.2 x the Richardson P_c 12.10 (docs/free_motion.md 9)
WALL = 1800.0


@pytest.fixture(scope="module")
def free():
    sw0 = rodsim.preset("abf", motion="free")
    nu = Numerics()
    nu1 = dataclasses.replace(nu, nodes=nu.nodes_for(sw0), extrapolate=False)
    d, y, st, _ = _continued(sw0, P, nu1, n=8)
    lam = complex(st.growth_rate, st.growth_frequency) / d.scales.rate
    a = find_attractor(d.swimmer, nu1, d, y, lam, deadline=time.perf_counter() + WALL, levels=False)
    return d, y, lam, a


def test_free_motion_at_1_2_pc_is_a_periodic_orbit_reached_along_one_slow_real_multiplier(free):
    d, y, lam, a = free
    assert a.kind == "periodic", a.message
    base = a.levels[0]
    assert base["slow_steps"] >= 1, base
    # the slow multiplier against the Hopf normal form's: MEASURED here 0.99263 against 0.99288, (1 - mu) 1.035 x
    # (1 - mu_Hopf); over successive windows of 16 plain cycles of a long run 0.9921-0.9928, i.e. up to 1.12 x.
    # The margin 0.25 is SLOW_AGREE's, the halves' agreement the measurement itself is accepted on
    mu_h = math.exp(-2.0 * lam.real * a.values["period"] / d.scales.time)
    assert abs((1.0 - base["slow_multiplier"]) / (1.0 - mu_h) - 1.0) < 0.25
    assert 15.0 < a.values["tilt_mean_deg"] < 25.0  # measured 20.052 deg: whirling and tilted, not the start's 0.6


def test_the_accepted_orbit_stays_put_under_plain_integration(free, monkeypatch):
    d, y, lam, a = free
    base = a.levels[0]
    monkeypatch.setattr(tr, "_after_cycle", lambda *args, **kw: None)  # plain: no jumps, no extrapolation
    n = 16
    la = tr.follow(d, dataclasses.replace(Numerics(), nodes=d.N, extrapolate=False), y, a.y_cross, sigma=lam.real, period=a.values["period"] / d.scales.time,
                   deadline=time.perf_counter() + WALL, rtol=base["rtol"], linear_start=False, max_cycles=n,
                   keep_last=False)
    assert len(la.cycles) == n, la.message
    shape = np.concatenate([d.pos_idx[:-1].ravel(), d.th_idx])
    S = np.array([c.y_cross[shape] for c in la.cycles[1:]])  # the first carries the restart's transient
    size = float(np.max(np.abs(S[-1] - np.asarray(y)[shape])))
    drift = float(np.max(np.abs(rm.trend(S)[0]))) / size
    tail = base["tail_factor"]
    # a fixed point of the return map to the acceptance's tolerance: the remaining distance drift x tail below
    # TAIL_TOL (1e-4); MEASURED 1.2e-8 x 149 = 1.8e-6
    assert drift * tail < tr.TAIL_TOL, (drift, tail)
    # and the mean speed of those cycles lies within the accepted orbit's cycles term of its U_mean: MEASURED
    # 5.1e-9 m/s against a term of 7.6e-6 (the term is pessimistic: its window still holds the restart's
    # transient; docs/attractor.md 4.1)
    U = np.array([c.U_mean for c in la.cycles[1:]]) * d.scales.speed
    assert abs(float(np.mean(U)) - a.values["U_mean"]) <= a.error_terms["U_mean"]["cycles"]


P_C_98 = 12.541  # P_c at 12 intervals per turn (98 nodes): scripts/attractor_study.py --case abf-free --intervals-per-turn 12


@pytest.fixture(scope="module")
def coarse():
    sw0 = rodsim.preset("abf", motion="free")
    nu = Numerics(intervals_per_turn=12)
    nu1 = dataclasses.replace(nu, intervals_per_turn=nu.per_turn(sw0), extrapolate=False)
    nu1 = dataclasses.replace(nu1, nodes=nu1.nodes_for(sw0))
    d, y, st, _ = _continued(sw0, 1.2 * P_C_98, nu1)
    lam = complex(st.growth_rate, st.growth_frequency) / d.scales.rate
    return d, find_attractor(d.swimmer, nu1, d, y, lam, deadline=time.perf_counter() + WALL, levels=False), y, lam


def test_coarse_free_motion_grows_to_its_orbit(coarse):
    # at 12 intervals per turn IDA stopped during the growth (23 cycles in, at 0.39 L): a second Landau jump made
    # on the first one's transient (extrapolation.landau_jump_factor). Now the level is periodic
    d, a = coarse[:2]
    assert d.N == 98
    assert a.kind == "periodic", a.message
    L = d.swimmer.L
    # against the default base level's orbit (194 nodes, 4.1): 0.7788 L and 20.056 deg. MEASURED here 0.7848 L
    # (0.77 % above) and 20.21 deg (0.15 deg above). The margins are the next refinement's own changes, 194 -> 386
    # nodes: +2.3 % in amplitude (31.151 -> 31.862 um) and 0.36 deg in tilt (20.056 -> 20.418)
    assert abs(a.values["amplitude"] / L / 0.7788 - 1.0) < 0.023
    assert abs(a.values["tilt_mean_deg"] - 20.056) < 0.36


def test_a_recentred_orientation_chart_integrates_the_same_orbit(coarse, monkeypatch):
    """The orientation chart re-centred (rodsim.orientation; the 1.5 P_c orbit tilts through 90 deg, where the
    body's chart ends): plain integration from the accepted 98-node orbit (tilt 20 deg) with ``CHART_TURN`` at 5
    deg, so that the integration chart is re-centred at the first sample (an IDA restart) and the crossing gauge's
    at the first crossing, gives the cycles of the body's chart to within what an IDA restart alone moves them
    (the same re-centring with the identity for the chart: the same coordinates, a restart). MEASURED over 6
    cycles, the largest difference from the body chart's run, re-centred / restart alone (and, for scale, the
    run at ``rtol / 10``): crossing shape 1.70e-7 / 5.73e-7 (5.6e-8), orientation 2.28e-6 / 7.72e-6 (1.4e-7),
    amplitude 5.8e-7 / 2.1e-6, mean tilt 2.5e-6 / 8.4e-6 rad, U_mean 3.3e-6 / 1.15e-5, period 2.36e-8 / 7.0e-8:
    0.28-0.34 of the restart's; asserted below 1. (A restart moves the path by 10-70x what the tolerance's
    tenfold refinement does: IDA's order and step history start afresh.)"""
    from rodsim import orientation as O

    d, a, y, lam = coarse
    assert a.kind == "periodic", a.message
    monkeypatch.setattr(tr, "_after_cycle", lambda *args, **kw: None)  # plain: no jumps, no extrapolation
    nu = dataclasses.replace(Numerics(), nodes=d.N, extrapolate=False)
    rtol = a.levels[0]["rtol"]

    def run(r):
        return tr.follow(d, nu, y, a.y_cross, sigma=lam.real, period=a.values["period"] / d.scales.time,
                         deadline=time.perf_counter() + WALL, rtol=r, linear_start=False, max_cycles=6,
                         keep_last=False)

    body = run(rtol)
    monkeypatch.setattr(O, "CHART_TURN", math.radians(5.0))
    turned = run(rtol)
    monkeypatch.setattr(O, "centred", lambda e: np.eye(3))
    ident = run(rtol)
    assert len(body.cycles) == len(turned.cycles) == len(ident.cycles) == 6, (body.message, turned.message)
    assert body.frames.charts == 0 and turned.frames.charts >= 1 and turned.frames.anchor_charts >= 1
    assert d.ref.e_chart is None  # the search put the rest reference back
    shape = np.concatenate([d.pos_idx[:-1].ravel(), d.th_idx])

    def observed(la):
        # per cycle: the crossing state's shape, its orientation in the body's axes, and the cycle's means
        return dict(shape=np.array([c.y_cross[shape] for c in la.cycles]),
                    e=np.array([O.vector(*c.y_cross[d.ie], la.ref.e_chart) for c in la.cycles]),
                    **{q: np.array([getattr(c, q) for c in la.cycles])
                       for q in ("amplitude", "tilt_mean", "U_mean", "period")})

    b, c, i = observed(body), observed(turned), observed(ident)
    for q in b:
        chart, restart = float(np.max(np.abs(c[q] - b[q]))), float(np.max(np.abs(i[q] - b[q])))
        assert chart < restart, (q, chart, restart)


def test_free_motion_at_1_5_pc_turns_over_to_the_stable_steady_state_of_the_reversed_torque():
    """At 1.5 P_c (98 nodes) the whirling orbit does not settle: its mean tilt creeps from 19 to 27 deg over ~300
    cycles, then runs away, and the swimmer turns over (the torque direction through 90 deg of tilt, where the
    body's orientation chart ends: rodsim.orientation) and settles head first on a stable steady state, 179.5 deg
    from its first orientation (docs/attractor.md 3.3). The body-frame equations see only ``M e``, so that state is
    the steady state of the reversed torque, which the steady engine computes on its own: the attractor's polished
    state (Newton, the stability check, the 194-node level) must be it. MEASURED (AMD EPYC, 2 cores, another run on
    the other core): 348 cycles, 454 s; U_mean 1.0576330e-2 against the reversed run's -U 1.0576330e-2 (5e-16
    relative: two Newton solves to ``newton_tol`` 1e-12, asserted 1e-10), its error estimate 1.8097e-5 against
    1.8097e-5 (6e-11 relative, asserted 1e-8); tilt 179.5012 deg; rightmost eigenvalue -827.8 1/s."""
    from rodsim.status import STEADY
    from rodsim.steady.drive import scaled

    sw0 = rodsim.preset("abf", motion="free")
    nu = Numerics(intervals_per_turn=12, levels=2)
    nu = dataclasses.replace(nu, intervals_per_turn=nu.per_turn(sw0))
    nu1 = dataclasses.replace(nu, nodes=nu.nodes_for(sw0), extrapolate=False)
    P = 1.5 * P_C_98
    d, y, st, _ = _continued(sw0, P, nu1)
    lam = complex(st.growth_rate, st.growth_frequency) / d.scales.rate
    sw = scaled(sw0, P / sw0.P)
    a = find_attractor(sw, nu, d, y, lam, deadline=time.perf_counter() + WALL, levels=True)
    assert a.kind == STEADY and a.complete, a.message
    assert a.levels[0]["steady_stability"] == "stable"
    assert a.values["tilt_mean_deg"] > 170.0
    assert d.ref.e_chart is None
    rev = rodsim.run(dataclasses.replace(sw, torque=-sw.torque), nu)
    assert rev.status == "steady", rev.message
    assert abs(a.values["U_mean"] + rev.U) <= 1e-10 * abs(rev.U)
    assert abs(a.values["omega_mean"] + rev.omega) <= 1e-10 * abs(rev.omega)
    assert abs(a.error_estimate["U_mean"] - rev.error_estimate["U"]) <= 1e-8 * rev.error_estimate["U"]
