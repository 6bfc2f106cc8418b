"""Free swimming in the simulation (issue 16): the DAE, its rigid limit, stability, outputs, export.

Independent references: Lighthill's RFT and Stokes' sphere written out (tests/textbook.py) for the
DAE's rigid 6x6 and the head's loads (since issue 26 the DAE's and the theory's discrete 6x6 are one
function, the model's own resistance); the rigid free motion of that 6x6 solved by the theory
(rodsim.theory.free), dense QZ for the eigenvalues, finite differences for the Jacobian.
Tolerances: "round-off" checks carry the largest value measured over the cases
(x10, the measured value in the docstring); convergence checks assert the measured order.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import meshio
import numpy as np
import pytest

import rodsim
from rodsim.hydro import head as H
from rodsim.hydro import rft
from rodsim.params import ConfigError, Numerics
from rodsim.solve import run
from rodsim.steady.fields import steady_fields as steady_result
from rodsim.steady import newton_steady
from rodsim.steady import stability as S
from rodsim.swimmer import SwimmerDAE
from rodsim.theory import free as F
from rodsim.theory import resistance as R

import textbook

CASES = [("abf", {}), ("salmonella", {}), ("abf", dict(head_radius=0.0, alpha_deg=30.0)),
         ("abf", dict(handedness=-1, turns=5.5)), ("salmonella", dict(alpha_deg=70.0, handedness=-1))]


def _free(name, **kw):
    return rodsim.preset(name, motion="free", **kw)


def _with_P(sw, P):
    return replace(sw, youngs_modulus=None, bending_stiffness=sw.EI * sw.P / P)


def _steady(sw, nodes=31, **kw):
    d = SwimmerDAE(sw, Numerics(nodes=nodes), **kw)
    nr = newton_steady(d, d.initial_state())
    assert nr.converged, nr.message
    return d, nr.y


# --- the hydrodynamic interface ------------------------------------------------------------------
def test_loads_of_a_rigid_motion_equal_loads_of_the_node_rates():
    """loads(X, Xd, thd, V, Omega) = loads(X, Xd + V + Omega x X, thd + Omega . t, 0, 0) (measured 3e-16)."""
    rng = np.random.default_rng(3)
    X = np.cumsum(rng.normal(size=(12, 3)), axis=0)
    Xd, thd = rng.normal(size=(12, 3)), rng.normal(size=11)
    V, Om = rng.normal(size=3), rng.normal(size=3)
    t = np.diff(X, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    a = rft.loads(X, Xd, thd, V, Om, 1.3, 0.6, 0.2)
    b = rft.loads(X, Xd + V + np.cross(Om, X), thd + t @ Om, np.zeros(3), np.zeros(3), 1.3, 0.6, 0.2)
    for u, v in zip(a, b):
        assert np.max(np.abs(u - v)) < 1e-14 * np.max(np.abs(v))
    # totals: the force sum and the torque about the origin
    F_, T_, Ft, Tt = a
    assert np.allclose(Ft, F_.sum(axis=0), rtol=1e-14, atol=0)
    assert np.allclose(Tt, np.cross(X, F_).sum(axis=0) + (T_[:, None] * t).sum(axis=0), rtol=1e-13, atol=1e-14)


def test_jets_match_finite_differences_including_V_Omega():
    """RFT.jets over (x_{i-1}, x_i, x_{i+1}, xdot_i, V, Omega) and (x_j, x_{j+1}, thetadot_j, Omega) (FD 1e-9)."""
    rng = np.random.default_rng(4)
    n = 9
    X = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    Xd, thd = rng.normal(size=(n, 3)), rng.normal(size=n - 1)
    V, Om = rng.normal(size=3), rng.normal(size=3)
    m = rft.RFT(1.3, 0.6, 0.2)
    (Fj, Tqj), (Tj, Ttj) = m.jets(X, Xd, thd, V, Om)
    assert Fj[0].g.shape == (n, rft.N_NODE) and Tj.g.shape == (n - 1, rft.N_EDGE)
    h = 1e-6
    i = 4  # an interior node: local variables x_3, x_4, x_5, xdot_4, V, Omega

    def node_vals(Xv, Xdv, Vv, Ov):
        F_, _, _, _ = rft.loads(Xv, Xdv, thd, Vv, Ov, 1.3, 0.6, 0.2)
        return np.concatenate([F_[i], np.cross(Xv[i], F_[i])])

    for k in range(rft.N_NODE):
        args = [X.copy(), Xd.copy(), V.copy(), Om.copy()]
        dirs = []
        for sgn in (1, -1):
            a = [x.copy() for x in args]
            if k < 9:
                a[0][i - 1 + k // 3, k % 3] += sgn * h
            elif k < 12:
                a[1][i, k - 9] += sgn * h
            elif k < 15:
                a[2][k - 12] += sgn * h
            else:
                a[3][k - 15] += sgn * h
            dirs.append(node_vals(*a))
        fd = (dirs[0] - dirs[1]) / (2 * h)
        an = np.array([Fj[c].g[i, k] for c in range(3)] + [Tqj[c].g[i, k] for c in range(3)])
        assert np.max(np.abs(fd - an)) < 1e-7 * max(1.0, np.max(np.abs(an)))
    j = 3

    def edge_vals(Xv, tv, Ov):
        _, T_, _, _ = rft.loads(Xv, Xd, tv, V, Ov, 1.3, 0.6, 0.2)
        t = (Xv[j + 1] - Xv[j]) / np.linalg.norm(Xv[j + 1] - Xv[j])
        return np.concatenate([[T_[j]], T_[j] * t])

    for k in range(rft.N_EDGE):
        vals = []
        for sgn in (1, -1):
            Xv, tv, Ov = X.copy(), thd.copy(), Om.copy()
            if k < 6:
                Xv[j + k // 3, k % 3] += sgn * h
            elif k == 6:
                tv[j] += sgn * h
            else:
                Ov[k - 7] += sgn * h
            vals.append(edge_vals(Xv, tv, Ov))
        fd = (vals[0] - vals[1]) / (2 * h)
        an = np.array([Tj.g[j, k]] + [Ttj[c].g[j, k] for c in range(3)])
        assert np.max(np.abs(fd - an)) < 1e-7 * max(1.0, np.max(np.abs(an)))


def test_head_loads_and_resistance_are_stokes_sphere():
    """hydro.head (mu = 1) and theory.resistance.head_resistance (SI) against Stokes' sphere written out in
    tests/textbook.py (centre velocity U + Omega x c, force -6 pi mu a (U + Omega x c), torque about the origin
    c x F - 8 pi mu a^3 Omega), entry by entry, on the axis behind the clamp and off it; the loads
    (hydro.head.head_loads, the residual's) against -R Y and against Stokes' with a motor's own spin.
    Measured: matrices 1.8e-16 (entrywise relative), the entries by hand 2.2e-16, loads 9.3e-17 (relative to the
    largest); asserted 1e-14."""
    mu, a = 1e-3, 2e-6
    on_axis = (0.0, 0.0, -a)
    assert H.centre(a) == on_axis  # behind the clamp, on the helix axis
    six, eight = 6 * math.pi * mu * a, 8 * math.pi * mu * a**3
    Rt = R.head_resistance(mu, a)
    # the entries by hand: rotating about x or y moves the centre at a |Omega| (lever a): 8 + 6 pi mu a^3
    for (i, j), v in {(2, 2): six, (5, 5): eight, (3, 3): eight + six * a * a, (4, 4): eight + six * a * a,
                      (0, 4): -six * a, (4, 0): -six * a, (1, 3): six * a, (3, 1): six * a, (2, 5): 0.0}.items():
        assert Rt[i, j] == pytest.approx(v, rel=1e-14, abs=0), (i, j)

    def same(Rm, ref):
        return np.all(np.abs(Rm - ref) <= 1e-14 * np.abs(ref))  # entrywise: every zero is exactly zero

    off_axis = (0.3 * a, -0.2 * a, -1.1 * a)
    for c in (on_axis, off_axis):
        ref = textbook.stokes_sphere_resistance(mu, a, c)
        assert same(R.head_resistance(mu, a, c), ref), c
        cn = np.array(c) / a  # non-dimensional (mu = 1, lengths in a)
        assert same(H.head_resistance(1.0, cn), textbook.stokes_sphere_resistance(1.0, 1.0, cn)), c
    rng = np.random.default_rng(0)
    an = 0.05  # non-dimensional radius (mu = 1), as the DAE's
    Rn = textbook.stokes_sphere_resistance(1.0, an, (0.0, 0.0, -an))
    for _ in range(3):
        Y = rng.normal(size=6)
        Fh, Th = H.head_loads(Y[:3], Y[3:], an)
        ref = -Rn @ Y
        assert np.abs(np.concatenate([Fh, Th]) - ref).max() <= 1e-14 * np.abs(ref).max()
        spin = Y[3:] + np.array([0.0, 0.0, rng.normal()])  # a motor's head turns at its own rate about z
        Fh, Th = H.head_loads(Y[:3], Y[3:], an, spin)
        ref = np.concatenate(textbook.stokes_sphere_loads(1.0, an, (0.0, 0.0, -an), Y[:3], Y[3:], spin))
        assert np.abs(np.concatenate([Fh, Th]) - ref).max() <= 1e-14 * np.abs(ref).max()


# --- the DAE ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["abf", "salmonella"])
def test_free_jacobian_matches_finite_differences(name):
    """dF/dy and dF/dyp of the free DAE (magnetic: V, Omega, x, y; motor: V, Omega, omega_rel) against FD."""
    d = SwimmerDAE(_free(name), Numerics(nodes=15))
    rng = np.random.default_rng(2)
    y = d.initial_state()
    ns = d.n - d.n_border
    y[:ns] = 1e-2 * rng.standard_normal(ns)
    y[d.kin_idx] += 1e-3 * rng.standard_normal(d.n_border)
    assert_jacobian_is_the_residuals_derivative(d, y, 1e-2 * rng.standard_normal(d.n))


def assert_jacobian_is_the_residuals_derivative(d, y, yp):
    """``d``'s sparse ``dF/dy``, ``dF/dyp`` at ``(y, yp)`` against central differences of its residual (step 1e-7:
    error O(h^2) ~ 1e-14 of the scale plus round-off / h ~ 1e-9, asserted 1e-6; the residual is linear in the
    rates), and every entry the differences see inside the sparsity pattern."""
    Jy, Jyp = (d.matrix(x).toarray() for x in d.jacobian_data(y, yp))
    h = 1e-7
    eye = np.eye(d.n)
    fdy = np.array([(d.residual(y + h * e, yp) - d.residual(y - h * e, yp)) / (2 * h) for e in eye]).T
    fdyp = np.array([(d.residual(y, yp + e) - d.residual(y, yp - e)) / 2 for e in eye]).T
    scale = np.max(np.abs(Jy))
    assert np.max(np.abs(fdy - Jy)) < 1e-6 * scale
    assert np.max(np.abs(fdyp - Jyp)) < 1e-9 * scale
    assert np.all((np.abs(fdy) > 1e-9 * scale) <= (d.sparsity.toarray() != 0))


@pytest.mark.parametrize("name,kw", CASES)
def test_dae_resistance_is_lighthills_rft_and_stokes_sphere(name, kw):
    """SwimmerDAE.resistance (the model's own, the free motion's rigid reference and --json's) against the 6x6
    written out in tests/textbook.py on the DAE's layout as described, not as built by rod.layout: N nodes at
    s_k = (k - 1/2) h, h = L/(N - 2) on the helix r0(s) (eq. centreline); the ghosts 0 and N - 1 carry no drag,
    node k = 1..N-2 the cell [(k-1) h, k h] (half of each adjacent chord), its tangent the normalised sum of the
    two chords' unit vectors; every chord's spin drag zeta_r |e_j| (Omega.t_j), halved on the first and the last
    (only their halves inside [0, L] are in the fluid); Lighthill's coefficients; Stokes' head at (0, 0, -a).
    Measured 6.5e-16 (largest over the cases, relative to the largest entry in units of mu, L), the z-z entries
    (the paper's -A, -B, -D) 5.6e-16 each relative; asserted 1e-14.
    (Its convergence to the quadrature at order 2: test_theory_free::test_discrete_resistance_second_order.)"""
    sw = _free(name, **kw)
    N = 40
    d = SwimmerDAE(sw, Numerics(nodes=N))
    assert d.N == N
    h = sw.L / (N - 2)
    s = (np.arange(N) - 0.5) * h
    ph = 2 * math.pi * s / sw.wavelength
    X = np.stack([sw.R0 * np.cos(ph), sw.handedness * sw.R0 * np.sin(ph), sw.pitch * s / sw.wavelength], axis=1)
    cells = [[]] + [[k - 1, k] for k in range(1, N - 1)] + [[]]
    share = np.ones(N - 1)
    share[0] = share[-1] = 0.5
    mu, r, a = sw.viscosity, sw.filament_radius, sw.head_radius
    zp, zl = textbook.lighthill_coefficients(mu, sw.wavelength, r)
    ref = (textbook.rft_rigid_resistance(X, zp, zl, 4 * math.pi * mu * r * r, cells, share)
           + textbook.stokes_sphere_resistance(mu, a, (0.0, 0.0, -a)))
    sc = d.scales
    units = np.outer([sc.force] * 3 + [sc.torque] * 3, [1 / sc.speed] * 3 + [1 / sc.rate] * 3)
    Rn_d = R.scaled(d.resistance() * units, mu, sw.L)
    Rn_ref = R.scaled(ref, mu, sw.L)
    assert np.max(np.abs(Rn_d - Rn_ref)) < 1e-14 * np.max(np.abs(Rn_ref))
    for i, j in ((2, 2), (2, 5), (5, 5)):
        assert Rn_d[i, j] == pytest.approx(Rn_ref[i, j], rel=1e-14, abs=0)


@pytest.mark.parametrize("name,kw", CASES)
def test_rigid_free_state_solves_the_dae_balances(name, kw):
    """Item 3: the theory's rigid free swimmer on the discrete 6x6 (the model's own resistance, pinned by
    test_dae_resistance_is_lighthills_rft_and_stokes_sphere) satisfies the DAE's six balances and its
    orientation (or head) rows at the rigid reference shape, to round-off (measured 3e-14 of the terms): the
    residual's rows (the loads and head_loads, the torque's direction) against the theory's solve of the 6x6;
    the DAE's own rigid_free: the same axis, U_mean and wobble angle (measured 2e-15)."""
    sw = _free(name, **kw)
    N = 60
    d = SwimmerDAE(sw, Numerics(nodes=N))
    sc = d.scales
    rg = F.rigid_free(R.discrete_resistance(sw, N), sw.torque, sw.mode)
    extra = [rg.axis[:2]] if sw.mode == "magnetic" else [[rg.omega_rel / sc.rate]]
    kin = np.concatenate([rg.V / sc.speed, rg.Omega / sc.rate] + extra)
    r = d.residual(d.pack_state(d.ref.x, np.zeros(d.N - 1), kin), np.zeros(d.n))
    terms = np.max(np.abs(d.resistance()) @ np.abs(kin[:6])) + 1.0
    assert np.max(np.abs(r[d.kin_idx[:6]])) < 3e-13 * terms
    assert np.max(np.abs(r[d.kin_idx[6:]])) < 1e-14 * np.linalg.norm(kin[3:6])
    own = d.rigid_free()
    assert np.max(np.abs(own["n"] - rg.axis)) < 1e-14
    U0, w0 = d.rigid_kinematics()
    assert U0 * sc.speed == pytest.approx(rg.U_mean, rel=1e-13, abs=0)
    assert w0 * sc.rate == pytest.approx(rg.omega, rel=1e-13)
    f = steady_result(d, d.initial_state())
    assert f["wobble_angle_deg0"] == pytest.approx(rg.wobble_angle_deg, rel=1e-12, abs=0)
    assert f["orbit_radius0"] == pytest.approx(rg.orbit_radius, rel=1e-12, abs=0)
    if sw.mode == "magnetic":
        # the axis is an eigenvector of the rotation-torque block of the mobility (numpy's inverse of the 6x6)
        Nb = np.linalg.inv(R.discrete_resistance(sw, N).swimmer)[3:, 3:]
        nb = rg.axis @ Nb @ rg.axis
        assert np.linalg.norm(Nb @ own["n"] - nb * own["n"]) < 1e-12 * nb


