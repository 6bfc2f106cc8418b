"""The attractor of a swimmer whose steady state is lost, at every resolution, with its error estimate.

:func:`find_attractor` starts from the unstable steady state ``y*`` of the base level
perturbed along its unstable mode (:mod:`rodsim.dynamics.mode`; both signs for a real
eigenvalue), follows the DAE to its attractor (:func:`rodsim.dynamics.trajectory.follow`),
and, when that is a periodic orbit,

* repeats it at every refined level of ``numerics`` (``N - 2`` doubled; each from the
  coarser level's orbit, interpolated, and its own steady state, by Newton), and
* once more at the base level with IDA's tolerance divided by :data:`RTOL_REFINE`
  (from the base orbit).

Each reported quantity ``q`` (period, time-averaged speed and rotation rate, their
changes from the rigid swimmer, the amplitudes, the mean tilt) is the Richardson
extrapolation over the levels (:func:`rodsim.steady.extrapolate.combine`) and its
error estimate is the sum of three parts (``error_terms``):

* ``levels``: the extrapolation's own estimate;
* ``time_tolerance``: ``|q(rtol / RTOL_REFINE) - q(rtol)|`` at the base level;
* ``cycles``: the change of ``q`` between the last two cycles (largest over the levels).

Units: SI in everything this module returns.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import deadline as _deadline
from ..status import ATTRACTORS, PERIODIC, SELF_CONTACT, STEADY, UNSETTLED, message
from ..steady.extrapolate import combine
from ..steady.start import interpolate_state
from ..steady.ida import MAX_EDGE_TURN
from ..steady.newton import newton_steady
from . import extrapolation as _x
from . import returnmap as _rm
from .frames import in_rest_gauge, settled_state
from .mode import start_state, unstable_mode
from .trajectory import START_FRACTION, follow
from .transfer import carried_lengths

__all__ = ["Attractor", "find_attractor", "budgeted", "level_start", "landau_rescale", "hopf_multiplier",
           "ATTRACTOR_RTOL", "RTOL_REFINE", "QUANTITIES", "KINDS"]

#: IDA's relative tolerance on the attractor (its absolute one: this times the motion's size)
ATTRACTOR_RTOL = 1e-6
#: the time-tolerance check divides it by this
RTOL_REFINE = 10.0
#: the reported quantities (SI), each with an error estimate
QUANTITIES = ("period", "U_mean", "omega_mean", "delta_U_mean", "delta_omega_mean", "amplitude", "amplitude_s",
              "tilt_mean_deg", "U_min", "U_max", "lab_rate", "force_mean")
KINDS = ATTRACTORS
#: a refined level's start (from the third level on): the coarser level's deviation at the section plus its
#: change from the level before, divided by ``2^LEVEL_ORDER`` (the next change of a sequence converging at that
#: order as the spacing halves; measured order 2: docs/attractor.md 3.1); False: the coarser orbit only
START_PREDICTION = True
LEVEL_ORDER = 2
#: the second level's start scaled to the Landau amplitude at its own growth rate (:func:`landau_rescale`)
LANDAU_LEVEL_START = True
#: frames of the exported period (every other sample)
EXPORT_STRIDE = 2


@dataclass(frozen=True)
class Attractor:
    """What the swimmer does past the loss of its steady state (SI units).

    ``kind`` in :data:`KINDS` (``self_contact``: the rod reached itself or the head; the
    motion is not physical); ``values`` the :data:`QUANTITIES` (periodic) with
    ``error_estimate`` and ``error_terms`` (``levels``, ``time_tolerance``, ``cycles``);
    ``cycles`` the cycles integrated at the base level; ``levels`` one record per
    resolution; ``mode`` the unstable eigenvalue and the growth measured from the
    perturbation; ``frames`` one period of shapes (``t`` [s], body-frame points ``x``
    [m], lab-frame rotation ``Q`` and offset ``x0``: lab = ``Q x + x0``);
    ``y_steady`` (internal): the state a ``steady`` attractor settled on, Newton-polished at the base level (twist
    angles in the rest gauge, the orientation in ``steady_chart``).
    """

    kind: str
    message: str
    values: dict = field(default_factory=dict)
    error_estimate: dict = field(default_factory=dict)
    error_terms: dict = field(default_factory=dict)
    cycles: int = 0
    levels: tuple = ()
    mode: dict = field(default_factory=dict)
    frames: dict | None = None
    wall_time_s: float = 0.0
    y_steady: object = None
    steady_chart: object = None  # (internal) the orientation chart of ``y_steady`` (None: the body's; orientation.py)
    y_cross: object = None  # (internal) the base orbit's crossing state: the next drive's start (continuation)
    self_contact: bool = False
    complete: bool = False  # every level and the tolerance check converged
    provisional: bool = False  # unsettled: ``values`` are the last cycle's (not converged, no error estimate)

    def to_dict(self) -> dict:
        """The ``--json`` record (``frames`` and the internal state left out)."""
        return {
            "attractor": self.kind, "message": self.message, "self_contact": self.self_contact,
            "complete": self.complete, "provisional": self.provisional, "cycles": self.cycles, **{k: self.values.get(k) for k in QUANTITIES},
            "error_estimate": {k: self.error_estimate.get(k) for k in QUANTITIES} if self.error_estimate else None,
            "error_terms": self.error_terms or None, "levels": list(self.levels), "mode": self.mode,
            "wall_time_s": self.wall_time_s,
        }


def _level_values(dae, la) -> dict | None:
    """The :data:`QUANTITIES` of one level's periodic orbit (SI), from its last cycle."""
    c = la.last_cycle
    if c is None:
        return None
    sc = dae.scales
    U0, w0 = dae.rigid_kinematics()
    T = c.period * sc.time
    w = c.w_mean * sc.rate
    return dict(period=T, U_mean=c.U_mean * sc.speed, omega_mean=w, delta_U_mean=(c.U_mean - U0) * sc.speed,
                delta_omega_mean=(c.w_mean - w0) * sc.rate, amplitude=c.amplitude * sc.length,
                amplitude_s=c.amplitude_s * sc.length, tilt_mean_deg=math.degrees(c.tilt_mean),
                U_min=c.U_range[0] * sc.speed, U_max=c.U_range[1] * sc.speed,
                force_mean=c.force_mean * sc.force if math.isfinite(c.force_mean) else None,
                # the rate at which the orbit's pattern turns in the lab: the body turns at omega_mean about
                # e_z, the pattern at sense 2 pi/T in the body frame
                lab_rate=w + la.sense * 2.0 * math.pi / T)


