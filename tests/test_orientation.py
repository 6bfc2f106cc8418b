"""The orientation chart of free magnetic motion (rodsim.orientation): the DAE in a re-centred chart.

Independent references: the chart's rotation checked against its definition (orthonormal, pole on ``e``);
the DAE's Jacobian in a tilted chart against central finite differences of its residual; the same physical
state in two charts against itself (the balances, the consistent rates ``V``, ``Omega`` and ``de/dt``).
Tolerances: round-off checks carry 10x the largest value measured (in each docstring); the finite-difference
check the one of tests/test_free_motion.py (its step 1e-7, error O(h^2) ~ 1e-14 of the scale, plus round-off
/ h ~ 1e-9: asserted 1e-6).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import rodsim
from rodsim import orientation as O
from rodsim.dynamics.frames import convert
from rodsim.params import Numerics
from rodsim.swimmer import SwimmerDAE

from test_free_motion import assert_jacobian_is_the_residuals_derivative

#: chart poles (tilt from the body's axis, azimuth), deg: near the body's axis, past 60 deg, past 90 and 150, -e_z
POLES = [(10.0, 30.0), (75.0, -40.0), (110.0, 200.0), (150.0, 95.0), (180.0, 0.0)]


def _unit(tilt_deg, az_deg):
    t, a = math.radians(tilt_deg), math.radians(az_deg)
    return np.array([math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), math.cos(t)])


@pytest.mark.parametrize("pole", POLES)
def test_centred_chart_is_a_rotation_with_its_pole_on_e(pole):
    """``centred(e)`` is orthonormal with determinant 1 and third column ``e``; ``coords`` and ``vector`` invert
    each other in it; a direction 90 deg or more from the pole is refused (measured 1.8e-15 at 150 deg)."""
    e = _unit(*pole)
    C = O.centred(e)
    assert np.abs(C.T @ C - np.eye(3)).max() < 2e-14
    assert abs(np.linalg.det(C) - 1.0) < 2e-14
    assert np.abs(C[:, 2] - e).max() < 2e-14
    d = _unit(pole[0] + 35.0, pole[1] + 20.0)  # a direction 35-ish deg from the pole
    x, y = O.coords(d, C)
    assert np.abs(O.vector(x, y, C) - d).max() < 2e-14
    assert abs(O.pole_angle(x, y) - math.acos(float(C[:, 2] @ d))) < 1e-12
    with pytest.raises(O.ChartError):
        O.coords(-e, C)
    with pytest.raises(O.ChartError):
        O.local(0.8, 0.7)


def _dae_and_state(seed=2):
    d = SwimmerDAE(rodsim.preset("abf", motion="free"), Numerics(nodes=15))
    rng = np.random.default_rng(seed)
    y = d.initial_state()
    ns = d.n - d.n_border
    y[:ns] = 1e-2 * rng.standard_normal(ns)
    y[d.kin_idx[:6]] += 1e-3 * rng.standard_normal(6)
    return d, y, rng


def _in_chart(d, e, pole):
    """``d`` with its reference's chart centred on ``pole`` and a state whose orientation is ``e``."""
    d.ref = dataclasses.replace(d.ref, e_chart=O.centred(_unit(*pole)))
    return O.coords(e, d.ref.e_chart)


@pytest.mark.parametrize("pole", POLES)
def test_free_jacobian_in_a_tilted_chart_matches_finite_differences(pole):
    """dF/dy and dF/dyp of the free magnetic DAE with its chart centred at ``pole``, the orientation 25 deg from
    it, against central differences of the residual (as tests/test_free_motion.py does in the body's chart)."""
    d, y, rng = _dae_and_state()
    y[d.ie] = _in_chart(d, _unit(pole[0] + 25.0, pole[1] - 10.0), pole)
    assert_jacobian_is_the_residuals_derivative(d, y, 1e-2 * rng.standard_normal(d.n))


