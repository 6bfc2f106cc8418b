"""Resistive-force theory (eq. RFT) with Lighthill's coefficients, on the current shape.

The filament moves with its co-moving shape rates (``xdot_i``, ``thetadot_j``)
on top of a rigid motion of the body frame: the velocity ``V`` of the body
origin and the angular velocity ``Omega`` (3-vectors, body frame; the axial
model is ``V = U e_z``, ``Omega = omega e_z``). Per node ``i`` (lumped:
trapezoidal rule, second order in the node spacing), with the current node
tangent ``t_i`` (normalised sum of the adjacent chord tangents; the single
chord at an end), Voronoi length ``l_i`` (half the adjacent current chord
lengths) and lab velocity ``V_i = xdot_i + V + Omega x x_i``:

* force (eq. RFT with ``zeta_par = rho zeta_perp``)
  ``F_i = -zeta_perp l_i [V_i - (1 - rho)(t_i . V_i) t_i]``;

per edge ``j``:

* viscous torque about the tangent ``N_j = -zeta_r |e_j| (Omega . t_j +
  s_j) t_j`` with ``s_j`` the spin of the material frame beyond the body's
  (the argument ``thd``). The DAE passes (:meth:`rodsim.swimmer.SwimmerDAE.unpack`)

  ``s_j = thetadot_j + psi_dot_j``,  ``psi_dot_j = G_j . (xdot_{j+1} - xdot_j)``   (eq. psi_dot)

  ``thetadot_j`` the spin relative to the edge's reference director and
  ``psi_dot_j`` that director's own spin under shape change
  (:func:`rodsim.rod.energy.reference_spin`; ``G_j``
  :func:`rodsim.rod.energy.couple_gradient`, from the reference tangent
  ``tbar_j`` of the DAE's current reference, :mod:`rodsim.rod.gauge`). So the
  torque's power ``N_j . t_j s_j`` is the work rate of the generalised forces
  it puts on ``theta_j`` and, through ``G_j``, on the edge's nodes: the twist
  drag is symmetric and dissipative, and the DAE the same in every gauge of
  the frames (``tests/test_spin.py``). One exception: with the centred free
  end the last node is a drag-free ghost, algebraic, whose rate must not
  enter the residual, so the last (half) edge takes its neighbour's rate
  difference (:func:`rodsim.rod.energy.rate_differences`: the ghost's rate
  extrapolated, ``O(h^2)``); there symmetry and gauge invariance hold to that
  order (held helix, 98 nodes, 88 deg from rest: rightmost ``Re lambda``
  5.2528 rest gauge against 5.2627 re-based at 1.1 P_c). (Before, ``psi_dot`` was left out:
  exact in the steady state and for frames transported in time, but the
  dynamics depended on the frames; the held rotating helix's growth rate at
  1.1 P_c was 2.606 1/s in the rest gauge against 5.263 re-based,
  docs/attractor.md 2.8.)

The filament's totals are the force ``sum F_i`` and the torque about the body
origin ``sum x_i x F_i + sum N_j t_j``.

Lumping the drag on the nodes (rather than on edge midpoints) matters: with
midpoint velocities ``(xdot_j + xdot_{j+1})/2`` the zigzag mode of the nodes
feels no drag and the DAE loses its index-1 structure.

The head's drag is in :mod:`rodsim.hydro.head`.
"""

from __future__ import annotations

import math

import numpy as np

from .. import kernels
from ..rod import jet as J
from .base import HydroModel

__all__ = [
    "lighthill",
    "RFT",
    "node_loads",
    "edge_twist_loads",
    "loads",
    "N_NODE",
    "N_EDGE",
]

N_NODE = 18  # x_{i-1}(3) x_i(3) x_{i+1}(3) xdot_i(3) V(3) Omega(3)
N_EDGE = 10  # x_j(3) x_{j+1}(3) s_j Omega(3); the DAE's stencil adds xdot_j, xdot_{j+1} (rod.energy.spin_jets)
_N_NODE_SHAPE = 12  # the stencil's own variables; V and Omega columns follow by the chain rule
_N_EDGE_SHAPE = 7


