"""Compiled kernels of the couples' nodal forces (:func:`rodsim.rod.energy.couple_forces`, issue 24).

A couple ``T_j`` about edge ``j``'s tangent works on the edge's end nodes through the spin of the
reference director, ``+T_j G_j`` on node ``j + 1`` and ``-T_j G_j`` on node ``j`` with
``G_j = -(tbar_j x t_j) / ((1 + tbar_j . t_j) |e_j|)`` (:func:`rodsim.rod.energy.couple_gradient`
derives it). The same formulas, in the same order of operations, per edge on scalars:

* :func:`forces` - the nodal forces of couples ``T`` (:func:`rodsim.rod.energy.couple_forces`);
* :func:`force_jets` - the force on node ``j + 1`` and its first derivatives over the edge stencil's
  variables (:func:`rodsim.rod.energy.couple_force_jets`): ``dG/de`` by complex step (exact to
  round-off: ``G`` is analytic in ``e``), then the product rule with the couple's own jet;
* :func:`spin` - the reference directors' spins ``psi_dot_j = G_j . (xdot_{j+1} - xdot_j)``
  (:func:`rodsim.rod.energy.reference_spin`), the same ``G`` that moves the couples' work onto the nodes;
* :func:`spin_jets` - the drag jets taken to the DAE's edge stencil through ``psi_dot``
  (:func:`rodsim.rod.energy.spin_jets`).
"""

from __future__ import annotations

import numpy as np

from ._jit import jit
from .vec import cross, div, dot, row, sqrt

__all__ = ["forces", "force_jets", "spin", "spin_jets"]

CS_STEP = 1e-100  # as rodsim.rod.analytic.CS_STEP


@jit
def _G(tb, e):
    """``G`` of one edge (:func:`rodsim.rod.energy.couple_gradient`), real or with a complex step."""
    n = sqrt(dot(e, e))
    inv = div(1.0, n)
    t = (e[0] * inv, e[1] * inv, e[2] * inv)
    c = cross(tb, t)
    k = div(-1.0, (1.0 + dot(tb, t)) * n)
    return (c[0] * k, c[1] * k, c[2] * k)


@jit
def _edge(e0, dX, j):
    return (e0[j, 0] + (dX[j + 1, 0] - dX[j, 0]), e0[j, 1] + (dX[j + 1, 1] - dX[j, 1]),
            e0[j, 2] + (dX[j + 1, 2] - dX[j, 2]))


@jit
def _G_and_derivative(tbar, e0, dX, j, dG):
    """``G`` of edge ``j``, and ``dG/de`` (3, 3) into ``dG`` by complex step (exact to round-off: ``G`` is analytic)."""
    h = CS_STEP
    tb = row(tbar, j)
    e = _edge(e0, dX, j)
    for i in range(3):
        ec = (complex(e[0], h if i == 0 else 0.0), complex(e[1], h if i == 1 else 0.0),
              complex(e[2], h if i == 2 else 0.0))
        Gc = _G(tb, ec)
        for m in range(3):
            dG[m, i] = Gc[m].imag / h
    return _G(tb, e)


@jit
def forces(e0, tbar, dX, T):
    """Nodal forces (N, 3) of couples ``T`` (N-1,) about the edge tangents at displacement ``dX`` (N, 3)."""
    N = dX.shape[0]
    c = np.empty((N - 1, 3))
    for j in range(N - 1):
        G = _G(row(tbar, j), _edge(e0, dX, j))
        for m in range(3):
            c[j, m] = T[j] * G[m]
    Q = np.zeros((N, 3))
    for j in range(N - 1):  # as the reference: Q[1:] += c, then Q[:-1] -= c
        for m in range(3):
            Q[j + 1, m] += c[j, m]
    for j in range(N - 1):
        for m in range(3):
            Q[j, m] -= c[j, m]
    return Q


@jit
def force_jets(e0, tbar, dX, Tv, Tg):
    """``(v, g)``: the couples' force on node ``j + 1`` of each edge, ``T_j G_j``, values (N-1, 3) and
    derivatives (3, N-1, k) over the edge stencil's variables (``x_j, x_{j+1}, ...``: ``Tg``'s columns)."""
    n = Tv.shape[0]
    k = Tg.shape[1]
    v = np.empty((n, 3))
    g = np.zeros((3, n, k))
    dG = np.empty((3, 3))
    for j in range(n):
        G = _G_and_derivative(tbar, e0, dX, j, dG)
        for m in range(3):
            v[j, m] = Tv[j] * G[m]
            # product rule as rodsim.rod.jet.Jet.__mul__: T.v * G.g + G.v * T.g, G.g = (-dG/de, +dG/de, 0 ...)
            for c in range(k):
                gG = 0.0
                if c < 3:
                    gG = -dG[m, c]
                elif c < 6:
                    gG = dG[m, c - 3]
                g[m, j, c] = Tv[j] * gG + G[m] * Tg[j, c]
    return v, g



@jit
def _w(Xd, j, n, ghost):
    """``xdot_{j+1} - xdot_j``; the last edge's neighbour's with a ghost end (:func:`rodsim.rod.energy.rate_differences`)."""
    if ghost and j == n - 1 and n > 1:
        j = n - 2
    return (Xd[j + 1, 0] - Xd[j, 0], Xd[j + 1, 1] - Xd[j, 1], Xd[j + 1, 2] - Xd[j, 2])


@jit
def spin(e0, tbar, dX, Xd, ghost):
    """``psi_dot`` (N-1,) at displacement ``dX`` and node rates ``Xd`` (N, 3); ``ghost``: a ghost end."""
    n = e0.shape[0]
    out = np.empty(n)
    for j in range(n):
        G = _G(row(tbar, j), _edge(e0, dX, j))
        w = _w(Xd, j, n, ghost)
        out[j] = G[0] * w[0] + G[1] * w[1] + G[2] * w[2]
    return out


@jit
def _spin_row(g, j, s, Gv, dpsi, out, oj):
    """One jet row ``g[j]`` (10 columns, ``s`` its spin column) into ``out[oj]`` (16 columns)."""
    for c in range(10):
        out[oj, c] = g[j, c]
    for m in range(3):
        out[oj, m] -= s * dpsi[m]
        out[oj, 3 + m] += s * dpsi[m]
        out[oj, 10 + m] = -s * Gv[m]
        out[oj, 13 + m] = s * Gv[m]


@jit
def spin_jets(e0, tbar, dX, Xd, Tg, Sg, ghost):
    """``(Tg16, Sg16)``: the twist drag's gradient ``Tg`` (N-1, 10) and its vector's ``Sg`` (3, N-1, 10) over
    ``x_j, x_{j+1}, s_j, Omega`` taken to ``x_j, x_{j+1}, thetadot_j, Omega, xdot_j, xdot_{j+1}`` through
    ``s_j = thetadot_j + psi_dot_j`` (``dG/de`` by complex step, as :func:`force_jets`)."""
    n = e0.shape[0]
    T16 = np.zeros((n, 16))
    S16 = np.zeros((3, n, 16))
    dG = np.empty((3, 3))
    dpsi = np.empty(3)
    for j in range(n):
        G = _G_and_derivative(tbar, e0, dX, j, dG)
        w = _w(Xd, j, n, ghost)
        for i in range(3):
            dpsi[i] = dG[0, i] * w[0] + dG[1, i] * w[1] + dG[2, i] * w[2]
        _spin_row(Tg, j, Tg[j, 6], G, dpsi, T16, j)
        for m in range(3):
            _spin_row(Sg[m], j, Sg[m, j, 6], G, dpsi, S16[m], j)
    return T16, S16
