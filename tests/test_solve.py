"""Time stepping to the steady state, and its cross-check by Newton."""

import math

import numpy as np
import pytest

import rodsim
from rodsim.params import Numerics
from rodsim.solve import run
from rodsim.steady import newton_steady
from rodsim.swimmer import SwimmerDAE


@pytest.fixture(scope="module")
def abf41():
    return run(rodsim.preset("abf"), Numerics(nodes=41, extrapolate=False))


def test_abf_reaches_steady_state_and_agrees_with_newton(abf41):
    r = abf41
    assert r.status == "steady" and r.success
    assert r.newton["converged"]
    # the issue's criterion: IDA's settled state and the Newton polish agree to 1e-8 in U
    assert r.newton["U_rel_diff"] < 1e-8
    assert r.shape_rate < r.numerics.steady_tol
    assert r.steps > 0 and r.nfev > r.steps and r.njev > 0 and r.wall_time_s > 0


def test_direct_newton_from_rigid_helix_finds_the_same_state(abf41):
    d = SwimmerDAE(rodsim.preset("abf"), Numerics(nodes=41))
    y0 = np.zeros(d.n)
    y0[d.iU], y0[d.iW] = d.rigid_kinematics()
    nr = newton_steady(d, y0)
    assert nr.converged
    U = nr.y[d.iU] * d.scales.speed
    assert U == pytest.approx(abf41.U, rel=1e-9, abs=0)
    X = d.points(d.unpack(nr.y).X) * d.scales.length
    assert np.max(np.abs(X - abf41.x)) < 1e-9 * np.max(np.abs(abf41.delta_r))


def test_steady_state_balances_forces_and_torques(abf41):
    """The clamp carries the filament's drag: internal force F(0) = 6 pi mu a U e_z + (transverse), whose z
    part balances the head's drag (eq. ForceBalance), and the internal moment about the origin
    M(0) + x(0) x F(0) = 8 pi mu a^3 omega - M along z (eq. TorqueBalance: the applied torque, less the head's
    drag). Measured 2.2e-16 and 1.6e-15 relative (the balances are rows of the DAE, solved to round-off);
    asserted 1e-12 with no absolute floor (F(0)_z is 7.6e-13 N, M 4.3e-17 N m)."""
    r = abf41
    sw = r.swimmer
    F0 = r.internal_force[0]
    assert F0[2] == pytest.approx(6 * math.pi * sw.viscosity * sw.head_radius * r.U, rel=1e-12, abs=0)
    M0 = r.internal_moment[0] + np.cross(r.x[0], F0)
    head = 8 * math.pi * sw.viscosity * sw.head_radius**3 * r.omega
    assert M0[2] == pytest.approx(head - sw.torque, rel=1e-12, abs=0)
    # the integration starts from the free end, where both vanish (eq. BC; exactly, by construction)
    assert np.all(r.internal_force[-1] == 0.0) and np.all(r.internal_moment[-1] == 0.0)


def test_mirror_symmetry_of_handedness():
    # the mirror image (y -> -y) of a right-handed swimmer driven by -M is the
    # left-handed swimmer driven by +M (torque is a pseudo-vector): same U,
    # opposite omega, mirrored shape, to round-off
    M = rodsim.preset("abf").torque
    right = run(rodsim.preset("abf", alpha_deg=40.0, torque=-M), Numerics(nodes=34))
    left = run(rodsim.preset("abf", alpha_deg=40.0, handedness=-1), Numerics(nodes=34))
    assert right.status == left.status == "steady"
    assert left.U == pytest.approx(right.U, rel=1e-9, abs=0)
    assert left.omega == pytest.approx(-right.omega, rel=1e-9)
    mirror = right.x * np.array([1, -1, 1])
    assert np.max(np.abs(left.x - mirror)) < 1e-9 * np.max(np.abs(left.delta_r))
    # for the same torque only the rigid speeds are opposite (delta U is not odd in M)
    right_p = run(rodsim.preset("abf", alpha_deg=40.0), Numerics(nodes=34))
    assert left.U0 == pytest.approx(-right_p.U0, rel=1e-12, abs=0)


def test_motor_mode_counter_rotates_the_body():
    r = run(rodsim.preset("salmonella"), Numerics(nodes=34))
    assert r.status == "steady"
    sw = r.swimmer
    assert r.omega_head == pytest.approx(-sw.torque / (8 * math.pi * sw.viscosity * sw.head_radius**3))
    assert r.omega * r.omega_head < 0


