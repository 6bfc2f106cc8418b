"""The relax stage of a level (:mod:`rodsim.steady.level`): where its Newton starts, a :class:`Start`.

:func:`relax_from_rigid` steps the DAE with IDA from the rigid helix (:func:`rodsim.steady.ida.relax`, handed the
consistent start: the rigid helix at the drive's start with its consistent rates)
and, when time stepping ends without a steady state, runs the fallback
(:func:`rodsim.steady.fallback.continuation`, issue 17); :func:`start_at` starts from a given state, the
interpolated coarser level (:func:`interpolate_state`) or the rigid helix,
without time stepping. Both read the build stage's outcome (:class:`rodsim.steady.build.Built`) as data.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from .. import deadline as _deadline
from ..status import PATH_CONTINUATION, PATH_IDA, PATH_NEWTON, STEADY, message
from .build import Built, rigid_state
from .fallback import continuation
from .ida import Relaxation, relax
from .newton import NewtonResult

__all__ = ["Start", "relax_from_rigid", "start_at", "interpolate_state", "FALLBACK_WALL_SHARE"]

#: share of the time left reserved for the fallback: time stepping stops at the rest
FALLBACK_WALL_SHARE = 0.25


@dataclass(frozen=True)
class Start:
    """The relax stage's outcome: the state ``y`` a level's Newton starts from, its status and how it was reached.

    ``relaxation``: the time stepping (:func:`relax_from_rigid`), else ``None``; ``newton``: IDA's
    near-steady Newton that ended it (the polish reuses it); ``fallback``: the fallback's record;
    ``iterations``: Newton iterations spent so far; ``refinable``: a failed Newton from here may be
    retried by continuation in the drive (a refined level started from the coarser one).
    """

    y: np.ndarray
    status: str
    message: str
    path: str
    relaxation: Relaxation | None = None
    newton: NewtonResult | None = None
    fallback: dict = field(default_factory=dict)
    iterations: int = 0
    refinable: bool = False

    @property
    def success(self) -> bool:
        return self.status == STEADY


def relax_from_rigid(built: Built, numerics, deadline: float, transient_samples: int = 0, on_step=None) -> Start:
    """IDA from the rigid helix with the torque switched on at ``t = 0`` until the co-moving shape is steady
    (``numerics.steady_tol``); the fallback when it ends otherwise (unless at a ``t_max`` the user set).

    The fallback's share of the time left (:data:`FALLBACK_WALL_SHARE`) is reserved, so that IDA and the
    fallback together keep ``wall_time_max``.
    """
    dae = built.dae
    sc = dae.scales
    t_relax = built.t_relax
    _deadline.check("while setting up the run")
    t_max = numerics.t_max / sc.time if numerics.t_max is not None else 200.0 * t_relax
    t_on = numerics.ramp_time * t_relax

    def ramp(tt):
        return 1.0 if t_on == 0.0 else -math.expm1(-tt / t_on)

    # the rigid helix at the drive's start, its rates and kinematics made consistent (IDA's start, as data)
    y0, yp0 = dae.consistent_rates(dae.initial_state(ramp(0.0)), drive=ramp(0.0))
    now = time.perf_counter()
    ida_deadline = now + (1.0 - FALLBACK_WALL_SHARE) * (deadline - now) if numerics.fallback else deadline
    rel = relax(dae, numerics, y0, t_max=t_max, deadline=ida_deadline, rate_tol=numerics.steady_tol,
                drive=ramp if t_on else None, transient_samples=transient_samples, on_step=on_step,
                time_unit=sc.time, yp0=yp0)
    iterations = rel.newton.iterations if rel.newton is not None else 0
    # issue 17: every end of time stepping without a steady state but a t_max the user set -> the fallback
    if not numerics.fallback or rel.status == STEADY or (rel.reason == "t_max" and numerics.t_max is not None):
        return Start(rel.y, rel.status, rel.message, PATH_IDA, rel, rel.newton, {}, iterations)
    fb, record = continuation(dae, numerics.newton_tol, deadline, y_guess=rel.y, ida_status=rel.status,
                              ida_message=rel.message)
    iterations += fb.newton_iterations
    if not fb.converged:
        return Start(rel.y, rel.status, message("fallback_failed", ida=rel.message, fallback=fb.message), PATH_IDA,
                     rel, rel.newton, record, iterations)
    # how far time stepping had come: max|q_ida - q*| / max|q*|
    q_star = fb.y[dae.pos_idx]
    record["ida_distance"] = float(np.max(np.abs(rel.y[dae.pos_idx] - q_star))) / max(
        float(np.max(np.abs(q_star))), 1e-300)
    # the fallback's state is polished afresh (not IDA's near-steady Newton)
    return Start(fb.y, STEADY, message("fallback_found", fallback=fb.message, status=rel.status, ida=rel.message),
                 fb.path, rel, None, record, iterations)


def start_at(built: Built, y_start=None, coarse=None) -> Start:
    """A level without time stepping: from ``y_start`` (path ``continuation``), from the ``coarse`` level
    interpolated (path ``newton``; refinable), or from the rigid helix (path ``newton``)."""
    dae = built.dae
    if y_start is not None:
        return Start(np.array(y_start, float), STEADY, "", PATH_CONTINUATION)
    if coarse is not None:
        return Start(interpolate_state(coarse.dae, coarse.y, dae), STEADY, "", PATH_NEWTON, refinable=True)
    return Start(rigid_state(built), STEADY, "", PATH_NEWTON)


def interpolate_state(coarse, yc, fine) -> np.ndarray:
    """Fine-grid unknowns from a coarse steady state: cubic splines in arclength (rod nodes, edge midpoints)."""
    st = coarse.unpack(yc)
    sn_c = (np.arange(coarse.N) - 0.5) * coarse.h
    se_c = np.arange(coarse.N - 1) * coarse.h
    sn_f = (np.arange(fine.N) - 0.5) * fine.h
    se_f = np.arange(fine.N - 1) * fine.h
    dX = CubicSpline(sn_c, st.dX, axis=0)(sn_f)
    th = CubicSpline(se_c, st.th)(se_f)
    # the kinematic block is non-dimensional in units that do not depend on the resolution
    return fine.pack_state(fine.ref.x + dX, th, yc[coarse.kin_idx])
