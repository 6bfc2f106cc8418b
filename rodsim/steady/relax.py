"""The scales of the relaxation to a steady state, known before any solve: the filament's slowest relaxation
time (the clock of every steady-state test) and its linear response at the rigid helix (the size of the
deformation, and so its round-off).

A clamped-free beam of bending stiffness ``EI`` in a fluid of perpendicular
drag ``zeta_perp`` relaxes its first bending mode in
``T_relax = zeta_perp L^4 / ((1.8751)^4 EI)``, ``1.8751`` being the first root
of ``1 + cos k cosh k = 0``. Time stepping runs for multiples of it, the
shape rate is measured in units of it, and the torque continuation's short IDA
runs are as long as a few dozen of it.

The linear response (:func:`linear_response_size`, one Newton step from the rigid helix) caps IDA's
absolute tolerance (:func:`rodsim.steady.ida.deformation_atol`) and gives the deformation's relative
round-off (:func:`shape_roundoff`), above which nothing is computed (:data:`rodsim.steady.levels.ROUNDOFF_LIMIT`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["T_RELAX_FACTOR", "relaxation_time", "linear_response_size", "shape_roundoff"]

T_RELAX_FACTOR = 1.8751040687119611**4  # (first clamped-free beam eigenvalue)^4 = 12.362


def relaxation_time(dae) -> float:
    """``T_relax`` of :class:`rodsim.swimmer.SwimmerDAE` ``dae`` (non-dimensional: ``L = 1``)."""
    return dae.zperp / (dae.EI * T_RELAX_FACTOR)


def linear_response_size(dae, y_rigid) -> float:
    """``max|q_lin|``: the shape part of one Newton step on ``F(y, 0) = 0`` from the rigid helix (scaled units).

    The linear response to the drive, within ``O(P)`` relative of the steady
    deformation (2% at the presets); NaN where the Jacobian is singular.
    """
    from scipy.sparse.linalg import splu

    # a DAE's set-up does not change: the same y_rigid gives the same number, asked twice per run (the
    # base level's round-off and IDA's atol); the DAE keeps the last one (declared in its set-up)
    key = np.asarray(y_rigid, dtype=float).tobytes()
    memo = dae._linear_response_memo
    if memo is not None and memo[0] == key:
        return memo[1]
    zero = np.zeros(dae.n)
    try:
        Jy, _ = dae.jacobian_data(y_rigid, zero)
        d = splu(dae.matrix(Jy).tocsc()).solve(-dae.residual(y_rigid, zero))
    except (RuntimeError, ValueError):
        q = math.nan
    else:
        q = float(np.max(np.abs(d[dae.pos_idx])))
    dae._linear_response_memo = (key, q)
    return q


def shape_roundoff(dae, y_rigid) -> float:
    """Relative round-off of the steady deformation: ``eps_mach / (P h max|q_lin|)``.

    The unknowns carry the shape in units of ``P L`` on top of the rigid helix,
    and the curvatures difference them over ``h``: a deformation of relative size
    ``P max|q|`` is resolved to about this fraction (the stalled Newton updates
    sit at 1-7 ``eps_mach / P``, :mod:`rodsim.steady.newton`). Measured
    (docs/stiff_limit.md): the shape's error is about ``0.03`` times this and
    ``delta_U``'s grows faster, 0.3% at 0.012 and 13% at 0.12 (abf).
    Infinite when the linear response is zero, NaN when it is not defined.
    """
    q = linear_response_size(dae, y_rigid)
    if not math.isfinite(q):
        return math.nan
    if q == 0.0:
        return math.inf
    return float(np.finfo(float).eps / (dae.eps * dae.h * q))