def test_rotation_mode_held_keeps_U_zero_and_reports_the_torque():
    sw = rodsim.preset("abf", mode="rotation", rotation_rate=100.0, translation="held")
    r = run(sw, Numerics(nodes=34))
    assert r.status == "steady"
    assert abs(r.U) < 1e-12 * r.swimmer.U_hat
    assert r.omega == pytest.approx(100.0, rel=1e-12)
    assert r.torque_applied > 0


def test_budget_exhaustion_is_not_steady_and_finite():
    r = run(rodsim.preset("abf"), Numerics(nodes=34, t_max=1e-6))
    assert r.status == "not_steady"
    assert "t_max" in r.message
    d = r.to_dict()
    assert all(v is None or math.isfinite(v) for v in d.values() if isinstance(v, float))


def test_json_has_the_public_keys(abf41):
    d = abf41.to_dict()
    for k in ["U0", "omega0", "U", "omega", "omega_head", "delta_U", "delta_omega", "delta_z_L", "delta_x_L",
              "delta_y_L", "P", "chi", "status", "message", "nodes", "wall_time_s", "steps", "nfev", "njev"]:
        assert k in d, k
    assert d["nodes"] == 41
    assert d["delta_U"] == pytest.approx(d["U"] - d["U0"], rel=1e-12, abs=0)


def _constitutive_moment(res):
    """``EI (Omega - Omega_bar) + GJ (tau - tau_bar) t`` at interior nodes, from the shape alone."""
    from rodsim.rod import jet as J
    from rodsim.rod.energy import _cols, _frame, _unit, bend_twist_strains

    sw = res.swimmer
    d = SwimmerDAE(sw, res.numerics)
    ref, L = d.ref, sw.L
    # the rod's nodes (clamp ghost, nodes 1 .. N-2, outer ghost) from the reported points
    X = d.nodes_from_points(res.x / L)
    th = res.theta
    xa, xb, xc = _cols(X[:-2]), _cols(X[1:-1]), _cols(X[2:])
    frames = (_cols(ref.tbar[:-1]), _cols(ref.ubar[:-1]), _cols(ref.tbar[1:]), _cols(ref.ubar[1:]))
    k1, k2, tau = bend_twist_strains(xa, xb, xc, th[:-1], th[1:], *frames)
    ta, _ = _unit(J.vsub(xb, xa))
    tb, _ = _unit(J.vsub(xc, xb))
    _, m1a, m2a = _frame(ta, frames[0], frames[1], th[:-1])
    _, m1b, m2b = _frame(tb, frames[2], frames[3], th[1:])
    m1 = np.stack([(m1a[m] + m1b[m]) / 2 for m in range(3)], 1)
    m2 = np.stack([(m2a[m] + m2b[m]) / 2 for m in range(3)], 1)
    t = np.stack([ta[m] + tb[m] for m in range(3)], 1)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    lb = ref.lbar * L
    # kb = K1 m1 + K2 m2 with (K1, K2) = (-kappa2, kappa1) in Bergou's convention
    bend = (sw.EI / lb)[:, None] * (-(k2 - ref.kbar2)[:, None] * m1 + (k1 - ref.kbar1)[:, None] * m2)
    # rod stencil i sits on reported point i: points 1 .. N-2
    return bend + (sw.GJ / lb * (tau - ref.taubar))[:, None] * t


def test_steady_shape_satisfies_the_kirchhoff_moment_balance():
    # an independent check of the whole steady state: the moment the shape's
    # curvature and twist carry (constitutive law) equals the moment of the drag
    # on the *deformed* shape integrated from the free end (eq. Mintegral).
    # Measured relative differences 0.141, 0.041, 0.011 at 41, 81, 161 nodes:
    # order 1.77 then 1.95, approaching 2
    errs = []
    for N in (41, 81):
        r = run(rodsim.preset("abf"), Numerics(nodes=N, extrapolate=False))
        Mel = _constitutive_moment(r)
        Mld = r.internal_moment[1:-1]
        errs.append(np.max(np.abs(Mel - Mld)) / np.max(np.abs(Mld)))
    order = np.log2(errs[0] / errs[1])
    assert order > 1.5, (errs, order)
    assert errs[1] < 0.06