@pytest.mark.parametrize("head", [2e-6, 0.0])
def test_integer_turns_axis_nearly_axial_and_converging(head):
    """Integer turns: the rigid free tilt of the DAE falls like n^-2 (no head: -2.00; with the abf head the
    local slopes steepen towards -2, measured -1.44 / -1.63 between n = 4, 8, 16) and converges to the
    quadrature at order 2 in the node spacing (measured 2.005, 2.001 for 24/48/96 intervals per turn)."""
    tilts = []
    for n in (4, 8, 16):
        sw = _free("abf", turns=n, head_radius=head)
        q = F.rigid_free_swimmer(sw).wobble_angle_deg
        ds = []
        for k in (24, 48, 96):
            nn = SwimmerDAE(sw, Numerics(intervals_per_turn=k)).rigid_free()["n"]
            ds.append(math.degrees(math.atan2(math.hypot(nn[0], nn[1]), nn[2])))
        e = np.abs(np.array(ds) - q)
        assert np.all(np.abs(np.log2(e[:-1] / e[1:]) - 2.0) < 0.02)
        tilts.append(ds[-1])
    slopes = np.log2(np.array(tilts[1:]) / np.array(tilts[:-1]))
    if head == 0.0:
        assert np.all(np.abs(slopes + 2.0) < 0.02), slopes
    else:
        assert np.all((slopes < -1.4) & (slopes > -2.0)) and slopes[1] < slopes[0], slopes
    assert tilts[1] < 0.25  # 8 turns: the rotation axis within a quarter degree of the helix axis


