"""Compiled RFT kernels: the nodal drag and the twist drag about the edge tangents, with their jets.

The same formulas as :func:`rodsim.hydro.rft.node_loads` and :func:`rodsim.hydro.rft.edge_twist_loads`
(eq. RFT; their docstrings define them), per node and per edge on scalars. The jets are the
first derivatives over each stencil's variables, in the column order of :mod:`rodsim.hydro.rft`
(node: ``x_{i-1}, x_i, x_{i+1}, xdot_i, V, Omega``; edge: ``x_j, x_{j+1}, s_j, Omega``),
written out by the chain rule instead of propagated by jets. With ``a = x_i - x_{i-1}``,
``b = x_{i+1} - x_i``, the node tangent ``t = tt/|tt|``, ``tt = w_m a/|a| + w_p b/|b|``::

    dtt = w_m P_a da + w_p P_b db,   P_a = (I - a a^T/|a|^2)/|a|,   dt = (I - t t^T) dtt / |tt|
    dl  = (wl_m a.da/|a| + wl_p b.db/|b|) / 2,   dV_i = dxdot_i + Omega x dx_i
    F   = c W,  c = -zeta_perp l,  W = V_i - k t,  k = (1 - rho) t.V_i
    dF  = -zeta_perp dl W + c (dV_i - dk t - k dt),   dk = (1 - rho)(dt.V_i + t.dV_i)
    d(x_i x F) = dx_i x F + x_i x dF;

per edge, ``T = -zeta_r m |e| (Omega.t + s)`` (``s = thetadot + psi_dot``, eq. psi_dot; its chain rule on to
``xdot_j, xdot_{j+1}`` is :func:`rodsim.kernels.couple.spin_jets`):
``dT/de = -zeta_r m [(Omega.t + s) t + Omega - (Omega.t) t]``, ``d(T t) = dT t + T (I - t t^T) de/|e|``.
The ``V`` and ``Omega`` columns follow as in the reference (``d/dV = d/dxdot_i``,
``d/dOmega_k = d/dxdot_i . (e_k x x_i)``; edge: ``d/dOmega_k = t_k d/ds``).
"""

from __future__ import annotations

import numpy as np

from ._jit import jit
from .vec import cross, dot, row, scale, sub

__all__ = ["loads", "node_jets", "edge_jets"]


@jit
def _neighbours(X, i):
    N = X.shape[0]
    xc = row(X, i)
    if i > 0:
        xm = row(X, i - 1)
    else:
        xm = (2 * X[0, 0] - X[1, 0], 2 * X[0, 1] - X[1, 1], 2 * X[0, 2] - X[1, 2])
    if i < N - 1:
        xp = row(X, i + 1)
    else:
        xp = (2 * X[N - 1, 0] - X[N - 2, 0], 2 * X[N - 1, 1] - X[N - 2, 1], 2 * X[N - 1, 2] - X[N - 2, 2])
    return xm, xc, xp


@jit
def _node(xm, xc, xp, v, V, Om, wtm, wtp, wlm, wlp, zp, rho):
    """One node's drag: ``(F, em, ep, lm, lp, tt, ntt, t, ell, Vl, k, c)`` (the intermediates the jets need)."""
    em = sub(xc, xm)
    ep = sub(xp, xc)
    lm = np.sqrt(dot(em, em))
    lp = np.sqrt(dot(ep, ep))
    im, ip = wtm / lm, wtp / lp
    tt = (em[0] * im + ep[0] * ip, em[1] * im + ep[1] * ip, em[2] * im + ep[2] * ip)
    ntt = np.sqrt(dot(tt, tt))
    it = 1.0 / ntt
    t = (tt[0] * it, tt[1] * it, tt[2] * it)
    ell = 0.5 * (lm * wlm + lp * wlp)
    Vl = (v[0] + V[0] + (Om[1] * xc[2] - Om[2] * xc[1]),
          v[1] + V[1] + (Om[2] * xc[0] - Om[0] * xc[2]),
          v[2] + V[2] + (Om[0] * xc[1] - Om[1] * xc[0]))
    k = (1.0 - rho) * dot(t, Vl)
    c = (-zp) * ell
    F = (c * (Vl[0] - k * t[0]), c * (Vl[1] - k * t[1]), c * (Vl[2] - k * t[2]))
    return F, em, ep, lm, lp, ntt, t, ell, Vl, k, c


