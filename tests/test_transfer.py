"""A state carried to another resolution in its own frames (:mod:`rodsim.dynamics.transfer`).

What ``scripts/held_orbit.py refine --intervals-per-turn`` needs for the held helix's folded regime, whose edges
stand 177 deg from rest (docs/attractor.md 4.5): no rest gauge. Checked here: the carried state does not depend
on the gauge it was written in; carried to its own level it is itself; carried from a coarser level it differs
from the finer level's own state by the discretisation error, at its order (2); and its rates are consistent.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import rodsim
from rodsim.dynamics import extrapolation as _x
from rodsim.dynamics.transfer import bishop_angles, carry_to_level
from rodsim.params import Numerics
from rodsim.rod import gauge as _g
from rodsim.steady import newton_steady
from rodsim.swimmer import SwimmerDAE


def _level(ipt, sw=None):
    sw = rodsim.preset("abf") if sw is None else sw
    nu = Numerics(intervals_per_turn=ipt)
    return SwimmerDAE(sw, dataclasses.replace(nu, nodes=nu.nodes_for(sw)))


def _folded(d, fold):
    """A state of ``d`` folded back by ``fold`` (rad) at the free end, with a smooth twist, in the Bishop gauge of
    its shape: the rest gauge cannot hold it (an edge turned past 170 deg from its rest tangent)."""
    se = np.arange(d.N - 1) * d.h  # the edges' midpoints
    L = se[-1] + 0.5 * d.h
    phi = fold * np.clip(se / L, 0.0, None) ** 2
    e = np.diff(d.ref.x, axis=0) * (1.0 + 1e-4 * np.sin(math.pi * se / L))[:, None]  # a slight smooth stretch
    c, sn = np.cos(phi), np.sin(phi)
    e = np.stack([c * e[:, 0] + sn * e[:, 2], e[:, 1], -sn * e[:, 0] + c * e[:, 2]], axis=1)  # each edge turned
    X = d.ref.x[0] + np.concatenate([np.zeros((1, 3)), np.cumsum(e, axis=0)])
    ref = _g.rebase(d.ref, X)
    th = 0.3 * np.sin(math.pi * se / L)
    kin = np.asarray(d.initial_state(), float)[d.kin_idx]
    return d.pack_state(X, th, kin), ref


def test_a_folded_state_is_carried_whatever_its_gauge_and_to_its_own_level_unchanged():
    d, f = _level(12), _level(24)
    assert d.h == pytest.approx(2 * f.h, rel=1e-12, abs=0)  # every other fine edge's midpoint is a coarse one's
    y, ref = _folded(d, 1.1 * math.pi)
    assert math.degrees(_g.edge_turn(d.ref, d.unpack(y).X)) > 170.0  # beyond the rest gauge
    rest_c, rest_f = d.initial_state(), f.initial_state()
    # the same state written in a second gauge: frames re-based on a shape half as folded
    X = d.unpack(y).X
    ref2 = _g.rebase(d.ref, d.unpack(_folded(d, 0.55 * math.pi)[0]).X)
    y2 = _g.convert_twist(d, y, ref, ref2)
    assert np.max(np.abs(y2[d.th_idx] - y[d.th_idx])) * d.eps > 0.1  # other angles
    a, ra = carry_to_level(d, y, ref, f, rest_c, rest_f)
    b, rb = carry_to_level(d, y2, ref2, f, rest_c, rest_f)
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * np.max(np.abs(a)))
    np.testing.assert_allclose(rb.ubar, ra.ubar, rtol=0, atol=1e-13)
    # to its own level: the same shape and angles, to round-off
    c, rc = carry_to_level(d, y, ref, d, rest_c, rest_c)
    np.testing.assert_allclose(d.unpack(c).X, X, rtol=0, atol=1e-13)
    np.testing.assert_allclose(_g.convert_angles(d.unpack(c).th, X, rc, ref), d.unpack(y).th, rtol=0, atol=1e-12)
    # the stretch carried: each edge its own steady length times the state's stretch, the state's own where the
    # fine edge's midpoint is a coarse one's
    np.testing.assert_allclose((_x.edge_lengths(f, a) / _x.edge_lengths(f, rest_f))[::2],
                               _x.edge_lengths(d, y) / _x.edge_lengths(d, rest_c), rtol=1e-13)


def test_a_carried_state_is_made_consistent_by_the_start_s_newton():
    """The outer ghost node is algebraic and enters the residual nonlinearly: its spline value is not consistent,
    and the start's one linear step (:meth:`SwimmerDAE.consistent_rates`, then IDA's corrector) leaves a
    residual of the elastic forces' size. Repeated, the step converges to the round-off floor in the carried
    gauge; measured 3.1e4, 15, 0.057, 1.2e-4, 3.1e-7, 2.0e-7 against forces of 2.5e4 (8e-12 of them)."""
    d, f = _level(12), _level(18)
    y, ref = _folded(d, 1.1 * math.pi)
    yf, rf = carry_to_level(d, y, ref, f, d.initial_state(), f.initial_state())
    old = f.ref
    f.ref = rf  # the DAE in the carried state's gauge, as a search runs it (rodsim.dynamics.frames)
    try:
        scale = float(np.max(np.abs(f.residual(yf, np.zeros_like(yf)))))
        res = []
        for _ in range(6):
            yf, yp = f.consistent_rates(yf)
            res.append(float(np.max(np.abs(f.residual(yf, yp)))))
    finally:
        f.ref = old
    assert res[-1] < 1e-9 * scale and res[2] < 1e-4 * res[0], (res, scale)


@pytest.fixture(scope="module")
def steady_levels():
    """abf's steady state at 6, 12, 24 intervals per turn (P = 1, the preset's: a few percent deformed)."""
    out = {}
    for ipt in (6, 12, 24):
        d = _level(ipt)
        nr = newton_steady(d, d.initial_state(), max_iter=40, reuse=False)
        assert nr.converged, nr.message
        out[ipt] = (d, nr.y)
    return out


def test_a_coarse_steady_state_carried_to_a_fine_level_differs_from_its_own_at_second_order(steady_levels):
    """The carried state's error against the fine level's own steady state is the coarse level's discretisation
    error (the splines' is O(h^4)): halving ``h`` divides it by 4. In the rest gauge and in the shape's Bishop gauge
    the same comparison holds; here the positions and the Bishop angles, which no gauge enters."""
    df, yf = steady_levels[24]
    Xf, thf, _ = bishop_angles(df, yf, df.ref)
    errs = []
    for ipt in (6, 12):
        dc, yc = steady_levels[ipt]
        ycar, rcar = carry_to_level(dc, yc, dc.ref, df, yc, yf)
        st = df.unpack(ycar)
        thc = _g.convert_angles(st.th, st.X, rcar, _g.rebase(df.ref, st.X))
        errs.append((np.max(np.abs(st.X - Xf)), np.max(np.abs(thc - thf))))
    (ex6, et6), (ex12, et12) = errs
    order_x, order_t = math.log2(ex6 / ex12), math.log2(et6 / et12)
    # h ratio 2 between 6 and 12 per turn, 24 the reference: (h6^2 - h24^2)/(h12^2 - h24^2) = 5, log2 = 2.32;
    # measured 4.93e-5 / 1.01e-5 L (order 2.29) and 6.36e-5 / 1.19e-5 rad (2.42), of displacements 5.7e-4 L
    assert 1.8 < order_x < 2.8 and 1.8 < order_t < 2.8, (errs, order_x, order_t)