@pytest.mark.parametrize("name", ["abf", "salmonella"])
@pytest.mark.parametrize("phase", [0.7, math.pi])
def test_turning_the_reference_helix_turns_the_solution(name, phase):
    """Invariance: the helix turned by `phase` about its axis gives the same steady swimmer, turned: scalars
    and turned-back vectors agree to round-off (measured 2e-13 scalars, 6e-15 vectors, 3e-12 shape)."""
    sw = _free(name)
    out = []
    for ph in (0.0, phase):
        d, y = _steady(sw, nodes=40, phase=ph)
        f = steady_result(d, y)
        c, s = math.cos(ph), math.sin(ph)
        Q = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        out.append(dict(U=f["U"], w=f["omega"], wob=f["wobble_angle_deg"], orb=f["orbit_radius"],
                        V=Q.T @ f["velocity"], Om=Q.T @ f["angular_velocity"], n=Q.T @ f["rotation_axis"],
                        dr=np.linalg.norm(f["dr"], axis=1)))
    a, b = out
    for k in ("U", "w", "wob", "orb"):
        assert b[k] == pytest.approx(a[k], rel=2e-12, abs=0)
    for k in ("V", "Om"):
        assert np.max(np.abs(b[k] - a[k])) < 1e-13 * np.linalg.norm(a[k])
    assert np.max(np.abs(b["n"] - a["n"])) < 1e-13
    assert np.max(np.abs(b["dr"] - a["dr"])) < 3e-11 * np.max(a["dr"])


