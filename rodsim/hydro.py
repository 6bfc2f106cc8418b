"""Hydrodynamic load: resistive-force theory on the current shape, and the head.

Per edge ``j`` (midpoint rule, second order in the node spacing), with the
current chord tangent ``t_j``, length ``|e_j|`` and midpoint lab velocity
``V = (xdot_j + xdot_{j+1})/2 + omega e_z x x_mid + U e_z``:

* force (eq. RFT with ``zeta_par = rho zeta_perp``)
  ``F_j = -zeta_perp |e_j| [V - (1 - rho)(t_j . V) t_j]``, shared equally
  by the two nodes;
* viscous torque about the tangent ``N_j = -zeta_r |e_j| (omega t_j . e_z +
  thetadot_j) t_j``. ``thetadot_j`` is the spin of the material frame
  relative to the edge's reference director; the director's own spin under
  shape change is left out, which alters the transient only (it vanishes in
  the steady state, where all rates are zero).

The head is a sphere of radius ``a`` on the axis: force ``-6 pi mu a U e_z``
and torque ``-8 pi mu a^3 omega_head e_z``.
"""

from __future__ import annotations

import math

import numpy as np

from .rod import jet as J

__all__ = ["lighthill_coefficients", "edge_loads", "head_force", "head_torque", "N_LOCAL"]

N_LOCAL = 15  # x_j(3) x_{j+1}(3) xdot_j(3) xdot_{j+1}(3) thetadot_j U omega


def lighthill_coefficients(mu, Lam, r):
    """``(zeta_perp, zeta_par, rho)`` of eqs. Lighthill_resistive_coefficients and _ratio."""
    lg = np.log(0.18 * np.asarray(Lam) / np.asarray(r))
    zperp = 4.0 * math.pi * mu / (lg + 0.5)
    zpar = 2.0 * math.pi * mu / lg
    return zperp, zpar, zpar / zperp


def edge_loads(x0, x1, v0, v1, thdot, U, omega, zeta_perp, rho, zeta_r):
    """Loads of each edge (tuples of components; arrays or Jets).

    Returns
    -------
    F : 3-tuple, RFT force on the edge.
    T : twisting torque about the tangent (acts on ``theta_j``).
    Fz, Tz : the edge's contribution to the swimmer's z force and z torque
        (torque about the origin: ``(x_mid x F)_z + T t_z``).
    """
    e = J.vsub(x1, x0)
    le = J.sqrt(J.dot(e, e))
    inv = 1.0 / le
    t = tuple(e[m] * inv for m in range(3))
    xm = tuple(0.5 * (x0[m] + x1[m]) for m in range(3))
    V = (
        0.5 * (v0[0] + v1[0]) - omega * xm[1],
        0.5 * (v0[1] + v1[1]) + omega * xm[0],
        0.5 * (v0[2] + v1[2]) + U,
    )
    tV = J.dot(t, V)
    c = (-zeta_perp) * le
    k = (1.0 - rho) * tV
    F = tuple(c * (V[m] - k * t[m]) for m in range(3))
    T = ((-zeta_r) * le) * (omega * t[2] + thdot)
    Tz = xm[0] * F[1] - xm[1] * F[0] + T * t[2]
    return F, T, F[2], Tz


def seed_edges(X, Xdot, thdot, U, omega):
    """Local variables of every edge as first-order Jets (``N_LOCAL`` each)."""
    n = X.shape[0] - 1
    vals = np.concatenate(
        [X[:-1], X[1:], Xdot[:-1], Xdot[1:], thdot[:, None], np.full((n, 1), U), np.full((n, 1), omega)], axis=1
    )
    v = J.seed(vals, N_LOCAL, False)
    return (v[0], v[1], v[2]), (v[3], v[4], v[5]), (v[6], v[7], v[8]), (v[9], v[10], v[11]), v[12], v[13], v[14]


def head_force(U, a):
    """Head drag along z, ``-6 pi mu a U`` (in units where ``mu = 1``)."""
    return -6.0 * math.pi * a * U


def head_torque(omega_head, a):
    """Head drag torque about z, ``-8 pi mu a^3 omega_head`` (``mu = 1``)."""
    return -8.0 * math.pi * a**3 * omega_head
