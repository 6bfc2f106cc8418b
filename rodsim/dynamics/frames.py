"""The rod's reference frames along an attractor search: re-based where edges turn far, crossing states in one gauge.

The discrete rod's reference directors are parallel transports from reference tangents
(:mod:`rodsim.rod.gauge`), singular where an edge points backwards. A shape fixed in the lab turns once
per cycle in the body frame, so an edge at elevation ``e`` turns by up to ``180 - 2 e`` deg within
one cycle from *any* fixed reference (the held rotating helix's folded orbit: past 170 deg from the
rest tangents). :class:`Frames` therefore keeps two references on the DAE's behalf:

* the *integration* reference (``dae.ref``): once a sample's largest edge turn from it exceeds
  :data:`REBASE_TURN` it is re-based on that sample, space-parallel (:func:`rodsim.rod.gauge.rebase`), and
  IDA restarted there with the cycle being recorded going on; from then on (:attr:`Frames.active`) every
  sample re-bases it with the directors transported (:meth:`Frames.carry`: the angles unchanged, no
  restart), so the frames are transported in time; a space-parallel re-base with a restart again whenever a
  reference twist drifts past :data:`MREF_LIMIT`. (The per-sample re-bases were made when the twist drag
  left the reference director's spin out, to keep it zero; with the spin in (eq. psi_dot of
  :mod:`rodsim.hydro.rft`) the DAE is the same in every gauge and they are no longer needed, but they stay:
  a carry changes what IDA's twist rates mean by the old frames' ``psi_dot`` over one sample, its history
  unconverted; removing them is not yet measured, docs/attractor.md 2.9);
* the *crossing* gauge (:attr:`Frames.anchor`): every crossing state, and the unstable steady state
  the deviations are measured from, are expressed in it (:func:`rodsim.rod.gauge.convert_twist`), so the
  cycle acceptance, the extrapolations and the jumps compare and combine states of one gauge. It is
  re-based on a crossing state (and the states in hand converted) once that crossing's turn from it
  exceeds :data:`REBASE_TURN`; near an orbit the crossings stay close, so it stays fixed.

The orientation of free magnetic motion (:mod:`rodsim.orientation`) is the rest of a state's gauge: its chart
travels with each reference (:attr:`rodsim.rod.reference.RodReference.e_chart`). The integration reference's
chart is re-centred on a sample once its orientation is :data:`rodsim.orientation.CHART_TURN` from the
chart's pole (:meth:`Frames.rechart`, an IDA restart with the cycle going on), the crossing gauge's on a
crossing that far from its pole (:meth:`Frames.rechart_anchor`).

A run whose edges never turn past :data:`REBASE_TURN` from the rest tangents, and whose orientation never
tilts past :data:`~rodsim.orientation.CHART_TURN`, never re-bases: both references are the rest one and every
conversion is the identity (the same path, bit for bit).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import orientation as _chart
from ..rod import gauge as _g

__all__ = ["MREF_LIMIT", "REBASE_TURN", "Frames", "convert", "in_rest_gauge", "settled_state"]

#: an edge turned further than this from its reference tangent re-bases the reference (the transport's
#: ``1 / (1 + tbar . t)`` is 2 there, 66 at the 170 deg the frames are refused at; the reference director's
#: spin per turn, ``tan(turn / 2)``, is 1.7). Above the held rotating
#: helix's unstable steady state (86 deg from rest at 1.5 P_c), so its linear regime is integrated in the gauge
#: its stability check used; measured there: see docs/attractor.md 2.7
REBASE_TURN = math.radians(120.0)

#: a stencil's reference twist beyond this (rad) in frames carried by transport re-bases the reference
#: space-parallel (an IDA restart): ``m_ref``'s ``atan2`` has its branch cut at ``pi``; a lab-fixed shape's edges
#: sweep cones in the body frame, and transport in time turns their directors by the cones' solid angles per cycle
MREF_LIMIT = math.radians(90.0)


def convert(dae, y, ref_from, ref_to):
    """The state ``y`` of ``dae`` in ``ref_from``'s gauge taken to ``ref_to``'s: its twist angles
    (:func:`rodsim.rod.gauge.convert_twist`, unless the two share their frames) and its orientation's chart
    coordinates; :class:`rodsim.orientation.ChartError` when the orientation lies outside ``ref_to``'s chart."""
    if ref_from is ref_to:
        return y
    if ref_from.tbar is not ref_to.tbar or ref_from.ubar is not ref_to.ubar:
        y = _g.convert_twist(dae, y, ref_from, ref_to)
    if dae.ie is not None and ref_from.e_chart is not ref_to.e_chart:
        y = np.array(y, float)
        y[dae.ie] = _chart.coords(_chart.vector(*y[dae.ie], ref_from.e_chart), ref_to.e_chart)
    return y


