"""Issue 24: the inextensible limit (``stretching``), its check against an independent solution, the error budget."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import rodsim
from rodsim.params import ConfigError, Numerics, preset
from rodsim.steady.fields import steady_fields as steady_result
from rodsim.steady import inextensible as inx
from rodsim.steady.newton import newton_steady
from rodsim.swimmer import SwimmerDAE

from conftest import load_script, rodsim_process



@pytest.fixture(scope="module")
def kirchhoff():
    return load_script("kirchhoff_bvp.py", "rodsim_kirchhoff_bvp")


def test_stretching_keys_are_validated():
    assert preset("abf").stretching == "physical"
    with pytest.raises(ConfigError, match="swimmer.stretching"):
        preset("abf", stretching="rigid")
    with pytest.raises(ConfigError, match="stretching = 'inextensible'"):
        preset("abf", stretching_stiffness=math.inf)
    with pytest.raises(ConfigError, match="swimmer.stretching_stiffness"):
        preset("abf", stretching_stiffness=-1.0)
    sw = preset("abf", stretching_stiffness=2.0e-4)
    assert sw.EA == 2.0e-4 and preset("abf").EA == pytest.approx(1e10 * math.pi * 50e-9**2, rel=1e-12, abs=0)


def _end(f):
    d = f["dr"][-1]
    return np.array([d[2], math.hypot(d[0], d[1])])


@pytest.mark.parametrize("name", ["abf", "rotation"])
def test_tangent_is_the_limit_of_raised_stretching_stiffness(name):
    # the steady state at k EA approaches the tangent limit as 1/k (measured: (q(k) - q_t)/(q(1) - q_t) k =
    # 1.0000 +- 4e-5 for k = 10 .. 1e4 on abf, Salmonella, rotation 100 / 1000 rad/s; scripts in the note)
    sw = preset("abf") if name == "abf" else preset("abf", mode="rotation", translation="held", head_radius=0.0)
    nu = Numerics(nodes=98)
    dae = SwimmerDAE(sw, nu)
    y = newton_steady(dae, dae.initial_state(1.0), tol=1e-13).y
    y_inf = inx.tangent_limit(dae, y, inx.jacobian_solver(dae, y))
    q1, qt = _end(steady_result(dae, y)), _end(steady_result(dae, y_inf))
    gap = q1 - qt
    assert abs(gap[0]) > 1e-5 * abs(qt[0])  # the physical EA's own effect on delta z(L) (1e-4 .. 7e-4)
    for k in (10.0, 1e3):
        dk = SwimmerDAE(dataclasses.replace(sw, stretching_stiffness=k * sw.EA), nu)
        qk = _end(steady_result(dk, newton_steady(dk, y, tol=1e-13).y))
        assert abs((qk[0] - qt[0]) * k / gap[0] - 1.0) < 1e-3
        assert abs(qk[1] - qt[1]) <= 2.0 * abs(gap[1]) / k + 1e-12 * abs(qt[1])


@pytest.mark.parametrize("case", [
    "rotation1000",
    pytest.param("abf", marks=pytest.mark.slow),
    pytest.param("salmonella", marks=pytest.mark.slow),
    pytest.param("rotation100", marks=pytest.mark.slow),
])
def test_inextensible_run_matches_the_kirchhoff_bvp(kirchhoff, case):
    # issue 24's target: delta z(L) and the end deflection within 2e-5 of the converged inextensible value,
    # here an independent solution (scripts/kirchhoff_bvp.py, collocation converged to 1e-8: tolerances
    # 1e-8 -> 1e-9 change it by < 3e-8). Measured differences: 1.7e-6, 6.2e-6, 1.3e-6, 4.3e-6 (delta z(L)),
    # below 2.3e-6 (end deflection), each equal to the run's own error estimate to 2%; the physical rod is
    # 1.2e-4 .. 6.5e-4 off in delta z(L)
    sw = kirchhoff.CASES[case]()
    ref = kirchhoff.solve(sw, tol=1e-8)
    assert ref.status == 0
    r = rodsim.run(dataclasses.replace(sw, stretching="inextensible"), theory=False)
    assert r.status == "steady" and r.stretching["model"] == "inextensible"
    dz = r.delta_z_L / ref.delta_z_L - 1.0
    de = math.hypot(r.delta_x_L, r.delta_y_L) / ref.end_deflection - 1.0
    assert abs(dz) < 2e-5 and abs(de) < 2e-5
    # and within the run's own error bar (twice: the BVP's 1e-8 and the estimate's spread)
    assert abs(r.delta_z_L - ref.delta_z_L) <= 2.0 * r.error_estimate["delta_z_L"] + 1e-8 * abs(ref.delta_z_L)
    # the physical rod's gap is the model term of its budget, which the physical run reports
    phys = r.stretching["other"]
    assert phys["stretching"] == "physical"
    assert abs(phys["delta_z_L"] / ref.delta_z_L - 1.0) > 5.0 * abs(dz)


def test_error_budget_terms_and_the_summary():
    sw = preset("abf", turns=2)
    nu = Numerics(intervals_per_turn=12)
    phys = rodsim.run(sw, nu, theory=False)
    inext = rodsim.run(dataclasses.replace(sw, stretching="inextensible"), nu, theory=False)
    for r in (phys, inext):
        assert r.status == "steady"
        for q, b in r.error_budget.items():
            terms = [b[k] for k in ("discretisation", "roundoff", "time_tolerance", "stretching") if k in b]
            assert b["total"] == pytest.approx(sum(t for t in terms if math.isfinite(t)), rel=1e-12, abs=0)
            assert r.error_estimate[q] == b["total"]
            big = b["largest"]
            assert all(b[big] >= b[k] for k in ("discretisation", "roundoff", "time_tolerance", "stretching",
                                                "model") if k in b and math.isfinite(b[k]))
    bp, bi = phys.error_budget["delta_z_L"], inext.error_budget["delta_z_L"]
    assert "model" in bp and "stretching" not in bp and "stretching" in bi and "model" not in bi
    # the model term is the physical value's distance from the inextensible one (both extrapolated alike)
    assert bp["model"] == pytest.approx(abs(phys.delta_z_L - inext.delta_z_L), rel=1e-6, abs=0)
    assert bp["total_vs_theory"] == pytest.approx(bp["total"] + bp["model"], rel=1e-12, abs=0)
    # the steady solves are converged far below the discretisation error; the tangent's error far below that
    assert bp["time_tolerance"] < 1e-6 * bp["discretisation"]
    assert bi["stretching"] < 1e-6 * abs(inext.delta_z_L)
    assert "checked by Newton at 10 EA" in inext.stretching["check"]
    text = phys.summary()
    assert "stretching  physical" in text and "largest term" in text


def test_cli_json_says_which_stretching(tmp_path):
    out = rodsim_process(["run", "--json", "--preset", "abf", "--set", "turns=2", "--set", "stretching=inextensible",
                          "--set", "intervals_per_turn=12"], cwd=tmp_path, text=True)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["swimmer"]["stretching"] == "inextensible" and d["stretching"]["model"] == "inextensible"
    assert d["stretching"]["other"]["stretching"] == "physical"
    b = d["error_budget"]["delta_z_L"]
    assert b["total"] == d["error_estimate"]["delta_z_L"] and b["largest"] in b
    bad = rodsim_process(["run", "--json", "--preset", "abf", "--set", "stretching=stiff"], cwd=tmp_path, text=True)
    assert bad.returncode != 0 and "swimmer.stretching" in bad.stderr and "Traceback" not in bad.stderr
