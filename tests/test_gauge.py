"""Re-based reference frames (:mod:`rodsim.rod.gauge`): the same material configuration, the same energy."""

import numpy as np
import pytest

from rodsim.helix import centreline, frenet_frame
from rodsim.rod import energy as E
from rodsim.rod import gauge as G


def _rod(N=30, alpha=0.6981317007977318, turns=3):  # 40 deg
    Lam = 1.0 / turns
    R0 = Lam * np.sin(alpha) / (2 * np.pi)
    s = np.linspace(0.0, 1.0, N)
    x = centreline(s, R0, Lam, 1, Lam * np.cos(alpha))
    d1, _, _ = frenet_frame(s[:1], alpha, Lam, 1)
    return E.make_reference(x, d1[0], EI=1.0, GJ=0.8, EA=50.0)


def _folded(ref, angle=3.0543261909900767, seed=0):  # 175 deg
    """A configuration whose far edges are turned by up to ``angle`` from their rest tangents (a bend about
    e_x growing along the rod), with small random displacements and twists on top."""
    rng = np.random.default_rng(seed)
    x = ref.x
    s = np.linspace(0.0, 1.0, len(x))
    X = np.empty_like(x)
    X[0] = x[0]
    for i in range(1, len(x)):
        a = angle * s[i]
        c, sn = np.cos(a), np.sin(a)
        R = np.array([[1, 0, 0], [0, c, -sn], [0, sn, c]])
        X[i] = X[i - 1] + R @ (x[i] - x[i - 1])
    X += 1e-3 * rng.standard_normal(X.shape)
    return X - x, 0.3 * rng.standard_normal(len(x) - 1)


def _moved(ref, dX, th, amp=5e-3, seed=1):
    # (at 2e-2, 0.6 of an edge, neighbouring edges fold onto each other and the discrete twist's atan2 takes its
    # other branch, in either gauge: a 2 pi jump of tau, not a gauge effect)
    rng = np.random.default_rng(seed)
    return dX + amp * rng.standard_normal(dX.shape), th + amp * rng.standard_normal(th.shape)


def test_rebase_moves_the_reference_tangents_and_keeps_the_material_constants():
    ref = _rod()
    dX, _ = _folded(ref)
    X = ref.x + dX
    new = G.rebase(ref, X)
    assert G.edge_turn(ref, X) > np.radians(150)
    assert G.edge_turn(new, X) < 1e-7
    for k in ("x", "ebar", "lbar", "kbar1", "kbar2", "taubar"):
        assert getattr(new, k) is getattr(ref, k)
    assert np.max(np.abs(np.linalg.norm(new.ubar, axis=1) - 1)) < 1e-15
    assert np.max(np.abs(np.sum(new.ubar * new.tbar, axis=1))) < 1e-15
    # the new directors are space-parallel along X: no reference twist there (the rest helix's is zero too)
    assert np.max(np.abs(G.reference_twist(new, X))) < 1e-13
    assert np.max(np.abs(G.reference_twist(ref, ref.x))) < 1e-13


@pytest.mark.parametrize("where", ["at the re-base", "away from it"])
def test_energy_is_the_same_function_of_the_material_configuration(where):
    ref = _rod()
    dX, th = _folded(ref)
    new = G.rebase(ref, ref.x + dX)
    if where == "away from it":
        dX, th = _moved(ref, dX, th)
    th_new = G.convert_angles(th, ref.x + dX, ref, new)
    e0, e1 = E.energy(ref, dX, th), E.energy(new, dX, th_new)
    # round-off of a sum of ~30 stencil energies (measured ~1e-15 relative)
    assert abs(e1 - e0) <= 1e-12 * abs(e0)


def test_forces_agree_up_to_the_twist_balance_at_the_re_base():
    """``dE/dx`` at fixed new twist = ``dE/dx`` at fixed old twist + ``dE/dtheta`` times ``d theta_old/dx``,
    whose spin term is the old gauge's couple forces (:func:`rodsim.rod.energy.couple_forces`); the new gauge's
    couple forces vanish there. So the rod's part of the position rows differs by the couple forces of the twist
    balance's residual ``dE/dtheta + T``, zero wherever the twist balance holds."""
    ref = _rod()
    dX, th = _folded(ref)
    N = ref.n_nodes
    new = G.rebase(ref, ref.x + dX)
    g0, g1 = E.gradient(ref, dX, th), E.gradient(new, dX, G.convert_angles(th, ref.x + dX, ref, new))
    scale = np.max(np.abs(g0))
    gth = g0[3 * N:]
    assert np.max(np.abs(g1[3 * N:] - gth)) < 1e-12 * scale
    expect = g0[:3 * N].reshape(N, 3) - E.couple_forces(ref, dX, gth)
    assert np.max(np.abs(g1[:3 * N].reshape(N, 3) - expect)) < 1e-11 * scale
    T = np.random.default_rng(3).standard_normal(N - 1)
    assert np.max(np.abs(E.couple_forces(new, dX, T))) < 1e-12 * np.max(np.abs(E.couple_forces(ref, dX, T)))


