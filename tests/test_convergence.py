"""Convergence of the discretisation, the solver and the stiff limit (issues 5 and 12).

Style of scikit-fem's test_convergence.py: the cases are data (``tests/convergence_cases.py``:
a swimmer, a ladder of resolutions, and per quantity the expected observed order with its
margin); a case is computed on successively refined meshes and the *observed* order
p = log2(|q_{N}-q_{2N}| / |q_{2N}-q_{4N}|) is asserted. Every margin is the measured deviation
with a factor of about 2 (the measurements are in each case's ``measured`` field and in
docs/convergence.md, printed by ``python scripts/convergence_tables.py`` and ``pytest -s``).

Nominal order of the scheme: second order in the node spacing h = L/(N - 2), with even powers
only (discrete elastic rod with Voronoi-length bending, midpoint lumped nodal RFT drag, chords of
the exact helix, the clamped edge centred on the clamp s = 0 and the last edge centred on the free
end s = L, each beyond it a ghost node). A first version clamped the edge [0, h] instead; this suite
found that it acts as a clamp at s = h/2 and made the transverse end deflection first order:
``test_cantilever_clamp_order`` keeps that evidence on a bare static cantilever. A node at s = L
with a half drag cell added h^3 terms that dominated delta U of stiff rods (issue 12). The
extrapolated (order 4) values are checked in tests/test_convergence_extrapolated.py.

Most steady states here come from ``newton_steady`` from the rigid helix (tens of ms);
``test_time_stepped_equals_direct_newton`` shows it equals ``run()`` to ~1e-15 in U.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from convergence_cases import CASES, newton_case, stiff_to_theory, stiffer
from rodsim import theory
from rodsim.helix import parallel_transport
from rodsim.params import Numerics, preset
from rodsim.rod import energy as E
from rodsim.solve import run
from rodsim.swimmer import SwimmerDAE

STIFF_FACTORS = {"abf": (10, 100, 1000, 10000), "salmonella": (1e2, 1e3, 1e4, 1e5)}


# --- 1. observed orders of every case in tests/convergence_cases.py (cases as data) ------------------------
def _check(case):
    obs, limits = case.measure()
    for k, p in obs.items():
        want, margin = case.expect[k]
        print(f"\n{case.id} {k}: orders {np.round(p, 3)} (expected {want} +- {margin}; measured {case.measured})")
        assert abs(p[-1] - want) < margin, (case.id, k, p)
        if case.prev is not None:
            assert abs(p[-2] - want) < case.prev, (case.id, k, p)
    for k, (R, est) in limits.items():
        # the error's own limit is zero: the closed form is exact, not merely approached at order 2
        print(f"{case.id} {k}: Richardson limit of the error {R:.3g}, its estimate {est:.3g}")
        assert abs(R) <= case.limit * est, (case.id, k, R, est)


FAST_CASES = [c for c in CASES if not c.slow]
SLOW_CASES = [c for c in CASES if c.slow]


@pytest.mark.parametrize("case", FAST_CASES, ids=[c.id for c in FAST_CASES])
def test_observed_order(case):
    _check(case)


@pytest.mark.slow
@pytest.mark.parametrize("case", SLOW_CASES, ids=[c.id for c in SLOW_CASES])
def test_observed_order_slow(case):
    _check(case)


def test_stiff_limit_errors_at_the_finest_level():
    """The stiff-limit discretisation error itself, not only its order (abf 45 deg, N = 322, P = 3.5e-5/3.5e-6)."""
    e = stiff_to_theory("abf", 45.0, (322,), (1e3, 1e4))
    # measured: dU 1.39%, dz 0.72%, dx 0.28% at 322 nodes (single level: the extrapolated run is far better,
    # tests/test_convergence_extrapolated.py); asserted 2x
    assert abs(e["dz"][-1]) < 0.015 and abs(e["dx"][-1]) < 0.006 and abs(e["dU"][-1]) < 0.028


def _cantilever_tip(N, centred):
    """Tip deflection / (F L^3 / EI) of a straight DER cantilever (EI = GJ = 1, L = 1), exact 1/3.

    ``centred``: node 0 at s = -h/2, so the clamped edge 0 is centred on the clamp s = 0.
    """
    h = 1.0 / (N - 1.5) if centred else 1.0 / (N - 1)
    s = (np.arange(N) - (0.5 if centred else 0.0)) * h
    x = np.stack([0 * s, 0 * s, s], 1)
    ref = E.make_reference(x, np.array([1.0, 0, 0]), 1.0, 1.0, 1e6)
    _, r, c, v = E.hessian_triplets(ref, np.zeros((N, 3)), np.zeros(N - 1))
    K = sp.csr_matrix((v, (r, c)), shape=(4 * N - 1,) * 2)
    free = np.r_[6 : 3 * N, 3 * N + 1 : 4 * N - 1]
    f = np.zeros(4 * N - 1)
    f[3 * (N - 1)] = 1e-6
    u = np.zeros(4 * N - 1)
    u[free] = spsolve(K[free][:, free].tocsc(), f[free])
    return u[3 * (N - 1)] / 1e-6


def test_cantilever_clamp_order():
    """Clamping the edge [0, h] is first order; centring the clamped edge on s = 0 (rodsim's clamp) is second.

    Measured orders (N = 11..161): 0.98, 0.99, 0.99, 1.00 and 2.07, 2.04, 2.02, 2.01; the error of the
    uncentred clamp is -h/2 (F L^2/EI): that rod behaves as clamped at s = h/2.
    """
    Ns = (11, 21, 41, 81, 161)
    e0 = [_cantilever_tip(N, False) - 1 / 3 for N in Ns]
    e1 = [_cantilever_tip(N, True) - 1 / 3 for N in Ns]
    p0 = np.log2(np.abs(np.array(e0[:-1]) / np.array(e0[1:])))
    p1 = np.log2(np.abs(np.array(e1[:-1]) / np.array(e1[1:])))
    assert np.all(np.abs(p0 - 1) < 0.05)
    assert np.all(np.abs(p1 - 2) < 0.1)
    assert abs(e0[-1] / (-0.5 / (Ns[-1] - 1)) - 1) < 0.05


# --- 2. solver tolerances and time stepping vs direct Newton --------------------------------
@pytest.fixture(scope="module")
def abf41():
    sw = preset("abf")
    return sw, run(sw, Numerics(nodes=41, extrapolate=False)), run(sw, Numerics(nodes=41, rtol=1e-10, atol=1e-12,
                                                                                  extrapolate=False))


def test_tighter_tolerances_change_delta_U_little(abf41):
    _, a, b = abf41
    assert a.status == b.status == "steady"
    # polished delta U: measured relative change 3.7e-13 (Newton polish to 1e-12 of the scaled unknowns);
    # asserted < 1e-9
    assert abs(b.delta_U - a.delta_U) < 1e-9 * abs(a.delta_U)
    # time-stepped U before the polish: measured change 2.2e-18 m/s = 2.4e-10 of delta U; asserted < 1e-7
    assert abs(b.newton["U_ida"] - a.newton["U_ida"]) < 1e-7 * abs(a.delta_U)
    # and the polish itself moves U by 2.8e-12 (default) / 8.2e-12 (tight) relative; asserted < 1e-9
    assert a.newton["U_rel_diff"] < 1e-9 and b.newton["U_rel_diff"] < 1e-9


def test_time_stepped_equals_direct_newton(abf41):
    sw, a, _ = abf41
    nc = newton_case(sw, 41)
    assert nc["converged"]
    # measured 3.4e-16 relative in U (both are Newton-converged on the same equations); asserted 1e-10
    assert abs(nc["U"] - a.U) < 1e-10 * abs(a.U)
    assert np.max(np.abs(nc["dr"] - (a.x - a.x_ref))) < 1e-8 * np.max(np.abs(a.x - a.x_ref))


# --- 3. stiff limit ---------------------------------------------------------------------------
STIFF_FACTORS = {"abf": (10, 100, 1000, 10000), "salmonella": (1e2, 1e3, 1e4, 1e5)}


def stiff_series(name, alpha, N=81, extra=False):
    """sim/P at the stiffenings ``STIFF_FACTORS`` (``extra``: one decade more)."""
    f = STIFF_FACTORS[name] + ((STIFF_FACTORS[name][-1] * 10,) if extra else ())
    cases = [newton_case(stiffer(name, k, alpha_deg=alpha), N) for k in f]
    Ps = np.array([stiffer(name, k, alpha_deg=alpha).P for k in f])
    return Ps, {k: np.array([c[k] for c in cases]) / Ps for k in ("dU", "dz", "rho")}


def p_slopes(Ps, v):
    """log-log slopes of successive differences of v(P) (v = sim/P): 1 when v = a + b P."""
    d = np.abs(np.diff(v))
    return np.log(d[:-1] / d[1:]) / np.log(Ps[:-2] / Ps[1:-1])


def test_stiff_limit_nonlinearity_is_order_P():
    Ps, v = stiff_series("abf", 45.0)
    s = {k: p_slopes(Ps, x) for k, x in v.items()}
    print("\nabf 45, N=81, P =", Ps, {k: np.round(x, 3) for k, x in s.items()})
    # (sim/P)(P) - (sim/P)(P/10) shrinks like P: measured dU 0.99, 1.00 (asserted |slope-1| < 0.1); dz 1.25, 0.89:
    # dz/P is non-monotone in P (3.943, 3.970, 3.968, 3.968 e-8), its O(P) and O(P^2) parts nearly cancel
    # at P ~ 1e-3 (the former free end gave 1.07, 0.91 in docs/convergence.md); asserted |slope-1| < 0.4
    assert np.all(np.abs(s["dU"] - 1) < 0.1) and np.all(np.abs(s["dz"] - 1) < 0.4)
    # rho: 1.5, 1.1 (a P^2 term still visible at P = 3.5e-3): 0.9 < slope < 1.7
    assert np.all((0.9 < s["rho"]) & (s["rho"] < 1.7))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["abf", "salmonella"])
@pytest.mark.parametrize("alpha", [20.0, 45.0, 70.0])
def test_stiff_limit_nonlinearity_is_order_P_slow(name, alpha):
    Ps, v = stiff_series(name, alpha, N=82, extra=True)
    s = {k: p_slopes(Ps, x) for k, x in v.items()}
    print(f"\n{name} {alpha}, N=82, P =", Ps, {k: np.round(x, 3) for k, x in s.items()})
    # delta U at the pair that ends at the fourth P: measured 0.91..1.03 over the six cases; asserted
    # |slope-1| < 0.1 (the fifth P, 3.5e-7 abf / 1.9e-7 salmonella, reaches the round-off of delta U/P in
    # salmonella 70 deg: slope 0.62 there)
    assert abs(s["dU"][1] - 1) < 0.1
    # end deflections at the smallest pair: measured dz 0.85..1.00, rho 0.99..1.42 (at larger P a P^2 term
    # and, at 20 and 45 deg, a near-cancellation of the P and P^2 parts of dz/P: slope 0.55 at abf 20 deg,
    # P = 3.5e-5); asserted: they shrink at least like P^0.6 there
    assert s["dz"][-1] > 0.6 and s["rho"][-1] > 0.6


# --- 4. slenderness: closed forms vs exact first order as R0/L -> 0 (theory only) --------------
@pytest.mark.parametrize("name", ["abf", "salmonella"])
def test_closed_forms_vs_exact_first_order_in_turns(name):
    """What test_theory_*.py does not cover: the summary's closed forms *with a head*, n = 4..256.

    * corrected delta U, printed delta z(L) (extensioncompression) and printed delta x(L) (Appendix delta r)
      equal the exact first order for integer n (measured <= 7e-10 relative; it grows with n like the
      quadrature's round-off);
    * printed Appendix delta y(L) (wrong sign, docs/theory.md item 1) differs by O(R0/L): slope -0.97;
    * printed delta U with a head: O(1) error that does not shrink with n (measured |printed - exact| / |exact|
      >= 0.07 for every case and n; no limit 1).
    """
    ns = np.array([4, 16, 64, 256])
    for alpha in (20.0, 45.0, 70.0):
        dy, dUpr = [], []
        for n in ns:
            th = theory.summary(preset(name, turns=int(n), alpha_deg=alpha))
            fo = th["delta_U_first_order"]
            r = math.hypot(th["delta_x_L_first_order"], th["delta_y_L_first_order"])
            assert abs(th["delta_U_corrected"] / fo - 1) < 1e-8
            assert abs(th["delta_z_L_closed_form"] / th["delta_z_L_first_order"] - 1) < 1e-8
            assert abs(th["delta_x_L_closed_form"] - th["delta_x_L_first_order"]) < 1e-8 * r
            dy.append(abs(th["delta_y_L_closed_form"] - th["delta_y_L_first_order"]) / r)
            dUpr.append(abs(th["delta_U_closed_form"] - fo) / abs(fo))
        slope = np.polyfit(np.log(ns), np.log(dy), 1)[0]
        # measured -0.968 (all cases; the fit includes the pre-asymptotic n = 4)
        assert abs(slope + 1) < 0.05, slope
        assert min(dUpr) > 0.05, dUpr


# --- 5. invariances of the elastic energy ------------------------------------------------------
def _random_state(ref, amp, seed):
    rng = np.random.default_rng(seed)
    N = ref.x.shape[0]
    return amp * rng.standard_normal((N, 3)), amp * rng.standard_normal(N - 1)


def _rot(phi):
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _material_d1(ref, X, th):
    e = np.diff(X, axis=0)
    t = e / np.linalg.norm(e, axis=1, keepdims=True)
    u = parallel_transport(ref.tbar, t, ref.ubar)
    v = np.cross(t, u)
    return t, np.cos(th)[:, None] * u + np.sin(th)[:, None] * v


def _twist_for(ref, X, m1):
    """Twist angles that give material director ``m1`` on the shape ``X`` (reference frames of ``ref``)."""
    e = np.diff(X, axis=0)
    t = e / np.linalg.norm(e, axis=1, keepdims=True)
    u = parallel_transport(ref.tbar, t, ref.ubar)
    return np.arctan2(np.sum(np.cross(u, m1) * t, axis=1), np.sum(u * m1, axis=1))


@pytest.fixture(scope="module")
def rod():
    d = SwimmerDAE(preset("abf"), Numerics(nodes=41))
    return d.ref


def test_elastic_force_sums_to_zero(rod):
    """Translation invariance: the node forces of any deformation sum to zero (round-off)."""
    for seed in range(3):
        dX, th = _random_state(rod, 1e-3, seed)
        g = E.gradient(rod, dX, th)
        F = g[: 3 * rod.x.shape[0]].reshape(-1, 3)
        assert np.max(np.abs(F.sum(axis=0))) < 1e-11 * np.max(np.abs(F))


def test_elastic_energy_rotation_invariant_and_zero_z_torque(rod):
    """Rotation about z: exact invariance when positions AND frames rotate; hence zero z torque.

    (a) rotating the shape and the reference (make_reference of the rotated reference polyline) leaves
    E unchanged with the same twists; (b) in the fixed reference, rotating the shape and the
    material frames (twists recomputed) leaves E unchanged; (c) its derivative, the z torque
    sum_i (e_z x x_i) . dE/dx_i + sum_j dE/dtheta_j dtheta_j/dphi, is zero.
    """
    x0 = rod.x
    dX, th = _random_state(rod, 1e-3, 7)
    X = x0 + dX
    E0 = E.energy(rod, dX, th)
    R = _rot(0.7)
    rref = E.make_reference(x0 @ R.T, R @ rod.ubar[0], rod.EI, rod.GJ, rod.EA)
    assert abs(E.energy(rref, dX @ R.T, th) - E0) < 1e-11 * E0
    _, m1 = _material_d1(rod, X, th)

    def rotated(phi):
        Rp = _rot(phi)
        Xp = X @ Rp.T
        return Xp, _twist_for(rod, Xp, m1 @ Rp.T)

    Xp, thp = rotated(0.7)
    assert abs(E.energy(rod, Xp - x0, thp) - E0) < 1e-11 * E0
    g = E.gradient(rod, dX, th)
    N = x0.shape[0]
    Fx = g[: 3 * N].reshape(N, 3)
    h = 1e-6
    dth = (rotated(h)[1] - rotated(-h)[1]) / (2 * h)
    ez_x = np.stack([-X[:, 1], X[:, 0], np.zeros(N)], axis=1)
    parts = np.concatenate([np.sum(ez_x * Fx, axis=1), g[3 * N :] * dth])
    # round-off of the twist derivative (central difference, h = 1e-6): measured ~1e-10 of the parts
    assert abs(parts.sum()) < 1e-7 * np.sum(np.abs(parts))
