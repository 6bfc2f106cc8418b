"""Torque continuation (rodsim.continuation): rescaling, agreement with run(), outputs, CLI."""

from __future__ import annotations

import csv
import json
import math
import os
import time

import numpy as np
import pytest

from dataclasses import replace

from rodsim import continuation as cont
from rodsim.atomic import atomic_write
from rodsim.steady import drive
from rodsim.params import ConfigError, Numerics, preset
from rodsim.solve import run
from rodsim.steady import growth_rate, newton_steady
from rodsim.swimmer import SwimmerDAE

N = 41


def test_physical_state_round_trip_rescales_shape_by_P_ratio():
    """Repacking a state for another torque keeps the physical shape: q_new = q_old * P_old / P_new."""
    sw = preset("abf")
    d1 = SwimmerDAE(sw, Numerics(nodes=15))
    d2 = SwimmerDAE(drive.scaled(sw, 3.0), Numerics(nodes=15))
    rng = np.random.default_rng(0)
    y1 = rng.standard_normal(d1.n)
    y2 = drive.from_phys(d2, drive.to_phys(d1, y1))
    np.testing.assert_allclose(y2[d2.pos_idx], y1[d1.pos_idx] / 3.0, rtol=1e-12)
    np.testing.assert_allclose(y2[d2.th_idx], y1[d1.th_idx] / 3.0, rtol=1e-12)
    # U, omega in units of M/(mu L^2), 1/(mu L^3/M): the SI values are kept
    assert y2[d2.iU] * d2.scales.speed == pytest.approx(y1[d1.iU] * d1.scales.speed, rel=1e-12, abs=0)
    assert y2[d2.iW] * d2.scales.rate == pytest.approx(y1[d1.iW] * d1.scales.rate, rel=1e-12, abs=0)
    np.testing.assert_allclose(d2.unpack(y2).X, d1.unpack(y1).X, rtol=0, atol=1e-14)


def test_sweep_values():
    sw = preset("abf")
    f = cont.sweep_values(sw, P_max=1.0, points=5)
    assert len(f) == 5 and np.all(np.diff(f) > 0)
    assert f[-1] * sw.P == pytest.approx(1.0) and f[0] * sw.P == pytest.approx(1e-3)
    np.testing.assert_allclose(cont.sweep_values(sw, factors="2, 1,0.5"), [0.5, 1, 2])
    np.testing.assert_allclose(cont.sweep_values(sw, P_values=[sw.P]), [1.0])
    for bad in ("0", "-1", "nan", "inf", "a", "", ","):
        with pytest.raises(ConfigError) as e:
            cont.sweep_values(sw, factors=bad)
        assert e.value.field == "--factors"
    with pytest.raises(ConfigError):
        cont.sweep_values(sw, P_max=1.0, P_min=2.0)
    with pytest.raises(ConfigError):
        cont.sweep_values(sw, P_max=1.0, points=1)


@pytest.fixture(scope="module")
def small_sweep():
    sw = preset("abf")
    return cont.sweep_torque(sw, Numerics(nodes=N), [0.01, 0.1, 0.5, 1.0, 2.0], stability=True)


def test_sweep_matches_run_at_preset(small_sweep):
    """Continuation (Newton from the previous state) and run() (IDA from rest + Newton) agree."""
    s = small_sweep
    assert s.status == "complete", s.message
    p = next(q for q in s.points if q.factor == 1.0)
    res = run(preset("abf"), Numerics(nodes=N, extrapolate=False))  # the sweep's own resolution
    assert res.status == "steady"
    assert p.U == pytest.approx(res.U, rel=1e-8, abs=0)
    assert p.omega == pytest.approx(res.omega, rel=1e-8)
    assert p.delta_z_L == pytest.approx(res.delta_z_L, rel=1e-5, abs=1e-15)
    assert p.end_deflection == pytest.approx(math.hypot(res.delta_x_L, res.delta_y_L), rel=1e-5, abs=0)