def _cycle_change(dae, la) -> dict:
    """``|q(last cycle) - q(the cycle before)|`` for every quantity (both cycles of plain integration), times
    the geometric tail ``mu / (1 - mu)`` when the changes decay with the multiplier ``mu`` (near the loss of
    stability ``mu -> 1``: agreeing cycles are then further from the orbit than their change)."""
    cs = [c for c in la.cycles if not c.after_restart]
    if len(cs) < 2 or cs[-1] is not la.last_cycle:
        return {}
    if la.window >= 3 and len(cs) >= la.window:
        return _window_change(dae, la, cs[-la.window:])
    a = _level_values(dae, _Proxy(cs[-2], la.sense))
    b = _level_values(dae, _Proxy(cs[-1], la.sense))
    f = max(1.0, la.tail_factor)
    return {k: f * abs(b[k] - a[k]) for k in b if b[k] is not None and a[k] is not None}


def _window_change(dae, la, cs) -> dict:
    """The ``cycles`` term of a level accepted on a window's trend (``slowmode.window_accepted``): per
    quantity, the least-squares slope over the window's cycles times the tail (the remaining distance of a
    geometric sequence) plus the cycles' scatter about that line (the last cycle, whose values are reported,
    is one draw of it)."""
    vals = [_level_values(dae, _Proxy(c, la.sense)) for c in cs]
    f = max(1.0, la.tail_factor)
    out = {}
    for k in vals[-1]:
        if all(v[k] is not None for v in vals):
            slope, noise = _rm.trend([v[k] for v in vals])
            out[k] = f * abs(float(slope)) + float(noise)
    return out


@dataclass
class _Proxy:
    last_cycle: object
    sense: float = 0.0