@pytest.mark.parametrize("pole", POLES[:2])
def test_one_state_in_two_charts_has_the_same_motion(pole):
    """The same shape and orientation ``e`` (40 deg from the body's axis) in the body's chart and in one centred
    at ``pole``: the consistent ``V``, ``Omega`` agree and so does ``de/dt`` (each chart's ``(xdot, ydot)``
    mapped to the body frame); the state converted by :func:`rodsim.dynamics.frames.convert` is the one built in
    the chart. Measured over four random shapes (relative to the largest of each): ``V``, ``Omega`` and ``de/dt``
    8.7e-13 (the sparse solve's round-off on this conditioning; 5e-15 for three of the four), the shape's rates
    6.5e-15, ``de/dt + Omega x e`` 3.0e-16."""
    d, y, _ = _dae_and_state(5)
    e = _unit(40.0, pole[1])
    y[d.ie] = O.coords(e)
    body = d.ref
    y0, yp0 = d.consistent_rates(y)
    y1 = np.array(y)
    y1[d.ie] = _in_chart(d, e, pole)
    assert np.abs(convert(d, y, body, d.ref)[d.ie] - y1[d.ie]).max() < 1e-14
    y1, yp1 = d.consistent_rates(y1)
    k6, ns = d.kin_idx[:6], d.n - d.n_border
    scale = np.abs(y0[k6]).max()
    assert np.abs(y1[k6] - y0[k6]).max() < 1e-11 * scale
    assert np.abs(yp1[:ns] - yp0[:ns]).max() < 7e-14 * np.abs(yp0[:ns]).max()

    def e_rate(x, y_, xd, yd, C):
        el = O.local(x, y_)
        eld = np.array([xd, yd, -(x * xd + y_ * yd) / el[2]])
        return eld if C is None else C @ eld

    r0 = e_rate(*y0[d.ie], *yp0[d.ie], None)
    r1 = e_rate(*y1[d.ie], *yp1[d.ie], d.ref.e_chart)
    assert np.abs(r1 - r0).max() < 1e-11 * np.abs(r0).max()
    assert np.abs(r0 + np.cross(y0[d.kin_idx[3:6]], e)).max() < 3e-15 * np.abs(r0).max()


def test_a_swimmer_that_turned_over_is_polished_to_the_steady_state_of_the_reversed_torque():
    """abf free at 1.5 P_c turns over (docs/attractor.md 4.1): its torque direction ``e`` ends antiparallel to the
    body's axis. The body-frame equations see only ``M e``, so that state is the steady state of the reversed
    torque ``-M`` with ``-e``, which the steady engine computes on its own (``rodsim.run``, 98 and 194 nodes).
    Here that state, turned over (``e -> -e``) in a chart 30 deg off its pole, is handed to the steady attractor's
    polish (``dynamics.attractor._steady_attractor``: Newton, the stability check, the refined level): it is
    stable, and its speed, rotation rate and tilt are the reversed run's (``U`` and ``omega`` change sign with the
    rotation axis ``n = e``) to round-off, and so are their error estimates (the levels' Richardson estimate).
    Measured: U 1.6e-16, omega 1.5e-16, tilt 9.5e-16 relative (asserted 1e-14); the estimates 6.2e-11 relative
    (differences of nearly equal levels; asserted 1e-9)."""
    from rodsim.dynamics import attractor as A
    from rodsim.dynamics.frames import Frames, settled_state
    from rodsim.dynamics.trajectory import LevelAttractor
    from rodsim.steady.drive import scaled
    from rodsim.status import STEADY

    sw0 = rodsim.preset("abf", motion="free")
    nu = Numerics(intervals_per_turn=12, levels=2)
    nu = dataclasses.replace(nu, intervals_per_turn=nu.per_turn(sw0))
    P = 18.81  # 1.5 x P_c at 98 nodes (12.541)
    sw = scaled(sw0, P / sw0.P)
    from test_attractor import _continued

    nu98 = dataclasses.replace(nu, nodes=nu.nodes_for(sw), extrapolate=False)
    d, y_star, st, _ = _continued(sw0, P, nu98)
    assert d.N == 98
    assert st.verdict == "unstable"
    rev = rodsim.run(dataclasses.replace(sw, torque=-sw.torque), nu)
    assert rev.status == "steady" and rev.stability["verdict"] == "stable", rev.message
    d_rev, y_rev, _, _ = _continued(dataclasses.replace(sw0, torque=-sw0.torque), P, nu98)
    e_rev = d_rev.kinematics_of(y_rev[d_rev.kin_idx])[2]
    C = O.centred(_unit(150.0, 20.0))
    y_flip = np.array(y_rev)
    y_flip[d.ie] = O.coords(-e_rev, C)
    base = LevelAttractor(STEADY, "settled (test)", d, y_star)
    base.frames = Frames(d, y_star)
    base.frames.close()
    base.y_steady, base.steady_ref = y_flip, dataclasses.replace(d.ref, e_chart=C)
    a = A._steady_attractor(sw, nu, d, y_star, base, settled_state(base), levels=True, recs=[{}], mrec={},
                            t0=0.0)
    assert d.ref.e_chart is None  # the polish put the rest reference back
    assert a.kind == STEADY and a.complete, a.message
    assert a.levels[0]["steady_stability"] == "stable"
    v, e = a.values, a.error_estimate
    ee = rev.error_estimate
    for q, ref, err in (("U_mean", -rev.U, ee["U"]), ("omega_mean", -rev.omega, ee["omega"]),
                        ("tilt_mean_deg", 180.0 - rev.wobble_angle_deg, ee["wobble_angle_deg"])):
        assert abs(v[q] - ref) <= 1e-14 * abs(ref), (q, v[q], ref)
        assert abs(e[q] - err) <= 1e-9 * err, (q, e[q], err)


