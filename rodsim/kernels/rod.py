"""Compiled rod kernels: the stencil gradients of the elastic energy and their Hessians.

The same formulas as :mod:`rodsim.rod.analytic` (whose docstring derives them) written per
stencil on scalars, so one call costs arithmetic, not NumPy's per-operation overhead:

* :func:`bend_twist_grad` - one bend-twist stencil (interior node; 11 local variables
  ``dx_{i-1}, dx_i, dx_{i+1}, theta_{i-1}, theta_i``), compiled for real and complex variables;
* its Hessian by complex step (``Im g(v + i h e_l) / h``, exact to round-off as in
  :func:`rodsim.rod.analytic.complex_step_hessian`);
* the stretching stencil (``dx_j, dx_{j+1}``) with its Hessian in closed form:
  ``g_e = EA (d/n) e``, ``d = (n - ebar)/ebar``, ``n = |e|``, so
  ``dg_e/de = EA [(d/n) I + e e^T / n^3]`` (``d/n = 1/ebar - 1/n``);
* :func:`gradient` and :func:`hessian` - every stencil of the rod, scattered into the full
  vector ``[x_0, ..., x_{N-1}, theta_0, ...]`` (:func:`gradient`) or laid out in the triplet order
  of :func:`rodsim.rod.energy.hessian_triplets` (:func:`hessian`).

The couples' work through the reference director (issue 24) is :mod:`rodsim.kernels.couple`.
"""

from __future__ import annotations

import numpy as np

from . import dual as D
from . import dualvec as V
from ._jit import jit
from .vec import add, atan, cos, cross, div, dot, row, scale, sin, sqrt, sub, transport

__all__ = ["bend_twist_grad", "gradient", "hessian"]

CS_STEP = 1e-100  # as rodsim.rod.analytic.CS_STEP


@jit
def _frame(t, tbar, ubar, th):
    u = transport(tbar, t, ubar)
    v = cross(t, u)
    c, s = cos(th), sin(th)
    m1 = add(scale(c, u), scale(s, v))
    m2 = sub(scale(c, v), scale(s, u))
    return u, m1, m2


@jit
def _bend_twist_core(ea, eb, tha, thb, tba, uba, tbb, ubb, lbar, kbar1, kbar2, taubar, EI, GJ):
    """``(dE/de_a, dE/de_b, dE/dtheta_a, dE/dtheta_b)`` of one bend-twist stencil from its two edges and twists.

    The stencil's energy depends on its 11 local variables only through ``e_a = e0_a + dx_i -
    dx_{i-1}``, ``e_b = e0_b + dx_{i+1} - dx_i`` and the two twists: 8 variables.
    """
    la = sqrt(dot(ea, ea))
    lb = sqrt(dot(eb, eb))
    ta = (div(ea[0], la), div(ea[1], la), div(ea[2], la))
    tb = (div(eb[0], lb), div(eb[1], lb), div(eb[2], lb))
    ua, m1a, m2a = _frame(ta, tba, uba, tha)
    ub, m1b, m2b = _frame(tb, tbb, ubb, thb)
    chi = 1.0 + dot(ta, tb)
    f = div(2.0, chi)
    kb = scale(f, cross(ta, tb))
    M1 = scale(0.5, add(m2a, m2b))
    M2 = scale(-0.5, add(m1a, m1b))
    k1, k2 = dot(M1, kb), dot(M2, kb)
    w = transport(ta, tb, ua)
    X = dot(w, ub)
    Y = dot(cross(w, ub), tb)
    mref = 2.0 * atan(div(Y, sqrt(X * X + Y * Y) + X))
    tau = thb - tha + mref
    wl = 1.0 / lbar
    A1 = (EI * wl) * (k1 - kbar1)
    A2 = (EI * wl) * (k2 - kbar2)
    A3 = (GJ * wl) * (tau - taubar)
    g_tha = -0.5 * A1 * dot(m1a, kb) - 0.5 * A2 * dot(m2a, kb) - A3
    g_thb = -0.5 * A1 * dot(m1b, kb) - 0.5 * A2 * dot(m2b, kb) + A3
    M = add(scale(A1, M1), scale(A2, M2))
    Mk = A1 * k1 + A2 * k2
    hb = scale(0.5 * A3, kb)
    q = div(Mk, chi)
    ga = add(sub(scale(f, cross(tb, M)), scale(q, tb)), hb)
    gb = add(sub(scale(-f, cross(ta, M)), scale(q, ta)), hb)
    # holonomy of the reference directors: phi acts like theta
    ga = sub(ga, scale(div(g_tha, 1.0 + dot(tba, ta)), cross(tba, ta)))
    gb = sub(gb, scale(div(g_thb, 1.0 + dot(tbb, tb)), cross(tbb, tb)))
    pa, pb = dot(ga, ta), dot(gb, tb)
    gea = (div(ga[0] - pa * ta[0], la), div(ga[1] - pa * ta[1], la), div(ga[2] - pa * ta[2], la))
    geb = (div(gb[0] - pb * tb[0], lb), div(gb[1] - pb * tb[1], lb), div(gb[2] - pb * tb[2], lb))
    return gea, geb, g_tha, g_thb