def _level_record(dae, la, vals, role: str) -> dict:
    return dict(nodes=dae.N, role=role, attractor=la.kind, message=la.message, cycles=len(la.cycles),
                jumps=la.jumps, extrapolations=la.extrapolations, restarts=la.restarts, change=la.change,
                multiplier=la.multiplier, tail_factor=la.tail_factor, rtol=la.rtol_used,
                slow_steps=la.slow_steps, slow_multiplier=la.slow_multiplier, window=la.window,
                period_change=la.period_change, newton_policy=la.newton_policy, nfev=la.counters.nfev,
                njev=la.counters.njev, wall_time_s=la.wall_time_s, closest_contact_radii=la.closest_contact,
                **(vals or {}))


def _frames(dae, la) -> dict | None:
    """One period of the base orbit: body-frame points and the lab-frame placement (SI)."""
    c = la.last_cycle
    if c is None or not c.states:
        return None
    sc = dae.scales
    states = c.states[::EXPORT_STRIDE]
    if states[-1] is not c.states[-1]:
        states.append(c.states[-1])
    t = np.array([s[0] for s in states]) - states[0][0]
    pts, V, Om = [], [], []
    for _, y in states:
        st = dae.unpack(y)
        pts.append(dae.points(st.X))
        V.append(np.asarray(st.V, float))
        Om.append(np.asarray(st.Omega, float))
    pts, V, Om = np.array(pts), np.array(V), np.array(Om)
    Q, x0 = _lab_motion(t, V, Om)
    return dict(t=t * sc.time, x=pts * sc.length, Q=Q, x0=x0 * sc.length, U=V[:, 2] * sc.speed,
                omega=Om[:, 2] * sc.rate, period=c.period * sc.time)


def _lab_motion(t, V, Om, substeps: int = 8):
    """``Q(t)``, ``x0(t)`` with ``Qdot = Q [Omega]x``, ``x0dot = Q V`` (body-frame ``V``, ``Omega`` at ``t``,
    linear between), ``Q(0) = I``, ``x0(0) = 0``: RK4 on ``substeps`` per interval, re-orthonormalised."""
    def skew(w):
        return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])

    Q = [np.eye(3)]
    x0 = [np.zeros(3)]
    for k in range(len(t) - 1):
        q, x = Q[-1].copy(), x0[-1].copy()
        h = (t[k + 1] - t[k]) / substeps
        for j in range(substeps):
            def f(s, q_):
                lam = (s - t[k]) / (t[k + 1] - t[k])
                w = (1 - lam) * Om[k] + lam * Om[k + 1]
                v = (1 - lam) * V[k] + lam * V[k + 1]
                return q_ @ skew(w), q_ @ v
            s0 = t[k] + j * h
            k1q, k1x = f(s0, q)
            k2q, k2x = f(s0 + h / 2, q + h / 2 * k1q)
            k3q, k3x = f(s0 + h / 2, q + h / 2 * k2q)
            k4q, k4x = f(s0 + h, q + h * k3q)
            q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            x = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            u, _, vt = np.linalg.svd(q)
            q = u @ vt
        Q.append(q)
        x0.append(x)
    return np.array(Q), np.array(x0)


def _steady_scale(dae, y_star) -> float:
    """The largest displacement of a reported point of the steady state (units of L)."""
    return float(np.max(np.linalg.norm(dae.point_displacements_of(dae.unpack(y_star).dX), axis=1)))


def budgeted(numerics, search) -> Attractor:
    """``search(deadline)`` (a :func:`find_attractor` call) on the attractor's own budget.

    The budget is ``numerics.attractor_wall_time_max`` seconds from now, made active by
    :func:`rodsim.deadline.within`: an enclosing budget that ends earlier stays in force, and ``deadline``
    is whichever ends first (the search stops there, ``unsettled`` with what it has). The budget running
    out inside an uninterruptible operation (:class:`rodsim.deadline.WallTimeExceeded`) is an
    ``unsettled`` attractor when it is this budget's; an enclosing budget's passes on to whoever set it.
    Any other exception of the search is an ``unsettled`` attractor saying so (the steady state stands).
    """
    budget_s = numerics.attractor_wall_time_max
    with _deadline.within(time.perf_counter() + budget_s, budget_s) as budget:
        try:
            return search(budget.deadline)
        except _deadline.WallTimeExceeded as e:
            if not budget.owns(e):
                raise
            return Attractor(UNSETTLED, message("attractor_wall_time_out", budget=budget_s, where=e.what))
        except Exception as e:  # noqa: BLE001 - the steady-state result stands; the attractor's failure is reported
            return Attractor(UNSETTLED, message("attractor_raised", kind=type(e).__name__, error=e))