def test_banded_and_sparse_linear_solvers_give_the_same_steady_state(abf41):
    # the default GMRES + exact bordered-banded preconditioner, and SUNDIALS'
    # SuperLU_MT with the CSC Jacobian: the same Newton-polished state
    r = run(rodsim.preset("abf"), Numerics(nodes=41, linear_solver="sparse", extrapolate=False))
    assert r.status == "steady" and abf41.numerics.linear_solver == "banded"
    assert r.U == pytest.approx(abf41.U, rel=1e-11, abs=0)
    assert np.max(np.abs(r.x - abf41.x)) < 1e-9 * np.max(np.abs(abf41.delta_r))


def test_loose_default_tolerances_do_not_change_the_steady_state(abf41):
    # the transient is only the way there: tight and default tolerances give the
    # same polished state (measured difference 1e-15 relative in U)
    r = run(rodsim.preset("abf"), Numerics(nodes=41, rtol=1e-9, atol=1e-11, extrapolate=False))
    assert r.status == "steady" and r.steps > 3 * abf41.steps
    assert r.U == pytest.approx(abf41.U, rel=1e-11, abs=0)
    assert np.max(np.abs(r.x - abf41.x)) < 1e-9 * np.max(np.abs(abf41.delta_r))


def test_settles_by_newton_check_when_ida_noise_holds_the_rate_up():
    # Salmonella at alpha = 20 deg, P = 0.04 (campaign `stiffness`): the transient
    # decays at 81 1/s, but at rtol = atol = 1e-4 IDA's error-control noise keeps
    # the shape rate near 0.3 to t_max. The run then retightens atol to the size
    # of the deformation and accepts an IDA state within 1e-3 of the Newton
    # steady state; the state equals a tight-tolerance run (which settles by the
    # rate test, some 10x slower).
    sw = rodsim.preset("salmonella", alpha_deg=20.0, bending_stiffness=1.43e-22 * 0.193 / 0.0398)
    # (whether the noise holds the rate up depends on N and on IDA's path: with the twist drag's reference
    # spin, N = 32, 34, 38, 40 happen to settle by the rate test, N = 26, 28, 30, 31, 33, 36 do not; before
    # it N = 31 settled and 26, 28, 30, 32, 33, 34, 40 did not)
    r = run(sw, Numerics(nodes=33, extrapolate=False))
    assert r.status == "steady" and "of the Newton steady state" in r.message
    assert r.stability["stable"] is True
    tight = run(sw, Numerics(nodes=33, rtol=1e-8, atol=1e-10, extrapolate=False))
    assert tight.status == "steady" and "shape rate" in tight.message
    assert r.U == pytest.approx(tight.U, rel=1e-11, abs=0)
    assert np.max(np.abs(r.x - tight.x)) < 1e-9 * np.max(np.abs(tight.delta_r))


def test_newton_update_outside_the_state_space_is_a_failed_update_not_a_crash():
    # free motion: an iterate whose orientation leaves the chart e_z > 0 makes the residual raise
    # ValueError (seen in sweep_torque, free abf at 386 nodes near the Hopf point); Newton must end
    # with converged = False, or (a chord step) refresh its Jacobian, and never propagate the error
    sw = rodsim.preset("abf", motion="free")
    dae = SwimmerDAE(sw, Numerics(nodes=34, extrapolate=False))
    real, calls = dae.residual, []

    def residual(y, yp):
        calls.append(1)
        if len(calls) == 2:
            raise ValueError("the torque direction left the chart e_z > 0 (injected)")
        return real(y, yp)

    dae.residual = residual
    nr = newton_steady(dae, dae.initial_state())  # the first update (a fresh Jacobian's) is the one refused
    assert not nr.converged and "left the state space" in nr.message and "injected" in nr.message
    assert np.all(np.isfinite(nr.y))


@pytest.mark.parametrize("args, field", [(("abf",), "swimmer"), (({"helix_angle": 0.5},), "swimmer"),
                                         ((None,), "swimmer"), ((rodsim.preset("abf"), {"nodes": 40}), "numerics")])
def test_run_names_an_argument_of_the_wrong_type(args, field):
    # a preset's name passed for the swimmer used to end in an AttributeError deep in the resolution check
    with pytest.raises(TypeError, match=rf"^{field}: expected a rodsim\.") as e:
        rodsim.run(*args)
    assert "\n" not in str(e.value)