@jit
def _frame_dual(t, tbar, ubar, th):
    """:func:`_frame` on duals (``t``, ``th``), ``tbar`` and ``ubar`` real."""
    u = V.transport_rdr(tbar, t, ubar)
    v = V.cross(t, u)
    c, s = D.cos(th), D.sin(th)
    m1 = V.add(V.scale(c, u), V.scale(s, v))
    m2 = V.sub(V.scale(c, v), V.scale(s, u))
    return u, m1, m2


@jit
def _bend_twist_core_dual(ea, eb, tha, thb, tba, uba, tbb, ubb, lbar, kbar1, kbar2, taubar, EI, GJ):
    """:func:`_bend_twist_core` on duals (:mod:`.dual`): the edges ``ea``, ``eb`` and twists ``tha``, ``thb``
    carry the tangents, line for line the same operations (so each tangent is that complex step's imaginary part)."""
    la = D.sqrt(V.dot(ea, ea))
    lb = D.sqrt(V.dot(eb, eb))
    ta = (D.div(ea[0], la), D.div(ea[1], la), D.div(ea[2], la))
    tb = (D.div(eb[0], lb), D.div(eb[1], lb), D.div(eb[2], lb))
    ua, m1a, m2a = _frame_dual(ta, tba, uba, tha)
    ub, m1b, m2b = _frame_dual(tb, tbb, ubb, thb)
    chi = D.radd(1.0, V.dot(ta, tb))
    f = D.rdiv(2.0, chi)
    kb = V.scale(f, V.cross(ta, tb))
    M1 = V.rscale(0.5, V.add(m2a, m2b))
    M2 = V.rscale(-0.5, V.add(m1a, m1b))
    k1, k2 = V.dot(M1, kb), V.dot(M2, kb)
    w = V.transport(ta, tb, ua)
    X = V.dot(w, ub)
    Y = V.dot(V.cross(w, ub), tb)
    mref = D.rmul(2.0, D.atan(D.div(Y, D.add(D.sqrt(D.add(D.mul(X, X), D.mul(Y, Y))), X))))
    tau = D.add(D.sub(thb, tha), mref)
    wl = 1.0 / lbar
    A1 = D.rmul(EI * wl, D.subr(k1, kbar1))
    A2 = D.rmul(EI * wl, D.subr(k2, kbar2))
    A3 = D.rmul(GJ * wl, D.subr(tau, taubar))
    g_tha = D.sub(D.sub(D.mul(D.rmul(-0.5, A1), V.dot(m1a, kb)), D.mul(D.rmul(0.5, A2), V.dot(m2a, kb))), A3)
    g_thb = D.add(D.sub(D.mul(D.rmul(-0.5, A1), V.dot(m1b, kb)), D.mul(D.rmul(0.5, A2), V.dot(m2b, kb))), A3)
    M = V.add(V.scale(A1, M1), V.scale(A2, M2))
    Mk = D.add(D.mul(A1, k1), D.mul(A2, k2))
    hb = V.scale(D.rmul(0.5, A3), kb)
    q = D.div(Mk, chi)
    ga = V.add(V.sub(V.scale(f, V.cross(tb, M)), V.scale(q, tb)), hb)
    gb = V.add(V.sub(V.scale(D.neg(f), V.cross(ta, M)), V.scale(q, ta)), hb)
    # holonomy of the reference directors: phi acts like theta
    ga = V.sub(ga, V.scale(D.div(g_tha, D.radd(1.0, V.dot_rd(tba, ta))), V.cross_rd(tba, ta)))
    gb = V.sub(gb, V.scale(D.div(g_thb, D.radd(1.0, V.dot_rd(tbb, tb))), V.cross_rd(tbb, tb)))
    pa, pb = V.dot(ga, ta), V.dot(gb, tb)
    gea = (D.div(D.sub(ga[0], D.mul(pa, ta[0])), la), D.div(D.sub(ga[1], D.mul(pa, ta[1])), la),
           D.div(D.sub(ga[2], D.mul(pa, ta[2])), la))
    geb = (D.div(D.sub(gb[0], D.mul(pb, tb[0])), lb), D.div(D.sub(gb[1], D.mul(pb, tb[1])), lb),
           D.div(D.sub(gb[2], D.mul(pb, tb[2])), lb))
    return gea, geb, g_tha, g_thb