def lighthill(mu: float, Lam: float, r: float) -> tuple[float, float, float]:
    """Lighthill's coefficients ``(zeta_perp, zeta_par, zeta_r)`` (SI, eqs. Lighthill_resistive_coefficients).

    ``zeta_perp = 4 pi mu / (ln(0.18 Lam/r) + 1/2)``, ``zeta_par = 2 pi mu /
    ln(0.18 Lam/r)`` (their ratio ``rho``, eq. Lighthill_resistive_coefficients_ratio),
    and the rotational drag about the tangent ``zeta_r = 4 pi mu r^2``.
    """
    lg = math.log(0.18 * Lam / r)
    return 4.0 * math.pi * mu / (lg + 0.5), 2.0 * math.pi * mu / lg, 4.0 * math.pi * mu * r**2


def node_loads(xm, xc, xp, v, V, Omega, wt_m, wt_p, wl_m, wl_p, zeta_perp, rho):
    """RFT force on each node (tuples of components; arrays or Jets).

    ``v`` is the co-moving rate ``xdot_i``, ``V``, ``Omega`` the rigid motion
    (3-tuples of scalars, arrays or Jets). ``wt_m``, ``wt_p`` (0 or 1) switch
    the previous / next chord on in the node tangent, ``wl_m``, ``wl_p`` in its
    Voronoi length (an end node uses its single chord; a node carrying no drag
    has zero length).

    Returns
    -------
    F : 3-tuple, force on the node.
    Tq : 3-tuple, its torque about the body origin ``x_i x F_i``.
    """
    em = J.vsub(xc, xm)
    ep = J.vsub(xp, xc)
    lm = J.sqrt(J.dot(em, em))
    lp = J.sqrt(J.dot(ep, ep))
    im, ip = wt_m / lm, wt_p / lp
    tt = tuple(em[m] * im + ep[m] * ip for m in range(3))
    it = 1.0 / J.sqrt(J.dot(tt, tt))
    t = tuple(tt[m] * it for m in range(3))
    ell = 0.5 * (lm * wl_m + lp * wl_p)
    Ox, Oy, Oz = Omega
    Vl = (v[0] + V[0] + (Oy * xc[2] - Oz * xc[1]),
          v[1] + V[1] + (Oz * xc[0] - Ox * xc[2]),
          v[2] + V[2] + (Ox * xc[1] - Oy * xc[0]))
    k = (1.0 - rho) * J.dot(t, Vl)
    c = (-zeta_perp) * ell
    F = tuple(c * (Vl[m] - k * t[m]) for m in range(3))
    Tq = (xc[1] * F[2] - xc[2] * F[1], xc[2] * F[0] - xc[0] * F[2], xc[0] * F[1] - xc[1] * F[0])
    return F, Tq


def edge_twist_loads(x0, x1, thdot, Omega, zeta_r, mask=1.0):
    """Viscous torque ``T_j`` about each edge tangent, and its vector ``T_j t_j`` (3-tuple).

    ``Omega`` (3-tuple) is the body's angular velocity, spinning the edge at
    ``Omega . t_j`` on top of ``thdot`` (the spin rate ``s_j``, eq. psi_dot); ``mask`` (0 to 1 per edge) scales the
    drag of an edge (0: off).
    """
    e = J.vsub(x1, x0)
    le = J.sqrt(J.dot(e, e))
    t = (e[0] / le, e[1] / le, e[2] / le)
    spin = Omega[0] * t[0] + Omega[1] * t[1] + Omega[2] * t[2]
    T = ((-zeta_r) * mask * le) * (spin + thdot)
    return T, (T * t[0], T * t[1], T * t[2])


def node_neighbours(X):
    """``(X_prev, X_next)``; an end node's missing neighbour is its mirror image (given zero weight)."""
    Xm = np.empty_like(X)
    Xp = np.empty_like(X)
    Xm[1:] = X[:-1]
    Xm[0] = 2 * X[0] - X[1]
    Xp[:-1] = X[1:]
    Xp[-1] = 2 * X[-1] - X[-2]
    return Xm, Xp


def end_weights(n_nodes):
    """Weights of a plain rod: every node drags, the ends on their single chord."""
    wm, wp = np.ones(n_nodes), np.ones(n_nodes)
    wm[0], wp[-1] = 0.0, 0.0
    return wm, wp, wm, wp, np.ones(n_nodes - 1)


