"""One resolution's attractor: integrate from a start, cross the section, accelerate, classify.

:func:`follow` integrates the DAE of one level with :class:`~rodsim.dynamics.stepper.Stepper`
from a start state (the unstable steady state perturbed along its unstable mode, or a
coarser level's attractor interpolated), samples it :data:`SAMPLES_PER_PERIOD` times per
expected period, records every cycle between crossings of the Poincare section
(:mod:`rodsim.dynamics.section`) and ends with one of

* ``periodic``: two successive cycles of plain integration (neither opened by a
  restart) agree: their closing crossing states to :data:`CYCLE_TOL` of the amplitude
  (max norm over the shape unknowns) and their periods to :data:`CYCLE_TOL` relative;
  from a linear start the motion must also have left the linear regime
  (:func:`orbit_accepted`);
* ``steady``: the motion dies out. Either the deviation from the unstable steady state
  decays (the start was below the loss of stability: the steady state attracts), or the
  shape stops moving elsewhere; then Newton from the last state gives the steady state;
* ``self_contact``: the rod reached itself or the head (:mod:`rodsim.dynamics.contact`);
* ``unsettled``: the budget (wall time, :data:`MAX_CYCLES`) ran out first, or IDA failed;
  the record says how far it got (cycles, the last cycle-to-cycle change).

Between crossings nothing is changed: the growth jumps and the extrapolations
(:mod:`rodsim.dynamics.extrapolation`) act on crossing states only, and restart the
integration from the new state, which opens a new cycle. The convergence test compares
cycles of plain integration, so the accepted orbit is IDA's own.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import deadline as _deadline
from ..orientation import ChartError
from ..status import ATTRACTORS, PERIODIC, SELF_CONTACT, STEADY, UNSETTLED
from ..steady.ida import MAX_EDGE_TURN, Counters, max_edge_turn
from . import extrapolation as _x
from . import slowmode as _sm
from .acceptance import APPROACH, CYCLE_TOL, LEAVE_START, TAIL_MULTIPLIER_MAX, TAIL_TOL, orbit_accepted
from .acceptance import shape as _shape
from .contact import ContactMonitor
from .frames import Frames
from .section import Observer, Section
from .stepper import Stepper, StepperFailure, default_atol

__all__ = ["follow", "orbit_accepted", "LevelAttractor", "SAMPLES_PER_PERIOD", "CYCLE_TOL", "TAIL_TOL", "MAX_CYCLES",
           "KINDS"]

KINDS = ATTRACTORS
#: samples per expected period (IDA's interpolant; crossings and means between them by cubic Hermite)
SAMPLES_PER_PERIOD = 64
#: cycles of one level before it is declared unsettled
MAX_CYCLES = 4000
#: the start is in the linear regime (for the measured growth) when its largest point displacement is this
#: fraction of the steady deformation
START_FRACTION = 1e-3
#: growth jumps stop at this free-end amplitude (units of L): the nonlinear regime starts well below it
JUMP_CEILING = 0.05
#: cycles whose growth is further than this (relative) from Re lambda are transients, not the Landau law
FIT_BAND = 0.5
#: the far jumps (below) are made where the mode grows by less than this per cycle (``Re lambda T``): there an
#: e-folding is over 2000 cycles, so the approach beyond JUMP_CEILING cannot be integrated, a jump's transient
#: weighs ``1 / (Re lambda T)`` times more in the measured growth, and IDA's damping (proportional to its tolerance,
#: measured 3.8 % of Re lambda at the held rotating helix's 1.5 P_c, Re lambda T = 2.3e-4) is as large as the Landau
#: departures a fit against Re lambda would read. Above it (abf 1.2 P_c: 7.7e-3, 1.1 P_c: 4.5e-3; abf axial at
#: 15 deg, 1.1 P_c: 6.6e-4; Salmonella 45 deg near 1.1 P_c: ~1e-3) the jumps are as before: measured, the far
#: jumps there took abf 1.2 P_c's base level 244 cycles instead of 39, the tail multiplier read 0.995
SLOW_GROWTH = 5e-4
#: after a growth jump at slow growth (SLOW_GROWTH) the cycles carry the jump's transient
#: until two successive growth rates differ by less than SETTLE_BAND Re lambda (at most SETTLE_MAX cycles); until
#: then they are not measured (neither fitted nor taken for the end of the growth). Measured: the held rotating
#: helix at 1.5 P_c, jumped from 0.27 to 0.40 L, grew at -48, -6.0, -1.2, 0.04, 0.67, 0.72, 0.75, 0.77 Re lambda
#: in the cycles after it (the transient halves per cycle); with the 2 cycles of a small jump the second ended the
#: growth phase at 0.15 L
SETTLE_BAND = 0.01
SETTLE_MAX = 40
#: the smallest Landau-guided jump from beyond JUMP_CEILING (below it, the approach's small jumps or RRE)
FAR_LANDAU_MIN = 1.05
#: a far jump never turns an edge further than this fraction of MAX_EDGE_TURN from its reference direction (the
#: held rotating helix's steady state at 1.5 P_c is already at 86 deg; with 0.8 its jumps stopped at 0.55 L, where
#: it grew at 0.69 Re lambda, 9000 cycles per e-folding, with 0.95 at 0.83 L, 0.27 Re lambda; the orbit itself
#: swings ~10 deg beyond its crossing state). A jump refused there while the growth goes on ends the level
FAR_EDGE_TURN = 0.97
#: below this growth (fraction of Re lambda) the Landau law no longer guides the jumps ...
NONLINEAR_PHASE = 0.5
#: above this multiplier IDA's tolerance is tightened for the extrapolation, down to RTOL_MIN
TIGHTEN_ABOVE = 0.9
RTOL_MIN = 1e-9
#: ... and the jumps are small, ``1 + APPROACH_JUMP g / Re lambda`` ...
APPROACH_JUMP = 0.5
#: fresh cycles at the start's amplitude growing below (1 - LINEAR_BAND) Re lambda before IDA's tolerance is
#: divided by DAMPED_TIGHTEN (its damping per cycle, proportional to rtol, outweighs the growth)
DAMPED_CYCLES = 2
DAMPED_TIGHTEN = 100.0
#: the motion has died out when the deviation from the unstable state has shrunk by this factor ...
DECAY_FACTOR = 1e-4
#: ... or the shape rate (max |xdot| T / max deviation) stays below this over a whole expected period
STILL_RATE = 1e-6
#: a section is defined once the free end has moved this fraction of its deviation sideways (the turning sense)
SENSE_SAMPLES = SAMPLES_PER_PERIOD // 8


@dataclass
class LevelAttractor:
    """What :func:`follow` found at one resolution (non-dimensional; lengths in ``L``).

    ``kind`` in :data:`KINDS`; ``cycles`` every :class:`~rodsim.dynamics.section.Cycle`
    (the last one is the attractor's when periodic, with its states); ``growth``: the
    per-cycle growth rates measured in the linear regime (check (a)); ``y_steady``: the
    steady state it settled on (``steady``); ``y_cross``: the last crossing state.
    """

    kind: str
    message: str
    dae: object
    y_star: np.ndarray
    cycles: list = field(default_factory=list)
    growth: list = field(default_factory=list)
    y_cross: np.ndarray | None = None
    y_steady: np.ndarray | None = None
    t_end: float = 0.0
    restarts: int = 0
    jumps: int = 0
    extrapolations: int = 0
    counters: Counters = field(default_factory=Counters)
    wall_time_s: float = 0.0
    change: float = math.nan  # the last cycle-to-cycle change of the crossing state (over the amplitude)
    period_change: float = math.nan
    closest_contact: float = math.inf  # smallest clearance seen, in filament radii
    newton_policy: str = "stored"
    last_cycle: object = None
    sense: float = 0.0  # +1: the free end turns anticlockwise about e_z in the body frame
    multiplier: float = math.nan  # the ratio of the last successive changes (nan: not decaying geometrically)
    rtol_used: float = math.nan  # IDA's tolerance of the last cycles (tightened near the loss of stability)
    ida_failed: bool = False  # IDA itself stopped (not the budget, not the state)
    plane: tuple | None = None  # the section's (normal, side, sense): a refined level crosses the same plane

    multiplier_prior: float = math.nan  # the coarser level's multiplier: used until this level measures its own
    multiplier_floor: float = math.nan  # the Hopf normal form's exp(-2 Re lambda T): the tail's multiplier is never below
    refusals: int = 0  # agreeing cycle pairs refused because the motion was still in the linear regime
    refusal: str = ""  # why the last one was refused
    frames: object = None  # the references of the search (:class:`~rodsim.dynamics.frames.Frames`): re-bases
    ref: object = None  # the reference whose gauge the twist angles of ``y_cross`` and ``cycles`` are in
    steady_ref: object = None  # the reference whose gauge ``y_steady`` is in (the integration reference there)
    tightenings: int = 0  # IDA's tolerance divided because the linear mode did not grow at Re lambda
    far_jumps: int = 0  # growth jumps at slow growth (of ``jumps``; SLOW_GROWTH), each followed until it settles
    slow_steps: int = 0  # extrapolations along the one slow real multiplier (:func:`~rodsim.dynamics.slowmode.slow_step`)
    slow_multiplier: float = math.nan  # the slow real multiplier those steps measured
    window: int = 0  # accepted on the trend of this many last cycles (:func:`~rodsim.dynamics.slowmode.window_accepted`; 0: the last pair)
    drift: float = math.nan  # that trend's change of the crossing state per cycle (over the amplitude)

    @property
    def tail_factor(self) -> float:
        """``mu / (1 - mu)``: a geometric sequence's remaining distance per last change (1 when not geometric).

        ``mu`` is the measured multiplier, else the prior (a refined level is accepted after too few cycles
        to measure it: measured at abf 1.2 P_c, a refined level's orbit started from two different states
        moved U_mean by 1e-4 while its last cycle-to-cycle change was 3.5e-6; the base multiplier 0.984).

        ``mu`` is never taken below ``multiplier_floor`` (the Hopf normal form's, when given): a measured ratio of
        successive changes well below it is a faster mode's (the 0.18 pair) or noise, and shortens the tail and
        with it the acceptance and the error bar (measured: abf 1.1 P_c through ``rodsim.run``, 0.963 measured
        against 0.991; the code before accepted abf 1.1 P_c's 770-node level on a measured 0.768)."""
        mu = self.multiplier if math.isfinite(self.multiplier) else self.multiplier_prior
        if math.isfinite(self.multiplier_floor) and not (math.isfinite(mu) and mu >= self.multiplier_floor):
            mu = self.multiplier_floor
        return mu / (1.0 - mu) if math.isfinite(mu) and 0.0 < mu < 1.0 else 1.0


def follow(dae, numerics, y_star, y_start, *, sigma: float, period: float, deadline: float, rtol: float,
           linear_start: bool = True, max_cycles: int = MAX_CYCLES, keep_last: bool = True,
           policy: str = "auto", on_cycle=None, plane=None, multiplier_prior: float = math.nan,
           multiplier_floor: float = math.nan, start_ref=None, samples: int | None = None,
           accelerate: bool = True) -> LevelAttractor:
    """:func:`_follow`, once more with the other Newton policy when IDA stops before the first cycle.

    ``auto`` starts with the stored Jacobian, so its retry takes the iterate's, and the other way round.
    Measured: (abf, 6 intervals per turn, 1.2 P_c, a 50-node orbit of 0.3 L interpolated to 98 nodes) with
    the current iterate's Jacobian IDA's corrector failed at the first sample (h -> 1e-11), with the stored
    one it ran; (Salmonella 45 deg, 1.5 P_c, the 146-node orbit of 0.5 L interpolated to 290 nodes without
    :func:`~rodsim.dynamics.attractor.level_start`'s edge lengths: 2.6e-3 stretch) the stored one failed at
    t = 0 and the iterate's ran. The retry had been with the stored Jacobian only, i.e. ``auto``'s own first
    choice again.
    """
    out = _follow(dae, numerics, y_star, y_start, sigma=sigma, period=period, deadline=deadline, rtol=rtol,
                  linear_start=linear_start, max_cycles=max_cycles, keep_last=keep_last, policy=policy,
                  on_cycle=on_cycle, plane=plane, multiplier_prior=multiplier_prior,
                  multiplier_floor=multiplier_floor, start_ref=start_ref, samples=samples, accelerate=accelerate)
    first = "stored" if policy == "auto" else policy
    other = "iterate" if first == "stored" else "stored"
    if out.ida_failed and not out.cycles and time.perf_counter() < deadline:
        again = _follow(dae, numerics, y_star, y_start, sigma=sigma, period=period, deadline=deadline, rtol=rtol,
                        linear_start=linear_start, max_cycles=max_cycles, keep_last=keep_last, policy=other,
                        on_cycle=on_cycle, plane=plane, multiplier_prior=multiplier_prior,
                        multiplier_floor=multiplier_floor, start_ref=start_ref, samples=samples,
                        accelerate=accelerate)
        again.message += f" (retried with the {other} Jacobian: {out.message})"
        return again
    return out


def _follow(dae, numerics, y_star, y_start, *, sigma: float, period: float, deadline: float, rtol: float,
            linear_start: bool = True, max_cycles: int = MAX_CYCLES, keep_last: bool = True,
            policy: str = "auto", on_cycle=None, plane=None, multiplier_prior: float = math.nan,
            multiplier_floor: float = math.nan, start_ref=None, samples: int | None = None,
            accelerate: bool = True) -> LevelAttractor:
    """The attractor reached from ``y_start`` on ``dae`` (see the module docstring).

    Parameters
    ----------
    y_star : the unstable steady state (amplitudes are measured from it).
    y_start : the start state (scaled unknowns).
    sigma : ``Re lambda`` of the unstable mode (non-dimensional; the linear growth the jumps
        and check (a) compare with; ``<= 0`` below the loss of stability: no jumps).
    period : the expected period (``2 pi / |Im lambda|``; sets the sample spacing).
    linear_start : the start is a small perturbation (measure the linear growth, allow jumps);
        ``False`` for a start near the attractor (a coarser level's, a neighbouring drive's).
    rtol : IDA's relative tolerance; the absolute one is ``rtol`` times the deviation's size.
    on_cycle : optional ``on_cycle(cycle, growth_rate, record)`` after every cycle (progress).
    plane : optional ``(normal, side, sense)`` of a section already defined (a coarser level's
        :attr:`LevelAttractor.plane`, the start being its crossing state): the section is that
        half-plane through this level's steady free end from the start on, so every level crosses
        the same plane (their crossing states are comparable, and the first cycle is a whole one).
    multiplier_prior : the slowest multiplier of the return map as a coarser level measured it (or the Hopf
        normal form's, :func:`rodsim.dynamics.attractor.hopf_multiplier`): the acceptance test and the
        cycle-to-cycle error use it until this level measures its own.
    multiplier_floor : the Hopf normal form's multiplier: the tail never takes a smaller one
        (:attr:`LevelAttractor.tail_factor`).
    start_ref : the reference whose gauge ``y_start``'s twist angles are in (an earlier search's
        :attr:`LevelAttractor.ref`); default ``dae.ref``. ``y_star`` is in ``dae.ref``'s.
    samples : samples per expected period (default :data:`SAMPLES_PER_PERIOD`; a return-map evaluation of
        :mod:`rodsim.dynamics.orbit` takes more).
    accelerate : ``False``: plain integration, no growth jumps and no extrapolations (the restarts they
        would make are skipped; the acceptance tests run as before). To tell an attractor from what the
        accelerations made of it (docs/attractor.md 4.5).
    """
    t_wall = time.perf_counter()
    out = LevelAttractor(UNSETTLED, "", dae, np.array(y_star, float), multiplier_prior=float(multiplier_prior),
                         multiplier_floor=float(multiplier_floor))
    dt = period / (samples or SAMPLES_PER_PERIOD)
    observer = Observer(dae, y_star)
    sw = dae.swimmer
    L = dae.scales.length
    monitor = ContactMonitor(dae.s, sw.filament_radius / L, dae.a)
    section = Section(keep_states=keep_last, min_period=0.25 * period)
    frames = out.frames = Frames(dae, y_star, start_ref)
    y_star = frames.y_star
    shape_star = _shape(dae, y_star)
    cnt = out.counters
    state = dict(policy="stored" if policy == "auto" else policy, phase="growth" if linear_start else "near", seq=[], sense=None,
                 last_r=None, last_cross=None, since_restart=0, sat=math.inf, amp=[], rate=[], agree=0, fit=[],
                 rtol=float(rtol), rtol0=float(rtol), changes=[],
                 linear_start=bool(linear_start), amp0=None, cur=None, atol=None, accelerate=bool(accelerate))

    def restart(t, y, rebase=False):
        # a re-base restarts IDA on the sample in hand with its atol, and the cycle being recorded goes on (once
        # re-bases have begun, on every sample: Frames); any other restart is from a crossing-gauge state and
        # opens a new cycle
        if rebase:
            y = frames.rechart(y) if rebase == "chart" else frames.rebase(y)
            atol = state["atol"]
        else:
            y = frames.start(y)
            dev = max(float(np.max(np.abs(_shape(dae, y) - shape_star))), 1e-300)
            atol = state["atol"] = default_atol(state["rtol"], dev)
        st = Stepper(dae, numerics, state["rtol"], atol, dt, deadline, policy=policy, counters=cnt,
                     initial_policy=state["policy"] if policy == "auto" else None)
        s0 = st.start(t, y)
        state["cur"] = s0
        o = observer.observe(s0.t, s0.y, s0.yp)
        if rebase:
            if section.normal is not None and section.prev is not None:
                # the sample's own observation (IDA's rates: the restart's algebraic rates are difference
                # quotients, and a crossing or maximum interpolated on them was off: measured, free-end maxima of
                # 1.4 L on abf at P = 20 against 0.87 L) with its state in the new gauge
                section.prev = dataclasses.replace(section.prev, y=np.array(s0.y))
            return st, o
        out.restarts += 1
        monitor.reset()
        if section.normal is not None:
            section.prev = o
            section.open_cycle(o, observer.points_star)
        state["seq"] = [np.array(s0.y)] if section.normal is not None else []
        state["since_restart"] = 0
        state["last_r"] = float(section.side @ (o.end - section.centre)) if section.normal is not None else None
        return st, o

    try:
        stepper, obs = restart(0.0, y_start)
    except StepperFailure as e:
        out.ida_failed = e.kind == "solver_failed"
        out.message = f"IDA could not start: {e}"
        frames.close()
        out.wall_time_s = time.perf_counter() - t_wall
        return out
    if plane is not None:
        normal, side, sense = plane
        section.define_plane(observer.end_star, normal, side, sense)
        state["sense"] = section.sense
        section.open_cycle(obs, observer.points_star)
        state["seq"] = [np.array(obs.y)]
        state["last_r"] = float(section.side @ (obs.end - section.centre))
    first = obs
    still_since = 0.0
    n_samples = 0
    try:
        while True:
            cur = state["cur"]
            if (frames.active and not frames.carry(cur.y)) or (not frames.active and frames.needs_rebase(cur.y)):
                stepper, obs = restart(cur.t, cur.y, rebase=True)
            elif frames.chart_far(cur.y):
                stepper, obs = restart(cur.t, cur.y, rebase="chart")
            s = state["cur"] = stepper.advance()
            # an enclosing budget (rodsim.deadline) that ends before ``deadline`` stops the search too
            _deadline.check("following the attractor (IDA samples)")
            state["policy"] = stepper.newton_policy
            n_samples += 1
            obs = observer.observe(s.t, s.y, s.yp)
            X = dae.points(dae.unpack(s.y).X)
            hit = monitor.check(X)
            if hit is not None:
                out.kind, out.message = SELF_CONTACT, f"{hit} at t = {s.t:.6g}"
                break
            turn = max_edge_turn(dae, s.y)
            if turn > MAX_EDGE_TURN:
                out.message = (f"an edge turned {math.degrees(turn):.0f} deg from its reference direction at "
                               f"t = {s.t:.6g} (the discrete rod's reference frames hold below "
                               f"{math.degrees(MAX_EDGE_TURN):.0f} deg)")
                break
            dev = float(np.max(obs.deviation))
            # the motion dies out: back to the unstable (i.e. stable) steady state, or still elsewhere
            if dev < DECAY_FACTOR * float(np.max(first.deviation)):
                out.kind, out.y_steady, out.steady_ref = STEADY, np.array(s.y), dae.ref
                out.message = (f"the perturbation decayed by {dev / float(np.max(first.deviation)):.2g} at "
                               f"t = {s.t:.6g}: the steady state attracts")
                break
            rate = float(np.max(np.abs(s.yp[dae.drag_pos_idx]))) / max(
                float(np.max(np.abs(s.y[dae.drag_pos_idx] - y_star[dae.drag_pos_idx]))), 1e-300) * period
            still_since = still_since + dt if rate < STILL_RATE else 0.0
            if still_since >= period:
                out.kind, out.y_steady, out.steady_ref = STEADY, np.array(s.y), dae.ref
                out.message = f"the shape stopped moving (rate {rate:.2g} per period) at t = {s.t:.6g}"
                break
            if section.normal is None:
                if n_samples >= SENSE_SAMPLES:
                    d = obs.end - observer.end_star
                    sense = float(np.cross(d, obs.end_rate)[2])
                    if math.hypot(d[0], d[1]) > 0 and sense != 0:
                        section.define(obs, observer.end_star, sense)
                        state["sense"] = math.copysign(1.0, sense)
                        section.open_cycle(obs, observer.points_star)
                        state["seq"] = [frames.to_anchor(np.array(s.y))]
                        state["last_r"] = float(section.side @ (obs.end - section.centre))
                continue
            cyc = section.add(obs, observer.points_star, observer)
            if cyc is None:
                if time.perf_counter() > deadline:
                    raise StepperFailure("deadline", "wall-clock budget reached")
                continue
            cyc.after_restart = state["since_restart"] == 0
            if frames.rechart_anchor(cyc.y_cross, state["seq"]):
                y_star = frames.y_star
            cyc.y_cross = frames.to_anchor(cyc.y_cross)
            moved = frames.reanchor(cyc.y_cross, state["seq"])
            if moved is not None:
                cyc.y_cross = moved
                y_star = frames.y_star
                shape_star = _shape(dae, y_star)
            if out.cycles:
                out.cycles[-1].states = []  # the states of the last cycle only are kept (the export's period)
            out.cycles.append(cyc)
            out.last_cycle = cyc
            out.y_cross = cyc.y_cross
            state["since_restart"] += 1
            state["seq"].append(np.array(cyc.y_cross))
            r0, r1 = state["last_r"], cyc.radius
            state["last_r"] = r1
            g = math.log(r1 / r0) / cyc.period if (r0 and r1 and r0 > 0 and r1 > 0) else math.nan
            with frames.in_anchor():
                action = _after_cycle(out, state, cyc, g, sigma, dae, y_star, shape_star)
            if on_cycle is not None:
                on_cycle(cyc, g, out)
            if isinstance(action, str) and action == "done":
                break
            if isinstance(action, np.ndarray):
                stepper, obs = restart(cyc.t0 + cyc.period, action)
                first_dev = float(np.max(first.deviation))
                if float(np.max(obs.deviation)) > first_dev:
                    first = obs  # the decay test compares with the largest start
            if len(out.cycles) >= max_cycles:
                out.message = f"{len(out.cycles)} cycles without two agreeing ({_progress(out)})"
                break
    except ChartError as e:  # a state the crossing gauge's chart cannot hold (rodsim.orientation)
        out.message = (f"the orientation turned 90 deg or more from a state in hand after {len(out.cycles)} cycles: "
                       f"{e} ({_progress(out)})")
    except StepperFailure as e:
        if e.kind == "deadline":
            out.message = f"wall-clock budget reached after {len(out.cycles)} cycles ({_progress(out)})"
        else:
            out.ida_failed = e.kind == "solver_failed"
            out.message = f"IDA stopped after {len(out.cycles)} cycles: {e} ({_progress(out)})"
    except BaseException:
        frames.close()  # the caller's DAE keeps its rest reference whatever ends the search
        raise
    out.ref = frames.anchor
    frames.close()
    out.t_end = float(stepper.t)
    out.closest_contact = monitor.closest
    out.newton_policy = state["policy"]
    out.rtol_used = state["rtol"]
    out.sense = state["sense"] or 0.0
    if section.normal is not None:
        out.plane = (section.normal.copy(), section.side.copy(), section.sense)
    out.wall_time_s = time.perf_counter() - t_wall
    return out


def _progress(out: LevelAttractor) -> str:
    if not out.cycles:
        return "no complete cycle"
    c = out.cycles[-1]
    txt = (f"last cycle: period {c.period:.6g}, amplitude {c.amplitude:.4g} L, cycle-to-cycle change "
           f"{out.change:.2g} of the amplitude")
    if out.refusals:
        txt += f"; {out.refusals} agreeing cycle pairs refused, the last: {out.refusal}"
    return txt


def _after_cycle(out, state, cyc, g, sigma, dae, y_star, shape_star):
    """Bookkeeping after a cycle: the linear growth, convergence, jumps, extrapolation.

    Returns ``"done"``, ``None`` (go on) or a state to restart from. While the motion
    still grows markedly (``g > APPROACH sigma``) it is accelerated by growth jumps:
    linear ones (and up to the Landau prediction) while ``g > NONLINEAR_PHASE sigma``,
    then small ones (:data:`APPROACH_JUMP`); closer to the attractor by reduced-rank
    extrapolation of the return map.
    """
    amp = cyc.amplitude
    # an e-folding of more than 1/SLOW_GROWTH cycles: the growth is approached by the far jumps (see SLOW_GROWTH)
    slow = sigma > 0 and sigma * cyc.period < SLOW_GROWTH
    if state["linear_start"] and state.get("amp0") is None:
        state["amp0"] = amp  # the start's amplitude (the first cycle opens on the start itself)
    # the first cycle after a (re)start carries transients; after a jump from far out, more (SETTLE_BAND)
    if state.get("far_jump"):
        g_prev, state["g_prev"] = state.get("g_prev", math.nan), (g if state["since_restart"] >= 2 else math.nan)
        if (abs(g - g_prev) <= SETTLE_BAND * abs(sigma) or state["since_restart"] >= SETTLE_MAX) and sigma > 0:
            state["far_jump"] = False
        else:
            g = math.nan  # not a measurement of the growth: the convergence test below refuses on it too
    fresh = state["since_restart"] >= 2 and math.isfinite(g)
    # the growth of the cycle before, when it was measured (a Landau jump waits for two that agree: SETTLE_BAND)
    g_before, state["g_fresh"] = state.get("g_fresh", math.nan), (g if fresh else math.nan)
    if fresh and sigma > 0 and abs(g / sigma - 1) < FIT_BAND:
        state["fit"].append((amp, g))
        if abs(g / sigma - 1) <= _x.LINEAR_BAND:
            out.growth.append((amp, g))
    # convergence of successive cycles of plain integration
    seq = state["seq"]
    if len(seq) >= 2 and state["since_restart"] >= 1:
        a, b = _shape(dae, seq[-2]), _shape(dae, seq[-1])
        size = max(float(np.max(np.abs(b - shape_star))), 1e-300)
        out.change = float(np.max(np.abs(b - a))) / size
        prev = out.cycles[-2] if len(out.cycles) >= 2 and state["since_restart"] >= 2 else None
        out.period_change = abs(cyc.period - prev.period) / cyc.period if prev is not None else math.nan
        ch = state["changes"]
        if state["since_restart"] >= 2:
            ch.append(cyc.radius)
        else:
            ch.clear()
        # the slowest multiplier: the ratio of successive changes of the section coordinate (a smooth scalar;
        # the state's max-norm change carries the integration's noise) while they keep their sign and shrink
        if len(ch) >= 4:
            d = np.diff(ch[-4:])
            if np.all(d > 0) or np.all(d < 0):
                r = d[1:] / d[:-1]
                out.multiplier = float(min(np.mean(r), TAIL_MULTIPLIER_MAX)) if np.all((r > 0) & (r < 1)) else math.nan
            else:
                out.multiplier = math.nan
        # agreeing cycles, and (when the changes decay geometrically) an orbit not far beyond them; from a
        # start in the linear regime, an orbit that has left it (cycles of a barely growing mode agree too)
        ok, why = orbit_accepted(out.change, out.period_change if prev is not None else 0.0, out.tail_factor,
                                 g, sigma, cyc.amplitude, state["amp0"])
        if not ok and state.get("rre_off"):
            ok, why = _sm.window_accepted(out, state, dae, g, sigma, cyc, shape_star)
        if why and state["since_restart"] >= 3:
            out.refusals += 1
            out.refusal = why
        # the cycle that a restart opened carries the restart's transient in its means: the two compared
        # cycles must both be later ones
        state["agree"] = state["agree"] + 1 if (ok and state["since_restart"] >= 3) else 0
        if state["agree"] >= 1:
            out.kind = PERIODIC
            out.message = (f"periodic: two successive cycles agree to {out.change:.2g} of the amplitude (state) "
                           f"and {out.period_change:.2g} (period) after {len(out.cycles)} cycles")
            if math.isfinite(out.drift):
                out.message += (f"; over the last {out.window} cycles the crossing state drifts by {out.drift:.2g} "
                                f"of the amplitude per cycle (least squares)")
            elif state.get("rre_off"):
                # the cycles error term from the trend of the cycles since the restart (not the pair's change
                # times a tail of ~100, which multiplies the crossings' scatter: attractor._window_change)
                n = min(state["since_restart"] - 2, _sm.SLOW_WINDOW - 1)
                out.window = n if n >= 3 else 0
            return "done"
    if not fresh or not state["accelerate"]:
        return None
    # a linear mode that the integration does not grow at sigma: IDA's own damping per cycle (~2.5e-4 at rtol =
    # 1e-6, proportional to rtol) is not small against sigma T. Measured: held rotating helix at 1.5 P_c (sigma T
    # = 2.3e-4) growth 0.03 sigma at rtol = 1e-6, 0.96-0.99 sigma at 1e-8; abf axial 15 deg at 1.1 P_c (sigma T =
    # 6.6e-4) 0.58 sigma at 1e-6, too far below sigma for the jumps. At the start's amplitude the Landau law
    # cannot bend the growth by more than LINEAR_BAND (see orbit_accepted): tighten, restart from this crossing
    if (sigma > 0 and state["phase"] == "growth" and state["amp0"] is not None
            and amp < LEAVE_START * state["amp0"] and g < (1.0 - _x.LINEAR_BAND) * sigma):
        state["damped"] = state.get("damped", 0) + 1
        if state["damped"] >= DAMPED_CYCLES and state["rtol"] > RTOL_MIN:
            state["rtol"] = max(state["rtol"] / DAMPED_TIGHTEN, RTOL_MIN)
            state["damped"] = 0
            out.rtol_used = state["rtol"]
            out.tightenings += 1
            state["far_jump"] = False
            return np.array(cyc.y_cross)
        if state["rtol"] > RTOL_MIN:
            return None
    else:
        state["damped"] = 0
    if sigma > 0 and g > APPROACH * sigma and state["phase"] == "growth":
        f = 1.0
        if g >= NONLINEAR_PHASE * sigma:
            fit = state["fit"]
            bent = [p for p in fit if p[1] < (1 - _x.NONLINEAR_BAND) * sigma]
            sat = (_x.landau_amplitude([p[0] for p in fit], [p[1] for p in fit], sigma) if len(bent) >= 2
                   else math.inf)
            if abs(g / sigma - 1) <= _x.LINEAR_BAND and amp < JUMP_CEILING:
                f = _x.jump_factor(g, sigma, amp, sat, JUMP_CEILING)
            elif slow and amp >= JUMP_CEILING:
                # beyond the ceiling, linear growth against the rate this integration measured in the linear
                # regime (its damping included) still means the whole deviation grows as one: jump on; once it
                # departs, by the Landau law fitted against that rate, in steps of any factor above FAR_LANDAU_MIN
                # (the held helix grows at 0.73 Re lambda at 0.51 L: 8000 cycles per e-folding)
                g_lin, sat_lin = _linear_rate_and_saturation(out, state, sigma)
                f = _x.far_jump_factor(g, g_lin, amp, sat_lin)
                if f == 1.0 and math.isfinite(sat_lin):
                    f = min(_x.JUMP_FAR_MAX, _x.JUMP_SATURATION_FRACTION * sat_lin / amp)
                    f = f if f >= FAR_LANDAU_MIN else 1.0
            elif not state.get("landau_wait") or abs(g - g_before) <= SETTLE_BAND * sigma:
                # after a Landau jump, the next one waits until the growth has settled: the cycles after a jump
                # into the nonlinear regime carry its transient (measured, abf free at 98 nodes, 1.5 P_c: from
                # 0.051 L to 0.43 L, then -5.1 and 0.81 Re lambda; the second jump from there, by 2.4, and IDA's
                # corrector failed at the restart, h = 8.7e-11)
                state["landau_wait"] = False
                f = _x.landau_jump_factor(g, sigma, amp, sat, FIT_BAND)
                state["landau_wait"] = f > 1.0 + 1e-9
        else:
            f = 1.0 + APPROACH_JUMP * g / sigma
        if f > 1.0 + 1e-9:
            try:
                y_new = _x.scale_deviation(dae, y_star, cyc.y_cross, f)
            except ValueError:  # the orientation would leave its chart: integrate instead
                return None
            # the rod's frames would not hold such a jump: a smaller one (measured: the held helix at 0.39 L
            # refused a jump by 2 on every cycle), else integrate
            while slow and amp >= JUMP_CEILING and max_edge_turn(dae, y_new) > FAR_EDGE_TURN * MAX_EDGE_TURN:
                f = 1.0 + 0.5 * (f - 1.0)
                if f < FAR_LANDAU_MIN:
                    # still growing (at 1/(g T) cycles per e-folding) where the next jump leaves the rod's frames:
                    # end here, unsettled, rather than spend the budget on the last approach
                    sat = _linear_rate_and_saturation(out, state, sigma)[1]
                    out.message = (
                        f"the deviation still grows at {g / sigma:.3g} Re lambda at {amp:.3g} L (one e-folding in "
                        f"{1.0 / (g * cyc.period):.3g} cycles), and a jump would turn an edge beyond "
                        f"{math.degrees(FAR_EDGE_TURN * MAX_EDGE_TURN):.0f} deg from its reference direction (the "
                        f"discrete rod's frames hold below {math.degrees(MAX_EDGE_TURN):.0f} deg); the Landau law "
                        f"fitted to the growth puts the orbit at {sat:.3g} L ({_progress(out)})")
                    return "done"
                try:
                    y_new = _x.scale_deviation(dae, y_star, cyc.y_cross, f)
                except ValueError:  # the orientation would leave its chart: integrate instead
                    return None
            out.jumps += 1
            # at slow growth a jump's transient weighs 1 / (Re lambda T) in the measured growth: many cycles
            # (SETTLE_BAND; measured, the held helix at 1.1 P_c read 0.57 Re lambda on the second cycle after its
            # jump to 0.046 L, which then entered the Landau fit)
            state["far_jump"], state["g_prev"] = slow, math.nan
            if state["far_jump"]:
                out.far_jumps += 1
            return y_new
        return None
    state["phase"] = "near"  # no more jumps: an overshoot would only have to decay again
    # near the loss of stability the slowest multiplier tends to 1 and an extrapolation multiplies the
    # integration's noise by ~1/(1 - multiplier): tighten IDA's tolerance in proportion (at most to RTOL_MIN)
    mu = out.multiplier
    if math.isfinite(mu) and mu > TIGHTEN_ABOVE:
        new = max(min(state["rtol"], state["rtol0"] * (1.0 - mu) / (1.0 - TIGHTEN_ABOVE)), RTOL_MIN)
        if new < 0.5 * state["rtol"]:
            state["rtol"] = new
            state["rre_off"] = False  # a tighter tolerance: the extrapolation gets another chance
            state["rre_changes"] = []
        out.rtol_used = state["rtol"]
    # reduced-rank extrapolation once enough crossings of plain integration are in hand (not the restart
    # state itself: the first cycle after a restart also carries the restart's own fast transient)
    need = _x.RRE_RANK + 2
    if state.get("rre_off"):
        return _sm.slow_step(out, state, dae, sigma, shape_star)
    if len(seq) >= need + 1 and state["since_restart"] >= need:
        # an extrapolation that did not halve the cycle-to-cycle change over the last two rounds is not
        # working (a direction with a multiplier ~1, e.g. the free swimmer's nutation): plain integration
        hist = state.setdefault("rre_changes", [])
        hist.append(out.change)
        if len(hist) >= 3 and not hist[-1] < 0.5 * hist[-3]:
            state["rre_off"] = True
            return None
        try:
            x_new, _ = _rre_state(dae, seq[-need:])
        except (ValueError, np.linalg.LinAlgError):
            return None
        d_new = float(np.max(np.abs(_shape(dae, x_new) - shape_star)))
        d_old = float(np.max(np.abs(_shape(dae, seq[-1]) - shape_star)))
        # towards the steady state only when it is stable (sigma < 0: the orbit decays, e.g. below a
        # supercritical loss of stability; the extrapolation then lands on it and the decay test ends the run)
        low = 0.0 if sigma < 0 else d_old / _x.RRE_AMPLITUDE_BAND
        if not (np.all(np.isfinite(x_new)) and low <= d_new <= _x.RRE_AMPLITUDE_BAND * d_old):
            return None
        out.extrapolations += 1
        state["far_jump"] = False
        return x_new
    return None


def _linear_rate_and_saturation(out, state, sigma):
    """The growth this run measured in the linear regime (its median; ``sigma`` before any) and the Landau
    saturation fitted against it to the measured cycles (``inf``: none ahead)."""
    g_lin = float(np.median([p[1] for p in out.growth])) if out.growth else sigma
    fit = state["fit"]
    return g_lin, (_x.landau_amplitude([p[0] for p in fit], [p[1] for p in fit], g_lin) if fit else math.inf)


def _rre_state(dae, seq):
    """RRE of the crossing states, its edges given the last state's lengths (the kinematics are made
    consistent at the restart)."""
    X = [np.asarray(y, float) for y in seq]
    x, gamma = _x.rre(X)
    return _x.keep_edge_lengths(dae, x, X[-1]), gamma
