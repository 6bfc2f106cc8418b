"""The sparse Jacobian of the swimmer's DAE laid out: where each part of the linearisation goes, and its values.

``dF/dy`` and ``dF/dyp`` (:class:`rodsim.swimmer.SwimmerDAE`) are sums of three parts: the rod's
Hessian (:func:`rodsim.rod.energy.force_jets`' values, times ``-eps``), the drag model's first-order
jets over the stencil of each node and edge (:meth:`rodsim.hydro.base.HydroModel.jets`, with the
couples' forces about the tangents on the edge's two nodes), and the kinematic rows' own entries
(:meth:`rodsim.swimmer.SwimmerDAE._border_entries`). :func:`layout` fixes once per DAE where each
goes (:func:`stencil_maps`, :func:`feeds`, :func:`pattern`; the CSC slots of
:func:`rodsim.jacobian.pattern_slots`, once per layout of the unknowns); :func:`values` gives one
state's values in that order, which one scatter sums into the slots
(:func:`rodsim.kernels.scatter.scatter_parts`; for the DAE's own RFT in one compiled call,
:func:`rodsim.kernels.assemble.rft_jacobian`, by the layout's ``plan``).

The functions read the DAE's index data (``N``, ``_full2free``, ``kin_cols``, ``drag_rows``, ``eps``; the DAE
keeps its layout as ``jacobian_layout``) and are handed the state and the kinematic rows' entries as data.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .jacobian import pattern_slots
from .rod import energy as rod_energy

__all__ = ["Layout", "layout", "stencil_maps", "feeds", "pattern", "values", "SOURCES"]

#: the jets' outputs by name (:func:`feeds`) as the source codes of the layout's ``plan`` rows
#: (:func:`rodsim.kernels.assemble.rft_jacobian`)
SOURCES = {"F": 0, "Tq": 1, "T": 2, "Qa": 3, "Qb": 4, "Tt": 5}


class Layout(NamedTuple):
    """One DAE's Jacobian layout: the stencils' columns (:func:`stencil_maps`), the rows each jet feeds
    (:func:`feeds`), the parts' order as ``plan`` rows ``(source, component, repeats)`` and the pattern's
    slots (:func:`rodsim.jacobian.pattern_slots`: ``keep, nnz, slot_y, slot_yp, rate, slot_all, sparsity,
    csr``)."""

    maps: tuple
    feeds: tuple
    plan: np.ndarray
    keep: np.ndarray
    nnz: int
    slot_y: np.ndarray
    slot_yp: np.ndarray
    rate: np.ndarray
    slot_all: np.ndarray
    sparsity: object
    csr: tuple


#: the pattern and slot maps per layout of the unknowns (read-only), once a process: 10-20 ms a build
_PATTERNS: dict = {}
_PATTERNS_MAX = 64


def layout(dae, border) -> Layout:
    """The :class:`Layout` of ``dae``; ``border``: the kinematic rows' ``(rows, cols, is_rate)``."""
    maps, fd = stencil_maps(dae), feeds(dae)
    node, edge = fd
    plan = np.array([(SOURCES[name], c, len(rows)) for (name, c), rows in node + edge], dtype=np.int64)
    key = (type(dae), dae.N, dae.free, dae.mode, dae.held, dae.FREE_END)
    got = _PATTERNS.get(key)
    if got is None:
        got = pattern_slots(*pattern(dae, maps, fd, border), dae.n)
        if len(_PATTERNS) >= _PATTERNS_MAX:
            _PATTERNS.pop(next(iter(_PATTERNS)))
        _PATTERNS[key] = got
    return Layout(maps, fd, plan, *got)


def stencil_maps(dae):
    """Free columns (or -1), column scales and rate flags of the drag stencils' local variables:
    ``(node, edge)``, each ``(cols, scale, is_rate)``."""
    N, f2f = dae.N, dae._full2free
    i = np.arange(N)
    pos = lambda k: f2f[3 * k[:, None] + np.arange(3)]  # noqa: E731
    prev = pos(np.maximum(i - 1, 0))
    prev[0] = -1  # the mirrored ghost carries zero weight
    nxt = pos(np.minimum(i + 1, N - 1))
    nxt[-1] = -1
    kv = np.broadcast_to(dae.kin_cols[:3], (N, 3))
    ko = np.broadcast_to(dae.kin_cols[3:], (N, 3))
    ncols = np.concatenate([prev, pos(i), nxt, pos(i), kv, ko], axis=1)
    nscale = np.array([dae.eps] * 12 + [1.0] * 6)
    nrate = np.array([False] * 9 + [True] * 3 + [False] * 6)
    j = np.arange(N - 1)
    ke = np.broadcast_to(dae.kin_cols[3:], (N - 1, 3))
    # x_j, x_{j+1}, thetadot_j, Omega, then xdot_j, xdot_{j+1}: the reference spin (rod_energy.spin_jets)
    ecols = np.concatenate([pos(j), pos(j + 1), f2f[3 * N + j][:, None], ke, pos(j), pos(j + 1)], axis=1)
    if dae.FREE_END != "node":  # the ghost's rate stays out: the last edge reads nodes N-3, N-2 (rate_differences)
        ecols[-1, 10:] = np.concatenate([pos(np.array([N - 3]))[0], pos(np.array([N - 2]))[0]])
    escale = np.array([dae.eps] * 7 + [1.0] * 3 + [dae.eps] * 6)
    erate = np.array([False] * 6 + [True] + [False] * 3 + [True] * 6)
    return (ncols, nscale, nrate), (ecols, escale, erate)