class Frames:
    """The integration reference and the crossing gauge of one :func:`~rodsim.dynamics.trajectory.follow`.

    ``dae.ref`` is the integration reference while a search runs; :meth:`close` puts the rest one back.
    """

    def __init__(self, dae, y_star, start_ref=None):
        self.dae = dae
        self.rest = dae.ref
        self.anchor = dae.ref if start_ref is None else start_ref
        self.y_star_rest = np.array(y_star, float)
        self.y_star = self._star_in(self.anchor)
        self.rebases = 0  # of the integration reference (each an IDA restart)
        self.anchor_rebases = 0
        self.rest_turn_max = 0.0  # the largest edge turn from the rest tangents at a re-base (rad)
        self.carried = 0  # re-bases with transported directors (no restart)
        self.charts = 0  # re-centred orientation charts of the integration reference (each an IDA restart)
        self.anchor_charts = 0

    def _star_in(self, ref):
        """The unstable steady state in ``ref``'s gauge; where ``ref``'s chart cannot hold its orientation (a swimmer
        that turned over), its shape with no orientation coordinates (``nan``: a growth jump from it is refused)."""
        try:
            return convert(self.dae, self.y_star_rest, self.rest, ref)
        except _chart.ChartError:
            ys = np.array(convert(self.dae, self.y_star_rest, self.rest,
                                  dataclasses.replace(ref, e_chart=self.rest.e_chart)), float)
            ys[self.dae.ie] = math.nan
            return ys

    def X(self, y):
        return self.dae.unpack(y).X

    def turn(self, y, ref=None) -> float:
        """The largest edge turn of ``y`` from ``ref``'s tangents (default the integration reference)."""
        return _g.edge_turn(self.dae.ref if ref is None else ref, self.X(y))

    def rest_turn(self, y) -> float:
        """The largest edge turn of ``y`` from the rest tangents."""
        return _g.edge_turn(self.rest, self.X(y))

    def needs_rebase(self, y) -> bool:
        return self.turn(y) > REBASE_TURN

    def rebase(self, y):
        """Re-base the integration reference on the sample ``y``; returns ``y`` in the new gauge (its angles
        again to round-off, except where a stencil's reference twist sat at ``pi`` and round-off moved it to
        the other branch: :func:`rodsim.rod.gauge.convert_twist` keeps the twists)."""
        old = self.dae.ref
        X = self.X(y)
        self.dae.ref = _g.rebase(old, X)
        self.rebases += 1
        self.rest_turn_max = max(self.rest_turn_max, _g.edge_turn(self.rest, X))
        return convert(self.dae, y, old, self.dae.ref)

    def _orientation(self, y) -> np.ndarray:
        """The body-frame orientation ``e`` of ``y``, a state in the integration reference's gauge."""
        return _chart.vector(*np.asarray(y, float)[self.dae.ie], self.dae.ref.e_chart)

    def chart_far(self, y) -> bool:
        """Free magnetic motion: the orientation of the sample ``y`` lies :data:`~rodsim.orientation.CHART_TURN`
        or further from the integration chart's pole."""
        return self.dae.ie is not None and _chart.pole_angle(*np.asarray(y, float)[self.dae.ie]) > _chart.CHART_TURN

    def rechart(self, y):
        """Re-centre the integration reference's orientation chart on the sample ``y``; returns ``y`` in it."""
        old = self.dae.ref
        self.dae.ref = dataclasses.replace(old, e_chart=_chart.centred(self._orientation(y)))
        self.charts += 1
        return convert(self.dae, y, old, self.dae.ref)

    def rechart_anchor(self, y, states: list) -> bool:
        """Re-centre the crossing gauge's chart on ``y`` (a crossing state in the integration reference's gauge)
        when its orientation lies :data:`~rodsim.orientation.CHART_TURN` or further from that chart's pole;
        ``states`` (crossing-gauge states in hand) and the unstable steady state are converted. Whether it moved.

        A tumbling swimmer's older crossings may lie 90 deg or more from the new pole: ``states`` keeps the latest
        ones that the new chart holds (the accelerations use the latest few; measured, abf free 1.5 P_c at 194
        nodes: a crossing 90.2 deg from one at 71 deg of tilt). An unstable steady state it cannot hold keeps its
        shape and has no orientation coordinates (``nan``): a growth jump from it is then refused (the
        orientation would leave its chart: :func:`rodsim.dynamics.extrapolation.scale_deviation`)."""
        if self.dae.ie is None:
            return False
        e = self._orientation(y)
        C = self.anchor.e_chart
        if math.acos(max(-1.0, min(1.0, float(e[2] if C is None else C[:, 2] @ e)))) <= _chart.CHART_TURN:
            return False
        new = dataclasses.replace(self.anchor, e_chart=_chart.centred(e))
        kept = []
        for s in reversed(states):
            try:
                kept.append(convert(self.dae, s, self.anchor, new))
            except _chart.ChartError:
                break
        states[:] = kept[::-1]
        self.y_star = self._star_in(new)
        self.anchor = new
        self.anchor_charts += 1
        return True

    @property
    def active(self) -> bool:
        """Re-bases have begun: from then on every cycle starts from the crossing gauge re-based on its start."""
        return self.rebases > 0

    def carry(self, y) -> bool:
        """Once :attr:`active`: re-base the integration reference on the sample ``y`` with its directors
        transported (the angles unchanged, IDA goes on: the twist rates' meaning moves by the old frames'
        ``psi_dot``, one sample's turn, which IDA's history keeps), unless a stencil's reference
        twist has drifted past :data:`MREF_LIMIT` (the holonomy of transport in time), which needs a
        space-parallel re-base and a restart: then ``False``."""
        X = self.X(y)
        if np.max(np.abs(_g.reference_twist(self.dae.ref, X))) > MREF_LIMIT:
            return False
        self.dae.ref = _g.rebase(self.dae.ref, X, bishop=False)
        self.carried += 1
        self.rest_turn_max = max(self.rest_turn_max, _g.edge_turn(self.rest, X))
        return True

    def to_anchor(self, y):
        """A state of the integration reference's gauge in the crossing gauge."""
        return convert(self.dae, y, self.dae.ref, self.anchor)

    def start(self, y):
        """The integration reference for a (re)start from the crossing-gauge state ``y``: the crossing gauge,
        re-based on ``y`` once re-bases have begun (:attr:`active`). So each cycle's re-bases are a function
        of its start, the return map ``y -> G(y)`` a function of ``y`` alone, and its fixed point an orbit
        (with the reference carried on, the re-bases fell 2.5 to a cycle and the periods of successive cycles
        repeated every 3rd, 6.283057, 6.283205, 6.283339 at 0.73 L: then the twist drag's rate left the
        reference director's spin out, :mod:`rodsim.hydro.rft`)."""
        if self.active:
            self.dae.ref = _g.rebase(self.anchor, self.X(y))
            self.rebases += 1
            return convert(self.dae, y, self.anchor, self.dae.ref)
        self.dae.ref = self.anchor
        return y

    def reanchor(self, y_cross, states: list):
        """Re-base the crossing gauge on ``y_cross`` (a crossing-gauge state) when it turned past
        :data:`REBASE_TURN` from it; ``states`` (crossing-gauge states in hand) are converted in place, the
        unstable steady state too. Returns ``y_cross`` in the (new) crossing gauge, or ``None`` when it stayed."""
        if _g.edge_turn(self.anchor, self.X(y_cross)) <= REBASE_TURN:
            return None
        new = _g.rebase(self.anchor, self.X(y_cross))
        for k, y in enumerate(states):
            states[k] = convert(self.dae, y, self.anchor, new)
        y_cross = convert(self.dae, y_cross, self.anchor, new)
        self.y_star = self._star_in(new)
        self.anchor = new
        self.anchor_rebases += 1
        return y_cross

    def in_anchor(self):
        """A context in which ``dae.ref`` is the crossing gauge's (the bookkeeping after a cycle)."""
        return _Using(self.dae, self.anchor)

    def close(self) -> None:
        """Put the rest reference back on the DAE (the states handed back are in :attr:`anchor`'s gauge)."""
        self.dae.ref = self.rest


