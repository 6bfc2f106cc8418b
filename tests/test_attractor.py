"""Past the loss of stability (issue 21): the attractor against the linear theory of its own steady state.

Checks (a)-(d) of the issue at a coarse resolution (6 intervals per turn: abf 50 nodes, Salmonella 38), where the
loss of stability is located first (the rightmost eigenvalue's real part through zero, by bisection); every
comparison is between quantities of the same discretisation. Margins are stated beside each assertion with the
measured value (docs/attractor.md, ``scripts/attractor_study.py --intervals-per-turn 6``).
"""

from __future__ import annotations

# approx(..., abs=0): every comparison here is purely relative (the guard of tests/conftest.py, issue 25)

import dataclasses
import math
import time

import numpy as np
import pytest

import rodsim
from rodsim.dynamics import find_attractor
from rodsim.params import Numerics
from rodsim.steady import newton_steady
from rodsim.steady import stability as S
from rodsim.steady.drive import from_phys, scaled, to_phys
from rodsim.swimmer import SwimmerDAE

pytestmark = pytest.mark.slow

PER_TURN = 6
WALL = 900.0


def _numerics(sw):
    nu = Numerics(intervals_per_turn=PER_TURN)
    return dataclasses.replace(nu, nodes=nu.nodes_for(sw), extrapolate=False)


def _at(sw0, P, nu, prev=None):
    sw = scaled(sw0, P / sw0.P)
    d = SwimmerDAE(sw, nu)
    nr = newton_steady(d, d.initial_state() if prev is None else from_phys(d, prev), max_iter=60, reuse=False)
    assert nr.converged, nr.message
    return d, nr.y, S.assess(d, nr.y), to_phys(d, nr.y)


def _continued(sw0, P, nu, n=12, lo=0.05, mid=8.0):
    """``_at`` at ``P`` by continuation from far below: 10 log-spaced steps from ``lo`` to ``mid``, ``n`` on to ``P``
    (abf free's path)."""
    prev = None
    for p in list(np.geomspace(lo, mid, 10)) + list(np.geomspace(mid, P, n)):
        d, y, st, prev = _at(sw0, p, nu, prev)
    return d, y, st, prev


def _critical(sw0, nu, lo, hi):
    """P where the rightmost eigenvalue's real part crosses zero (bisection in log P to 1e-4) and the state below."""
    prev = None
    for P in np.geomspace(lo / 100, lo, 10):
        *_, prev = _at(sw0, P, nu, prev)
    a, b, pa = lo, hi, prev
    for _ in range(14):
        m = math.sqrt(a * b)
        _, _, st, pm = _at(sw0, m, nu, pa)
        if st.growth_rate > 0:
            b = m
        else:
            a, pa = m, pm
    return math.sqrt(a * b), pa


class _Case:
    def __init__(self, sw0, lo, hi):
        self.sw0 = sw0
        self.nu = _numerics(sw0)
        self.Pc, self.ph = _critical(sw0, self.nu, lo, hi)
        self.runs = {}

    def attractor(self, factor, levels=False):
        key = (factor, levels)
        if key not in self.runs:
            d, y, st, _ = _at(self.sw0, factor * self.Pc, self.nu, self.ph)
            lam = complex(st.growth_rate, st.growth_frequency) / d.scales.rate
            nu = dataclasses.replace(self.nu, extrapolate=True) if levels else self.nu
            a = find_attractor(d.swimmer, nu, d, y, lam, deadline=time.perf_counter() + WALL, levels=levels)
            self.runs[key] = (d, y, st, a)
        return self.runs[key]


@pytest.fixture(scope="module")
def abf():
    return _Case(rodsim.preset("abf"), 3.0, 6.0)


@pytest.fixture(scope="module")
def salmonella():
    return _Case(rodsim.preset("salmonella"), 0.6, 1.4)


# --- (a) the period tends to the Hopf period, the growth is the eigenvalue's ---------------------------------------
@pytest.mark.parametrize("name", ["abf", "salmonella"])
def test_a_period_tends_to_the_hopf_period_and_the_growth_is_re_lambda(name, request):
    case = request.getfixturevalue(name)
    shift = {}
    for f in (1.1, 1.2):
        d, y, st, a = case.attractor(f)
        assert a.kind == "periodic", a.message
        m = a.mode
        # the growth measured on the cycles in the linear regime: -1.0 .. -2.0 % of Re lambda measured (both
        # presets, 1.05-1.2 P_c; the first cycles' transients of the other modes); margin 1.5x
        assert m["growth_measured"] == pytest.approx(m["growth_rate"], rel=0.03, abs=0)
        assert m["growth_cycles"] >= 3
        shift[f] = a.values["period"] / m["period_linear"] - 1.0
    # the period's shift from 2 pi/|Im lambda| vanishes linearly at the loss of stability (Hopf normal form):
    # measured shift(1.1)/shift(1.2) = 0.549 (abf), 0.548 (Salmonella); linear in P - P_c gives 0.5
    assert 0 < shift[1.1] < shift[1.2]
    ratio = shift[1.1] / shift[1.2]
    assert 0.4 < ratio < 0.65, ratio
    # extrapolated linearly to P_c it is below a fifth of its value at 1.2 P_c (measured 0.10)
    at_Pc = shift[1.1] - (shift[1.2] - shift[1.1]) * (1.1 - 1.0) / (1.2 - 1.1)
    assert abs(at_Pc) < 0.2 * shift[1.2], (at_Pc, shift)


