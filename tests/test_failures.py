"""Loss of steady state and solver failures end with a status, a message and finite numbers.

* a case that does not settle within its budget (``t_max``, ``wall_time_max``,
  ``max_steps``) ends ``not_steady`` with a message naming the budget and the
  last time reached;
* a residual, elastic gradient or Jacobian that turns NaN (or inf) ends
  ``diverged`` / ``solver_failed`` within seconds, never hangs, and no NaN
  reaches ``to_dict()`` / the JSON;
* the CLI reports the same (exit 1, one JSON object, no NaN literal).
"""

from __future__ import annotations

import contextlib
import json
import math
import re
import signal
import time

import numpy as np
import pytest

from conftest import rodsim_process
from rodsim import kernels
from rodsim.params import Numerics, preset
from rodsim.rod import energy
from rodsim.solve import run
from rodsim.swimmer import SwimmerDAE

N = 34  # coarse (4 intervals per turn, the fewest accepted), fast; the failure handling does not depend on resolution
FAILED = ("diverged", "solver_failed")


class _Timeout(Exception):
    pass


@contextlib.contextmanager
def deadline(seconds: float):
    """Fail (instead of hanging) when the body runs longer than ``seconds``.

    The solver's callbacks are Python, so SIGALRM's handler runs within one
    residual evaluation of the deadline.
    """
    if not hasattr(signal, "setitimer"):
        yield
        return

    def handler(signum, frame):
        raise _Timeout(f"did not finish within {seconds} s")

    old = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _no_nan_json(res):
    """``to_dict()`` is strict JSON (no NaN / Infinity) and its numbers are finite."""
    d = res.to_dict()
    text = json.dumps(d, allow_nan=False)  # raises on NaN / inf

    def walk(v):
        if isinstance(v, dict):
            for x in v.values():
                walk(x)
        elif isinstance(v, list):
            for x in v:
                walk(x)
        elif isinstance(v, float):
            assert math.isfinite(v)

    walk(d)
    return d, text


def _last_time(message: str) -> float:
    m = re.search(r"t(?:_max)? = ([0-9.eE+-]+) s", message)
    assert m, f"no time in message {message!r}"
    return float(m.group(1))


def _assert_finite_shape(res):
    for name in ("x", "x_ref", "s"):
        a = getattr(res, name)
        assert a is not None and np.all(np.isfinite(a)), name


# --- budgets -------------------------------------------------------------------


def test_t_max_too_short_is_not_steady_with_last_time():
    with deadline(60):
        res = run(preset("abf"), Numerics(nodes=N, t_max=2e-5))
    assert res.status == "not_steady"
    assert not res.success
    assert "t_max" in res.message and "shape rate" in res.message
    t_last = _last_time(res.message)
    assert t_last == pytest.approx(2e-5, rel=1e-3)
    assert res.t_final == pytest.approx(2e-5, rel=1e-6)
    assert math.isfinite(res.U) and math.isfinite(res.omega) and math.isfinite(res.shape_rate)
    _assert_finite_shape(res)
    d, _ = _no_nan_json(res)
    assert d["status"] == "not_steady" and d["success"] is False
    assert res.newton == {}  # no polish of an unsettled state


def test_wall_time_budget_is_not_steady_with_last_time():
    with deadline(60):
        t0 = time.perf_counter()
        # tight tolerances: some 700 steps, well beyond 0.05 s
        res = run(preset("abf"), Numerics(nodes=N, wall_time_max=0.05, rtol=1e-9, atol=1e-11, fallback=False))
        elapsed = time.perf_counter() - t0
    assert res.status == "not_steady"
    assert "wall_time_max" in res.message
    assert _last_time(res.message) == pytest.approx(res.t_final, rel=1e-3, abs=0)
    assert elapsed < 20.0
    _assert_finite_shape(res)
    _no_nan_json(res)


