"""The inextensible limit ``EA -> infinity`` of a steady state, and the steady equations' own residual.

The theory's filament is inextensible; the discrete rod carries a stretching energy with a
finite ``EA`` (``Swimmer.EA``). With the stretching force scaled by ``k`` the steady equations
are ``F(y; k) = F_o(y) + k F_s(y) = 0`` (``F_s``: the stretching part of the elastic force, in
the free nodes' rows). Their solution is a smooth function of ``sigma = 1/k``::

    q(sigma) = q_inf + a sigma + b sigma^2 + ...                                    (1)

(a penalty formulation of the length constraint; measured on abf, Salmonella and the rotation
mode: ``q(1/k) - q_inf`` falls exactly as ``1/k`` from ``k = 1`` to ``1e6``, the ``sigma^2``
term below ``1e-9`` of ``q``; ``docs/stiff_limit.md``). The limit is taken from the physical
steady state ``y`` (``k = 1``) by its tangent::

    y_inf = y - dy/dsigma = y - J^{-1} F_s(y)                                         (2)

(``J = dF/dy``, at ``k = 1``: ``J dy/dk = -F_s``, ``dy/dsigma = -dy/dk``), one linear solve
with the Jacobian the Newton polish already uses, exact to the ``b`` term of (1).
:func:`tangent_error` measures that term: one Newton solve at ``k = K`` from the tangent's
prediction gives ``q(1/K) - [q(1) - (1 - 1/K) q'(1)] = b (1 - 1/K)^2``.

Raising ``EA`` itself (Newton at ``k = 10 .. 1e6`` from ``y``) gives the same limit (measured:
the ``k = 1e6`` state equals (2) to 1e-10 of ``delta z(L)``; Newton converges in 3-6
iterations at every ``k``), but each ``k`` is a nonlinear solve and the stretching rows'
condition grows as ``k``; (2) needs neither.

:func:`newton_correction` is the steady equations' own remaining error: one Newton update
from the polished state (the error budget's ``time_tolerance`` term: the state's distance from
the root it was solved to).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..rod import energy as rod_energy
from ..status import message
from .krylov import LOCAL_BOUND, jacobian_solver, local_bound_solver  # noqa: F401 - the linear solves at the steady state

__all__ = ["stretch_force", "jacobian_solver", "local_bound_solver", "tangent_limit", "tangent_error",
           "newton_correction", "CHECK_FACTOR", "LOCAL_BOUND"]

#: :func:`tangent_error` solves the steady state at this multiple of ``EA``
CHECK_FACTOR = 10.0


def stretch_force(dae, y) -> np.ndarray:
    """``F_s(y)``: the stretching part of the steady residual, ``-dE_stretch/dx`` in the free nodes' rows (n,)."""
    st = dae.unpack(y)
    N = dae.N
    g = rod_energy.gradient(dae.ref, st.dX, st.th)
    g -= rod_energy.gradient(dataclasses.replace(dae.ref, EA=0.0), st.dX, st.th)
    out = np.zeros(dae.n)
    out[dae.pos_idx] = -g[: 3 * N].reshape(N, 3)[2:]
    return out


def tangent_limit(dae, y, solver) -> np.ndarray:
    """The inextensible limit (2) of the steady state ``y`` (scaled unknowns of ``dae``)."""
    return y - solver(stretch_force(dae, y))


def newton_correction(dae, y, solver) -> np.ndarray:
    """One Newton update ``-J^{-1} F(y, 0)`` from ``y``: the distance of ``y`` from the root."""
    return -solver(dae.residual(y, np.zeros_like(y)))


def tangent_error(swimmer, numerics, dae, y, y_inf, quantities, newton_tol: float = 1e-12):
    """The ``b`` term of (1) per quantity: ``(errors, message)``; ``errors`` is ``None`` when the check failed.

    ``quantities(dae, y) -> dict`` of floats (SI). Newton at ``k = CHECK_FACTOR`` from the
    linear prediction ``y + (1 - 1/k)(y_inf - y)`` (one or two updates); the error of the
    tangent is ``|q(1/k) - q_pred| / (1 - 1/k)^2``.
    """
    from ..swimmer import SwimmerDAE
    from .newton import newton_steady, succeeded

    k = CHECK_FACTOR
    sw_k = dataclasses.replace(swimmer, stretching_stiffness=k * swimmer.EA)
    dae_k = SwimmerDAE(sw_k, dataclasses.replace(numerics, nodes=dae.N))
    c = 1.0 - 1.0 / k
    y_pred = y + c * (y_inf - y)
    nr = newton_steady(dae_k, y_pred, tol=newton_tol)
    if not succeeded(nr):
        return None, message("stretching_check_failed", factor=k, newton=nr.message)
    q1, qi, qk = quantities(dae, y), quantities(dae, y_inf), quantities(dae_k, nr.y)
    out = {}
    for name, v1 in q1.items():
        pred = np.asarray(v1) + c * (np.asarray(qi[name]) - np.asarray(v1))
        out[name] = float(np.max(np.abs(np.asarray(qk[name]) - pred))) / c**2
    return out, message("stretching_checked", factor=k, newton=nr.message)