@jit
def bend_twist_grad(v, e0a, e0b, tba, uba, tbb, ubb, lbar, kbar1, kbar2, taubar, EI, GJ, g):
    """Gradient ``g`` (11,) of one bend-twist stencil at its local variables ``v`` (11,).

    ``e0a``, ``e0b``: the reference edges; ``tba, uba, tbb, ubb``: reference tangents and
    directors of the two edges (3-tuples); ``lbar, kbar1, kbar2, taubar``: the node's reference
    data; ``EI``, ``GJ`` the stiffnesses.
    """
    ea = add(e0a, sub((v[3], v[4], v[5]), (v[0], v[1], v[2])))
    eb = add(e0b, sub((v[6], v[7], v[8]), (v[3], v[4], v[5])))
    gea, geb, g_tha, g_thb = _bend_twist_core(ea, eb, v[9], v[10], tba, uba, tbb, ubb, lbar, kbar1, kbar2,
                                              taubar, EI, GJ)
    for m in range(3):
        g[m] = -gea[m]
        g[3 + m] = gea[m] - geb[m]
        g[6 + m] = geb[m]
    g[9] = g_tha
    g[10] = g_thb


@jit
def _load_bt(dX, th, s, v):
    """The local variables of bend-twist stencil ``s`` (interior node ``s + 1``) into ``v``."""
    for m in range(3):
        v[m] = dX[s, m]
        v[3 + m] = dX[s + 1, m]
        v[6 + m] = dX[s + 2, m]
    v[9] = th[s]
    v[10] = th[s + 1]


@jit
def _stretch(dX, j, e0, ebar, EA):
    """Edge ``j``'s stretching: ``(e, n, c)`` with the edge ``e``, its length ``n`` and ``dE/de = c e``."""
    de = sub(row(dX, j + 1), row(dX, j))
    e0j = row(e0, j)
    D = 2.0 * dot(e0j, de) + dot(de, de)
    n = sqrt(D + ebar * ebar)
    d = D / (ebar * (n + ebar))
    return add(e0j, de), n, EA * d / n


@jit
def gradient(dX, th, e0, tbar, ubar, ebar, lbar, kbar1, kbar2, taubar, EI, GJ, EA):
    """``dE/d(x, theta)`` (4N - 1,) of the whole rod (:func:`rodsim.rod.energy.gradient`)."""
    N = dX.shape[0]
    out = np.zeros(4 * N - 1)
    v = np.empty(11)
    g = np.empty(11)
    for s in range(N - 2):
        _load_bt(dX, th, s, v)
        bend_twist_grad(v, row(e0, s), row(e0, s + 1), row(tbar, s), row(ubar, s), row(tbar, s + 1),
                        row(ubar, s + 1), lbar[s], kbar1[s], kbar2[s], taubar[s], EI, GJ, g)
        for k in range(9):
            out[3 * s + k] += g[k]
        out[3 * N + s] += g[9]
        out[3 * N + s + 1] += g[10]
    _add_stretch(out, dX, e0, ebar, EA)
    return out


@jit
def _add_stretch(out, dX, e0, ebar, EA):
    """Add the stretching forces to ``out``: their sum per node first, then onto the bending part.

    The order matters: with ``EA/EI ~ (L/r)^2`` the two edges' stretching forces on a node nearly
    cancel, and adding them one by one to the bending force would cost its digits (as the
    reference, which sums each energy's stencils apart, does not).
    """
    N = dX.shape[0]
    s = np.zeros((N, 3))
    for j in range(N - 1):
        e, n, c = _stretch(dX, j, e0, ebar[j], EA)
        for m in range(3):
            s[j, m] -= c * e[m]
            s[j + 1, m] += c * e[m]
    for i in range(N):
        for m in range(3):
            out[3 * i + m] += s[i, m]


@jit
def _columns_dual(K, G, r, h):
    """The stencil's Hessian ``K`` (8, 8) and gradient ``G`` (8,) from one dual evaluation's ``(dE/de_a,
    dE/de_b, dE/dtheta_a, dE/dtheta_b)``: column ``ll`` is tangent ``ll`` over ``h``."""
    gea, geb, gta, gtb = r
    for m in range(3):
        G[m] = gea[m][0]
        G[3 + m] = geb[m][0]
    G[6] = gta[0]
    G[7] = gtb[0]
    for ll in range(8):
        for m in range(3):
            K[m, ll] = gea[m][ll + 1] / h
            K[3 + m, ll] = geb[m][ll + 1] / h
        K[6, ll] = gta[ll + 1] / h
        K[7, ll] = gtb[ll + 1] / h


