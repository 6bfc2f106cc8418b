"""A refined level of the attractor's error estimate starts from the coarser orbit without stretching the rod
(issue 21; docs/attractor.md 2.7).

Salmonella (motor, 45 deg) at 1.5 P_c, default resolution: the base orbit (146 nodes) bends the filament by 0.5 L
and turns its edges by up to 62 deg. The 290-node level used to start from its steady state plus the base orbit's
deviation interpolated, which stretched edges by 2.6e-3 (the orbit's own stretch is 1.4e-6): IDA's corrector
failed at t = 0, the refined levels were lost and the case had no error bars. P_c = 0.75567 was measured by
``scripts/attractor_study.py --case salmonella`` (146 nodes).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest

import rodsim
from rodsim.dynamics import extrapolation as X
from rodsim.dynamics import find_attractor
from rodsim.dynamics.attractor import level_start
from rodsim.dynamics.stepper import Stepper, StepperFailure, default_atol
from rodsim.dynamics.trajectory import _shape
from rodsim.params import Numerics
from rodsim.status import PERIODIC
from rodsim.steady import newton_steady
from rodsim.steady import stability as S
from rodsim.steady.drive import from_phys, scaled, to_phys
from rodsim.steady.start import interpolate_state
from rodsim.swimmer import SwimmerDAE

pytestmark = pytest.mark.slow

P_C = 0.75567


def _stretch(dae, y, y_ref) -> float:
    return float(np.max(np.abs(X.edge_lengths(dae, y) / X.edge_lengths(dae, y_ref) - 1.0)))


def test_salmonella_at_1_5_Pc_gets_its_refined_levels_and_error_bars():
    sw0 = rodsim.preset("salmonella")
    nu = Numerics()
    nu = dataclasses.replace(nu, intervals_per_turn=nu.per_turn(sw0))
    nu1 = dataclasses.replace(nu, nodes=nu.nodes_for(sw0), extrapolate=False)
    prev = None
    for P in np.geomspace(0.01, 1.5 * P_C, 16):  # continuation
        d = SwimmerDAE(scaled(sw0, P / sw0.P), nu1)
        nr = newton_steady(d, d.initial_state() if prev is None else from_phys(d, prev), max_iter=60, reuse=False)
        assert nr.converged, nr.message
        prev = to_phys(d, nr.y)
    y_star = nr.y
    st = S.assess(d, y_star)
    assert st.growth_rate > 0
    lam = complex(st.growth_rate, st.growth_frequency) / d.scales.rate
    a = find_attractor(d.swimmer, nu, d, y_star, lam, deadline=time.perf_counter() + 900, levels=True)
    assert a.kind == PERIODIC and a.complete, a.message
    lv = [r for r in a.levels if r["role"] in ("base", "level")]
    assert [r["nodes"] for r in lv] == [146, 290, 578]
    assert lv[0]["amplitude"] / d.swimmer.L > 0.4  # 0.5 L (measured 0.498): the large orbit of the failure
    # the refined levels from the coarser orbit: measured 11 and 3 cycles (26 at the base); margin 2x
    assert lv[1]["cycles"] <= 22 and lv[2]["cycles"] <= 6, [r["cycles"] for r in lv]
    # no level measured its slowest multiplier (measured: none did), so each was accepted with the Hopf prior's
    # tail exp(-2 sigma T)/(1 - exp(-2 sigma T)) = 24.6 (measured), not 1
    assert all(r["tail_factor"] > 10 for r in lv), [r["tail_factor"] for r in lv]
    # the second level's start scaled to its Landau amplitude: sqrt(Re lambda 290 / Re lambda 146) (measured 1.0088,
    # the orbits' amplitude ratio 1.0120)
    assert 1.0 < lv[1]["start_scale"] < lv[1]["amplitude"] / lv[0]["amplitude"], lv[1]["start_scale"]
    # every level at the base orbit's tolerance (tightened to 1e-8 there, measured) or tighter
    assert all(r["rtol"] <= lv[0]["rtol"] for r in lv)
    # the levels converge at second order (measured p = 1.995 U_mean, 2.009 amplitude, 2.033 period); margin 0.3
    for q in ("U_mean", "amplitude", "period"):
        v = [r[q] for r in lv]
        p = math.log2(abs(v[1] - v[0]) / abs(v[2] - v[1]))
        assert abs(p - 2.0) < 0.3, (q, v, p)
        assert a.error_estimate[q] > 0

    # the cause, on the base orbit's crossing state
    f = SwimmerDAE(d.swimmer, dataclasses.replace(nu, nodes=290))
    nf = newton_steady(f, interpolate_state(d, y_star, f), tol=nu.newton_tol)
    assert nf.converged
    dev = interpolate_state(d, a.y_cross, f) - interpolate_state(d, y_star, f)
    plain, start = nf.y + dev, level_start(d, a.y_cross, y_star, f, nf.y, dev)
    own = _stretch(d, a.y_cross, y_star)
    # the orbit's own stretch (measured 1.369e-6); the plain start's 2.58e-3 (1886x); the level start's the orbit's,
    # interpolated (measured 1.016x): margins 100x below the plain start's and 1.1x
    assert _stretch(f, plain, nf.y) > 100 * own
    assert _stretch(f, start, nf.y) < 1.1 * own
    # the plain start is the failure seen (at rtol 1e-6): IDA with the stored Jacobian (auto's first policy) stops at
    # t = 0 (corrector convergence, h -> 2e-11). At the base's rtol 1e-8 the level start also stops there with the
    # stored Jacobian and runs with the iterate's (follow's retry, which before took the stored one again)
    amp = float(np.max(np.abs(_shape(f, plain) - _shape(f, nf.y))))  # the size follow's restart gives IDA's atol
    stepper = Stepper(f, nu, 1e-6, default_atol(1e-6, amp), a.values["period"] / d.scales.time / 64,
                      time.perf_counter() + 300, policy="stored")
    with pytest.raises(StepperFailure):
        stepper.start(0.0, plain)
        stepper.advance()
