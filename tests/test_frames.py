"""The attractor search's re-based frames (:mod:`rodsim.dynamics.frames`): edges turned past 170 deg from their rest
tangents, which the rest-referred frames refused (``MAX_EDGE_TURN``), are integrated through."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest

import rodsim
from rodsim.dynamics.attractor import _steady_scale
from rodsim.dynamics.mode import start_state, unstable_mode
from rodsim.dynamics.trajectory import START_FRACTION, follow
from rodsim.params import Numerics
from rodsim.steady import newton_steady
from rodsim.steady import stability as S
from rodsim.steady.drive import from_phys, scaled, to_phys
from rodsim.steady.ida import MAX_EDGE_TURN
from rodsim.swimmer import SwimmerDAE


def _unstable_abf(P, intervals_per_turn=4):
    """abf (axial) at ``P``, 4 intervals per turn (34 nodes): its steady state continued in P, mode and start."""
    sw0 = rodsim.preset("abf")
    nu = Numerics(intervals_per_turn=intervals_per_turn)
    nu = dataclasses.replace(nu, intervals_per_turn=nu.per_turn(sw0), extrapolate=False)
    nu = dataclasses.replace(nu, nodes=nu.nodes_for(sw0))
    prev = None
    for p in list(np.geomspace(0.05, 5.0, 10)) + list(np.geomspace(5.0, P, 12)):  # continuation
        d = SwimmerDAE(scaled(sw0, p / sw0.P), nu)
        nr = newton_steady(d, d.initial_state() if prev is None else from_phys(d, prev), max_iter=60, reuse=False)
        assert nr.converged, nr.message
        prev = to_phys(d, nr.y)
    st = S.assess(d, nr.y)
    mode = unstable_mode(d, nr.y, complex(st.growth_rate, st.growth_frequency) / d.scales.rate)
    return d, nu, nr.y, mode, start_state(d, nr.y, mode, START_FRACTION * _steady_scale(d, nr.y), sign=1.0)


@pytest.mark.slow
def test_an_edge_is_taken_past_170_deg_from_its_rest_tangent_and_the_run_goes_on():
    # abf at P = 60 (34 nodes): its whirl folds the free end down. Measured with the reference spin in the twist drag
    # (docs/attractor.md 2.9), the largest turn from rest at a re-base: 122 deg at cycle 11 (the first re-base), 167.2
    # over cycles 23-29, then 167.8, 168.4, 169.1, 169.7, 170.4 (cycle 34), 171.0, 171.6, 175.3 (37), 176.6 (40):
    # 40 cycles, ~20 s. (Before the spin it passed 170 deg after cycle 19 and the test ran 30 cycles.)
    d, nu, y_star, mode, y0 = _unstable_abf(60.0)
    rest = d.ref
    seen = []
    cycles = 40
    la = follow(d, nu, y_star, y0, sigma=mode.lam.real, period=mode.period, deadline=time.perf_counter() + 300.0,
                rtol=1e-6, max_cycles=cycles, on_cycle=lambda c, g, rec: seen.append(rec.frames.rest_turn_max))
    assert la.frames.rest_turn_max > math.radians(170.0), [math.degrees(t) for t in seen]
    assert la.frames.rest_turn_max > MAX_EDGE_TURN
    # the run is not stopped by the rod's frames nor by IDA: it spends its cycles (an orbit still converging)
    assert not la.ida_failed and "frames hold below" not in la.message, la.message
    assert len(la.cycles) == cycles, la.message
    # the count depends on the growth jumps' schedule (measured: over 100 on i21i, 51 with i21j's Landau rule, which
    # waits after a jump): the frames re-based, and the DAE keeps its rest reference
    assert la.frames.rebases > 0 and la.ref is not rest and d.ref is rest
    # the crossing states are in one gauge (la.ref): converted to the rest gauge where defined, the same energy
    y = la.y_cross
    st = d.unpack(y)
    X = st.X
    from rodsim.rod import energy as E
    from rodsim.rod import gauge as G

    if G.edge_turn(rest, X) < MAX_EDGE_TURN:
        th_rest = G.convert_angles(st.th, X, la.ref, rest)
        e_rest, e_ref = E.energy(rest, st.dX, th_rest), E.energy(la.ref, st.dX, st.th)
        assert abs(e_rest - e_ref) <= 1e-10 * abs(e_ref)