@pytest.mark.parametrize("max_steps", [10, 57])
def test_too_many_steps_is_not_steady(max_steps):
    with deadline(60):
        # tight tolerances: the run needs some 700 steps to settle
        res = run(preset("abf"), Numerics(nodes=N, max_steps=max_steps, rtol=1e-9, atol=1e-11, fallback=False))
    assert res.status == "not_steady"
    assert f"max_steps = {max_steps}" in res.message
    assert res.steps == max_steps
    assert _last_time(res.message) == pytest.approx(res.t_final, rel=1e-3, abs=0)
    assert len(res.history["t"]) == max_steps and np.all(np.isfinite(res.history["rate"]))
    _assert_finite_shape(res)
    _no_nan_json(res)


# --- NaN / inf injection ---------------------------------------------------------


def _after(k, value=math.nan):
    """A replacement of ``SwimmerDAE.residual`` that returns ``value`` everywhere after ``k`` calls."""
    orig = SwimmerDAE.residual
    calls = {"n": 0}

    def residual(self, y, yp, out=None, drive=1.0):
        r = orig(self, y, yp, out=out, drive=drive)
        calls["n"] += 1
        if calls["n"] > k:
            r = np.array(r, dtype=float)
            r[:] = value
        return r

    return residual, calls


@pytest.mark.parametrize("k", [0, 1, 5, 60])
def test_residual_turning_nan_ends_diverged_quickly(monkeypatch, k):
    residual, calls = _after(k)
    monkeypatch.setattr(SwimmerDAE, "residual", residual)
    t0 = time.perf_counter()
    with deadline(30):
        res = run(preset("abf"), Numerics(nodes=N))
    assert time.perf_counter() - t0 < 30
    assert res.status in FAILED, res.message
    assert "not finite" in res.message and "t = " in res.message
    assert calls["n"] > k
    _assert_finite_shape(res)  # the last finite state is kept
    d, text = _no_nan_json(res)
    assert "NaN" not in text and "Infinity" not in text
    for key in ("U", "omega", "delta_U"):
        assert d[key] is None or math.isfinite(d[key])


def test_residual_turning_inf_ends_diverged(monkeypatch):
    residual, _ = _after(10, math.inf)
    monkeypatch.setattr(SwimmerDAE, "residual", residual)
    with deadline(30):
        res = run(preset("abf"), Numerics(nodes=N))
    assert res.status in FAILED
    _no_nan_json(res)


@pytest.mark.parametrize("k", [3, 80])
def test_elastic_gradient_turning_nan_ends_diverged(monkeypatch, k):
    orig = energy.gradient
    calls = {"n": 0}

    def gradient(*a, **kw):
        g = orig(*a, **kw)
        calls["n"] += 1
        return g * math.nan if calls["n"] > k else g

    monkeypatch.setattr(energy, "gradient", gradient)
    # with the compiled kernels the residual's rod rows come from one call that does not pass through
    # energy.gradient (kernels.residual): the fault goes there, into the rows the gradient enters
    if kernels.available():
        from rodsim.kernels import residual as kres

        orig_rows = kres.rft_residual

        def rft_residual(dae, y, yp, r, *kin):
            out = orig_rows(dae, y, yp, r, *kin)
            calls["n"] += 1
            if calls["n"] > k:
                r[dae.pos_idx] = math.nan
                r[dae.th_idx] = math.nan
            return out

        monkeypatch.setattr(kres, "rft_residual", rft_residual)
    with deadline(30):
        res = run(preset("abf"), Numerics(nodes=N))
    assert res.status in FAILED, res.message
    _assert_finite_shape(res)
    _no_nan_json(res)


@pytest.mark.parametrize("k", [2, 20])
def test_jacobian_turning_nan_ends_diverged(monkeypatch, k):
    orig = energy.hessian_triplets
    calls = {"n": 0}

    def hessian_triplets(*a, **kw):
        out = orig(*a, **kw)
        calls["n"] += 1
        if calls["n"] > k:
            out = (*out[:3], out[3] * math.nan)
        return out

    monkeypatch.setattr(energy, "hessian_triplets", hessian_triplets)
    # with the compiled kernels the Jacobian comes from one call that does not pass through
    # energy.hessian_triplets (kernels.assemble): the fault goes there
    if kernels.available():
        from rodsim.kernels import assemble

        orig_values = assemble.rft_jacobian

        def rft_jacobian(*a):
            J = orig_values(*a)
            calls["n"] += 1
            return J * math.nan if calls["n"] > k else J

        monkeypatch.setattr(assemble, "rft_jacobian", rft_jacobian)
    with deadline(30):
        res = run(preset("abf"), Numerics(nodes=N))
    assert res.status in FAILED, res.message
    assert "Jacobian" in res.message
    _assert_finite_shape(res)
    _no_nan_json(res)