@pytest.mark.parametrize("name", ["abf", "salmonella"])
def test_mirror_image_swims_the_same(name):
    """Reflection y -> -y: the left-handed helix under the reversed torque swims with the same U_mean,
    wobble angle and orbit radius; the axis and velocity mirror, Omega mirrors as a pseudovector
    (measured 3e-15)."""
    sw = _free(name)
    out = []
    for s in (sw, replace(sw, handedness=-sw.handedness, torque=-sw.torque)):
        d, y = _steady(s, nodes=40)
        out.append(steady_result(d, y))
    a, b = out
    for k in ("U", "wobble_angle_deg", "orbit_radius"):
        assert b[k] == pytest.approx(a[k], rel=1e-12, abs=0)
    Mv, Mp = np.array([1.0, -1.0, 1.0]), np.array([-1.0, 1.0, -1.0])
    assert np.max(np.abs(b["rotation_axis"] - Mv * a["rotation_axis"])) < 1e-13
    assert np.max(np.abs(b["velocity"] - Mv * a["velocity"])) < 1e-12 * np.linalg.norm(a["velocity"])
    assert np.max(np.abs(b["angular_velocity"] - Mp * a["angular_velocity"])) < 1e-12 * np.linalg.norm(
        a["angular_velocity"])
    assert np.max(np.abs(b["dr"] - Mv * a["dr"])) < 1e-10 * np.max(np.abs(a["dr"]))


