"""A level's periodic orbit as the fixed point of its Poincare return map, by Newton-Krylov (docs/attractor.md 2.10).

:func:`periodic_orbit` is :func:`rodsim.dynamics.shooting.fixed_point` on ``P``, each evaluation of ``P`` one cycle
of the level (:func:`rodsim.dynamics.trajectory.follow`) from a state on its section plane, in its crossing gauge,
so that every image is comparable. Its use: an independent check of an orbit the search accepted (how far the
accepted crossing state is from the fixed point, against the search's ``cycles`` error term:
``scripts/orbit_check.py``), the orbit where the approach is too slow to integrate (``scripts/held_orbit.py``), and
estimates of the return map's dominant multipliers. The search itself does not call it (2.10 says why).

The unknowns are the differential ones (shape, twist, orientation): every start makes the algebraic ones
consistent with them (:meth:`~rodsim.dynamics.stepper.Stepper.start`), so ``P`` does not depend on them.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..status import SELF_CONTACT
from . import extrapolation as _x
from . import trajectory as _tr
from .acceptance import CYCLE_TOL, shape as _shape
from .frames import convert
from .shooting import FD_STEP, KRYLOV_MAX, NEWTON_MAX, fixed_point

__all__ = ["ShootingFailure", "Shooting", "return_map", "periodic_orbit", "VERIFY_CYCLES", "SAMPLES", "FD_EDGE"]

#: plain cycles integrated from the converged fixed point: the orbit's values are the last one's
VERIFY_CYCLES = 3
#: samples per expected period of a return-map evaluation (the search's: trajectory.SAMPLES_PER_PERIOD = 64). The
#: image is the crossing state interpolated between samples (``O(dt^4)``, ~1e-7 of the amplitude at 64), and Newton
#: restarts from it, so that error moves the fixed point by itself over ``1 - mu``. Measured (abf 1.2 P_c, 50 nodes,
#: mu = 0.998): plain cycles from the fixed point drift by 2.1e-8 L per cycle at 64, 2.6e-9 L at 256
SAMPLES = 256
#: the difference step is at most this fraction of the shortest edge (a node moved by 1e-3 L on the held helix's
#: 0.0103 L edges turns an edge by 0.1 rad: IDA could not start on that, t = 0.098)
FD_EDGE = 0.01


class ShootingFailure(RuntimeError):
    """A return-map evaluation that did not close a cycle (IDA stopped, self-contact, the budget)."""


@dataclass
class Shooting:
    """The periodic orbit found by :func:`periodic_orbit` (non-dimensional; lengths in ``L``).

    ``x`` the orbit's crossing state in gauge ``ref``; ``level`` :data:`VERIFY_CYCLES` plain cycles from ``x``
    once converged (the last is the orbit's: period, means, amplitude, and its states; before, the last return
    map's one cycle); ``residual`` ``|P(x) - x|``
    and ``step`` the last Newton step, both as the max over the shape unknowns over the amplitude (the step
    bounds the remaining distance to the fixed point); ``multipliers`` the Ritz values of ``M`` of the last
    Krylov space, largest modulus first: estimates, no stability verdict (measured 1.060 and 1.012 where the
    search's approach showed multipliers below one, docs/attractor.md 2.10); ``evaluations`` the cycles integrated.
    """

    converged: bool
    message: str
    x: np.ndarray
    ref: object
    level: object
    residual: float
    step: float
    multipliers: np.ndarray
    newton_iterations: int = 0
    evaluations: int = 0
    wall_time_s: float = 0.0
    history: list = field(default_factory=list)  # (iteration, residual, step, krylov dimension)


def return_map(dae, numerics, y_star, x, *, ref, plane, sigma, period, rtol, deadline, samples=None):
    """``P(x)``: the crossing state one cycle after ``x`` (gauge ``ref``, section ``plane``), and that cycle's
    level record (:class:`~rodsim.dynamics.trajectory.LevelAttractor`)."""
    la = _tr.follow(dae, numerics, y_star, x, sigma=sigma, period=period, deadline=deadline, rtol=rtol,
                    linear_start=False, max_cycles=1, plane=plane, start_ref=ref, samples=samples)
    if la.kind == SELF_CONTACT or not la.cycles:
        raise ShootingFailure(f"the return map did not close a cycle: {la.kind}, {la.message}")
    y = la.cycles[0].y_cross
    if la.ref is not ref:
        y = convert(dae, y, la.ref, ref)
    return np.array(y, float), la


def periodic_orbit(dae, numerics, y_star, x0, *, ref, plane, sigma: float, period: float, rtol: float,
                   deadline: float, tol: float = CYCLE_TOL, newton_max: int = NEWTON_MAX,
                   krylov_max: int = KRYLOV_MAX, fd_step: float = FD_STEP, trust: float = math.inf,
                   on_step=None) -> Shooting:
    """The fixed point of the return map near the crossing state ``x0`` by Newton-Krylov (:func:`fixed_point`).

    Parameters
    ----------
    x0, ref, plane : a crossing state of a search, its gauge (:attr:`LevelAttractor.ref`) and its section plane
        (:attr:`LevelAttractor.plane`).
    sigma, period, rtol : as for :func:`~rodsim.dynamics.trajectory.follow`.
    tol, newton_max, krylov_max, fd_step, trust : as for :func:`fixed_point`; the norm is the max over the shape
        unknowns over the amplitude (the distance of the shape from the unstable steady state's).
    on_step : optional ``on_step(iteration, residual, step, krylov_dim, level)`` after every Newton step.
    """
    t0 = time.perf_counter()
    A = np.asarray(dae.algebraic_idx)
    D = np.setdiff1d(np.arange(dae.n), A)
    # the shape unknowns (acceptance.shape) as positions in D: every one of them is differential
    S = np.searchsorted(D, _shape(dae, np.arange(dae.n)).astype(np.int64))
    shape_star = np.asarray(y_star, float)[D][S]
    count = [0]
    # the current iterate (its algebraic unknowns those its image made consistent), its image and that cycle
    cur = {"x": np.array(x0, float)}
    cur["y"] = cur["x"]

    def P(xD):
        count[0] += 1
        x = cur["x"].copy()
        x[D] = xD
        # a difference or a Newton step along any direction of the unknowns stretches the stiff edges (a transient
        # IDA could not start on, measured on the held helix at 1 L: t = 0.098); the map is taken on the states
        # with the image's edge lengths, which a stretch decays to within a fraction of a cycle anyway
        x = _x.keep_edge_lengths(dae, x, cur["y"])
        y, la = return_map(dae, numerics, y_star, x, ref=ref, plane=plane, sigma=sigma, period=period, rtol=rtol,
                           deadline=deadline, samples=SAMPLES)
        cur["image"], cur["la"] = y, la
        return y[D]

    def accept(xD):
        x = cur["x"].copy()
        x[D] = xD
        x[A] = cur["image"][A]
        cur["x"], cur["y"] = x, cur["image"]

    def report(it, res, step, m):
        if on_step is not None:
            on_step(it, res, step, m, cur["la"])

    try:
        # in the unknowns' units (displacements over dae.eps)
        h_edge = FD_EDGE * float(np.min(np.linalg.norm(np.diff(dae.unpack(cur["x"]).X, axis=0), axis=1))) / dae.eps
        fp = fixed_point(P, cur["x"][D], size=lambda v: float(np.max(np.abs(v[S]))),
                         amplitude=lambda x: max(float(np.max(np.abs(x[S] - shape_star))), 1e-300), tol=tol,
                         newton_max=newton_max, krylov_max=krylov_max, fd_step=fd_step, step_max=h_edge, trust=trust,
                         on_accept=accept, on_step=report, errors=(ShootingFailure,))
    except ShootingFailure as e:
        return Shooting(False, f"Newton-Krylov stopped after {count[0]} cycles: {e}", cur["x"], ref, cur.get("la"),
                        math.nan, math.nan, np.array([]), 0, count[0], time.perf_counter() - t0, [])
    x, la = cur["x"], cur["la"]
    msg = fp.message
    ok = fp.converged
    if ok:
        # the orbit's values from plain cycles: a restart's first cycle carries the start's transient in its means
        # (measured on abf 1.2 P_c, 50 nodes: U_mean 1.3e-3 relative off the plain cycles')
        la = _tr.follow(dae, numerics, y_star, x, sigma=sigma, period=period, deadline=deadline, rtol=rtol,
                        linear_start=False, max_cycles=VERIFY_CYCLES, plane=plane, start_ref=ref)
        count[0] += len(la.cycles)
        if len(la.cycles) < VERIFY_CYCLES or la.kind == SELF_CONTACT:
            ok = False
            msg += f"; but the plain cycles from it stopped: {la.kind}, {la.message}"
        elif not la.change < tol:
            ok = False
            msg += f"; but the plain cycles from it differ by {la.change:.2g} of the amplitude"
        else:
            msg += f"; {VERIFY_CYCLES} plain cycles from it agree to {la.change:.2g}"
    return Shooting(ok, msg + f" ({count[0]} cycles)", x, ref, la, fp.residual, fp.step, fp.multipliers,
                    fp.iterations, count[0], time.perf_counter() - t0, fp.history)