def find_attractor(swimmer, numerics, dae, y_star, lam_guess: complex, *, deadline: float, levels: bool = True,
                   rtol: float = ATTRACTOR_RTOL, on_cycle=None, start_fraction: float = START_FRACTION,
                   y_start=None, period_guess: float | None = None) -> Attractor:
    """The attractor from the steady state ``y_star`` of ``dae`` (the base level) left along its rightmost mode.

    Parameters
    ----------
    swimmer, numerics : the case (the refined levels are ``numerics.level_nodes(swimmer)``).
    dae, y_star : the base level and its steady state (scaled unknowns).
    lam_guess : the rightmost eigenvalue, non-dimensional (refined here).
    deadline : ``time.perf_counter()`` value; what is not done by then is reported as not done.
    levels : repeat a periodic orbit at the refined levels and with the refined tolerance.
    y_start, period_guess : start from this state instead (a neighbouring drive's orbit, continuation);
        ``period_guess`` non-dimensional.
    """
    t0 = time.perf_counter()
    sc = dae.scales
    mode = unstable_mode(dae, y_star, lam_guess)
    period = mode.period if period_guess is None else float(period_guess)
    if not math.isfinite(period):
        # a real eigenvalue: no turning to sample by; the slowest relaxation sets the clock instead
        from ..steady.relax import relaxation_time

        period = 2.0 * math.pi * relaxation_time(dae)
    mrec = dict(growth_rate=mode.lam.real * sc.rate, frequency=abs(mode.lam.imag) * sc.rate,
                period_linear=period * sc.time if mode.is_complex else None, eigenvector_residual=mode.residual,
                eigenvalue_error=mode.error * sc.rate)
    runs = []
    # the tail's multiplier at every level is at least the Hopf normal form's (LevelAttractor.tail_factor)
    mu_hopf = hopf_multiplier(mode.lam.real, period)
    if y_start is not None:
        la = follow(dae, numerics, y_star, y_start, sigma=mode.lam.real, period=period, deadline=deadline,
                    rtol=rtol, linear_start=False, on_cycle=on_cycle, multiplier_prior=mu_hopf,
                    multiplier_floor=mu_hopf)
        runs.append((1.0, la))
    else:
        size = start_fraction * _steady_scale(dae, y_star)
        for sign in mode.signs:
            y0 = start_state(dae, y_star, mode, size, sign=sign)
            la = follow(dae, numerics, y_star, y0, sigma=mode.lam.real, period=period, deadline=deadline, rtol=rtol,
                        on_cycle=on_cycle, multiplier_prior=mu_hopf, multiplier_floor=mu_hopf)
            runs.append((sign, la))
    sign, base = runs[0]
    growth = [g for _, g in base.growth]
    if growth:
        mrec["growth_measured"] = float(np.mean(growth)) * sc.rate
        mrec["growth_measured_spread"] = float(np.max(growth) - np.min(growth)) * sc.rate if len(growth) > 1 else None
        mrec["growth_cycles"] = len(growth)
    vals0 = _level_values(dae, base) if base.kind == PERIODIC else None
    recs = [_level_record(dae, base, vals0, "base")]
    if len(runs) > 1:
        other = runs[1][1]
        recs.append(_level_record(dae, other, _level_values(dae, other) if other.kind == PERIODIC else None,
                                  "base, opposite sign"))
    frames = _frames(dae, base) if base.kind == PERIODIC else None
    contact = base.kind == SELF_CONTACT
    if base.kind == STEADY:
        settled = settled_state(base)
        if settled is not None:
            return _steady_attractor(swimmer, numerics, dae, y_star, base, settled, levels=levels, recs=recs,
                                     mrec=mrec, t0=t0)
    if base.kind != PERIODIC:
        msg = base.message
        if len(runs) > 1 and runs[1][1].kind != base.kind:
            msg += f" (from the opposite perturbation: {runs[1][1].kind}: {runs[1][1].message})"
        # unsettled: the last cycle of plain integration says how far it got (no error estimate: not converged)
        last = [c for c in base.cycles if not c.after_restart]
        prov = _level_values(dae, _Proxy(last[-1], base.sense)) if base.kind == UNSETTLED and last else {}
        if prov:
            msg += "; the values are the last cycle's, provisional"
        return Attractor(base.kind, msg, cycles=len(base.cycles), levels=tuple(recs), mode=mrec,
                         wall_time_s=time.perf_counter() - t0, self_contact=contact,
                         y_steady=None, values=prov, complete=False, provisional=bool(prov))
    # the refined levels, each from the coarser orbit
    per_level = [(dae, base, vals0)]
    stars = [np.asarray(y_star, float)]
    notes = []
    # every level at the base orbit's tolerance (tightened there, 2.4) or tighter: the tolerance check measures the
    # time error at the base's, so a looser refined level would carry an error that no term counts (measured:
    # abf 1.2 P_c, the 770-node level accepted at 1e-6 against the base's 1.65e-7; Salmonella 45 deg 1.5 P_c the
    # refined levels at 1e-6 against 1e-8)
    r_base = base.rtol_used if math.isfinite(base.rtol_used) else rtol
    # the refined levels and the tolerance check are accepted before they measure their own slowest multiplier
    mu_prior = base.multiplier if math.isfinite(base.multiplier) else hopf_multiplier(
        mode.lam.real, base.last_cycle.period)
    if levels and numerics.extrapolate:
        Ns = numerics.level_nodes(swimmer)
        prev_dae, prev_la, prev_star = dae, base, np.asarray(y_star, float)
        from ..swimmer import SwimmerDAE

        for N in Ns[1:]:
            if time.perf_counter() > deadline:
                notes.append(f"level N = {N} not computed (wall-clock budget)")
                break
            d = SwimmerDAE(swimmer, dataclasses.replace(numerics, nodes=N))
            nr = newton_steady(d, interpolate_state(prev_dae, prev_star, d), tol=numerics.newton_tol)
            if not nr.converged:
                notes.append(f"level N = {N}: its steady state not found ({nr.message})")
                break
            # the coarser orbit's deviation from its own steady state, on this level's steady state: both steady
            # states are consistent at their resolution, so only the deviation carries interpolation error (the
            # interpolated orbit itself stopped IDA at its first sample, abf 6 per turn, 98 nodes, after the merge
            # of issue 24). Every level crosses the base level's section plane, so with two coarser levels the
            # deviation at the crossing is extrapolated to this one at the levels' order (LEVEL_ORDER)
            # (the levels are interpolated in their rest gauges: a re-based search's crossing converted back)
            yc = in_rest_gauge(prev_la, prev_la.y_cross)
            if yc is None:
                notes.append(f"level N = {N} not computed: the coarser orbit's edges turn past "
                             f"{math.degrees(MAX_EDGE_TURN):.0f} deg from their rest tangents, where no twist angle "
                             f"of the rest gauge interpolates it, or its orientation lies 90 deg or more from the "
                             f"body's axis, outside the rest gauge's chart")
                break
            dev = interpolate_state(prev_dae, yc, d) - interpolate_state(prev_dae, prev_star, d)
            if len(per_level) >= 2 and START_PREDICTION:
                d1, la1, star1 = per_level[-2][0], per_level[-2][1], stars[-2]
                dev1 = interpolate_state(d1, in_rest_gauge(la1, la1.y_cross), d) - interpolate_state(d1, star1, d)
                dev = dev + (dev - dev1) / 2.0**LEVEL_ORDER
            y0 = level_start(prev_dae, yc, prev_star, d, nr.y, dev)
            scale = 1.0
            if len(per_level) == 1 and LANDAU_LEVEL_START:
                y0, scale = landau_rescale(d, nr.y, y0, mode.lam)
            la = follow(d, numerics, nr.y, y0, sigma=mode.lam.real, period=prev_la.last_cycle.period,
                        deadline=deadline, rtol=min(rtol, r_base), linear_start=False, keep_last=False,
                        on_cycle=on_cycle, plane=base.plane, multiplier_prior=mu_prior,
                        multiplier_floor=mu_hopf)
            v = _level_values(d, la) if la.kind == PERIODIC else None
            recs.append(dict(_level_record(d, la, v, "level"), start_scale=scale))
            if la.kind != PERIODIC:
                notes.append(f"level N = {N}: {la.kind} ({la.message})")
                break
            per_level.append((d, la, v))
            stars.append(nr.y)
            prev_dae, prev_la, prev_star = d, la, nr.y
    # the time tolerance: the base orbit again at rtol / RTOL_REFINE
    tight = None
    if levels and time.perf_counter() < deadline:
        lt = follow(dae, numerics, y_star, base.y_cross, sigma=mode.lam.real, period=base.last_cycle.period,
                    deadline=deadline, rtol=r_base / RTOL_REFINE, linear_start=False, keep_last=False,
                    on_cycle=on_cycle, plane=base.plane, multiplier_prior=mu_prior,
                    multiplier_floor=mu_hopf, start_ref=base.ref)
        vt = _level_values(dae, lt) if lt.kind == PERIODIC else None
        recs.append(_level_record(dae, lt, vt, f"base, rtol / {RTOL_REFINE:g}"))
        if vt is not None:
            tight = vt
        else:
            notes.append(f"tolerance check: {lt.kind} ({lt.message})")
    elif levels:
        notes.append("tolerance check not computed (wall-clock budget)")
    values, err, terms = _combine(per_level, vals0, tight)
    n_levels = len(numerics.level_nodes(swimmer)) if numerics.extrapolate else 1
    complete = len(per_level) == n_levels and tight is not None
    msg = (f"periodic orbit: period {values['period']:.6g} s, amplitude {values['amplitude']:.4g} m (free end), "
           f"U_mean {values['U_mean']:.6g} m/s after {len(base.cycles)} cycles ({base.message})")
    if len(per_level) > 1:
        msg += f"; extrapolated from N = {', '.join(str(d.N) for d, _, _ in per_level)}"
    if notes:
        msg += "; " + "; ".join(notes)
    return Attractor(PERIODIC, msg, values=values, error_estimate=err, error_terms=terms, cycles=len(base.cycles),
                     levels=tuple(recs), mode=mrec, frames=frames, wall_time_s=time.perf_counter() - t0,
                     complete=complete, y_cross=in_rest_gauge(base, base.y_cross))