def feeds(dae):
    """Which rows each drag jet feeds: ``(node, edge)`` lists of ``(output, [row arrays])``.

    Node outputs ``("F", c)``, ``("Tq", c)``; edge outputs ``("T", 0)``, ``("Tt", c)``
    (:meth:`rodsim.hydro.base.HydroModel.jets`) and the couples' forces ``("Qa", c)``, ``("Qb", c)``
    on the edge's two nodes, in the fixed order of :func:`pattern` and :func:`values`.
    """
    N, f2f = dae.N, dae._full2free
    i, j = np.arange(N), np.arange(N - 1)
    node, edge = [], []
    for c in range(3):
        rows = [f2f[3 * i + c]]
        if dae.drag_rows[c] >= 0:
            rows.append(np.full(N, dae.drag_rows[c]))
        node.append((("F", c), rows))
    for c in range(3):
        if dae.drag_rows[3 + c] >= 0:
            node.append((("Tq", c), [np.full(N, dae.drag_rows[3 + c])]))
    edge.append((("T", 0), [f2f[3 * N + j]]))
    for c in range(3):  # the couples' forces on the edge's two nodes (couple_gradient)
        edge.append((("Qa", c), [f2f[3 * j + c]]))
        edge.append((("Qb", c), [f2f[3 * (j + 1) + c]]))
    for c in range(3):
        if dae.drag_rows[3 + c] >= 0:
            edge.append((("Tt", c), [np.full(N - 1, dae.drag_rows[3 + c])]))
    return node, edge


def pattern(dae, maps, fd, border):
    """Jacobian entries' ``(rows, cols, is_rate)`` in the fixed order of :func:`values` (``-1``: clamped)."""
    f2f = dae._full2free
    (ncols, _, nrate), (ecols, _, erate) = maps
    node, edge = fd
    br, bc, brate = border
    er, ec = rod_energy.triplet_index(dae.N)
    rows, cols, rate = [f2f[er]], [f2f[ec]], [np.zeros(len(er), dtype=bool)]
    for feeds_, cmap, is_rate in ((node, ncols, nrate), (edge, ecols, erate)):
        k = len(is_rate)
        for _, rlist in feeds_:
            for r in rlist:
                rows.append(np.repeat(r, k))
                cols.append(cmap.ravel())
                rate.append(np.tile(is_rate, len(r)))
    rows.append(np.array(br, dtype=np.int64))
    cols.append(np.array(bc, dtype=np.int64))
    rate.append(np.array(brate, dtype=bool))
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(rate)


def values(dae, st, border, parts=False):
    """Jacobian entries' values at the state ``st`` (:meth:`rodsim.swimmer.SwimmerDAE.unpack`) in the order of
    :func:`pattern`; ``border``: the kinematic rows' values. ``parts``: as ``(values, scale, repeats)``, whose
    ``values * scale`` repeated concatenate to them (:func:`rodsim.kernels.scatter.scatter_parts`)."""
    lay = dae.jacobian_layout
    (_, nscale, _), (_, escale, _) = lay.maps
    node, edge = lay.feeds
    # drag: first-order jets over the local variables of each node / edge stencil
    (F, Tq), (T, Tt) = dae.hydro.jets(st.X, st.Xd, st.thd, st.V, st.Omega)
    # the edge jets to the DAE's edge stencil through the spin rate thetadot + psi_dot (its node rates too)
    T, *Tt = rod_energy.spin_jets(dae.ref, st.dX, st.Xd, (T,) + tuple(Tt), dae.FREE_END != "node")
    # elastic: -Hessian, columns scaled by eps; the couples' forces as jets over the drag stencils
    ev, Qb = rod_energy.force_jets(dae.ref, st.dX, st.th, T)
    vals = [(ev, -dae.eps, 1)]
    out = {"F": F, "Tq": Tq, "T": (T,), "Tt": Tt, "Qb": Qb, "Qa": Qb}  # Qa = -Qb: its scale negated
    for feeds_, scale in ((node, nscale), (edge, escale)):
        for (name, c), rlist in feeds_:
            vals.append((out[name][c].g, -scale if name == "Qa" else scale, len(rlist)))
    vals.append((np.array(border, dtype=float), 1.0, 1))
    if parts:
        return vals
    return np.concatenate([np.tile((v * s).ravel(), k) for v, s, k in vals])
