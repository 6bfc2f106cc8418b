"""One case to a :class:`rodsim.result.Result`: the levels of the steady engine, then their extrapolation.

:func:`run` composes two things and nothing else:

1. the levels (:func:`steady_levels`, :mod:`rodsim.steady.levels`): the base resolution from the rigid helix, each refined
   level (node spacing halved) by Newton from the interpolated coarser one; each level is the
   engine's pipeline build -> relax -> polish -> stability -> fields (:mod:`rodsim.steady.level`).
   A rod too stiff for double precision ends at once (:data:`ROUNDOFF_LIMIT`); under a model that
   declares ``coarse_transient`` (nonlocal drag) the transient runs at half the base resolution;
   every steady level then gets its stretching stage (:func:`rodsim.steady.stretching.stretching`: the
   inextensible limit beside the physical rod, and the steady solve's remaining error);
2. their extrapolation (:func:`extrapolated`): Richardson per quantity, for ``delta r(s)`` and the
   rigid resistance, with an error estimate (:mod:`rodsim.steady.extrapolate`), or the finest level
   with a geometric-tail bound for a model whose error expansion is irregular; the estimate's terms
   by source are the error budget (:mod:`rodsim.steady.budget`).

The :class:`~rodsim.result.Result` is assembled by :func:`rodsim.result.assemble`. ``steady`` needs
every level steady and stable; otherwise the first level that is not says why
(:mod:`rodsim.status`).

Before anything starts, the resource preflight (:func:`rodsim.preflight.check`) refuses a case
that cannot fit in memory or that needs far more than its ``wall_time_max``. While it runs, its
``wall_time_max`` is a hard budget (:func:`bounded`, :mod:`rodsim.deadline`): checked inside the
long loops (slender-body assembly, GMRES, Newton, stability), and no dense call is started that
would not fit. A case whose budget runs out computed nothing: ``not_steady``, path ``none``, null
kinematics, the message ``MESSAGES["wall_time_out"]`` saying where it stopped.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import numpy as np

from . import deadline as _deadline
from .kernels.warmup import prepare as prepare_kernels
from .hydro.base import IRREGULAR
from .params import Numerics, Swimmer
from .plan import TRANSIENT_MIN_PER_TURN, make_plan
from .result import QUANTITIES, Result, assemble, not_computed
from .status import NOT_STEADY, STEADY, UNSTABLE, message
from .steady import budget as _budget
from .steady.levels import ROUNDOFF_LIMIT, steady_levels
from .steady.budget import ROUNDOFF_SHAPE_ERROR
from .steady.extrapolate import combine, combine_tail, ladder
from .steady.fields import positions_SI

__all__ = ["run", "bounded", "steady_levels", "extrapolated", "result_from_levels", "past_stability", "Extrapolated",
           "ROUNDOFF_LIMIT", "ROUNDOFF_SHAPE_ERROR", "TRANSIENT_MIN_PER_TURN"]

@dataclass(frozen=True)
class Extrapolated:
    """The case's outcome from its levels (:func:`extrapolated`): ``status``, ``message``, the kinematics
    ``kin`` and fields (``dr`` extrapolated, the rest the base level's own consistent state), the levels'
    ``records`` (``Result.levels``), the error estimates (the budget's totals) and observed orders, the rigid
    resistance and its error estimate, the error budget by source and the stretching record
    (:mod:`rodsim.steady.budget`)."""

    status: str
    message: str
    kin: dict
    fields: dict
    records: tuple
    error_estimate: dict = field(default_factory=dict)
    observed_order: dict | None = None
    resistance: dict = field(default_factory=dict)
    resistance_error: dict | None = None
    error_budget: dict | None = None
    stretching: dict | None = None

    @property
    def success(self) -> bool:
        return self.status == STEADY


def extrapolated(swimmer: Swimmer, numerics: Numerics, levels) -> Extrapolated:
    """The case's values from its levels: extrapolated when every level is steady (see the module docstring).

    Each level is read once, as its record (:meth:`rodsim.steady.level.Level.record`), and the records
    are extrapolated together (:func:`rodsim.steady.extrapolate.ladder`); the error budget
    (:mod:`rodsim.steady.budget`) adds the other sources to the discretisation estimates."""
    base = levels[0]
    bad = next((lv for lv in levels if lv.status != STEADY), None)
    records = tuple(lv.record() for lv in levels)
    status = STEADY if bad is None else bad.status
    msg = base.message if bad is None else (bad.message if bad is base else
                                            message("level_failed", nodes=bad.dae.N, why=bad.message))
    if bad is None and len(levels) < len(numerics.level_nodes(swimmer)):
        status, msg = NOT_STEADY, message("not_every_level")
    fields = dict(base.fields)
    kin = base.quantities()
    error_estimate, observed_order = {}, None
    # a model without a clean power of h (nonlocal drag): the finest level with a geometric-tail bound
    irregular = base.dae.hydro.error_expansion == IRREGULAR
    combine_ = combine_tail if irregular else combine
    # issue 13: the rigid resistance of the chosen hydrodynamics (and the holding force), extrapolated like the rest
    resistance = {k: v for k, v in levels[-1].resistance.items()}
    resistance_error = budget = None
    if status == STEADY and len(levels) > 1:
        lad = ladder(records, QUANTITIES, [lv.resistance for lv in levels], combine_)
        disc, observed_order = dict(lad.errors), lad.orders
        disc_force = disc.pop("force_applied", None)
        kin.update((q, lad.values[q]) for q in QUANTITIES)
        # x, theta and the internal loads stay the base level's own (consistent) state
        fields["dr"] = lad.values["delta_r"]
        resistance, resistance_error = lad.resistance, lad.resistance_error
        budget = _budget.budget(levels, kin, fields["dr"], disc, combine_, irregular)
        error_estimate = {q: b["total"] for q, b in budget.items()}
        if base.dae.held:
            fields["force_applied"] = lad.values["force_applied"]
            budget["force_applied"] = _budget.force_entry(levels, disc_force, fields["force_applied"], combine_,
                                                          irregular)
            error_estimate["force_applied"] = budget["force_applied"]["total"]
        nodes = ", ".join(str(lv.dae.N) for lv in levels)
        msg = message("finest_with_tail" if irregular else "extrapolated", base=base.message, nodes=nodes)
    if error_estimate and "rotation_axis" in kin:
        # extrapolated componentwise: back to unit length (a change of O(h^4), below the error estimate)
        kin["rotation_axis"] = kin["rotation_axis"] / np.linalg.norm(kin["rotation_axis"])
    for q in ("U", "omega", "omega_head", "torque_applied", "U_mean", "wobble_angle_deg", "orbit_radius",
              "wobble_angle_deg0", "orbit_radius0", "velocity", "angular_velocity", "rotation_axis"):
        fields[q] = kin[q]
    return Extrapolated(status=status, message=msg, kin=kin, fields=fields, records=records,
                        error_estimate=error_estimate, observed_order=observed_order, resistance=resistance,
                        resistance_error=resistance_error, error_budget=budget,
                        stretching=_budget.stretching_record(swimmer, levels, combine_))


def bounded(swimmer: Swimmer, numerics: Numerics, compute, *, theory: bool = True, t_start: float | None = None):
    """``compute()`` (a case's :class:`Result`) within a hard ``numerics.wall_time_max`` from ``t_start``.

    When this budget runs out inside it (:class:`rodsim.deadline.WallTimeExceeded`), the case computed
    nothing: :func:`rodsim.result.not_computed` with ``MESSAGES["wall_time_out"]`` (where it stopped),
    the theory attached when ``theory``. An enclosing budget that ends earlier stays in force, and its
    running out passes on to whoever set it. Used by :func:`run` and by the continuation drivers for
    each of their cases (:mod:`rodsim.continuation.stiffness`).
    """
    t0 = time.perf_counter() if t_start is None else t_start
    with _deadline.within(t0 + numerics.wall_time_max, numerics.wall_time_max) as budget:
        try:
            return compute()
        except _deadline.WallTimeExceeded as e:
            if not budget.owns(e):
                raise
            return not_computed(swimmer, numerics, message("wall_time_out", why=e.message), theory=theory,
                                wall_time_s=time.perf_counter() - t0)


def run(swimmer: Swimmer, numerics: Numerics | None = None, *, theory: bool = True, transient_samples: int = 0,
        on_step=None) -> Result:
    """One swimmer from the rigid helix to its steady state, with its discretisation error.

    Parameters
    ----------
    swimmer : rodsim.Swimmer
        The physical case (SI).
    numerics : rodsim.Numerics, optional
        Resolution and solver settings (default ``Numerics()``: 24 intervals per
        turn, three levels, Richardson extrapolation).
    theory : bool
        Attach :func:`rodsim.theory.summary` (the paper's theory for this swimmer) as ``Result.theory``.
    transient_samples : int
        Keep about this many shapes of the base level's transient (0: none).
    on_step : callable, optional
        ``on_step(t_s, rate)`` after every IDA step (time in seconds, shape rate).

    Returns
    -------
    Result
        ``status`` is ``steady`` only when every level is steady and linearly
        stable (:mod:`rodsim.status`). With ``numerics.extrapolate`` the
        kinematics and ``delta_r`` are the extrapolated values,
        ``error_estimate`` their estimated absolute discretisation errors,
        ``levels`` the unextrapolated values of each resolution.

    Raises
    ------
    rodsim.ConfigError
        When the resolution cannot resolve the helix (:func:`rodsim.params.check_resolution`), or the
        case cannot fit in memory or in (many times) its ``wall_time_max``
        (:class:`rodsim.preflight.ResourceRefused`).
    """
    # the run resolved once (numerics as used, levels, model, preflight) and passed down as data
    p = make_plan(swimmer, numerics, transient_samples=transient_samples)
    numerics = p.numerics
    prepare_kernels()  # compiled kernels loaded (or compiled) before the run's clock starts
    t_start = time.perf_counter()

    out = bounded(swimmer, numerics, functools.partial(steady_levels, swimmer, numerics,
                                                        deadline=t_start + numerics.wall_time_max,
                                                        transient_samples=transient_samples, on_step=on_step,
                                                        plan=p),
                  theory=theory, t_start=t_start)
    if isinstance(out, Result):  # the steady part's budget ran out: nothing computed
        return out
    levels, rel = out
    # past the loss of stability: the attractor, on its own budget after the steady part's (docs/attractor.md 4.4)
    att = past_stability(swimmer, numerics, levels)
    return result_from_levels(swimmer, numerics, levels, rel, theory=theory, t_start=t_start,
                              transient_samples=transient_samples, attractor=att)


def past_stability(swimmer: Swimmer, numerics: Numerics, levels, *, y_start=None, period_guess=None, on_cycle=None,
                   levels_too: bool = True):
    """The attractor (:func:`rodsim.dynamics.find_attractor`) when the base level's steady state is linearly
    unstable and ``numerics.attractor`` is on, else ``None``; an exception inside it is reported, not raised.

    Its budget is ``numerics.attractor_wall_time_max`` from now, its own (not ``wall_time_max``, the
    steady part's): :func:`rodsim.dynamics.budgeted` (an enclosing budget that ends earlier stays in
    force). ``y_start``, ``period_guess`` (non-dimensional): start from a neighbouring case's orbit
    (continuation).
    """
    base = levels[0]
    st = base.stability or {}
    if numerics.attractor != "on" or st.get("verdict") != UNSTABLE:
        return None
    from .dynamics import budgeted, find_attractor

    lam = complex(st["growth_rate"], st["growth_frequency"]) / base.dae.scales.rate
    return budgeted(numerics, lambda deadline: find_attractor(
        swimmer, numerics, base.dae, base.y, lam, deadline=deadline, y_start=y_start, period_guess=period_guess,
        on_cycle=on_cycle, levels=levels_too))


def result_from_levels(swimmer: Swimmer, numerics: Numerics, levels, rel=None, *, theory: bool = True,
                       t_start: float | None = None, transient_samples: int = 0, attractor=None) -> Result:
    """The :class:`Result` of a list of levels (:func:`steady_levels`): :func:`extrapolated`, then
    :func:`rodsim.result.assemble` (with the base level's transient in SI when it was kept, and the
    ``attractor`` past the loss of stability, :func:`past_stability`)."""
    ex = extrapolated(swimmer, numerics, levels)
    base = levels[0]
    transient = []
    if rel is not None:
        transient = [(ts * base.dae.scales.time, positions_SI(base.dae, ys)) for ts, ys in rel.samples]
        if transient_samples and ex.status == STEADY:
            transient.append((rel.t * base.dae.scales.time, base.fields["x"]))
    # the theory for this swimmer, made here and handed to the assembly as data (imported when used, as before)
    from .theory import recorded

    summary = recorded(swimmer) if theory else None
    return assemble(swimmer, numerics, levels, ex, rel, transient=transient, theory=theory, t_start=t_start,
                    attractor=attractor, theory_summary=summary)