def _c(a):
    return (a[:, 0], a[:, 1], a[:, 2])


def loads(X, Xd, thd, V, Omega, zeta_perp, rho, zeta_r, weights=None):
    """All loads as arrays, for the rigid motion ``V``, ``Omega`` (3-vectors) of the body frame.

    ``weights``: ``(wt_m, wt_p, wl_m, wl_p, edge_mask)`` (default :func:`end_weights`).

    Returns
    -------
    F : (N, 3) node forces.
    T : (N-1,) torques about the edge tangents.
    F_total : (3,) the filament's total force.
    T_total : (3,) its total torque about the body origin, ``sum x_i x F_i + sum T_j t_j``.
    """
    wt_m, wt_p, wl_m, wl_p, emask = end_weights(len(X)) if weights is None else weights
    V = tuple(float(c) for c in V)
    Om = tuple(float(c) for c in Omega)
    Xm, Xp = node_neighbours(X)
    F, Tq = node_loads(_c(Xm), _c(X), _c(Xp), _c(Xd), V, Om, wt_m, wt_p, wl_m, wl_p, zeta_perp, rho)
    T, Tt = edge_twist_loads(_c(X[:-1]), _c(X[1:]), thd, Om, zeta_r, emask)
    Ft = np.array([np.sum(F[m]) for m in range(3)])
    Tt = np.array([np.sum(Tq[m]) + np.sum(Tt[m]) for m in range(3)])
    return np.stack(F, axis=1), T, Ft, Tt


def seed_nodes(X, Xd):
    """The shape variables of every node's drag stencil as first-order Jets (12 each: x_{i-1}, x_i, x_{i+1}, xdot_i)."""
    Xm, Xp = node_neighbours(X)
    vals = np.concatenate([Xm, X, Xp, Xd], axis=1)
    v = J.seed(vals, _N_NODE_SHAPE, False)
    return (v[0], v[1], v[2]), (v[3], v[4], v[5]), (v[6], v[7], v[8]), (v[9], v[10], v[11])


def seed_edges(X, thd):
    """The shape variables of every edge's twist-drag stencil as first-order Jets (7 each: x_j, x_{j+1}, s_j)."""
    vals = np.concatenate([X[:-1], X[1:], thd[:, None]], axis=1)
    v = J.seed(vals, _N_EDGE_SHAPE, False)
    return (v[0], v[1], v[2]), (v[3], v[4], v[5]), v[6]


def _with_rigid_columns_node(jt, X):
    """Append the ``V``, ``Omega`` columns to a node jet over its 12 shape variables.

    The loads depend on ``V`` and ``Omega`` only through the lab velocity
    ``xdot_i + V + Omega x x_i``, so ``d/dV = d/dxdot_i`` and
    ``d/dOmega_k = d/dxdot_i . (e_k x x_i)`` (exact, no extra jet columns).
    """
    g = jt.g
    gv = g[:, 9:12]
    x0, x1, x2 = X[:, 0], X[:, 1], X[:, 2]
    gO = np.stack([gv[:, 2] * x1 - gv[:, 1] * x2, gv[:, 0] * x2 - gv[:, 2] * x0, gv[:, 1] * x0 - gv[:, 0] * x1],
                  axis=1)
    return J.Jet(jt.v, np.concatenate([g, gv, gO], axis=1))


def _with_rigid_columns_edge(jt, t):
    """Append the ``Omega`` columns to an edge jet over its 7 shape variables (``d/dOmega_k = t_k d/ds_j``)."""
    g = jt.g
    return J.Jet(jt.v, np.concatenate([g, g[:, 6:7] * t], axis=1))