def _steady_values(dae, y, y_star) -> dict:
    """The :data:`QUANTITIES` of a steady state ``y`` (SI) as an attractor's: its speed and rotation rate (the
    averages), the free end's and the largest distance of a reported point from the unstable steady state
    ``y_star`` (the amplitudes; its positions only, so its orientation may be in another chart), its tilt, the lab
    rate of a shape fixed in the body (``omega``); no period."""
    from ..steady.fields import steady_fields

    sc = dae.scales
    U0, w0 = dae.rigid_kinematics()
    st = dae.unpack(y)
    P, Ps = dae.points(st.X), dae.points(dae.unpack(y_star).X)
    dev = np.sqrt(np.sum((P - Ps) ** 2, axis=1))
    n = np.asarray(st.n, float)
    w = st.w * sc.rate
    force = steady_fields(dae, y)["force_applied"] if getattr(dae, "held", False) else None
    return dict(period=None, U_mean=st.U * sc.speed, omega_mean=w, delta_U_mean=(st.U - U0) * sc.speed,
                delta_omega_mean=(st.w - w0) * sc.rate, amplitude=float(dev[-1]) * sc.length,
                amplitude_s=float(np.max(dev)) * sc.length,
                tilt_mean_deg=math.degrees(math.atan2(math.hypot(n[0], n[1]), n[2])),
                U_min=st.U * sc.speed, U_max=st.U * sc.speed, force_mean=force, lab_rate=w)