def test_nan_in_newton_polish_is_not_steady(monkeypatch):
    """Time stepping settles; the steady residual (zero rates) is NaN in Newton: the polish fails, no NaN reported."""
    import sys

    orig = SwimmerDAE.residual

    def residual(self, y, yp, out=None, drive=1.0):
        r = orig(self, y, yp, out=out, drive=drive)
        if not np.any(yp) and sys._getframe(1).f_code.co_name == "newton_steady":
            return np.full_like(r, math.nan)
        return r

    monkeypatch.setattr(SwimmerDAE, "residual", residual)
    with deadline(60):
        res = run(preset("abf"), Numerics(nodes=N))
    assert res.status == "not_steady"
    assert "Newton polish failed" in res.message
    assert math.isfinite(res.U)
    _assert_finite_shape(res)
    _no_nan_json(res)


def test_exception_in_residual_becomes_a_status(monkeypatch):
    """An exception raised by the residual ends the run with status 'diverged' and the exception named."""
    orig = SwimmerDAE.residual
    calls = {"n": 0}

    def residual(self, y, yp, out=None, drive=1.0):
        calls["n"] += 1
        if calls["n"] > 30:
            raise FloatingPointError("injected")
        return orig(self, y, yp, out=out, drive=drive)

    monkeypatch.setattr(SwimmerDAE, "residual", residual)
    with deadline(30):
        res = run(preset("abf"), Numerics(nodes=N))
    assert res.status == "diverged"
    assert "FloatingPointError" in res.message and "injected" in res.message
    _no_nan_json(res)


# --- CLI ---------------------------------------------------------------------------


def _cli(args, timeout=120):
    return rodsim_process(args, timeout=timeout, text=True)


def _strict(text):
    def bad(c):
        raise ValueError(f"non-finite JSON literal {c}")

    return json.loads(text, parse_constant=bad)


def test_cli_not_steady_exit_1_strict_json(tmp_path):
    p = _cli(["run", "--json", "--nodes", str(N), "--set", "numerics.t_max=1e-6"])
    assert p.returncode == 1, p.stderr
    assert "Traceback" not in p.stderr
    d = _strict(p.stdout)
    assert d["status"] == "not_steady" and "t_max" in d["message"]
    assert d["t_final"] == pytest.approx(1e-6, rel=1e-6)


def test_cli_max_steps_exit_1(tmp_path):
    p = _cli(["run", "--json", "--nodes", str(N), "--set", "numerics.max_steps=10", "--set", "numerics.fallback=false"])
    assert p.returncode == 1, p.stderr
    d = _strict(p.stdout)
    assert d["status"] == "not_steady" and "max_steps = 10" in d["message"]
    assert d["steps"] == 10


# --- continuation: a failed step is reported, not raised ------------------------------


def test_sweep_reports_lost_when_newton_and_ida_fail(monkeypatch):
    from rodsim import continuation

    sw = preset("abf")
    nu = Numerics(nodes=N, wall_time_max=60)
    orig = SwimmerDAE.residual
    state = {"poison": False}

    def residual(self, y, yp, out=None, drive=1.0):
        r = orig(self, y, yp, out=out, drive=drive)
        if state["poison"] and self.eps > 1.5 * sw.P:
            return np.full_like(r, math.nan)
        return r

    monkeypatch.setattr(SwimmerDAE, "residual", residual)
    state["poison"] = True
    with deadline(60):
        s = continuation.sweep_torque(sw, nu, [0.5, 1.0, 4.0], stability=False, refine=1)
    assert s.status == "lost"
    assert [p.status for p in s.points][:2] == ["steady", "steady"]
    assert s.points[-1].status == "lost"
    assert s.P_steady_max < s.P_lost
    assert "no steady state found" in s.message
    for row in s.rows():
        json.dumps(row, allow_nan=False)
