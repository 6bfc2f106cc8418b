"""A Poincare section of the body-frame trajectory, and what each cycle between two crossings measures.

The unstable mode of the whirling filament turns its free end about the helix axis
(at ``-Im lambda`` in the body frame, nearly fixed in the lab), and the attractor
keeps doing so at a large amplitude (docs/attractor.md). The section is the
half-plane through the axis-parallel line ``p_c + R e_z`` (``p_c`` the centre the
end turns about: the steady end at the start, the mean end position of a cycle
later), normal to ``n`` (horizontal), on the side ``m = e_z x n`` of the centre:

    g(y) = n . (p_end(y) - p_c) = 0,   m . (p_end - p_c) > 0,   sign(dg/dt) = sense

``p_end`` (the free end ``s = L``) is linear in the unknowns and its rate linear in
theirs, so ``g`` and ``dg/dt`` are known at every sample and the crossing time is
the root of their cubic Hermite interpolant; the state there is the cubic Hermite
interpolant of the states and rates of the two samples (error ``O(dt^4)``, with 64
samples per period ``1e-7`` of the amplitude).

A :class:`Cycle` between two crossings holds its period, the means of the speed, the
rotation rate and (free motion) the tilt of the rotation axis over the cycle
(integrals of the cubic Hermite interpolants of the samples, exact to ``O(dt^4)``),
the amplitude (the largest distance of the free end from its unstable steady position,
and the largest over ``s`` of any point's, refined between samples), and its crossing
state for the return map (:mod:`rodsim.dynamics.extrapolation`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Observer", "Section", "Cycle", "hermite", "SUBSAMPLES"]

#: sub-samples per sample interval where maxima are refined on the Hermite interpolant
SUBSAMPLES = 8


def hermite(t0, t1, f0, f1, d0, d1, t):
    """The cubic Hermite interpolant of values ``f`` and derivatives ``d`` at ``t0``, ``t1``, at ``t`` (arrays ok)."""
    h = t1 - t0
    s = (np.asarray(t, float) - t0) / h
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    f0, f1, d0, d1 = (np.asarray(a, float) for a in (f0, f1, d0, d1))
    if np.ndim(t) == 0:
        return h00 * f0 + h10 * h * d0 + h01 * f1 + h11 * h * d1
    ex = (slice(None),) + (None,) * f0.ndim
    return h00[ex] * f0 + h10[ex] * h * d0 + h01[ex] * f1 + h11[ex] * h * d1


def _hermite_integral(t0, t1, f0, f1, d0, d1):
    """The integral of the cubic Hermite interpolant over ``[t0, t1]``."""
    h = t1 - t0
    return h * (f0 + f1) / 2.0 + h * h * (d0 - d1) / 12.0


@dataclass
class Observation:
    """What one sample measures (non-dimensional, body frame)."""

    t: float
    y: np.ndarray
    yp: np.ndarray
    end: np.ndarray  # (3,) free end position
    end_rate: np.ndarray  # (3,)
    U: float  # axial: U; free: V . n
    w: float  # axial: omega; free: Omega . n
    U_rate: float
    w_rate: float
    tilt: float  # angle (rad) of the rotation axis from e_z (axial: 0)
    P: np.ndarray  # (N, 3) reported points
    Pd: np.ndarray  # (N, 3) their rates
    deviation: np.ndarray  # (N,) distance of each reported point from its unstable steady position
    force: float = math.nan  # rotation mode, translation held: the axial force that holds the swimmer


class Observer:
    """The observables of a sample of ``dae``'s trajectory, against the unstable steady state ``y_star``."""

    def __init__(self, dae, y_star):
        self.dae = dae
        self.y_star = np.array(y_star, float)
        st = dae.unpack(self.y_star)
        self.points_star = dae.points(st.X)
        self.end_star = self.points_star[-1].copy()

    def _points_and_rates(self, y, yp):
        d = self.dae
        st = d.unpack(y, yp)
        P = d.points(st.X)
        # the rate of the reported points: points() is affine in X, so apply its linear part to Xd
        Pd = d.points(st.Xd + d.ref.x) - d.points(d.ref.x)
        return st, P, Pd

    def observe(self, t, y, yp) -> Observation:
        st, P, Pd = self._points_and_rates(y, yp)
        U_rate, w_rate = self._kin_rates(y, yp)
        n = np.asarray(st.n, float)
        tilt = math.atan2(math.hypot(n[0], n[1]), n[2])
        dev = np.sqrt(np.sum((P - self.points_star) ** 2, axis=1))
        force = math.nan
        if getattr(self.dae, "held", False):
            # the holding force balances the fluid's z force on the moving filament (U = 0: the head's is zero)
            _, _, Ft, _ = self.dae.hydro.loads(st.X, st.Xd, st.thd, st.V, st.Omega)
            force = -float(Ft[2])
        return Observation(float(t), np.array(y, float), np.array(yp, float), P[-1].copy(), Pd[-1].copy(),
                           float(st.U), float(st.w), U_rate, w_rate, tilt, P, Pd, dev, force)

    def _kin_rates(self, y, yp):
        """``dU/dt``, ``domega/dt`` from IDA's rates of the kinematic unknowns (axial: direct; free: by the chain rule)."""
        d = self.dae
        if not d.free:
            return float(yp[d.iU]), float(yp[d.iW])
        eps = 1e-7
        k = np.array(y[d.kin_idx], float)
        kd = np.array(yp[d.kin_idx], float)
        try:
            s0 = d.kinematics_of(k)
            s1 = d.kinematics_of(k + eps * kd)
        except ValueError:
            return math.nan, math.nan
        U0, w0 = float(s0[0] @ s0[3]), float(s0[1] @ s0[3])
        U1, w1 = float(s1[0] @ s1[3]), float(s1[1] @ s1[3])
        return (U1 - U0) / eps, (w1 - w0) / eps