class RFT(HydroModel):
    """Lighthill RFT on the nodes (non-dimensional ``zeta_perp``, ``rho``, ``zeta_r``): a local model.

    ``weights = (wt_m, wt_p, wl_m, wl_p, edge_mask)`` as in :func:`node_loads`
    and :func:`edge_twist_loads` (default :func:`end_weights`). The head (radius
    ``head_radius``, turning at its own rate when ``motor``, its motor's torque
    ``motor_torque``) does not interact with the filament: its Stokes drag is
    :mod:`rodsim.hydro.head`'s, added by the balances. Every capability and
    operator is :class:`~rodsim.hydro.base.HydroModel`'s default (sparse, exact jets).
    """

    def __init__(self, zeta_perp: float, rho: float, zeta_r: float, weights=None, *, head_radius: float = 0.0,
                 motor: bool = False, motor_torque: float = 0.0):
        self.zeta_perp, self.rho, self.zeta_r = zeta_perp, rho, zeta_r
        self.weights = weights
        self.a = float(head_radius)
        self.motor = bool(motor) and self.a > 0.0
        self.motor_torque = float(motor_torque)

    @classmethod
    def build(cls, swimmer, scales, local: "RFT") -> "RFT":
        """The model of ``swimmer`` on the DAE's nodes: ``local`` itself (the DAE's RFT)."""
        return local

    def _weights(self, n):
        return end_weights(n) if self.weights is None else self.weights

    def loads(self, X, Xd, thd, V, Omega):
        if kernels.compiled():
            from ..kernels import drag as K

            F, Tq, T, Tt = K.loads(*_real(X, Xd, thd, V, Omega), *self._weights(len(X)), self.zeta_perp, self.rho,
                                   self.zeta_r)
            # the totals as loads() forms them (NumPy's pairwise sums, component by component)
            Ft = np.array([np.sum(F[m]) for m in range(3)])
            Ttot = np.array([np.sum(Tq[m]) + np.sum(Tt[m]) for m in range(3)])
            return np.ascontiguousarray(F.T), T, Ft, Ttot
        return loads(X, Xd, thd, V, Omega, self.zeta_perp, self.rho, self.zeta_r, self.weights)

    def jets(self, X, Xd, thd, V, Omega):
        if kernels.compiled():
            return self._compiled_jets(X, Xd, thd, V, Omega)
        wt_m, wt_p, wl_m, wl_p, emask = self._weights(len(X))
        V = tuple(float(c) for c in V)
        Om = tuple(float(c) for c in Omega)
        xm, xc, xp, v = seed_nodes(X, Xd)
        F, Tq = node_loads(xm, xc, xp, v, V, Om, wt_m, wt_p, wl_m, wl_p, self.zeta_perp, self.rho)
        node = (tuple(_with_rigid_columns_node(f, X) for f in F), tuple(_with_rigid_columns_node(f, X) for f in Tq))
        x0, x1, td = seed_edges(X, thd)
        T, Tt = edge_twist_loads(x0, x1, td, Om, self.zeta_r, emask)
        e = np.diff(X, axis=0)
        t = e / np.linalg.norm(e, axis=1, keepdims=True)
        edge = (_with_rigid_columns_edge(T, t), tuple(_with_rigid_columns_edge(f, t) for f in Tt))
        return node, edge

    def _compiled_jets(self, X, Xd, thd, V, Omega):
        """:meth:`jets` by :mod:`rodsim.kernels.drag` (same jets, to round-off)."""
        from ..kernels import drag as K

        wt_m, wt_p, wl_m, wl_p, emask = self._weights(len(X))
        X, Xd, thd, V, Om = _real(X, Xd, thd, V, Omega)
        Fv, Fg, Qv, Qg = K.node_jets(X, Xd, V, Om, wt_m, wt_p, wl_m, wl_p, self.zeta_perp, self.rho)
        Tv, Tg, Sv, Sg = K.edge_jets(X, thd, Om, self.zeta_r, emask)
        node = (tuple(J.Jet(Fv[:, m], Fg[m]) for m in range(3)), tuple(J.Jet(Qv[:, m], Qg[m]) for m in range(3)))
        edge = (J.Jet(Tv, Tg), tuple(J.Jet(Sv[:, m], Sg[m]) for m in range(3)))
        return node, edge


def _real(X, Xd, thd, V, Omega):
    """The kernels' arguments: contiguous float arrays."""
    f = np.ascontiguousarray
    return (f(X, dtype=float), f(Xd, dtype=float), f(thd, dtype=float), f(np.asarray(V, dtype=float).ravel()),
            f(np.asarray(Omega, dtype=float).ravel()))
