"""One case's run, resolved once before it starts: a :class:`Plan` the driver passes down as data.

:func:`make_plan` fills in the numerics' default resolution (recorded as used), the node counts of every
level and their check (:func:`rodsim.params.resolution`), the hydrodynamic model's class and its dense
mobility size per level (:meth:`rodsim.hydro.base.HydroModel.mobility_size`), the resource preflight
(:func:`rodsim.preflight.check`: a case that cannot fit is refused before anything runs), and the
resolution of a coarser transient (:data:`TRANSIENT_MIN_PER_TURN`). :func:`rodsim.solve.run` makes the
plan; the levels (:func:`rodsim.steady.levels.steady_levels`) read their nodes from it instead of asking again.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .hydro import model_class
from .params import Numerics, Swimmer, resolution
from .preflight import Estimate
from .preflight import check

__all__ = ["Plan", "make_plan", "TRANSIENT_MIN_PER_TURN"]

#: nonlocal drag: the transient runs at half the base resolution when that keeps this many intervals per turn
TRANSIENT_MIN_PER_TURN = 6


@dataclass(frozen=True)
class Plan:
    """One case's run: the ``swimmer``, the ``numerics`` as used (``intervals_per_turn`` filled in), every
    level's ``nodes`` (checked), the ``model`` class of ``swimmer.hydrodynamics`` and its ``mobility_sizes``
    per level (0: no dense mobility), the preflight's ``estimate``, and ``transient_nodes``: the nodes of
    a coarser transient level, or ``None`` (see :func:`make_plan`)."""

    swimmer: Swimmer
    numerics: Numerics
    nodes: tuple
    model: type
    mobility_sizes: tuple
    estimate: Estimate | None
    transient_nodes: int | None = None


def make_plan(swimmer: Swimmer, numerics: Numerics | None = None, *, transient_samples: int = 0,
         preflight: bool = True) -> Plan:
    """The :class:`Plan` of ``rodsim.run(swimmer, numerics)`` (``preflight=False``: without the resource check,
    ``estimate`` then ``None``: a driver that checked its cases itself).

    Raises, in this order: ``TypeError`` when ``swimmer`` is not a :class:`rodsim.Swimmer` or ``numerics``
    not a :class:`rodsim.Numerics`; :class:`rodsim.preflight.ResourceRefused` when the case cannot fit in memory or in
    (many times) its ``wall_time_max``; :class:`rodsim.ConfigError` when its resolution cannot resolve the helix
    (:func:`rodsim.params.check_resolution`).

    The coarser transient: a nonlocal model's transient residuals cost an O(N^2) assembly and an O(N^3) LU per
    refresh; at half the base resolution the whole transient costs a third to a half as much, and Newton at the
    base level converges from it in a few cheap lagged iterations (docs/hydrodynamics.md). Only for a model
    that declares ``coarse_transient`` (with the lagged mobility); not when the transient itself is the output
    (``transient_samples``).
    """
    # a preset name or a dict would fail deep inside (AttributeError): name the argument instead
    if not isinstance(swimmer, Swimmer):
        raise TypeError(f"swimmer: expected a rodsim.Swimmer (e.g. rodsim.preset('abf')), "
                        f"got {type(swimmer).__name__} {swimmer!r:.60}")
    if numerics is not None and not isinstance(numerics, Numerics):
        raise TypeError(f"numerics: expected a rodsim.Numerics or None, got {type(numerics).__name__} "
                        f"{numerics!r:.60}")
    numerics = numerics or Numerics()
    if numerics.intervals_per_turn is None:
        numerics = dataclasses.replace(numerics, intervals_per_turn=numerics.per_turn(swimmer))
    nodes, bad = resolution(swimmer, numerics)
    model = model_class(swimmer.hydrodynamics)
    sizes = tuple(model.mobility_size(swimmer, N) for N in nodes)  # the model says its size
    est = check(swimmer, numerics, nodes=nodes, sizes=sizes) if preflight else None
    if bad is not None:
        raise bad
    Nc = None
    if model.coarse_transient and numerics.lagged_mobility and not transient_samples:
        Nc = (nodes[0] - 2) // 2 + 2
        if (nodes[0] - 2) % 2 or (Nc - 2) / swimmer.turns < TRANSIENT_MIN_PER_TURN:
            Nc = None
    return Plan(swimmer, numerics, tuple(nodes), model, sizes, est, Nc)