def test_hessian_is_the_chain_rule_of_the_old_gauges():
    """The new gauge's Hessian against central differences of the old gauge's energy composed with the gauge
    change: E_new(x, theta) = E_old(x, theta - offset(x))."""
    ref = _rod(N=12)
    dX, th = _folded(ref)
    N = ref.n_nodes
    new = G.rebase(ref, ref.x + dX)

    def e_new_via_old(z):
        d, t = z[:3 * N].reshape(N, 3), z[3 * N:]
        return E.energy(ref, d, G.convert_angles(t, ref.x + d, new, ref))

    th = G.convert_angles(th, ref.x + dX, ref, new)
    z0 = np.concatenate([dX.ravel(), th])
    _, r, c, v = E.hessian_triplets(new, dX, th)
    H = np.zeros((len(z0), len(z0)))
    np.add.at(H, (r, c), v)
    h = 1e-4
    n = len(z0)
    rng = np.random.default_rng(5)
    for _ in range(6):  # second differences along random directions: p^T H p
        p = rng.standard_normal(n)
        p /= np.linalg.norm(p)
        fd = (e_new_via_old(z0 + h * p) - 2 * e_new_via_old(z0) + e_new_via_old(z0 - h * p)) / h**2
        # second differences converge as h^2 (measured 4.7e-4, 4.3e-5, 4.7e-6, 4.3e-7, 4.7e-8 relative at
        # h = 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, the same digits with the new gauge's own energy): 20x margin
        assert abs(fd - p @ H @ p) < 1e-6 * abs(p @ H @ p)


def test_twist_conversion_round_trip_and_composition():
    ref = _rod()
    dX, th = _folded(ref)
    X = ref.x + dX
    a = G.rebase(ref, X)
    dX2, _ = _moved(ref, dX, th, seed=7)
    b = G.rebase(a, ref.x + dX2)
    Y = ref.x + _moved(ref, dX, th, seed=9)[0]
    ab, ba = G.twist_offset(a, b, Y), G.twist_offset(b, a, Y)
    assert np.max(np.abs(ab + ba)) < 1e-14
    # rest -> a -> b equals rest -> b (each edge's angles about the same tangent add)
    d = G.twist_offset(ref, a, Y) + ab - G.twist_offset(ref, b, Y)
    assert np.max(np.abs(np.angle(np.exp(1j * d)))) < 1e-13


def test_a_states_twist_conversion_round_trips_and_keeps_the_energy_for_references_of_any_history():
    import rodsim
    from rodsim.params import Numerics
    from rodsim.swimmer import SwimmerDAE

    d = SwimmerDAE(rodsim.preset("abf"), Numerics(nodes=34, extrapolate=False))
    y = d.initial_state()
    X = d.unpack(y).X
    # a configuration turned far from the rest tangents: the clamp's two nodes fixed, the rest bent about e_x
    Y = X.copy()
    for i in range(2, len(X)):
        a = np.radians(160) * (i - 1) / (len(X) - 2)
        c, s = np.cos(a), np.sin(a)
        Y[i] = Y[i - 1] + np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ (X[i] - X[i - 1])
    th = 0.2 * np.sin(np.arange(len(X) - 1))
    th[0] = 0.0
    y = d.pack(Y, th, 0.0, 0.0)
    new = G.rebase(d.ref, Y)
    assert np.array_equal(G.convert_twist(d, y, d.ref, d.ref), y)
    z = G.convert_twist(d, y, d.ref, new)
    st0, st1 = d.unpack(y), d.unpack(z)
    assert abs(E.energy(new, st1.dX, st1.th) - E.energy(d.ref, st0.dX, st0.th)) <= 1e-12 * E.energy(d.ref, st0.dX, st0.th)
    Z = Y.copy()
    Z[2:] += 0.02 * np.sin(np.arange(3 * (len(X) - 2))).reshape(-1, 3)
    w = d.pack(Z, th, 0.0, 0.0)
    back = G.convert_twist(d, G.convert_twist(d, w, d.ref, new), new, d.ref)
    assert np.max(np.abs(back - w)) * d.eps < 1e-13
    # references re-based along different paths: offsets of any size, and the energy (which reads every
    # stencil's twist as a number, not modulo 2 pi) still the same to round-off
    c = G.rebase(G.rebase(new, Z), Y)
    u = G.convert_twist(d, w, d.ref, c)
    st0, st1 = d.unpack(w), d.unpack(u)
    e0, e1 = E.energy(d.ref, st0.dX, st0.th), E.energy(c, st1.dX, st1.th)
    assert abs(e1 - e0) <= 1e-12 * abs(e0)
    off = np.angle(np.exp(1j * (st1.th - st0.th - G.twist_offset(d.ref, c, st0.X))))
    assert np.max(np.abs(off)) < 1e-12
