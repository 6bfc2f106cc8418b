"""The twist drag's spin includes the reference director's own, ``psi_dot_j = G_j . (xdot_{j+1} - xdot_j)``
(:mod:`rodsim.hydro.rft`): the DAE is then the same in every gauge, and its twist drag dissipates."""

import dataclasses

import numpy as np
import pytest

import rodsim
from rodsim import kernels
from rodsim.params import Numerics
from rodsim.rod import energy as E
from rodsim.rod import gauge as G
from rodsim.swimmer import SwimmerDAE


class NodeEndDAE(SwimmerDAE):
    """The former layout (last node at ``s = L``, with drag): no ghost, so every edge's spin reads its own nodes'
    rates (:func:`rodsim.rod.energy.rate_differences`) and the identities below hold on every edge."""

    FREE_END = "node"


def _dae(N=24, end="centred", **kw):
    cls = NodeEndDAE if end == "node" else SwimmerDAE
    return cls(rodsim.preset("abf", **kw), Numerics(nodes=N, extrapolate=False))


def _ghost(d):
    return d.FREE_END != "node"


def _bent(d, angle_deg=100.0, amp=0.02, seed=0, rate=1e3):
    """A state whose far edges are turned by up to ``angle_deg`` from rest (a bend about e_x growing along the
    rod: G_j of order 1), with random shape and twist, and random rates ``yp`` (of size ``rate``: the drag
    comparable with the elastic forces)."""
    rng = np.random.default_rng(seed)
    X = d.ref.x.copy()
    Y = X.copy()
    for i in range(2, len(X)):
        a = np.radians(angle_deg) * (i - 1) / (len(X) - 2)
        c, s = np.cos(a), np.sin(a)
        Y[i] = Y[i - 1] + np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ (X[i] - X[i - 1])
    Y[2:] += amp * d.h * rng.standard_normal((len(X) - 2, 3))
    th = 0.02 * rng.standard_normal(len(X) - 1)
    th[0] = 0.0
    y = d.pack_state(Y, th, d.initial_state()[d.kin_idx] + 0.1 * rng.standard_normal(d.n_border))
    yp = rate * rng.standard_normal(d.n)
    return y, yp


def _to_gauge(d, y, yp, ref_from, ref_to):
    """``(y, yp)`` of the same material motion in ``ref_to``'s gauge: angles by :func:`rodsim.rod.gauge.convert_twist`,
    twist rates by keeping the material spin ``thetadot + psi_dot``."""
    st = d.unpack(y, yp)
    z = G.convert_twist(d, y, ref_from, ref_to)
    zp = np.array(yp, float)
    dpsi = (E.reference_spin(ref_from, st.dX, st.Xd, _ghost(d))
            - E.reference_spin(ref_to, st.dX, st.Xd, _ghost(d)))
    zp[d.th_idx] += dpsi[1:] / d.eps
    return z, zp


def _residual_in(d, ref, y, yp):
    old = d.ref
    d.ref = ref
    try:
        return d.residual(y, yp)
    finally:
        d.ref = old


@pytest.mark.parametrize("kb", ["numpy", "compiled"])
@pytest.mark.parametrize("kw", [{}, {"motion": "free"}, {"mode": "rotation", "translation": "held"}, {"end": "node"}])
def test_the_residual_is_the_same_function_of_the_material_motion_in_two_gauges(kb, kw):
    """In ``ref_to``'s gauge ``theta_old = theta_new - offset(x)``, so by the chain rule the twist rows are equal
    and the position rows differ by the couple forces of the twist rows, ``Q_new(r_theta) - Q_old(r_theta)``
    (:func:`rodsim.rod.energy.couple_forces`; ``tests/test_gauge.py`` at the re-base). Exact only with the
    spin ``psi_dot`` in the twist drag: without it the twist rows differ by ``zeta_r |e| (psi_old - psi_new)``."""
    if kb == "compiled" and not kernels.available():
        pytest.skip("numba not installed")
    d = _dae(**kw)
    y, yp = _bent(d)
    rest = d.ref
    # re-based on another configuration, so that neither gauge's spin vanishes at the state
    y2, _ = _bent(d, angle_deg=60.0, seed=3)
    new = G.rebase(rest, d.unpack(y2).X)
    with kernels.use(kb):
        z, zp = _to_gauge(d, y, yp, rest, new)
        r0 = _residual_in(d, rest, y, yp)
        r1 = _residual_in(d, new, z, zp)
        st = d.unpack(y, yp)
    N = d.N
    rth = np.zeros(N - 1)
    rth[1:] = r0[d.th_idx]
    dq = E.couple_forces(new, st.dX, rth) - E.couple_forces(rest, st.dX, rth)
    expect = r0.copy()
    expect[d.pos_idx] += dq[2:]
    scale = np.max(np.abs(r0))
    # measured over these cases: 1.1-1.6e-16 of the largest row, 3.0-3.2e-16 of the largest twist row (either
    # kernels); the spin left out, the twist rows differ by far more (test below)
    assert np.max(np.abs(r1 - expect)) < 1e-12 * scale
    tw = np.max(np.abs(r0[d.th_idx]))
    assert np.max(np.abs(r1[d.th_idx] - r0[d.th_idx])) < 1e-12 * tw