def test_free_steady_state_is_a_screw_motion_about_the_torque():
    """At the steady state Omega || e (magnetic), all rates vanish, and e is a unit vector near e_z."""
    d, y = _steady(_free("abf"), nodes=40)
    st = d.unpack(y)
    assert np.linalg.norm(np.cross(st.Omega, st.e)) < 1e-12 * np.linalg.norm(st.Omega)
    assert abs(np.linalg.norm(st.e) - 1) < 1e-15 and st.e[2] > 0.999
    assert np.max(np.abs(d.residual(y, np.zeros(d.n)))) < 1e-9


def test_state_outside_the_orientation_chart_raises():
    d = SwimmerDAE(_free("abf"), Numerics(nodes=15))
    y = d.initial_state()
    y[d.ie] = [0.8, 0.7]
    with pytest.raises(ValueError, match="chart"):
        d.residual(y, np.zeros(d.n))


# --- stability -----------------------------------------------------------------------------------
STAB = [("abf", {}, None), ("abf", {}, 3.0), ("abf", {}, 20.0), ("abf", {}, 3.5e-6), ("salmonella", {}, None),
        ("salmonella", dict(alpha_deg=15.0), None), ("abf", dict(alpha_deg=70.0, handedness=-1), 2.0),
        ("abf", dict(head_radius=0.0), None)]


@pytest.mark.parametrize("name,kw,P", STAB)
def test_free_rightmost_eigenvalue_against_dense_qz(name, kw, P):
    """The shifts 0, i omega, i lambda0 find the eigenvalue dense QZ says is rightmost; the refined value agrees
    with QZ's within the refinement's error bound (measured: 5e-9 against a bound 7e-9; QZ itself carries the
    normwise round-off of the stiff stretching rows, so the bound is that of the QZ value refined once)."""
    sw = _free(name, **kw)
    if P is not None:
        sw = _with_P(sw, P)
    d, y = _steady(sw)
    A, B = S.pencil(d, y)
    ls = S.growth_rate(d, y, dense_max=0)
    ld = S.growth_rate(d, y, dense_max=10**6)
    _, err = S.eigen_error(A, B, ld)
    assert abs(ls.real - ld.real) <= 2 * err
    assert abs(abs(ls.imag) - abs(ld.imag)) <= 2 * err + 1e-12 * abs(ld)


@pytest.mark.parametrize("P", [0.035, 3.5e-6])
def test_error_bound_covers_roundoff_perturbations(P):
    """eigen_error's bound exceeds the move of the refined eigenvalue under random relative perturbations
    of every Jacobian entry by eps (measured: bound 14-85x the largest move over 5 draws)."""
    d, y = _steady(_with_P(_free("abf"), P))
    A, B = S.pencil(d, y)
    lam, err, ok = S.refined(A, B, S.growth_rate(d, y))
    assert ok
    rng = np.random.default_rng(5)
    eps = np.finfo(float).eps
    for _ in range(3):
        Ap, Bp = A.copy(), B.copy()
        Ap.data = Ap.data * (1 + eps * rng.uniform(-1, 1, Ap.nnz))
        Bp.data = Bp.data * (1 + eps * rng.uniform(-1, 1, Bp.nnz))
        lp, _, _ = S.refined(Ap, Bp, lam)
        assert abs(lp - lam) < err