def _steady_attractor(swimmer, numerics, dae, y_star, base, settled, *, levels: bool, recs: list, mrec: dict,
                      t0: float) -> Attractor:
    """A ``steady`` attractor polished and checked as any steady state (issue 21 item 1): Newton from the state
    the search settled on, the stability verdict of the base level, and the refined levels (each by Newton from
    the coarser one, interpolated, and its own unstable steady state for the amplitudes), Richardson-extrapolated.
    Its error estimate is the levels' (a Newton-polished state carries no time-tolerance or cycle term: both 0).
    A swimmer that turned over keeps the chart it settled in on every level (:mod:`rodsim.orientation`)."""
    from ..steady import stability as _S
    from ..swimmer import SwimmerDAE

    y0, ref = settled
    rest = dae.ref
    notes = []
    try:
        dae.ref = ref
        nr = newton_steady(dae, y0, tol=numerics.newton_tol)
        if not nr.converged:
            return Attractor(STEADY, f"{base.message}; Newton did not polish it ({nr.message}): not checked",
                             cycles=len(base.cycles), levels=tuple(recs), mode=mrec,
                             wall_time_s=time.perf_counter() - t0, y_steady=y0, steady_chart=ref.e_chart)
        stab = _S.assess(dae, nr.y)
        per = [_steady_values(dae, nr.y, y_star)]
    finally:
        dae.ref = rest
    nodes = [dae.N]
    prev_dae, prev_y, prev_star = dae, nr.y, np.asarray(y_star, float)
    if levels and numerics.extrapolate and stab.verdict == "stable":
        for N in numerics.level_nodes(swimmer)[1:]:
            d = SwimmerDAE(swimmer, dataclasses.replace(numerics, nodes=N))
            ns = newton_steady(d, interpolate_state(prev_dae, prev_star, d), tol=numerics.newton_tol)
            # the interpolation copies the kinematic block and reads only the shape: the orientation keeps its chart
            y_in = interpolate_state(prev_dae, prev_y, d)
            d_rest = d.ref
            d.ref = dataclasses.replace(d_rest, e_chart=ref.e_chart)
            try:
                nl = newton_steady(d, y_in, tol=numerics.newton_tol)
                ok = ns.converged and nl.converged
                if ok:
                    per.append(_steady_values(d, nl.y, ns.y))
                    nodes.append(N)
            finally:
                d.ref = d_rest
            if not ok:
                notes.append(f"level N = {N}: Newton did not converge "
                             f"({(ns if not ns.converged else nl).message})")
                break
            prev_dae, prev_y, prev_star = d, nl.y, ns.y
    values, err, terms = {}, {}, {}
    for q in QUANTITIES:
        seq = [v[q] for v in per]
        if any(x is None for x in seq):
            values[q], err[q], terms[q] = None, None, None
            continue
        R, e_lv = (combine(seq)[:2] if len(seq) > 1 else (seq[0], None))
        values[q] = float(R)
        terms[q] = dict(levels=e_lv, time_tolerance=0.0, cycles=0.0)
        err[q] = None if e_lv is None else float(e_lv)
    n_levels = len(numerics.level_nodes(swimmer)) if numerics.extrapolate else 1
    complete = len(per) == n_levels and stab.verdict == "stable"
    growth = f"{stab.growth_rate:.4g} 1/s" if stab.growth_rate is not None else "undecided"
    msg = (f"another steady state, {stab.verdict} (rightmost eigenvalue's real part {growth}): U {values['U_mean']:.6g} "
           f"m/s, tilt {values['tilt_mean_deg']:.4g} deg, the free end {values['amplitude']:.4g} m from its unstable "
           f"steady position ({base.message})")
    if len(per) > 1:
        msg += f"; extrapolated from N = {', '.join(str(n) for n in nodes)}"
    if notes:
        msg += "; " + "; ".join(notes)
    recs = list(recs)
    recs[0] = dict(recs[0], steady_stability=stab.verdict, steady_growth_rate=stab.growth_rate, **per[0])
    recs[1:1] = [dict(nodes=n, role="level", attractor=STEADY, method="newton", **v) for n, v in zip(nodes[1:], per[1:])]
    return Attractor(STEADY, msg, values=values, error_estimate=err if complete else {}, error_terms=terms,
                     cycles=len(base.cycles), levels=tuple(recs), mode=mrec, wall_time_s=time.perf_counter() - t0,
                     complete=complete, provisional=False, y_steady=nr.y, steady_chart=ref.e_chart)