@pytest.mark.parametrize("end", ["centred", "node"])
def test_the_twist_rate_conversion_is_the_rate_of_the_gauges_offset(end):
    """Independent of the drag: the two gauges' angles differ by ``offset(x)`` (:func:`rodsim.rod.gauge.twist_offset`,
    transports and atan2), so along a motion ``xdot`` the twist rates differ by ``d offset/dt``, which must be
    ``psi_dot_from - psi_dot_to`` (:func:`rodsim.rod.energy.reference_spin`): checked by central differences of
    the offset in time, on every edge whose rates are its own nodes' (with a ghost end all but the last)."""
    d = _dae(end=end)
    y, yp = _bent(d, rate=1.0)
    rest = d.ref
    new = G.rebase(rest, d.unpack(_bent(d, angle_deg=60.0, seed=3)[0]).X)
    st = d.unpack(y, yp)
    psi = E.reference_spin(rest, st.dX, st.Xd) - E.reference_spin(new, st.dX, st.Xd)
    rate = []
    for h in (1e-4, 5e-5):
        p, m = (G.twist_offset(rest, new, st.X + s * h * st.Xd) for s in (1, -1))
        rate.append((p - m) / (2 * h))
    k = slice(1, -1) if _ghost(d) else slice(1, None)
    e1, e2 = (np.max(np.abs(r[k] - psi[k])) / np.max(np.abs(psi[k])) for r in rate)
    # measured: 4e-8 and 1e-8 at h = 1e-4, 5e-5 (the h^2 truncation, ratio 4), a wrong sign or factor being O(1)
    assert e1 < 1e-6 and 3.5 < e1 / e2 < 4.5


def test_the_spin_is_what_makes_the_two_gauges_agree(monkeypatch):
    """The same comparison with ``psi_dot`` set to zero (the former model) fails by far more than round-off."""
    d = _dae()
    y, yp = _bent(d)
    rest = d.ref
    new = G.rebase(rest, d.unpack(_bent(d, angle_deg=60.0, seed=3)[0]).X)
    z = G.convert_twist(d, y, rest, new)
    zp = np.array(yp, float)
    st = d.unpack(y, yp)
    zp[d.th_idx] += (E.reference_spin(rest, st.dX, st.Xd, True) - E.reference_spin(new, st.dX, st.Xd, True))[1:] / d.eps
    with kernels.use("numpy"):
        monkeypatch.setattr(E, "reference_spin", lambda ref, dX, Xd, ghost_end=False: np.zeros(len(dX) - 1))
        r0, r1 = _residual_in(d, rest, y, yp), _residual_in(d, new, z, zp)
    # measured 2.3e-7 of the largest twist row (zeta_r |e| psi_dot beside elastic twist moments), against the
    # 3e-16 of the previous test with the spin in
    tw = np.max(np.abs(r0[d.th_idx]))
    assert np.max(np.abs(r1[d.th_idx] - r0[d.th_idx])) > 1e-8 * tw


