"""Newton's method on the steady equations ``F(y, 0) = 0`` of the swimmer's DAE."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse.linalg import splu

from .. import deadline as _deadline
from ..hydro.base import OPERATOR
from ..status import NOT_STEADY, STEADY, message

__all__ = ["NewtonResult", "succeeded", "newton_steady", "newton_krylov", "NEWTON", "STALL_TOL", "REFRESH_RATIO", "LINEAR_RTOL"]

STALL_TOL = 1e-6  # a stalled update below this (scaled unknowns) is round-off ...
STALL_ROUNDOFF = 100.0  # ... and below this many eps_mach / P (issue 17)
_EPS = float(np.finfo(float).eps)
REUSE_CONTRACTION = 0.25  # keep the Jacobian's LU while each update is at most this fraction of the previous one
#: Newton-Krylov (nonlocal drag): the exact Jacobian is re-formed when an update shrinks by less than this
REFRESH_RATIO = 0.05
#: Newton-Krylov, first phase (frozen mobility): at most this many iterations, to this relative update
LAGGED_ITER = 12
LAGGED_TOL = 1e-8
#: Newton-Krylov's first phase is damped (its residuals are cheap): at most this many halvings of an update
DAMPING_HALVINGS = 4
#: Newton-Krylov: relative (preconditioned) residual of each linear solve; the updates then shrink by this
#: factor at least. Below ~1e-7 the stretching stiffness's round-off, projected on the soft modes, is the
#: floor of the preconditioned residual (measured at 194 nodes: 1.6e-7): tighter solves stall there
LINEAR_RTOL = 1e-6


def succeeded(nr) -> bool:
    """A Newton outcome (``converged``, ``y``) that converged to a finite state: the only one a caller takes."""
    return bool(nr.converged and np.all(np.isfinite(nr.y)))


@dataclass(frozen=True)
class NewtonResult:
    """Outcome of :func:`newton_steady`.

    ``y``: last iterate (scaled unknowns); ``converged``; ``iterations``
    (updates); ``residual_norm`` (max norm of ``F(y, 0)``); ``message``;
    ``factorizations`` (Jacobians evaluated and factorised).
    """

    y: np.ndarray
    converged: bool
    iterations: int
    residual_norm: float
    message: str
    factorizations: int = 0
    operator: object = None  # nonlocal models: the last exact Jacobian operator (reused by the stability check)

    @property
    def success(self) -> bool:
        """Converged to a finite state (:func:`succeeded`)."""
        return succeeded(self)

    @property
    def status(self) -> str:
        """:data:`rodsim.status.STEADY` when converged, else :data:`rodsim.status.NOT_STEADY`."""
        return STEADY if self.converged else NOT_STEADY


def newton_steady(dae, y0: np.ndarray, tol: float = 1e-12, max_iter: int = 30, reuse: bool = True) -> NewtonResult:
    """Solve ``F(y, 0) = 0`` by Newton's method from ``y0``.

    Converged when the update is below ``tol`` in the max norm of the scaled
    unknowns (shape in units of ``P L``), or (a very stiff rod, ``P -> 0``,
    whose scaled unknowns carry round-off) when the update stalls below
    :data:`STALL_TOL` with a fresh Jacobian.

    ``reuse``: keep the LU factors of the Jacobian while each update shrinks by
    at least :data:`REUSE_CONTRACTION` (a chord step costs one residual, about a
    fiftieth of a Jacobian and its factorisation); a slower step refreshes them.
    The root, and the tolerance it is found to, are those of plain Newton.

    The linear algebra follows the model's Jacobian (``dae.hydro.jacobian``): the sparse
    Jacobian's LU here, or the solver :data:`NEWTON` names for another kind (an operator:
    Newton-Krylov, :func:`newton_krylov`, where ``reuse`` has no effect: its own chord rule applies).
    """
    solver = NEWTON.get(dae.hydro.jacobian)
    if solver is not None:
        return solver(dae, y0, tol=tol, max_iter=max_iter)
    y = np.array(y0, dtype=float)
    zero = np.zeros_like(y)
    step = prev = math.inf
    r = dae.residual(y, zero)
    lu, fresh, nfact, k = None, True, 0, 0
    while k < max_iter:  # k counts accepted updates; a rejected chord step only refreshes the Jacobian
        _deadline.check("during Newton's iterations")
        if lu is None or not reuse:
            Jy, _ = dae.jacobian_data(y, zero)
            try:
                lu = splu(dae.matrix(Jy).tocsc())
            except RuntimeError as e:  # singular factor
                return NewtonResult(y, False, k + 1, float(np.max(np.abs(r))), message("newton_singular", error=e),
                                    nfact)
            fresh, nfact = True, nfact + 1
        else:
            fresh = False
        d = lu.solve(-r)
        if not np.isfinite(d).all():
            if not fresh:  # a stale Jacobian's step: refresh it and try again from the same y
                lu, step = None, math.inf
                continue
            return NewtonResult(y, False, k + 1, math.inf, message("newton_not_finite"), nfact)
        d_norm = float(np.max(np.abs(d)))
        if not fresh and d_norm > REUSE_CONTRACTION * step:
            lu = None  # the chord step does not contract: drop it, refresh the Jacobian at the same y
            continue
        try:
            r_new = dae.residual(y + d, zero)
        except ValueError as e:  # the update left the state's chart (free motion: the orientation, e_z > 0)
            if not fresh:  # a stale Jacobian's step: refresh it and try again from the same y
                lu, step = None, math.inf
                continue
            return NewtonResult(y, False, k + 1, float(np.max(np.abs(r))), message("newton_left_chart", error=e),
                                nfact)
        k += 1
        y, r = y + d, r_new
        prev, step = step, d_norm
        scale = max(1.0, float(np.max(np.abs(y))))
        if step <= tol * scale:
            return NewtonResult(y, True, k, float(np.max(np.abs(r))), message("newton_converged", k=k), nfact)
        # a very stiff rod (P -> 0) has a round-off floor in the scaled unknowns: accept a stalled update
        # once it is that small. Measured, the last updates settle at 1-7 eps_mach/P whatever the resolution
        # (P = 1e-6 .. 1e4, 51-401 nodes); STALL_TOL alone (absolute, against a scale set by omega ~ 1)
        # accepted an update of 3e-9 on a deformation of 1.7e-6 (rotation, P = 1e4), a state 1.4% off
        if (fresh and k >= 3 and step >= 0.5 * prev
                and step <= min(STALL_TOL * scale, STALL_ROUNDOFF * _EPS / dae.eps)):
            return NewtonResult(
                y, True, k, float(np.max(np.abs(r))),
                message("newton_roundoff", k=k, step=step), nfact,
            )
    return NewtonResult(y, False, max_iter, float(np.max(np.abs(r))),
                        message("newton_no_convergence", max_iter=max_iter, step=step), nfact)


def newton_krylov(dae, y0: np.ndarray, tol: float = 1e-12, max_iter: int = 30, stats=None,
                  lagged_only: bool = False) -> NewtonResult:
    """:func:`newton_steady` for a nonlocal hydrodynamic model (issue 13): Newton-Krylov.

    Each update solves ``J d = -F(y, 0)`` by GMRES (:func:`rodsim.steady.krylov.solve`,
    relative residual :data:`LINEAR_RTOL`) with the exact Jacobian operator
    (:meth:`rodsim.swimmer.SwimmerDAE.jacobian_operator`) and the local Jacobian's banded LU
    as preconditioner. Two phases:

    1. (a model with ``lagging``) the mobility frozen at the starting shape
       (:meth:`rodsim.hydro.base.HydroModel.freeze`): its
       residual costs one LU solve and its Jacobian has no ``d(M x)/dX`` term, so this full
       Newton is cheap; it converges the shape to within the mobility's change over the
       (small) remaining correction (at most :data:`LAGGED_ITER` iterations, to
       :data:`LAGGED_TOL`);
    2. the exact model at the current shape, as a chord method: the operator is formed once
       and kept while each update shrinks by :data:`REFRESH_RATIO` or more.

    The converged state is that of the exact residual. Convergence tests as
    :func:`newton_steady`; the result carries the last exact operator (``operator``), which
    the stability check reuses. ``lagged_only``: stop after the first phase (the steady state
    of the frozen mobility: IDA's near-steady test, which the exact Newton then confirms).
    """
    from . import krylov as _krylov

    st = stats if stats is not None else _krylov.SolveStats()
    y = np.array(y0, dtype=float)
    model = dae.hydro
    its = 0
    if model.lagging:
        model.freeze(dae.unpack(y).X)
        try:
            y, k1, out1 = _newton_loop(dae, y, LAGGED_TOL, LAGGED_ITER, st, refresh=0.0, damped=True)
        finally:
            model.freeze(None)
        its += k1
        if lagged_only:
            converged, rnorm, key, fields, _ = out1
            return NewtonResult(y, converged, its, rnorm, message("lagged", newton=message(key, k=its, **fields)))
    # after the lagged phase U, omega already balance the drag (to the mobility's small change)
    y, k2, out = _newton_loop(dae, y, tol, max_iter, st, refresh=REFRESH_RATIO, balance=not model.lagging)
    its += k2
    converged, rnorm, key, fields, op = out
    return NewtonResult(y, converged, its, rnorm, message(key, k=its, **fields), op)


def _balance_kinematics(dae, y, zero):
    """``U``, ``omega`` that balance the drag of the shape in ``y`` (the balances are linear in them)."""
    r = dae.residual(y, zero)
    K = np.empty((2, 2))
    for j, i in enumerate((dae.iU, dae.iW)):
        e = y.copy()
        e[i] += 1.0
        K[:, j] = dae.residual(e, zero)[[dae.iU, dae.iW]] - r[[dae.iU, dae.iW]]
    y = y.copy()
    try:
        y[[dae.iU, dae.iW]] -= np.linalg.solve(K, r[[dae.iU, dae.iW]])
    except np.linalg.LinAlgError:
        pass
    return y


def _newton_loop(dae, y, tol, max_iter, st, refresh, damped=False, balance=True):
    """Newton-Krylov iterations from ``y``: ``(y, iterations, (converged, |r|, message key, its fields, operator))``
    (the message is formed by the caller, with the iterations of every phase as ``k``).

    ``refresh``: re-form the operator when an update shrinks by less than this (0: every iteration);
    ``balance``: first balance ``U``, ``omega`` against the starting shape's drag.
    """
    from . import krylov as _krylov

    zero = np.zeros_like(y)
    # U and omega first balance the drag of the starting shape: a refined level starts from the
    # coarser level's U, omega, which differ by the change of the rigid kinematics (10% between 6
    # and 12 intervals per turn for Salmonella under SBT, enough to throw Newton off)
    if balance:
        y = _balance_kinematics(dae, y, zero)
    r = dae.residual(y, zero)
    step = prev = math.inf
    op = pre = None
    for k in range(1, max_iter + 1):
        _deadline.check("during Newton's iterations")
        if op is None:
            op = dae.jacobian_operator(y, zero)
            pre = _krylov.local_preconditioner(dae, y, zero)
            st.linearizations += 1
            if pre is None:
                return y, k, (False, float(np.max(np.abs(r))), "krylov_singular_local", {}, op)
        sc = _krylov.unknown_scales(dae, y)
        d, _ = _krylov.solve(op.matvec, -r, pre, LINEAR_RTOL, stats=st, scale=sc)
        if not np.isfinite(d).all():
            return y, k, (False, math.inf, "newton_not_finite", {}, op)
        if damped:
            # natural monotonicity (Deuflhard): the next simplified Newton step, P^{-1} r (P ~ J), must shrink
            merit = float(np.linalg.norm(pre(r) / sc))
            lam = 1.0
            for _ in range(DAMPING_HALVINGS):
                r_try = dae.residual(y + lam * d, zero)
                if float(np.linalg.norm(pre(r_try) / sc)) <= (1.0 - 0.25 * lam) * merit:
                    break
                lam *= 0.5
            d = lam * d
        y = y + d
        r = dae.residual(y, zero)
        step = float(np.max(np.abs(d)))
        scale = max(1.0, float(np.max(np.abs(y))))
        if step <= tol * scale:
            return y, k, (True, float(np.max(np.abs(r))), "krylov_converged", {}, op)
        if k >= 3 and step >= 0.5 * prev and step <= STALL_TOL * scale:
            return y, k, (True, float(np.max(np.abs(r))),
                          "krylov_roundoff", {"step": step}, op)
        if step > refresh * prev:
            op = None
        prev = step
    return y, max_iter, (False, float(np.max(np.abs(r))),
                         "krylov_no_convergence", {"max_iter": max_iter, "step": step}, op)


#: Newton for a model whose exact Jacobian is not the sparse one (:attr:`rodsim.hydro.base.HydroModel.jacobian`);
#: a sparse Jacobian is :func:`newton_steady`'s own (its LU)
NEWTON = {OPERATOR: newton_krylov}