class _Using:
    def __init__(self, dae, ref):
        self.dae, self.ref = dae, ref

    def __enter__(self):
        self.saved = self.dae.ref
        self.dae.ref = self.ref

    def __exit__(self, *exc):
        self.dae.ref = self.saved
        return False


def in_rest_gauge(la, y):
    """``y``, a state that the search ``la`` (:class:`~rodsim.dynamics.trajectory.LevelAttractor`) handed back in
    its gauge (:attr:`~rodsim.dynamics.trajectory.LevelAttractor.ref`), in its DAE's rest gauge: what another
    DAE (a finer level, the next drive) interpolates. ``None`` when an edge of ``y`` turned past
    :data:`rodsim.steady.ida.MAX_EDGE_TURN` from its rest tangent (no rest-gauge twist there), or its orientation
    (free magnetic motion) lies 90 deg or more from the body's axis (outside the rest chart)."""
    from ..steady.ida import MAX_EDGE_TURN

    fr = la.frames
    if y is None or fr is None or la.ref is None or la.ref is fr.rest:
        return y
    if fr.rest_turn(y) > MAX_EDGE_TURN:
        return None
    try:
        return convert(fr.dae, y, la.ref, fr.rest)
    except _chart.ChartError:  # free magnetic motion tilted 90 deg or more from the body's axis
        return None


def settled_state(la):
    """``(y, ref)``: the state a ``steady`` search ``la`` settled on (:attr:`~rodsim.dynamics.trajectory.LevelAttractor.
    y_steady`) with its twist angles in the DAE's rest gauge and its orientation in the chart it was found in
    (``ref``: the rest reference, or it with that chart; a swimmer that turned over lies outside the rest chart).
    ``None`` when there is none or an edge turned past :data:`rodsim.steady.ida.MAX_EDGE_TURN` from its rest
    tangent."""
    from ..steady.ida import MAX_EDGE_TURN

    fr, y, ref = la.frames, la.y_steady, la.steady_ref
    if y is None or fr is None or ref is None:
        return None
    to = fr.rest if ref.e_chart is None else dataclasses.replace(fr.rest, e_chart=ref.e_chart)
    if ref is not fr.rest and fr.rest_turn(y) > MAX_EDGE_TURN:
        return None
    return convert(fr.dae, y, ref, to), to