def test_a_campaign_row_keeps_another_steady_states_values():
    """cases.csv (campaign.analysis._row): a run whose own steady state is unstable and whose swimmer settled on
    another steady state keeps that attractor's values and its delta U_mean bar; a steady run is its own attractor
    (its attractor columns nan but U_mean)."""
    from types import SimpleNamespace

    from rodsim.campaign.analysis import _row

    sw = rodsim.preset("abf", motion="free")
    att = dict(attractor="steady", period=None, U_mean=1.0209e-2, delta_U_mean=-2.09e-4, amplitude=1.17e-6, cycles=335,
               error_estimate=dict(U_mean=1.2e-8, delta_U_mean=1.9e-9))

    def rec(status, result):
        return dict(inputs=dict(swimmer=dataclasses.asdict(sw), numerics={}), status=status, message="m",
                    result=result, theory={}, metrics={}, code={})

    camp = SimpleNamespace(name="c")
    r = _row(camp, {}, "k", rec("not_steady", dict(U=1.0608e-2, **att)))
    assert r["attractor"] == "steady" and r["U_mean"] == 1.0209e-2 and r["delta_U_mean"] == -2.09e-4
    assert r["amplitude"] == 1.17e-6 and r["cycles"] == 335 and r["err_est_delta_U_mean"] == 1.9e-9
    r = _row(camp, {}, "k", rec("steady", dict(U=1.0608e-2, attractor="steady", U_mean=1.0608e-2, delta_U_mean=1e-4,
                                                amplitude=0.0, cycles=0)))
    assert r["U_mean"] == 1.0608e-2 and math.isnan(r["delta_U_mean"]) and math.isnan(r["err_est_delta_U_mean"])


def test_the_crossing_gauge_keeps_an_unstable_steady_state_it_cannot_orient():
    """Frames: a crossing gauge whose chart lies 150 deg from the unstable steady state's orientation holds that
    state's shape and twist (as the rest gauge's: the frames are the same) with no orientation coordinates (nan,
    so a growth jump from it is refused, extrapolation.scale_deviation); one 30 deg off converts it exactly."""
    from rodsim.dynamics.extrapolation import scale_deviation
    from rodsim.dynamics.frames import Frames

    d, y, _ = _dae_and_state(3)
    far = dataclasses.replace(d.ref, e_chart=O.centred(_unit(150.0, 0.0)))
    fr = Frames(d, y, start_ref=far)
    assert np.all(np.isnan(fr.y_star[d.ie]))
    keep = np.setdiff1d(np.arange(d.n), d.ie)
    assert np.array_equal(fr.y_star[keep], y[keep])
    with pytest.raises(ValueError):
        d.ref = far
        scale_deviation(d, fr.y_star, y, 2.0)
    d.ref = fr.rest
    near = dataclasses.replace(d.ref, e_chart=O.centred(_unit(30.0, 0.0)))
    fr = Frames(d, y, start_ref=near)
    e = O.vector(*fr.y_star[d.ie], near.e_chart)
    assert np.abs(e - O.vector(*y[d.ie])).max() < 1e-15