@jit
def _edge(X, j, thd, Om, zr, mask):
    """One edge's twist drag: ``(T, t, le)``."""
    e = sub(row(X, j + 1), row(X, j))
    le = np.sqrt(dot(e, e))
    t = (e[0] / le, e[1] / le, e[2] / le)
    spin = Om[0] * t[0] + Om[1] * t[1] + Om[2] * t[2]
    T = ((-zr) * mask * le) * (spin + thd)
    return T, t, le


@jit
def loads(X, Xd, thd, V, Om, wtm, wtp, wlm, wlp, emask, zp, rho, zr):
    """Components of :func:`rodsim.hydro.rft.loads`' terms: node forces ``F`` (3, N), their torques ``x_i x F_i``
    (3, N), twist torques ``T`` (N-1,) and their vectors ``T t`` (3, N-1).

    The totals are left to NumPy's (pairwise) sums of these rows, as in the reference: they balance
    the head's drag, and ``delta U`` is a small difference of them (a running sum here moved
    ``delta U`` of the stiffest resolved case, P = 1e-10, by 7%).
    """
    N = X.shape[0]
    F = np.empty((3, N))
    Q = np.empty((3, N))
    T = np.empty(N - 1)
    S = np.empty((3, N - 1))
    for i in range(N):
        xm, xc, xp = _neighbours(X, i)
        f = _node(xm, xc, xp, row(Xd, i), V, Om, wtm[i], wtp[i], wlm[i], wlp[i], zp, rho)[0]
        tq = cross(xc, f)
        for m in range(3):
            F[m, i] = f[m]
            Q[m, i] = tq[m]
    for j in range(N - 1):
        Tj, t, _ = _edge(X, j, thd[j], Om, zr, emask[j])
        T[j] = Tj
        for m in range(3):
            S[m, j] = Tj * t[m]
    return F, Q, T, S