def hopf_multiplier(sigma: float, period: float) -> float:
    """The slowest multiplier of the return map before one is measured: ``exp(-2 sigma T)``, the amplitude's.

    Near a supercritical Hopf point the amplitude obeys ``A' = sigma A - c A^3`` and relaxes to the orbit at
    ``-2 sigma`` (``sigma = Re lambda``). Measured (the ratio of successive changes, abf axial): 0.9931, 0.9835,
    0.9653 at 1.1, 1.2, 1.5 P_c against 0.9911, 0.9847, 0.9681. Salmonella 45 deg at 1.5 P_c measured none (26
    cycles, one extrapolation) and its levels were accepted with the tail taken as 1, their ``cycles`` terms
    1/25 of the remaining distance: 9.5 error estimates away from a run with every tolerance divided by 10.
    ``nan`` when ``sigma <= 0`` or ``period`` is not finite (no orbit to relax to).
    """
    if not (sigma > 0 and math.isfinite(period) and period > 0):
        return math.nan
    return math.exp(-2.0 * sigma * period)


def level_start(coarse, y_cross, y_star_c, fine, y_star_f, dev) -> np.ndarray:
    """A refined level's start: its steady state ``y_star_f`` plus the deviation ``dev`` (the coarser orbit's at
    the section, interpolated), each edge given its steady length times the coarser orbit's stretch there.

    The deviation is a difference of positions; added to a steady state that differs from the interpolated
    coarse one by the discretisation error (``O(h^2)``, ~1e-3 of an edge's direction), it stretches an edge
    that the orbit has turned by ``theta`` by about that error times ``theta``. Measured on Salmonella 45 deg at
    1.5 P_c (290 nodes, edges turned by up to 62 deg): 2.6e-3 against the orbit's own 1.4e-6, a stiff
    stretching transient on which IDA's corrector failed at t = 0 with the stored Jacobian (the refined level,
    hence the error bars, were lost); with the lengths set, the level started and converged (7 cycles at rtol 1e-6).
    """
    return _x.with_edge_lengths(fine, np.asarray(y_star_f, float) + dev,
                                carried_lengths(coarse, y_cross, y_star_c, fine, y_star_f))


