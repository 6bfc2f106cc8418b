"""Unlabelled minor ticks drawn as one artist per axis instead of one matplotlib ``Tick`` per location.

A log axis over eight decades has some 70 minor ticks; matplotlib makes each a ``Tick`` of five
artists (two marks, a grid line, two labels), positions and lays them out in every layout pass and
draws them one by one: about half the drawing time of the report's log-log figures. Where every
minor label is empty (a log axis over more than one decade; any axis with the default minor
formatter), :func:`lighten` replaces them by a :class:`MinorTicks` artist that draws the same
marks and grid lines, at the same locations (the axis's own minor locator at draw time, without
those on a major tick, clipped to the view as matplotlib does), as two or three lines. The images
are the same to within 2 of 255 levels at a few pixels (the compositing order with translucent
bands); ``tests/test_report_render.py`` compares them.
"""

from __future__ import annotations

import copy

import numpy as np
from matplotlib.artist import Artist
from matplotlib.lines import Line2D
from matplotlib.ticker import LogLocator, NullFormatter, NullLocator

__all__ = ["MinorTicks", "lighten"]


class MinorTicks(Artist):
    """The minor ticks of ``axis`` (marks and grid lines as its first minor ``Tick`` draws them)."""

    def __init__(self, axis):
        super().__init__()
        self.axis = axis
        self.locator = axis.get_minor_locator()
        ax = axis.axes
        tick = axis.get_minor_ticks(1)[0]  # carries the minor tick and grid properties (tick_params, grid)
        transform = ax.get_xaxis_transform if axis.axis_name == "x" else ax.get_yaxis_transform
        self.parts = []
        for art, which in ((tick.gridline, "grid"), (tick.tick1line, "tick1"), (tick.tick2line, "tick2")):
            if not art.get_visible():
                continue
            line = Line2D([], [])
            line.update_from(art)
            line.set_transform(transform(which))
            if which == "grid":
                line.set_clip_path(ax.patch)
            else:
                line.set_clip_on(False)
            line.set_figure(ax.figure)
            self.parts.append((line, which))
        self.set_zorder(axis.get_zorder())
        self.set_in_layout(False)  # the marks lie under the tick labels: no part of the layout

    def locations(self) -> np.ndarray:
        """The minor tick locations matplotlib would draw (``Axis.get_minorticklocs``, then the view)."""
        axis = self.axis
        minor = np.asarray(self.locator(), float)
        if not len(minor):
            return minor
        t = axis.get_transform()
        lo, hi = sorted(t.transform(axis.get_view_interval()))
        tm = t.transform(minor)
        if axis.remove_overlapping_locs:  # as Axis.get_minorticklocs: tolerance 1e-5 of the view
            major = t.transform(np.asarray(axis.get_majorticklocs(), float))
            on_major = np.isclose(tm[:, None], major[None, :], atol=(hi - lo) * 1e-5, rtol=0).any(axis=1)
            minor, tm = minor[~on_major], tm[~on_major]
        eps = (hi - lo) * 1e-10  # as Axis._update_ticks: inside the view, closed
        keep = (tm >= lo - eps) & (tm <= hi + eps)
        return minor[keep]

    def draw(self, renderer):
        if not self.get_visible():
            return
        locs = self.locations()
        along_x = self.axis.axis_name == "x"
        for line, which in self.parts:
            if which == "grid":  # one path, the segments apart (NaN between them)
                a = np.repeat(locs, 3)
                b = np.tile([0.0, 1.0, np.nan], len(locs))
            else:
                a, b = locs, np.full(len(locs), 0.0 if which == "tick1" else 1.0)
            line.set_data((a, b) if along_x else (b, a))
            line.draw(renderer)
        self.stale = False


def _unlabelled(axis) -> bool:
    """Whether every minor tick ``axis`` could show has an empty label (the count of its minor ticks
    depends on the axis's final length, so every location its locator could give is asked)."""
    loc, fmt = axis.get_minor_locator(), axis.get_minor_formatter()
    if isinstance(loc, NullLocator):
        return False
    if isinstance(fmt, NullFormatter):
        return True
    if isinstance(loc, LogLocator):
        probe = copy.copy(loc)
        probe.set_params(numticks=1000)  # one decade per major tick: every minor location there is
        probe.set_axis(axis)
        return not any(fmt.format_ticks(np.asarray(probe(), float)))
    return False


def lighten(fig):
    """Replace the unlabelled minor ticks of every axis of ``fig`` by :class:`MinorTicks`; returns ``fig``.

    Call before the figure is laid out (its view limits already final: the report's figures set no
    limits after they are built)."""
    # labelled minor ticks (a log axis over a decade or less) stay matplotlib's
    found = [axis for ax in fig.axes for axis in (ax.xaxis, ax.yaxis) if axis.get_visible() and _unlabelled(axis)]
    arts = [MinorTicks(axis) for axis in found]  # every one before any locator goes (shared axes share it)
    for axis, art in zip(found, arts):
        axis.set_minor_locator(NullLocator())
        art.locator.set_axis(axis)
        axis.axes.add_artist(art)
    return fig