@jit
def hessian(dX, th, e0, tbar, ubar, ebar, lbar, kbar1, kbar2, taubar, EI, GJ, EA):
    """Gradient (4N - 1,) and Hessian values in the triplet order of :func:`rodsim.rod.energy.hessian_triplets`.

    Bend-twist blocks ``(N-2, 11, 11)`` (``[s, j, l] = d g_j / d v_l``): the Hessian ``K`` (8, 8)
    over ``(e_a, e_b, theta_a, theta_b)`` by complex step (:func:`_bend_twist_core`), then
    ``L^T K L`` with the constant map ``L`` (8, 11) from the local variables (``+-1`` entries);
    the stretching blocks ``(N-1, 6, 6)`` in closed form; flattened and concatenated. The gradient's
    bend-twist part is the real part of the first complex step.
    """
    N = dX.shape[0]
    nb = N - 2
    vals = np.empty(nb * 121 + (N - 1) * 36)
    grad = np.zeros(4 * N - 1)
    v = np.empty(11)
    K = np.empty((8, 8))
    G = np.empty(8)
    # the map L from the local variables to (e_a, e_b, theta_a, theta_b): variable k is
    # s1[k] * (row p1[k]) + s2[k] * (row p2[k]) (e_a = e0_a + x_i - x_{i-1}, e_b = e0_b + x_{i+1} - x_i)
    p1 = np.empty(11, np.int64)
    p2 = np.empty(11, np.int64)
    s1 = np.empty(11)
    s2 = np.zeros(11)
    for m in range(3):
        p1[m], s1[m], p2[m] = m, -1.0, m
        p1[3 + m], s1[3 + m], p2[3 + m], s2[3 + m] = m, 1.0, 3 + m, -1.0
        p1[6 + m], s1[6 + m], p2[6 + m] = 3 + m, 1.0, 3 + m
    p1[9], s1[9], p2[9] = 6, 1.0, 6
    p1[10], s1[10], p2[10] = 7, 1.0, 7
    h = CS_STEP
    for s in range(nb):
        _load_bt(dX, th, s, v)
        ea = add(row(e0, s), sub((v[3], v[4], v[5]), (v[0], v[1], v[2])))
        eb = add(row(e0, s + 1), sub((v[6], v[7], v[8]), (v[3], v[4], v[5])))
        tba, uba, tbb, ubb = row(tbar, s), row(ubar, s), row(tbar, s + 1), row(ubar, s + 1)
        tha, thb, lb_, k1_, k2_, tau_ = v[9], v[10], lbar[s], kbar1[s], kbar2[s], taubar[s]
        # the 8 complex steps in one pass: tangent ll of the duals is complex step ll's imaginary part
        # (:mod:`.dual`), the value the real computation
        r = _bend_twist_core_dual(
            (D.seed(ea[0], 0, h), D.seed(ea[1], 1, h), D.seed(ea[2], 2, h)),
            (D.seed(eb[0], 3, h), D.seed(eb[1], 4, h), D.seed(eb[2], 5, h)),
            D.seed(tha, 6, h), D.seed(thb, 7, h), tba, uba, tbb, ubb, lb_, k1_, k2_, tau_, EI, GJ)
        _columns_dual(K, G, r, h)
        o = s * 121
        for k in range(11):
            gk = s1[k] * G[p1[k]] + s2[k] * G[p2[k]]
            if k < 9:
                grad[3 * s + k] += gk
            else:
                grad[3 * N + s + k - 9] += gk
            for ll in range(11):  # (L^T K L)[k, l]
                vals[o + k * 11 + ll] = (s1[k] * (s1[ll] * K[p1[k], p1[ll]] + s2[ll] * K[p1[k], p2[ll]])
                                         + s2[k] * (s1[ll] * K[p2[k], p1[ll]] + s2[ll] * K[p2[k], p2[ll]]))
    base = nb * 121
    for j in range(N - 1):
        e, n, c = _stretch(dX, j, e0, ebar[j], EA)
        n3 = EA / (n * n * n)
        o = base + 36 * j
        for a in range(3):
            for b in range(3):
                h = n3 * e[a] * e[b]
                if a == b:
                    h += c
                # rows (x_j, x_{j+1}) x columns (x_j, x_{j+1}): [[H, -H], [-H, H]]
                vals[o + 6 * a + b] = h
                vals[o + 6 * a + 3 + b] = -h
                vals[o + 6 * (3 + a) + b] = -h
                vals[o + 6 * (3 + a) + 3 + b] = h
    _add_stretch(grad, dX, e0, ebar, EA)
    return grad, vals