def test_the_twist_drag_is_symmetric_and_dissipates():
    """The twist drag's generalised forces on ``(x, theta)`` (the twist rows' ``T_j`` and the couple forces ``+-T_j
    G_j``) are ``-C`` times the rates, ``C = sum_j zeta_r m_j |e_j| b_j b_j^T``, ``b_j = (-G_j, +G_j, 1)`` on
    ``(xdot_j, xdot_{j+1}, thetadot_j)``: symmetric positive semidefinite, and the drag's power is ``-rates.C
    rates`` <= 0. Checked on the DAE's own residual: its rate Jacobian's twist-drag part (the residual's change
    with the rates at Omega = 0 minus the nodal RFT force's, which is diagonal per node). On the layout without a
    ghost: with one, the last edge reads the ghost's rate extrapolated (:func:`rodsim.rod.energy.rate_differences`)
    while its couple still works on the ghost, an O(h^2) asymmetry of that edge alone."""
    d = _dae(N=20, end="node", mode="rotation", translation="held")
    y, yp = _bent(d)
    y[d.kin_idx] = 0.0  # Omega = 0: the spin is thetadot + psi_dot alone
    _, Jyp = d.jacobian_data(y, yp)
    B = d.matrix(Jyp).toarray()
    # the nodal RFT force's rate block, from the drag model alone (no spin)
    st = d.unpack(y, yp)
    N = d.N
    (F, _), _ = d.hydro.jets(st.X, st.Xd, st.thd, st.V, st.Omega)
    Bn = np.zeros_like(B)
    for i in range(2, N):
        for m in range(3):
            for c in range(3):
                Bn[d.pos_idx[i - 2, m], d.pos_idx[i - 2, c]] = d.eps * F[m].g[i, 9 + c]
    Bt = (B - Bn)[: d.n - d.n_border, : d.n - d.n_border]
    assert np.max(np.abs(Bt - Bt.T)) < 1e-13 * np.max(np.abs(Bt))
    lam = np.linalg.eigvalsh(0.5 * (Bt + Bt.T))
    assert lam.max() < 1e-13 * np.max(np.abs(lam))
    # the rank is the number of spinning edges (one b_j each): the N - 2 free ones
    assert np.sum(lam < -1e-10 * np.max(np.abs(lam))) == N - 2
    # the power of the residual's twist drag along the rates is -rates . C rates
    v = yp[: d.n - d.n_border]
    assert v @ Bt @ v < 0


def fdy_h(d, y, yp, I, h):
    return np.array([(d.residual(y + h * e, yp) - d.residual(y - h * e, yp)) / (2 * h) for e in I]).T


def test_the_jacobian_rate_columns_match_differences_where_the_spin_is_large():
    """dF/dyp and dF/dy by central differences at a strongly turned state (G_j of order 1), the layered and the
    compiled path; the residual is linear in the rates (a unit step is exact)."""
    d = _dae(N=14, mode="rotation", translation="held")
    y, yp = _bent(d, angle_deg=140.0)
    I = np.eye(d.n)
    for kb in ["numpy"] + (["compiled"] if kernels.available() else []):
        with kernels.use(kb):
            Jy, Jyp = (d.matrix(x).toarray() for x in d.jacobian_data(y, yp))
            fdyp = np.array([(d.residual(y, yp + e) - d.residual(y, yp - e)) / 2 for e in I]).T
        scale = np.max(np.abs(Jy))
        # measured: 1.6e-15 (rates: round-off); positions 3.1e-5, 3.1e-7, 3.1e-9 at h = 1e-5, 1e-6, 1e-7 (the
        # h^2 truncation of a consistent Jacobian: a wrong or missing entry would stall the ratio near 1)
        assert np.max(np.abs(fdyp - Jyp)) < 1e-12 * scale
        e5, e6 = (np.max(np.abs(fdy_h(d, y, yp, I, h) - Jy)) / scale for h in (1e-5, 1e-6))
        assert 90 < e5 / e6 < 110
        assert np.all((np.abs(fdyp) > 1e-12 * scale) <= (d.sparsity.toarray() != 0))


def test_the_exact_operator_carries_the_spin():
    """The exact Jacobian as an operator (nonlocal models' path, :class:`rodsim.jacobian.JacobianOperator`, here
    SBT) against residual differences. Its twist rows' position-rate columns are the spin's alone (the model's
    twist drag is local, ``-zeta_r |e| (Omega . t + s)``): checked by themselves, to round-off."""
    d = SwimmerDAE(rodsim.preset("abf", hydrodynamics="sbt-rss"), Numerics(nodes=14, extrapolate=False))
    y, yp = _bent(d, angle_deg=120.0)
    A, B = d.jacobian_operator(y, yp).dense()
    rows, cols = d.th_idx, d.pos_idx.ravel()
    fd = np.array([(d.residual(y, yp + e)[rows] - d.residual(y, yp - e)[rows]) / 2 for e in np.eye(d.n)[cols]]).T
    Bs = B[np.ix_(rows, cols)]
    # the residual is linear in the rates: unit steps are exact up to the twist rows' round-off (measured 7e-14,
    # 6e-17 of the largest twist row, 1e-7 of the largest spin entry)
    tw = np.max(np.abs(d.residual(y, yp)[rows]))
    assert np.max(np.abs(Bs)) > 1e2 * 1e-12 * tw
    assert np.max(np.abs(Bs - fd)) < 1e-12 * tw
    v, vp = np.random.default_rng(4).standard_normal((2, d.n))
    op = d.jacobian_operator(y, yp)
    assert np.max(np.abs(A @ v + B @ vp - op.matvec(v, vp))) < 1e-12 * np.max(np.abs(A @ v + B @ vp))