@jit
def node_jets(X, Xd, V, Om, wtm, wtp, wlm, wlp, zp, rho):
    """Values ``(N, 3)`` and gradients ``(3, N, 18)`` of the nodal force ``F`` and of its torque ``x_i x F``."""
    N = X.shape[0]
    Fv = np.empty((N, 3))
    Fg = np.zeros((3, N, 18))
    Qv = np.empty((N, 3))
    Qg = np.zeros((3, N, 18))
    Pa = np.empty((3, 3))
    Pb = np.empty((3, 3))
    Qt = np.empty((3, 3))
    Jt = np.empty((3, 3))
    JV = np.empty((3, 3))
    dF = np.empty((3, 3))
    Jl = np.empty(3)
    dk = np.empty(3)
    rk = 1.0 - rho
    for i in range(N):
        xm, xc, xp = _neighbours(X, i)
        F, em, ep, lm, lp, ntt, t, ell, Vl, k, c = _node(xm, xc, xp, row(Xd, i), V, Om, wtm[i], wtp[i], wlm[i],
                                                          wlp[i], zp, rho)
        Q = cross(xc, F)
        W = sub(Vl, scale(k, t))
        ua = scale(1.0 / lm, em)
        ub = scale(1.0 / lp, ep)
        for m in range(3):
            Fv[i, m] = F[m]
            Qv[i, m] = Q[m]
            for n in range(3):
                dmn = 1.0 if m == n else 0.0
                Pa[m, n] = (dmn - ua[m] * ua[n]) / lm
                Pb[m, n] = (dmn - ub[m] * ub[n]) / lp
                Qt[m, n] = (dmn - t[m] * t[n]) / ntt
        # the four groups of three columns: x_{i-1}, x_i, x_{i+1}, xdot_i
        for grp in range(4):
            for n in range(3):
                for m in range(3):
                    # dtt/dz: x_{i-1}: -w_m P_a; x_i: w_m P_a - w_p P_b; x_{i+1}: w_p P_b; xdot: 0
                    s = 0.0
                    for p in range(3):
                        if grp == 0:
                            d = -wtm[i] * Pa[p, n]
                        elif grp == 1:
                            d = wtm[i] * Pa[p, n] - wtp[i] * Pb[p, n]
                        elif grp == 2:
                            d = wtp[i] * Pb[p, n]
                        else:
                            d = 0.0
                        s += Qt[m, p] * d
                    Jt[m, n] = s
                    if grp == 1:  # Omega x dx_i
                        if m == n:
                            JV[m, n] = 0.0
                        elif m == 0:
                            JV[m, n] = -Om[2] if n == 1 else Om[1]
                        elif m == 1:
                            JV[m, n] = Om[2] if n == 0 else -Om[0]
                        else:
                            JV[m, n] = -Om[1] if n == 0 else Om[0]
                    elif grp == 3:
                        JV[m, n] = 1.0 if m == n else 0.0
                    else:
                        JV[m, n] = 0.0
                if grp == 0:
                    Jl[n] = -0.5 * wlm[i] * ua[n]
                elif grp == 1:
                    Jl[n] = 0.5 * (wlm[i] * ua[n] - wlp[i] * ub[n])
                elif grp == 2:
                    Jl[n] = 0.5 * wlp[i] * ub[n]
                else:
                    Jl[n] = 0.0
                dk[n] = rk * (Vl[0] * Jt[0, n] + Vl[1] * Jt[1, n] + Vl[2] * Jt[2, n]
                              + t[0] * JV[0, n] + t[1] * JV[1, n] + t[2] * JV[2, n])
            for m in range(3):
                for n in range(3):
                    dF[m, n] = (-zp) * Jl[n] * W[m] + c * (JV[m, n] - dk[n] * t[m] - k * Jt[m, n])
            for n in range(3):
                col = 3 * grp + n
                for m in range(3):
                    Fg[m, i, col] = dF[m, n]
                # d(x_i x F) = x_i x dF (+ e_n x F for the x_i columns)
                Qg[0, i, col] = xc[1] * dF[2, n] - xc[2] * dF[1, n]
                Qg[1, i, col] = xc[2] * dF[0, n] - xc[0] * dF[2, n]
                Qg[2, i, col] = xc[0] * dF[1, n] - xc[1] * dF[0, n]
                if grp == 1:
                    if n == 0:
                        Qg[1, i, col] -= F[2]
                        Qg[2, i, col] += F[1]
                    elif n == 1:
                        Qg[0, i, col] += F[2]
                        Qg[2, i, col] -= F[0]
                    else:
                        Qg[0, i, col] -= F[1]
                        Qg[1, i, col] += F[0]
        # the rigid columns: d/dV = d/dxdot_i, d/dOmega_k = d/dxdot_i . (e_k x x_i)
        for G in (Fg, Qg):
            for m in range(3):
                g0, g1, g2 = G[m, i, 9], G[m, i, 10], G[m, i, 11]
                G[m, i, 12] = g0
                G[m, i, 13] = g1
                G[m, i, 14] = g2
                G[m, i, 15] = g2 * xc[1] - g1 * xc[2]
                G[m, i, 16] = g0 * xc[2] - g2 * xc[0]
                G[m, i, 17] = g1 * xc[0] - g0 * xc[1]
    return Fv, Fg, Qv, Qg


@jit
def edge_jets(X, thd, Om, zr, emask):
    """Values and gradients ``(N-1, 10)`` of the twist drag ``T``, and of ``T t`` (``(N-1, 3)``, ``(3, N-1, 10)``)."""
    N = X.shape[0]
    Tv = np.empty(N - 1)
    Tg = np.zeros((N - 1, 10))
    Sv = np.empty((N - 1, 3))
    Sg = np.zeros((3, N - 1, 10))
    for j in range(N - 1):
        T, t, le = _edge(X, j, thd[j], Om, zr, emask[j])
        Tv[j] = T
        cm = (-zr) * emask[j]
        spin = Om[0] * t[0] + Om[1] * t[1] + Om[2] * t[2]
        for n in range(3):
            d = cm * ((spin + thd[j]) * t[n] + (Om[n] - spin * t[n]))
            Tg[j, 3 + n] = d
            Tg[j, n] = -d
        Tg[j, 6] = cm * le
        for m in range(3):
            Sv[j, m] = T * t[m]
            for n in range(3):
                dmn = 1.0 if m == n else 0.0
                d = Tg[j, 3 + n] * t[m] + T * (dmn - t[m] * t[n]) / le
                Sg[m, j, 3 + n] = d
                Sg[m, j, n] = -d
            Sg[m, j, 6] = t[m] * Tg[j, 6]
        for k in range(3):
            Tg[j, 7 + k] = t[k] * Tg[j, 6]
            for m in range(3):
                Sg[m, j, 7 + k] = t[k] * Sg[m, j, 6]
    return Tv, Tg, Sv, Sg