def test_wobble_pair_found_and_resolved_in_the_stiff_limit():
    """P = 3.5e-6: the wobble pair sits at Re/Im ~ -1e-8; the verdict finds it near i lambda0, resolves its real
    part (error bound << |Re|) and calls it stable; its real part converges to the stiff-limit theory's
    (free.wobble_exponent, the continuum quasi-static first order, -1.8712e-6 1/s). Measured at 34, 66, 130
    nodes: relative differences -33.1%, -10.4%, -2.8% (falling 3.2x, 3.8x: order 1.7 -> 1.9, approaching 2),
    the Richardson value of the two finest -0.20%. Asserted: each fall > 2.5x and the Richardson value within
    0.5% (tests/test_free_motion.py::test_wobble_real_part_converges_to_the_stiff_limit_theory, slow, checks
    it to 2.5e-5 at 12/24/48 intervals per turn)."""
    from rodsim.theory.firstorder import Physics

    sw = _with_P(_free("abf"), 3.5e-6)
    theory = F.wobble_exponent(F.first_order_free_helix(sw), Physics.from_swimmer(sw))["re_lambda1"]
    re = []
    for nodes in (34, 66, 130):
        d, y = _steady(sw, nodes=nodes)
        st = S.assess(d, y)
        assert st.verdict == "stable", st.message
        assert st.wobble_growth_rate < 0 and st.wobble_error < 1e-3 * abs(st.wobble_growth_rate)
        assert st.wobble_frequency == pytest.approx(st.wobble_rigid, rel=1e-4)
        assert "wobble pair" in st.message
        re.append(st.wobble_growth_rate)
    e = np.array(re) / theory - 1
    assert np.all(np.abs(e[:-1] / e[1:]) > 2.5), e
    R = re[2] + (re[2] - re[1]) / 3
    assert R == pytest.approx(theory, rel=5e-3, abs=0)


def test_verdict_rule():
    """Stable only when Re lambda is resolved negative; neutral when within its error of zero."""
    assert S._verdict([(complex(-1e-3, 5.0), 1e-6)]) == "stable"
    assert S._verdict([(complex(-1e-3, 5.0), 1e-2)]) == "neutral"
    assert S._verdict([(complex(1e-3, 5.0), 1e-2)]) == "neutral"
    assert S._verdict([(complex(1e-3, 5.0), 1e-6)]) == "unstable"
    assert S._verdict([(complex(-1.0, 0.0), 1e-6), (complex(-1e-9, 5.0), 1e-6)]) == "neutral"


def test_neutral_verdict_is_not_reported_steady(monkeypatch):
    """A steady state whose rightmost real part is not resolved ends not_steady, the message saying why."""
    monkeypatch.setattr(S, "ROUNDOFF", 1e20)  # every error bound then covers the real parts
    r = run(_free("abf"), Numerics(nodes=34, extrapolate=False), theory=False)
    assert r.status == "not_steady"
    assert r.stability["verdict"] == "neutral" and r.stability["stable"] is None
    assert "neutral within error" in r.message and "not shown stable" in r.message


# --- run, outputs --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def free_run():
    return run(_free("abf"), Numerics(nodes=40))


def test_free_run_outputs(free_run):
    r = free_run
    assert r.status == "steady", r.message
    d = r.to_dict()
    for k in ("motion", "wobble_angle_deg", "rotation_axis", "velocity", "angular_velocity", "U_mean",
              "orbit_radius"):
        assert k in d
    assert d["motion"] == "free" and d["U"] == d["U_mean"]
    n, V, Om = (np.array(d[k]) for k in ("rotation_axis", "velocity", "angular_velocity"))
    assert abs(np.linalg.norm(n) - 1) < 1e-14 and n[2] > 0
    ee = d["error_estimate"]
    for k in ("U_mean", "wobble_angle_deg", "orbit_radius", "velocity", "angular_velocity", "rotation_axis"):
        assert ee[k] is not None and ee[k] >= 0
    # scalars and vectors are extrapolated separately: they agree within their error estimates
    assert abs(d["U_mean"] - V @ n) <= 2 * (ee["U_mean"] + ee["velocity"] + abs(V @ n) * ee["rotation_axis"])
    assert abs(d["omega"] - Om @ n) <= 2 * (ee["omega"] + ee["angular_velocity"] + abs(Om @ n) * ee["rotation_axis"])
    assert d["delta_U"] == pytest.approx(d["U"] - d["U0"], rel=1e-12, abs=0)
    tilt = math.degrees(math.atan2(math.hypot(n[0], n[1]), n[2]))
    assert abs(tilt - d["wobble_angle_deg"]) <= 2 * (ee["wobble_angle_deg"] + math.degrees(ee["rotation_axis"]))
    orb = np.linalg.norm(V - (V @ n) * n) / abs(Om @ n)
    assert abs(orb - d["orbit_radius"]) <= 2 * (ee["orbit_radius"] + (ee["velocity"] + np.linalg.norm(V)
                                                                       * ee["rotation_axis"]) / abs(Om @ n))
    th = d["theory"]
    for k in ("delta_U_first_order", "delta_U_first_order_free", "U0_free", "wobble_angle_deg0",
              "delta_U_closed_form"):
        assert k in th
    json.loads(r.to_json())
    text = r.summary()
    assert "free motion" in text and "1st order free" in text and "wobble" in text