def test_small_torque_approaches_first_order():
    """At small P and small chi the deformation follows the first order (delta r ~ P), to the discretisation
    error. abf at 0.3% and 0.6% of its torque (P = 1.05e-4, chi = 0.105), default N = 194 and 386 nodes:
    relative differences to the exact first order, end deflection -0.79% / -0.21%, delta z(L) -1.99% /
    -0.49% (each shrinking 3.9x and 4.1x: the h^2 discretisation error; their Richardson limits -8e-5 and
    2e-4 are the O(P) nonlinearity); doubling the torque doubles the deflection to 9e-5. Asserted: 2x the
    measured differences at 194 nodes, a fall by more than 3x to 386, and linearity to 1e-3."""
    errs = []
    for nodes in (None, 386):
        s = cont.sweep_torque(preset("abf"), Numerics(nodes=nodes), [0.003, 0.006], stability=False)
        a, b = s.points
        assert a.chi < 0.2 and a.P < 2e-4
        errs.append((a.end_deflection / a.end_deflection_first_order - 1,
                     a.delta_z_L / a.theory["delta_z_L_first_order"] - 1))
        assert b.end_deflection / a.end_deflection == pytest.approx(2.0, rel=1e-3, abs=0)
    (end1, dz1), (end2, dz2) = errs
    assert abs(end1) < 0.016 and abs(dz1) < 0.04
    assert end1 / end2 > 3 and dz1 / dz2 > 3


def test_small_sweep_is_stable(small_sweep):
    p = small_sweep.points[0]
    assert p.stable is True and p.growth_rate < 0


def test_points_are_consistent(small_sweep):
    pts = small_sweep.points
    assert [p.factor for p in pts] == sorted(p.factor for p in pts)
    for p in pts:
        assert p.steady and p.method.startswith("newton")
        assert p.P == pytest.approx(p.swimmer.P)
        assert p.swimmer.torque == pytest.approx(preset("abf").torque * p.factor, rel=1e-12, abs=0)
        json.dumps(p.row(), allow_nan=False)
    # rigid kinematics is linear in the torque
    k = [p.U0 / p.factor for p in pts]
    np.testing.assert_allclose(k, k[0], rtol=1e-10)


def test_outputs_atomic_and_readable(small_sweep, tmp_path):
    c = small_sweep.write_csv(tmp_path / "s.csv")
    png = small_sweep.plot(tmp_path / "s.png")
    assert sorted(os.listdir(tmp_path)) == ["s.csv", "s.png"]  # no temporary left behind
    rows = list(csv.DictReader(open(c)))
    assert len(rows) == len(small_sweep.points) and list(rows[0]) == cont.CSV_COLUMNS
    assert float(rows[0]["P"]) == pytest.approx(small_sweep.points[0].P)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_atomic_write_leaves_old_file_on_error(tmp_path):
    target = tmp_path / "x.csv"
    target.write_text("old")

    def boom(f):
        f.write(b"partial")
        raise RuntimeError("disk full")

    def write(tmp):
        with open(tmp, "wb") as f:
            boom(f)

    with pytest.raises(RuntimeError):
        atomic_write(target, write)
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["x.csv"]


def test_growth_rate_matches_ida_decay():
    """The rightmost eigenvalue of the linearised steady state is the rate at which IDA's transient approaches
    it: abf at 1/100 of its torque (P = 3.5e-4), 41 nodes, IDA at rtol = atol = 1e-8 from the rigid helix.
    The distance max|q(t) - q*| / max|q(0) - q*| falls from 1e-2 to 1e-4 at exp(Re lambda t): measured
    slope / Re lambda - 1 = -2.4e-4 (1.3e-4 at rtol 1e-10; 0.24% at rtol 1e-6, whose noise sets in at
    ~1e-4); asserted 2e-3. (Re lambda = -2.79e4 in units of M/(mu L^3), Im/Re = -0.006: the decay does not
    oscillate visibly over the window.)"""
    from rodsim.steady.ida import relax
    from rodsim.steady.relax import relaxation_time

    sw = preset("abf", torque=4.3e-19)
    nu = Numerics(nodes=N, rtol=1e-8, atol=1e-8)
    d = SwimmerDAE(sw, nu)
    y0 = d.initial_state()
    nr = newton_steady(d, y0)
    assert nr.converged
    lam = growth_rate(d, nr.y)
    assert lam.real < 0 and abs(lam.imag) < 0.01 * abs(lam.real)
    out = relax(d, nu, y0, t_max=40 * relaxation_time(d), deadline=time.perf_counter() + 60, rate_tol=1e-9,
                near_checks=False, transient_samples=200)
    assert out.status == "steady", out.message
    q = np.asarray(d.pos_idx).ravel()
    t = np.array([s[0] for s in out.samples])
    dist = np.array([np.max(np.abs(s[1][q] - nr.y[q])) for s in out.samples]) / np.max(np.abs(y0[q] - nr.y[q]))
    window = (dist < 1e-2) & (dist > 1e-4)
    assert window.sum() >= 8  # measured 14 samples
    slope = np.polyfit(t[window], np.log(dist[window]), 1)[0]
    assert slope == pytest.approx(lam.real, rel=2e-3, abs=0)