@pytest.mark.parametrize("end,tol,tol_im", [("node", 1e-6, 1e-9), ("centred", 5e-4, 1e-6)])
def test_the_rightmost_eigenvalue_is_the_same_in_the_rest_gauge_and_re_based_at_the_steady_state(end, tol, tol_im):
    """The held rotating helix (no head, 26 nodes) at P = 6000, its steady edges turned by up to 42 deg from
    rest: the stability check's rightmost eigenvalue in the rest gauge and in frames re-based on the steady
    state (where psi_dot vanishes to first order). Without a ghost node (``end = "node"``) one eigenvalue of one
    DAE: measured 4e-8 relative (Re -135.002570 / -135.002575). With the centred end's ghost, whose rate the last
    edge takes extrapolated (:func:`rodsim.rod.energy.rate_differences`), 1.5e-4 (-134.98167 / -135.00258; 2.1e-4
    at 50 nodes, 6.6e-5 at 98, the shapes at P = 6000 differing with N). Im: 2e-10 (node), 6.4e-8 (centred). With the spin left out (main before it),
    centred: -134.35995 / -135.00258, 4.8e-3."""
    from rodsim.steady import newton_steady
    from rodsim.steady import stability as S
    from rodsim.steady.drive import from_phys, scaled, to_phys

    sw0 = rodsim.preset("abf", mode="rotation", translation="held", head_radius=0.0, rotation_rate=1000.0)
    nu = Numerics(nodes=26, extrapolate=False)
    prev = None
    cls = NodeEndDAE if end == "node" else SwimmerDAE
    for P in np.geomspace(50, 6000, 8):  # continuation: Newton from the rigid helix does not reach 42 deg
        d = cls(scaled(sw0, P / sw0.P), nu)
        nr = newton_steady(d, d.initial_state() if prev is None else from_phys(d, prev), max_iter=60, reuse=False)
        assert nr.converged
        prev = to_phys(d, nr.y)
    assert G.edge_turn(d.ref, d.unpack(nr.y).X) > np.radians(40)
    a = S.assess(d, nr.y)
    b = S.assess_rebased(d, nr.y)
    assert b.growth_rate == pytest.approx(a.growth_rate, rel=tol)
    assert b.growth_frequency == pytest.approx(a.growth_frequency, rel=tol_im)


def test_the_held_helix_whirls_in_a_window_of_P_that_closes_near_twice_its_onset():
    """The clamped rotating helix (no head, translation held, 12 intervals per turn: 98 nodes, campaign
    ``instability``'s set-up) followed by continuation in P = mu omega L^4/EI: stable below its Hopf point
    (1.2047e4), unstable inside, and stable again past ~2.41e4, in the rest gauge and re-based at the steady state
    alike. Measured, rightmost Re lambda (the DAE's units) rest / re-based: P = 11900 -0.5083 / -0.5038, 18070
    +15.028 / +15.034, 24878 -4.3505 / -4.3729, 28000 -15.042 / -15.019; at 194 nodes the window is 1.17e4-2.33e4
    (both ends 3% lower). Without the spin the rest gauge read +2.914 at 24878 (re-based -4.373): the window seemed
    open there, and the campaign's former "2 P_c" case was unstable only in that gauge (docs/attractor.md 4.5).
    The two gauges differ by the ghost edge's O(h^2) rate: 0.0045-0.024 here."""
    from rodsim.steady import newton_steady
    from rodsim.steady import stability as S
    from rodsim.steady.drive import from_phys, scaled, to_phys

    sw0 = rodsim.preset("abf", mode="rotation", translation="held", head_radius=0.0, rotation_rate=1000.0)
    nu = Numerics(intervals_per_turn=12)
    nu = dataclasses.replace(nu, intervals_per_turn=nu.per_turn(sw0), extrapolate=False)
    nu = dataclasses.replace(nu, nodes=nu.nodes_for(sw0))
    targets = {11900.0: -1, 18070.0: +1, 24878.0: -1, 28000.0: -1}
    prev, seen = None, {}
    for P in sorted(set(np.geomspace(50.0, 28000.0, 80)) | set(targets)):
        d = SwimmerDAE(scaled(sw0, P / sw0.P), nu)
        nr = newton_steady(d, d.initial_state() if prev is None else from_phys(d, prev), max_iter=60, reuse=False)
        assert nr.converged, (P, nr.message)
        prev = to_phys(d, nr.y)
        if P in targets:
            seen[P] = (S.assess(d, nr.y).growth_rate, S.assess_rebased(d, nr.y).growth_rate)
    assert nu.nodes == 98
    for P, sign in targets.items():
        rest_re, based_re = seen[P]
        assert sign * rest_re > 0.25 and sign * based_re > 0.25, seen
        assert abs(rest_re - based_re) < 0.05, seen
