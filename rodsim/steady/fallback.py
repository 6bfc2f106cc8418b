"""A steady state when time stepping fails: Newton with continuation in the drive (issue 17).

:func:`rodsim.solve.run` reaches the steady state by IDA from the rigid helix.
When IDA stops (``solver_failed``), the state diverges, or no steady state is
reached within the budget, :func:`continuation_steady` looks for the steady
state directly, ``F(y, 0) = 0`` of :class:`rodsim.swimmer.SwimmerDAE`, by
Newton's method (:func:`rodsim.steady.newton_steady`):

1. from the rigid helix at the full drive (one Newton solve);
2. failing that, by continuation in the drive (torque ``M``, or rotation rate in
   rotation mode) from ``factor_start`` times the drive, where the response is
   linear and Newton from the rigid helix converges, up to the full drive:
   geometric steps with a secant predictor in physical units
   (:mod:`rodsim.steady.drive`), the step halved when Newton fails and
   lengthened after a success;
3. failing that, Newton from ``y_guess`` (e.g. IDA's last finite state).

The path that succeeded is reported (:data:`rodsim.status.PATH_CONTINUATION` for 1
and 2, :data:`rodsim.status.PATH_IDA_NEWTON` for 3). Nothing here decides stability:
the caller applies the same linear stability check as to an IDA steady state, so a
state found here is reported ``steady`` only when every mode decays.
:func:`continuation` is the engine's call: a level's resolution, the record it keeps,
an exception turned into a failed result.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..status import NOT_STEADY, PATH_CONTINUATION, PATH_IDA_NEWTON, PATH_NONE, STEADY, message
from . import newton as _newton_mod
from .drive import from_phys, predict, rigid_state, scaled, to_phys

__all__ = ["FallbackResult", "continuation_steady", "continuation", "drive_factory"]

FACTOR_START = 1e-3  # first drive factor of the continuation: P 1000 times smaller, a linear response
FIRST_STEPS = 6  # geometric steps planned from FACTOR_START to the full drive
MIN_LOG_STEP = 1e-4  # smallest step in log(drive) before giving up
NEWTON_ITER = 12  # Newton iterations per continuation point (a good predictor needs 2-4)


@dataclass
class FallbackResult:
    """Outcome of :func:`continuation_steady`.

    ``y``: the steady state in the unknowns of ``dae_factory(1.0)`` (``None`` when
    not found); ``path``: ``"continuation"`` (:data:`rodsim.status.PATH_CONTINUATION`: from
    the rigid helix; ``steps == 1`` when Newton converged at the full drive at once),
    ``"ida+newton"`` (:data:`rodsim.status.PATH_IDA_NEWTON`: from ``y_guess``) or ``"none"``;
    ``factors``: the drive factors where Newton converged, in order.
    """

    y: np.ndarray | None
    converged: bool
    path: str
    message: str
    steps: int = 0
    newton_iterations: int = 0
    factors: list = field(default_factory=list)
    wall_time_s: float = 0.0

    @property
    def success(self) -> bool:
        return self.converged

    @property
    def status(self) -> str:
        """:data:`rodsim.status.STEADY` when a steady state was found, else :data:`rodsim.status.NOT_STEADY`."""
        return STEADY if self.converged else NOT_STEADY


def drive_factory(swimmer, numerics):
    """``factor -> SwimmerDAE`` of ``swimmer`` with its drive (torque or rotation rate) times ``factor``."""
    from ..swimmer import SwimmerDAE

    return lambda f: SwimmerDAE(swimmer if f == 1.0 else scaled(swimmer, f), numerics)


def _newton(dae, y0, tol, max_iter):
    # full Newton (a fresh Jacobian each update): NEWTON_ITER is a budget for quadratic convergence.
    # Chord steps, which may contract by as little as REUSE_CONTRACTION per update, need 18 or more
    # updates from the rigid helix and ran out of it (robustness sweep: Salmonella motor, 60 deg, 75 nodes)
    nr = _newton_mod.newton_steady(dae, y0, tol=tol, max_iter=max_iter, reuse=False)
    ok = _newton_mod.succeeded(nr)
    return nr, ok


def continuation_steady(dae_factory, *, y_guess: np.ndarray | None = None, newton_tol: float = 1e-12,
                        factor_start: float = FACTOR_START, max_points: int = 200,
                        deadline: float | None = None) -> FallbackResult:
    """Steady state of ``dae_factory(1.0)`` by Newton with continuation in the drive.

    Parameters
    ----------
    dae_factory : callable ``factor -> SwimmerDAE``, the swimmer with its drive
        scaled by ``factor`` (:func:`drive_factory`); ``factor = 1`` is the case wanted.
    y_guess : optional state in the unknowns of ``dae_factory(1.0)``, tried last.
    newton_tol : Newton's tolerance (scaled unknowns), as ``numerics.newton_tol``.
    factor_start : the drive factor the continuation starts from.
    max_points : Newton solves allowed in the continuation.
    deadline : ``time.perf_counter()`` value after which no new solve starts.
    """
    t0 = time.perf_counter()
    out_of_time = (lambda: False) if deadline is None else (lambda: time.perf_counter() > deadline)
    target = dae_factory(1.0)
    iters = 0
    msgs = []

    def done(y, path, msg, steps, factors):
        return FallbackResult(y, y is not None, path, msg, steps, iters, factors, time.perf_counter() - t0)

    # 1. Newton from the rigid helix at the full drive
    nr, ok = _newton(target, rigid_state(target), newton_tol, NEWTON_ITER)
    iters += nr.iterations
    if ok:
        return done(nr.y, PATH_CONTINUATION, message("continuation_rigid", newton=nr.message), 1, [1.0])
    msgs.append(message("continuation_rigid_failed", newton=nr.message))

    # 2. continuation in log(drive) from factor_start
    hist, factors = [], []
    f_ok = None
    log_step = -math.log(factor_start) / FIRST_STEPS
    f_next = factor_start
    points = 0
    while points < max_points and not out_of_time():
        points += 1
        dae = target if f_next == 1.0 else dae_factory(f_next)
        pr = predict(hist, dae.eps)
        starts = ([from_phys(dae, pr)] if pr is not None else []) + (
            [from_phys(dae, hist[-1])] if hist else [rigid_state(dae)])
        ok = False
        for y0 in starts:
            nr, ok = _newton(dae, y0, newton_tol, NEWTON_ITER)
            iters += nr.iterations
            if ok:
                break
        if ok:
            hist.append(to_phys(dae, nr.y))
            hist = hist[-2:]
            factors.append(f_next)
            f_ok = f_next
            if f_ok == 1.0:
                return done(nr.y, PATH_CONTINUATION, message("continuation_done", start=factor_start,
                                                             found=len(factors), solves=points), points, factors)
            log_step *= 1.5
        else:
            if f_ok is None:  # not even the linear response: nothing to continue from
                msgs.append(message("continuation_no_start", factor=f_next, newton=nr.message))
                break
            log_step *= 0.5
            if log_step < MIN_LOG_STEP:
                msgs.append(message("continuation_lost", min_step=MIN_LOG_STEP, factor=f_ok))
                break
        f_next = 1.0 if f_ok is None else min(1.0, f_ok * math.exp(log_step))
    else:
        why = "out of time" if out_of_time() else f"{max_points} Newton solves used"
        msgs.append(message("continuation_budget", why=why, at=f" at factor {f_ok:.6g}" if f_ok is not None else ""))

    # 3. Newton from the caller's guess (e.g. IDA's last state)
    if y_guess is not None and np.all(np.isfinite(y_guess)) and not out_of_time():
        nr, ok = _newton(target, y_guess, newton_tol, NEWTON_ITER)
        iters += nr.iterations
        if ok:
            return done(nr.y, PATH_IDA_NEWTON, message("continuation_ida", newton=nr.message), 0, [1.0])
        msgs.append(message("continuation_ida", newton=nr.message))
    return done(None, PATH_NONE, "; ".join(msgs), points, factors)


def continuation(dae, newton_tol: float, deadline: float, y_guess=None, **record):
    """:func:`continuation_steady` at ``dae``'s resolution (its swimmer and numerics): ``(result, fallback
    record)``, the record being ``Result.fallback``'s dict with ``record``'s entries; an exception inside
    becomes a failed result (the fallback must not turn a reported failure into a crash)."""
    try:
        fb = continuation_steady(drive_factory(dae.swimmer, dae.numerics), y_guess=y_guess, newton_tol=newton_tol,
                                 deadline=deadline)
    except Exception as e:  # noqa: BLE001 - reported as the level's status
        fb = FallbackResult(None, False, PATH_NONE, message("fallback_raised", kind=type(e).__name__, error=e))
    return fb, {"converged": fb.converged, "path": fb.path, "message": fb.message, "steps": fb.steps,
                "newton_iterations": fb.newton_iterations, "wall_time_s": fb.wall_time_s, **record}