def landau_rescale(fine, y_star_f, y0, lam_c: complex):
    """``(y0 with its deviation from y_star_f scaled by f, f)``, ``f = sqrt(Re lambda_f / Re lambda_c)``: the
    Landau amplitude ``A^2 = -Re lambda / c`` of the orbit at the fine level's growth rate ``lambda_f`` (its
    unstable mode, refined from the coarse level's ``lam_c``), ``c`` taken as the coarse level's.

    The second level has no order-2 prediction of its orbit (one coarser level only), and its orbit differs from
    the coarser one mostly along the slowest multiplier, the amplitude's. Measured: abf 1.2 P_c, Re lambda
    386/194 nodes 1.0407 (f = 1.0202) against the orbits' amplitude ratio 1.0242; Salmonella 45 deg 1.5 P_c,
    290/146 nodes 1.0177 (f = 1.0088) against 1.0120: 74-83% of the step along the slow mode. ``f = 1`` when
    either growth rate is not positive or the scaled orientation would leave its chart.
    """
    m = unstable_mode(fine, y_star_f, lam_c)
    if not (m.lam.real > 0 and lam_c.real > 0):
        return y0, 1.0
    f = math.sqrt(m.lam.real / lam_c.real)
    try:
        return _x.scale_deviation(fine, y_star_f, y0, f), f
    except ValueError:
        return y0, 1.0


def _combine(per_level, vals0, tight):
    """Values, error estimates and their terms from the levels' values, the tolerance check and the cycles."""
    values, err, terms = {}, {}, {}
    changes = [_cycle_change(d, la) for d, la, _ in per_level]
    for q in QUANTITIES:
        seq = [v[q] for _, _, v in per_level]
        if any(x is None for x in seq):
            values[q], err[q], terms[q] = None, None, None
            continue
        if len(seq) > 1:
            R, e_lv, _ = combine(seq)
        else:
            R, e_lv = seq[0], None
        e_t = abs(tight[q] - vals0[q]) if tight is not None and tight[q] is not None else None
        e_c = max((c.get(q) or 0.0 for c in changes), default=0.0)
        values[q] = float(R)
        terms[q] = dict(levels=e_lv, time_tolerance=e_t, cycles=e_c)
        err[q] = None if (e_lv is None or e_t is None) else float(e_lv + e_t + e_c)
    # the lab rate omega_mean + sense 2 pi/T is the small difference of two large rates: its own three terms can
    # cancel where the errors of its parts do not, so it is at least the sum of its parts' estimates. Measured
    # (abf 1.2 P_c, against a run with rtol, CYCLE_TOL and TAIL_TOL / 10: scripts/attractor_reference.py): its own
    # terms 0.0149 rad/s against an actual difference of 0.026 rad/s
    e_w, e_T, T = err.get("omega_mean"), err.get("period"), values.get("period")
    if err.get("lab_rate") is not None and e_w is not None and e_T is not None and T:
        err["lab_rate"] = max(err["lab_rate"], float(e_w + 2.0 * math.pi * e_T / T**2))
    return values, err, terms