def test_rotation_mode_sweeps_rotation_rate():
    sw = preset("abf", mode="rotation", rotation_rate=10.0, translation="free")
    s = cont.sweep_torque(sw, Numerics(nodes=N), [0.1, 1.0, 3.0], stability=False)
    assert s.status == "complete", s.message
    for p in s.points:
        assert p.omega == pytest.approx(10.0 * p.factor, rel=1e-12)  # prescribed
        assert p.swimmer.rotation_rate == pytest.approx(10.0 * p.factor)
        assert p.torque_applied > 0 and math.isfinite(p.U)
    # held: U = 0
    sh = cont.sweep_torque(preset("abf", mode="rotation", rotation_rate=10.0, translation="held"),
                           Numerics(nodes=N), [1.0], stability=False)
    assert sh.points[0].U == 0.0


def test_lost_branch_is_bracketed(monkeypatch):
    """When Newton (and IDA) fail beyond some torque, the sweep bisects and stops with status 'lost'."""
    sw = preset("abf")
    import rodsim.steady.newton as newton

    real = newton.newton_steady

    def failing(dae, y0, **kw):
        r = real(dae, y0, **kw)
        if dae.eps > 3.0 * sw.P:
            r = replace(r, converged=False, message="forced failure")
        return r

    monkeypatch.setattr(newton, "newton_steady", failing)
    s = cont.sweep_torque(sw, Numerics(nodes=N), [1.0, 2.0, 8.0], stability=False, ida_fallback=False, refine=3)
    assert s.status == "lost"
    assert s.P_steady_max <= 3.0 * sw.P < s.P_lost
    assert s.P_lost / s.P_steady_max < 8.0 / 2.0  # bisection narrowed the bracket
    assert "no steady state found" in s.message


def _cli(argv, capsys):
    from rodsim.cli.common import Parser
    from rodsim.cli.sweep import register

    p = Parser(prog="rodsim")
    sub = p.add_subparsers(dest="cmd")
    handler = register(sub)
    args = p.parse_args(argv)
    try:
        rc = handler(args)
    except ConfigError as e:
        print(f"rodsim: error: {e}", file=__import__("sys").stderr)
        rc = 2
    return rc, capsys.readouterr()


def test_cli_sweep_torque_writes_outputs(tmp_path, capsys):
    out = tmp_path / "sw"
    rc, cap = _cli(["sweep-torque", "--nodes", "34", "--out", str(out), "--factors", "0.5,1", "--no-stability",
                    "--json"], capsys)
    assert rc == 0, cap.err
    d = json.loads(cap.out)
    assert d["status"] == "complete" and d["points"] == 2
    assert sorted(os.listdir(out)) == ["sweep.csv", "sweep.json", "sweep.png"]


def test_cli_sweep_torque_bad_input_writes_nothing(tmp_path, capsys):
    out = tmp_path / "sw"
    rc, cap = _cli(["sweep-torque", "--out", str(out), "--P-max", "-1"], capsys)
    assert rc == 2 and cap.err.startswith("rodsim: error: invalid --P-max") and len(cap.err.splitlines()) == 1
    assert not out.exists()


@pytest.mark.slow
def test_abf_45_stability_limit_default_nodes():
    """abf at 45 deg, N = 201: the steady branch is linearly stable up to P ~ 3.5 (Hopf), exists up to P ~ 140
    (the steady branch only: attractor off; the attractor past it is tests/test_attractor.py's)."""
    sw = preset("abf")
    s = cont.sweep_torque(sw, Numerics(attractor="off"), P_values=[1.0, 2.9, 4.5], ida_fallback=False)
    assert s.status == "complete"
    assert 2.9 < s.P_hopf < 4.5
    p = s.points[-1]
    assert p.status == "unstable" and p.growth_frequency == pytest.approx(abs(p.omega), rel=0.05)