# --- (b) supercritical: the squared amplitude grows linearly from P_c ----------------------------------------------
@pytest.mark.parametrize("name", ["abf", "salmonella"])
def test_b_the_loss_of_stability_is_a_supercritical_hopf(name, request):
    case = request.getfixturevalue(name)
    P, A2 = [], []
    for f in (1.1, 1.2):
        d, y, st, a = case.attractor(f)
        assert a.kind == "periodic", a.message
        P.append(f * case.Pc)
        A2.append(a.values["amplitude"] ** 2)
    assert A2[1] > A2[0] > 0
    # the line through the two points meets A = 0 within 3 % of P_c (measured 1.0 % below, both presets: the next
    # order of the expansion); a subcritical branch would bend back below P_c instead
    P0 = P[0] - A2[0] * (P[1] - P[0]) / (A2[1] - A2[0])
    assert P0 == pytest.approx(case.Pc, rel=0.03, abs=0), (P0, case.Pc)


# --- (c) convergence under resolution and time tolerance -----------------------------------------------------------
def test_c_time_averages_converge_at_second_order_in_h_and_within_their_tolerance_term(abf):
    d, y, st, a = abf.attractor(1.2, levels=True)
    assert a.kind == "periodic" and a.complete, a.message
    lv = [r for r in a.levels if r["role"] in ("base", "level")]
    assert [r["nodes"] for r in lv] == [50, 98, 194]
    for q in ("U_mean", "amplitude", "period"):
        v = [r[q] for r in lv]
        p = math.log2(abs(v[1] - v[0]) / abs(v[2] - v[1]))
        # second order in the node spacing (measured 2.0 at 194/386/770 nodes); margin 0.3
        assert abs(p - 2.0) < 0.3, (q, v, p)
        assert a.error_estimate[q] >= a.error_terms[q]["levels"] > 0
    # the time-tolerance term is |q(rtol/10) - q(rtol)|; the tighter run agrees with the base within it
    tight = next(r for r in a.levels if r["role"].startswith("base, rtol"))
    base = lv[0]
    for q in ("U_mean", "amplitude", "period"):
        assert abs(tight[q] - base[q]) == pytest.approx(a.error_terms[q]["time_tolerance"], rel=1e-12, abs=0)
        # ... and it is small against the change between the levels (measured: U_mean 5e-4 of it)
        assert a.error_terms[q]["time_tolerance"] < 0.1 * abs(lv[1][q] - lv[0][q])


# --- (d) below the loss of stability the steady state attracts -----------------------------------------------------
def test_d_below_the_loss_a_perturbed_run_returns_to_the_steady_state(abf):
    # 0.8 P_c of the 50-node base: the check's reference run has levels at 98 and 194 nodes, whose P_c is lower
    # (at 0.9 P_c the 98-node level is unstable after the merge of issue 24, whose couple work changed the DAE:
    # growth 4.15 1/s at 18900 rad/s, measured)
    d, y, st, _ = _at(abf.sw0, 0.8 * abf.Pc, abf.nu, abf.ph)
    assert st.verdict == "stable"
    lam = complex(st.growth_rate, st.growth_frequency) / d.scales.rate
    a = find_attractor(d.swimmer, abf.nu, d, y, lam, deadline=time.perf_counter() + WALL, levels=False,
                       start_fraction=0.05)
    assert a.kind == "steady", a.message
    nr = newton_steady(d, a.y_steady)
    assert nr.converged
    # the state it settled on is the steady state: to Newton's tolerance, far below the steady engine's error
    # estimate of the shape (measured at 0.9 P_c, 50/98/194 nodes, before issue 24: 1.6e-9 m)
    dr = np.abs(d.unpack(nr.y).dX - d.unpack(y).dX).max() * d.scales.length
    res = rodsim.run(d.swimmer, dataclasses.replace(abf.nu, extrapolate=True, attractor="off"))
    assert res.status == "steady"
    assert dr < res.error_estimate["delta_r"], (dr, res.error_estimate["delta_r"])