@dataclass
class Cycle:
    """One cycle between two section crossings (non-dimensional; lengths in ``L``)."""

    t0: float
    period: float
    U_mean: float
    w_mean: float
    tilt_mean: float  # rad
    amplitude: float  # max |p_end - p_end*| over the cycle
    amplitude_s: float  # max over s and t of |x(s, t) - x*(s)|
    U_range: tuple  # (min, max) over the samples
    force_mean: float  # rotation mode, held: the mean holding force (nan otherwise)
    y_cross: np.ndarray  # the state at the cycle's closing crossing (the return map's image)
    radius: float  # |p_end - p_c| at the closing crossing (the section's coordinate)
    samples: int
    states: list = field(default_factory=list, repr=False)  # (t, y) of the samples, kept for the last cycle only
    after_restart: bool = False  # opened at a restart (its statistics carry the restart's transient)


class Section:
    """Crossings of the half-plane section and the cycles between them.

    ``centre`` (3,), ``normal`` (3, horizontal unit) and ``sense`` (+1 or -1) define it;
    :meth:`define` places it through the current sample. Feed every :class:`Observation`
    to :meth:`add`; it returns a :class:`Cycle` when a crossing closes one.
    """

    def __init__(self, keep_states: bool = False, min_period: float = 0.0):
        self.min_period = float(min_period)  # crossings closer than this to the cycle's opening are ignored
        self.centre = None
        self.normal = None
        self.side = None
        self.sense = 0.0
        self.prev: Observation | None = None
        self.open_t = None  # time of the last crossing (a cycle is open from it)
        self.open_y = None
        self._acc = None
        self.keep_states = keep_states
        self.crossings = 0

    # --- definition -----------------------------------------------------------------------
    def define(self, obs: Observation, centre, sense: float):
        """The section through ``obs``'s free end about ``centre``, turning with ``sense`` (+1: anticlockwise about z)."""
        c = np.asarray(centre, float)
        d = obs.end - c
        d[2] = 0.0
        r = float(np.linalg.norm(d))
        if not r > 0.0:
            raise ValueError("the free end is on the section's axis")
        m = d / r
        self.centre, self.side = c, m
        self.normal = np.array([-m[1], m[0], 0.0])  # e_z x m: g grows when the end turns anticlockwise
        self.sense = 1.0 if sense >= 0 else -1.0
        self.prev = obs
        self.open_t, self.open_y = None, None
        self._acc = None
        self.crossings = 0

    def define_plane(self, centre, normal, side, sense: float):
        """The half-plane through ``centre`` normal to ``normal`` (horizontal unit) on the side ``side``."""
        self.centre = np.asarray(centre, float).copy()
        self.normal, self.side = np.asarray(normal, float).copy(), np.asarray(side, float).copy()
        self.sense = 1.0 if sense >= 0 else -1.0
        self.prev, self.open_t, self.open_y, self._acc = None, None, None, None
        self.crossings = 0

    def open_cycle(self, obs: Observation, points_star):
        """Open a cycle at ``obs`` (a restart on, or a definition through, the section), closing none."""
        self._points_star = np.asarray(points_star, float)
        self._end_star = self._points_star[-1]
        self.prev = obs
        oc = dict(end=obs.end, U=obs.U, w=obs.w, tilt=obs.tilt, dev_max=float(np.max(obs.deviation)), force=obs.force)
        self._start_acc(obs.t, np.array(obs.y, float), oc)

    def g(self, obs: Observation):
        return float(self.normal @ (obs.end - self.centre)), float(self.normal @ obs.end_rate)

    # --- accumulation ------------------------------------------------------------------------
    def _start_acc(self, t, y_c, obs_c):
        self._acc = dict(t0=t, U=0.0, w=0.0, tilt=0.0, F=0.0, amp=float(np.linalg.norm(obs_c["end"] - self._end_star)),
                         amp_s=obs_c["dev_max"], Umin=obs_c["U"], Umax=obs_c["U"], n=0,
                         states=[(t, y_c)] if self.keep_states else [])

    def add(self, obs: Observation, points_star, observer=None) -> Cycle | None:
        """Take the next sample; a :class:`Cycle` when a crossing closed one, else ``None``.

        ``points_star``: the reported points of the unstable steady state (amplitudes are
        distances from them); ``observer`` (:class:`Observer`) measures the crossing state.
        """
        self._points_star = np.asarray(points_star, float)
        self._end_star = self._points_star[-1]
        prev, self.prev = self.prev, obs
        if prev is None or self.normal is None:
            return None
        g0, dg0 = self.g(prev)
        g1, dg1 = self.g(obs)
        out = None
        tc = self._crossing(prev, obs, g0, g1, dg0, dg1)
        if tc is not None and self._acc is not None and tc - self._acc["t0"] < self.min_period:
            tc = None  # a restart's own crossing (the state sits on the section to round-off)
        if tc is None:
            if self._acc is not None:
                self._accumulate(prev, obs, prev.t, obs.t)
            return None
        y_c = hermite(prev.t, obs.t, prev.y, obs.y, prev.yp, obs.yp, tc)
        yp_c = _hermite_rate(prev.t, obs.t, prev.y, obs.y, prev.yp, obs.yp, tc)
        oc = self._point_obs(observer, tc, y_c, yp_c, prev, obs)
        if self._acc is not None:
            self._accumulate(prev, obs, prev.t, tc, end_obs=oc)
            out = self._close(tc, y_c, oc)
        self.crossings += 1
        self._start_acc(tc, y_c, oc)
        self._accumulate(prev, obs, tc, obs.t, start_obs=oc)
        return out

    def _crossing(self, a, b, g0, g1, dg0, dg1):
        """The crossing time in ``[a.t, b.t)`` in the section's sense on its side, or ``None``."""
        s = self.sense
        if not (s * g0 < 0.0 <= s * g1):
            return None
        lo, hi = a.t, b.t
        f = lambda t: float(hermite(a.t, b.t, g0, g1, dg0, dg1, t))  # noqa: E731
        flo = f(lo)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            fm = f(mid)
            if (fm < 0.0) == (flo < 0.0):
                lo, flo = mid, fm
            else:
                hi = mid
        tc = 0.5 * (lo + hi)
        pe = hermite(a.t, b.t, a.end, b.end, a.end_rate, b.end_rate, tc)
        if float(self.side @ (pe - self.centre)) <= 0.0:
            return None
        return tc

    def _point_obs(self, observer, t, y, yp, a, b):
        """Observables at an interpolated time: end, U, w, tilt and the largest deviation."""
        if observer is not None:
            o = observer.observe(t, y, yp)
            return dict(end=o.end, U=o.U, w=o.w, tilt=o.tilt, dev_max=float(np.max(o.deviation)),
                        U_rate=o.U_rate, w_rate=o.w_rate, force=o.force)
        end = hermite(a.t, b.t, a.end, b.end, a.end_rate, b.end_rate, t)
        U = float(hermite(a.t, b.t, a.U, b.U, a.U_rate, b.U_rate, t))
        w = float(hermite(a.t, b.t, a.w, b.w, a.w_rate, b.w_rate, t))
        lam = (t - a.t) / (b.t - a.t)
        return dict(end=end, U=U, w=w, tilt=(1 - lam) * a.tilt + lam * b.tilt,
                    dev_max=float(np.max((1 - lam) * a.deviation + lam * b.deviation)), U_rate=a.U_rate,
                    w_rate=a.w_rate, force=(1 - lam) * a.force + lam * b.force)

    def _accumulate(self, a: Observation, b: Observation, t0, t1, start_obs=None, end_obs=None):
        """Add the piece ``[t0, t1]`` of the sample interval ``[a.t, b.t]`` to the open cycle."""
        acc = self._acc
        if acc is None or t1 <= t0:
            return

        def at(t, o):
            if o is not None:
                return o["U"], o["w"], o["U_rate"], o["w_rate"], o["tilt"], o.get("force", math.nan)
            if t == a.t:
                return a.U, a.w, a.U_rate, a.w_rate, a.tilt, a.force
            return b.U, b.w, b.U_rate, b.w_rate, b.tilt, b.force

        U0, w0, Ud0, wd0, th0, F0 = at(t0, start_obs)
        U1, w1, Ud1, wd1, th1, F1 = at(t1, end_obs)
        acc["F"] += 0.5 * (t1 - t0) * (F0 + F1)  # the trapezoid: the force's rate is not at hand
        acc["U"] += _hermite_integral(t0, t1, U0, U1, Ud0, Ud1)
        acc["w"] += _hermite_integral(t0, t1, w0, w1, wd0, wd1)
        acc["tilt"] += 0.5 * (t1 - t0) * (th0 + th1)
        # maxima on the Hermite interpolant of the whole sample interval, restricted to [t0, t1]
        ts = np.linspace(t0, t1, SUBSAMPLES + 1)
        pe = hermite(a.t, b.t, a.end, b.end, a.end_rate, b.end_rate, ts)
        acc["amp"] = max(acc["amp"], float(np.max(np.linalg.norm(pe - self._end_star, axis=1))))
        Ps = hermite(a.t, b.t, a.P, b.P, a.Pd, b.Pd, ts)
        acc["amp_s"] = max(acc["amp_s"], float(np.max(np.sqrt(np.sum((Ps - self._points_star) ** 2, axis=2)))))
        Us = hermite(a.t, b.t, a.U, b.U, a.U_rate, b.U_rate, ts)
        acc["Umin"] = min(acc["Umin"], float(np.min(Us)))
        acc["Umax"] = max(acc["Umax"], float(np.max(Us)))
        if t1 == b.t:
            acc["n"] += 1
            if self.keep_states:
                acc["states"].append((b.t, b.y))

    def _close(self, tc, y_c, oc) -> Cycle:
        acc = self._acc
        T = tc - acc["t0"]
        radius = float(self.side @ (oc["end"] - self.centre))
        return Cycle(acc["t0"], T, acc["U"] / T, acc["w"] / T, acc["tilt"] / T, acc["amp"], acc["amp_s"],
                     (acc["Umin"], acc["Umax"]), acc["F"] / T, np.array(y_c, float), radius, acc["n"],
                     acc["states"] + ([(tc, np.array(y_c, float))] if self.keep_states else []),
                     )


def _hermite_rate(t0, t1, f0, f1, d0, d1, t):
    """The derivative of :func:`hermite` at ``t``."""
    h = t1 - t0
    s = (t - t0) / h
    dh00, dh10, dh01, dh11 = (6 * s * s - 6 * s) / h, 3 * s * s - 4 * s + 1, (-6 * s * s + 6 * s) / h, 3 * s * s - 2 * s
    return dh00 * np.asarray(f0) + dh10 * np.asarray(d0) + dh01 * np.asarray(f1) + dh11 * np.asarray(d1)