def test_wall_time_budget_gives_incomplete():
    s = cont.sweep_torque(preset("abf"), Numerics(nodes=N, wall_time_max=1e-6), [0.5, 1.0], stability=False)
    assert s.status == "failed" and "wall_time_max" in s.message and s.points == []


def test_ida_fallback_used_when_newton_fails(monkeypatch):
    """Newton forced to fail from the predictors: the short IDA run from the previous state is used."""
    import rodsim.steady.newton as newton

    real = newton.newton_steady
    calls = {"n": 0}

    def flaky(dae, y0, **kw):
        calls["n"] += 1
        r = real(dae, y0, **kw)
        if calls["n"] == 2:  # the predictor of the second point (one previous state)
            r = replace(r, converged=False, message="forced failure")
        return r

    monkeypatch.setattr(newton, "newton_steady", flaky)
    s = cont.sweep_torque(preset("abf"), Numerics(nodes=34), [0.5, 0.6], stability=False, ida_relax=60.0,
                          ida_steps=20000)
    p = s.points[1]
    assert p.status == "steady" and p.method == "ida+newton", p.message
    assert "IDA" in p.message
    # the IDA path reaches the same steady state as Newton
    ref = cont.sweep_torque(preset("abf"), Numerics(nodes=34), [0.6], stability=False).points[0]
    assert p.U == pytest.approx(ref.U, rel=1e-9, abs=0)


# --- continuation in stiffness (the campaigns' branches) ---------------------------------------------------------
def test_follow_stiffness_equals_independent_runs():
    """Each continued case equals the same case from the rigid helix (IDA), level by level and extrapolated."""
    from rodsim.continuation import follow_stiffness

    sw = preset("abf", turns=2, alpha_deg=30.0)
    nu = Numerics(intervals_per_turn=8)
    Ps = [1e-6, 1e-4, 1e-2, 0.3]
    br = follow_stiffness(sw, nu, Ps)
    assert [r.P for r in br.results] == pytest.approx(Ps)
    assert br.results[0].path == "ida" and all(r.path == "continuation" for r in br.results[1:])
    # measured agreement 1e-13..1e-12 (both Newton-converged to 1e-12 of the scaled unknowns); asserted 1e-9
    assert br.cross_check["ida_status"] == "steady" and br.cross_check["max_rel_diff"] < 1e-9
    ref = run(sw.with_P(1e-2), nu, theory=False)
    r = br.results[2]
    assert r.status == ref.status == "steady"
    for k in ("U", "delta_U", "delta_z_L", "delta_x_L"):
        assert getattr(r, k) == pytest.approx(getattr(ref, k), rel=1e-9, abs=0)
    # the estimates differ by their time-tolerance terms (IDA's noise, a function of each run's path) and the
    # levels' last digits: measured 5.1e-21 (1.3e-6 of the estimate) against time terms 0 and 5.6e-21 and levels
    # 1.4e-7 apart (with the twist drag's reference spin; before it 2.2e-21 against 2.8e-21 and 5.6e-21)
    bud_r, bud_ref = r.error_budget["delta_U"], ref.error_budget["delta_U"]
    bound = bud_r["time_tolerance"] + bud_ref["time_tolerance"] + 1e-6 * ref.error_estimate["delta_U"]
    assert abs(r.error_estimate["delta_U"] - ref.error_estimate["delta_U"]) <= bound


def test_follow_stiffness_reports_unstable_cases_as_results():
    """Past the loss of stability the continued steady state exists: not_steady with its growth rate
    (attractor off: the attractor past it is tests/test_attractor.py's, slow)."""
    from rodsim.continuation import follow_stiffness

    sw, nu = preset("abf"), Numerics(nodes=34, extrapolate=False, attractor="off")
    br = follow_stiffness(sw, nu, [1.0, 4.0, 12.0], cross_check=False)
    last = br.results[-1]
    assert last.status == "not_steady" and last.stability["verdict"] == "unstable"
    assert last.stability["growth_rate"] > 0 and math.isfinite(last.U)