def test_axial_run_reports_trivial_free_outputs():
    r = run(rodsim.preset("abf"), Numerics(nodes=40, extrapolate=False), theory=False)
    d = r.to_dict()
    assert d["motion"] == "axial" and d["wobble_angle_deg"] == 0.0 and d["orbit_radius"] == 0.0
    assert d["rotation_axis"] == [0.0, 0.0, 1.0] and d["velocity"][:2] == [0.0, 0.0]
    assert d["U_mean"] == d["U"]


def test_motion_free_in_rotation_mode_is_a_config_error():
    with pytest.raises(ConfigError, match="swimmer.motion"):
        rodsim.preset("abf", mode="rotation", motion="free")
    with pytest.raises(ConfigError, match="swimmer.motion"):
        rodsim.preset("abf", motion="sideways")


def test_cli_set_motion_free(capsys):
    from rodsim.cli import main

    code = main(["run", "--set", "motion=free", "--nodes", "34", "--set", "extrapolate=false", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["motion"] == "free" and d["swimmer"]["motion"] == "free"
    assert d["wobble_angle_deg"] > 0.1


# --- export --------------------------------------------------------------------------------------
def test_free_export_writes_the_lab_trajectory(free_run, tmp_path):
    from rodsim import vtu

    r = free_run
    out = tmp_path / "free"
    paths = vtu.export_result(r, out)
    names = {p.relative_to(out).as_posix() for p in paths}
    assert {"trajectory.vtu", "trajectory_end.vtu", "lab.pvd", "lab/shape_0000.vtu"} <= names
    m = meshio.read(out / "trajectory.vtu")
    t = m.point_data["time"]
    # the export moves the body with the (extrapolated) vectors: rate, drift and orbit from them
    V, Om, n = (np.asarray(getattr(r, k)) for k in ("velocity", "angular_velocity", "rotation_axis"))
    w, U = Om @ n, V @ n
    orbit = np.linalg.norm(V - U * n) / abs(w)
    period = 2 * math.pi / abs(w)
    assert t[-1] == pytest.approx(vtu.LAB_PERIODS * period, rel=1e-12, abs=0)
    X = m.points
    # the body origin: a circle of radius orbit_radius about Z plus the drift U_mean t along Z
    k = np.argmin(np.abs(t - period))
    assert X[k, 2] == pytest.approx(U * period, rel=1e-12, abs=0)
    assert np.max(np.abs(X[k, :2])) < 1e-12 * orbit  # back over its start after one period
    c = X[: vtu.LAB_POINTS_PER_PERIOD, :2].mean(axis=0)
    rad = np.linalg.norm(X[: vtu.LAB_POINTS_PER_PERIOD, :2] - c, axis=1)
    assert np.allclose(rad, orbit, rtol=1e-10, atol=0)
    # the reported orbit radius is extrapolated on its own: the radius of the extrapolated vectors differs
    # from it by the extrapolation's error (measured 2.7e-13 m = 1.2e-5 relative, 0.06 of its estimate
    # 4.7e-12 m; a relative 1e-6 here passed only through approx's former absolute floor)
    assert abs(orbit - r.orbit_radius) <= r.error_estimate["orbit_radius"]
    # the manifest owns the lab files: an axial export into the folder removes them
    axial = run(rodsim.preset("abf"), Numerics(nodes=34, extrapolate=False))
    vtu.export_result(axial, out)
    assert not (out / "trajectory.vtu").exists() and not (out / "lab").exists()
    assert (out / "steady.vtu").exists()


# --- continuation -------------------------------------------------------------------------------
def test_free_torque_continuation_follows_the_branch():
    """sweep_torque in free motion: Newton along the drive from the kinematic block's predictor; every
    point steady with its wobble pair judged; the first point equals run() at the same drive."""
    from rodsim.continuation import sweep_torque

    sw = _free("abf")
    nu = Numerics(nodes=34, extrapolate=False)
    sweep = sweep_torque(sw, nu, factors=[1.0, 4.0, 16.0])
    assert sweep.status == "complete", sweep.message
    assert all(p.status == "steady" and p.verdict == "stable" for p in sweep.points)
    r = run(sw, nu, theory=False)
    assert sweep.points[0].U == pytest.approx(r.U, rel=1e-10, abs=0)


# --- slow: the stiff limit ------------------------------------------------------------------------
def _signed_rel(a, b):
    return a / b - 1.0


@pytest.mark.slow
@pytest.mark.parametrize("name,quantities", [
    ("abf", ("delta_U", "delta_x_L", "delta_y_L", "wobble", "omega")),
    ("salmonella", ("delta_y_L", "wobble", "omega")),
])
def test_free_converges_to_the_free_first_order_in_the_stiff_limit(name, quantities):
    """Free simulation (default numerics, extrapolated) against the full-tensor first order as P -> 0.

    The signed relative difference is e(P) = b P^p + c: the first neglected order and a constant c
    from the DAE's finite stretching stiffness EA (the theory is inextensible; c falls tenfold with
    EA x 10, docs/free_motion.md). Three stiffnesses a decade apart give the order from the
    differences, p = log10((e1 - e2)/(e2 - e3)), free of c. Measured (P = 3.5e-3, 3.5e-4, 3.5e-5):
    abf p = 1.000, 0.987, 1.001, 1.001, 1.000 (delta U, delta x(L), delta y(L), wobble change,
    delta omega), |c| <= 9.8e-5; Salmonella 1.002, 1.018, 0.999 (delta y(L), wobble, delta omega),
    |c| <= 3.8e-5. (Salmonella's delta U has its O(P) term at the floor, 1e-4 at P = 3.5e-3, and is
    left out; delta z(L) is floor-dominated for both.) Asserted: p = 1 +- 0.1 and
    |c| = |e3 - (e2 - e3)/(10^p - 1)| < 3e-4."""
    base = _free(name)
    vals = []
    for P in (3.5e-3, 3.5e-4, 3.5e-5):
        r = run(_with_P(base, P), Numerics())
        assert r.status == "steady", r.message
        th = r.theory
        vals.append(dict(
            delta_U=_signed_rel(r.delta_U, th["delta_U_first_order_free"]),
            delta_x_L=_signed_rel(r.delta_x_L, th["delta_x_L_first_order_free"]),
            delta_y_L=_signed_rel(r.delta_y_L, th["delta_y_L_first_order_free"]),
            wobble=_signed_rel(r.wobble_angle_deg - r.wobble_angle_deg0, th["delta_wobble_angle_deg_first_order"]),
            omega=_signed_rel(r.omega - r.omega0, th["delta_omega_first_order_free"])))
    for q in quantities:
        e1, e2, e3 = (v[q] for v in vals)
        p = math.log10((e1 - e2) / (e2 - e3))
        c = e3 - (e2 - e3) / (10**p - 1)
        assert abs(p - 1.0) < 0.1, (q, e1, e2, e3, p)
        assert abs(c) < 3e-4, (q, c)


@pytest.mark.slow
def test_wobble_real_part_converges_to_the_stiff_limit_theory():
    """abf, E x 1e4 (chi = 0.0035): the DAE's wobble pair against free.wobble_exponent (quasi-static first
    order, continuum). Measured Re at 12/24/48 intervals per turn: -1.7826e-6, -1.8501e-6, -1.8675e-6 1/s,
    order 1.95; Richardson -1.87331e-6 against -1.87336e-6 (2.5e-5). Asserted: order 2 +- 0.15 and the
    Richardson value within 3x the extrapolation's own error estimate |R - R'|/15 of the theory."""
    from rodsim.theory.firstorder import Physics

    sw = _free("abf", youngs_modulus=1e14)
    w = F.wobble_exponent(F.first_order_free_helix(sw), Physics.from_swimmer(sw))
    re = []
    for ipt in (12, 24, 48):
        d = SwimmerDAE(sw, Numerics(intervals_per_turn=ipt))
        nr = newton_steady(d, d.initial_state())
        st = S.assess(d, nr.y)
        assert st.verdict == "stable" and st.wobble_error < 1e-3 * abs(st.wobble_growth_rate)
        re.append(st.wobble_growth_rate)
    order = math.log2((re[1] - re[0]) / (re[2] - re[1]))
    assert abs(order - 2.0) < 0.15, (re, order)
    R, Rc = re[2] + (re[2] - re[1]) / 3, re[1] + (re[1] - re[0]) / 3
    assert abs(R - w["re_lambda1"]) < 3 * abs(R - Rc) / 15, (R, w["re_lambda1"])
