"""The discrete rod's stress-free reference as one unit: frames, lengths and natural strains.

:func:`make_reference` takes the reference polyline (:func:`rodsim.rod.layout.layout`) and returns
the :class:`RodReference` the energy (:mod:`rodsim.rod.energy`) and the kernels read: the
space-parallel (Bishop) tangents and directors (:func:`rodsim.helix.bishop_frames`), the edge and
Voronoi lengths, and the natural curvatures ``kbar1, kbar2`` and twist ``taubar`` of the *discrete*
reference helix, so that the reference carries no elastic force.

The natural strains are the formula of :func:`rodsim.rod.energy.edge_strains` at ``theta = 0``
evaluated once on plain arrays (components first, the same operations in the same order, so the
same numbers to the last bit: ``tests/test_rod.py`` checks them against it); the energy's version is
written for :class:`rodsim.rod.jet.Jet` too, whose derivatives the reference does not need.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..helix import bishop_frames, cross3, dot3, transport

__all__ = ["RodReference", "make_reference"]


@dataclass(frozen=True)
class RodReference:
    """Stress-free data of the discrete rod (non-dimensional)."""

    x: np.ndarray  # (N, 3) reference nodes
    tbar: np.ndarray  # (N-1, 3) reference tangents
    ubar: np.ndarray  # (N-1, 3) reference directors
    ebar: np.ndarray  # (N-1,) reference edge lengths
    lbar: np.ndarray  # (N-2,) Voronoi lengths of interior nodes
    kbar1: np.ndarray  # (N-2,)
    kbar2: np.ndarray
    taubar: np.ndarray
    EI: float
    GJ: float
    EA: float
    #: the chart of free magnetic motion's orientation unknowns (:mod:`rodsim.orientation`; ``None``: the body
    #: frame). Not the rod's: it is the rest of a state's gauge, kept here so that it travels with the reference
    #: wherever a state's gauge does (re-based frames, crossing gauge, levels)
    e_chart: np.ndarray | None = None

    @property
    def n_nodes(self) -> int:
        return self.x.shape[0]

    @cached_property
    def kernel_args(self) -> tuple:
        """The reference data as the compiled kernels take it (:mod:`rodsim.kernels.rod`), formed once."""
        return (np.ascontiguousarray(np.diff(self.x, axis=0)), self.tbar, self.ubar, self.ebar, self.lbar,
                self.kbar1, self.kbar2, self.taubar, float(self.EI), float(self.GJ), float(self.EA))


def make_reference(x: np.ndarray, u0_hint: np.ndarray, EI: float, GJ: float, EA: float, *,
                   frames: tuple | None = None) -> RodReference:
    """Reference data of the rod whose stress-free shape is the polyline ``x`` (N, 3); ``u0_hint`` (3,): a
    vector not parallel to the first edge (its part normal to it is the first director). ``frames``: the
    polyline's ``(tbar, ubar)`` when known (:class:`rodsim.rod.layout.Layout`), else
    :func:`rodsim.helix.bishop_frames` of ``x`` from ``u0_hint``."""
    tbar, ubar = bishop_frames(x, u0_hint) if frames is None else frames
    ebar = np.linalg.norm(np.diff(x, axis=0), axis=1)
    lbar = 0.5 * (ebar[:-1] + ebar[1:])
    z = np.zeros(len(x) - 2)
    # every interior node's stencil (edges a = i-1, b = i), vectors components first: (3, N-2)
    ea, eb = x[1:-1].T - x[:-2].T, x[2:].T - x[1:-1].T
    ta = ea * (1.0 / np.sqrt(dot3(ea, ea)))
    tb = eb * (1.0 / np.sqrt(dot3(eb, eb)))
    # the material frames at theta = 0 (cos and sin kept: the same operations as the jet formula)
    c, s = np.cos(z), np.sin(z)
    ua = transport(tbar[:-1].T, ta, ubar[:-1].T)
    ub = transport(tbar[1:].T, tb, ubar[1:].T)
    va, vb = np.stack(cross3(ta, ua)), np.stack(cross3(tb, ub))
    m1a, m2a = c * ua + s * va, c * va - s * ua
    m1b, m2b = c * ub + s * vb, c * vb - s * ub
    kb = 2.0 * np.stack(cross3(ta, tb)) / (1.0 + dot3(ta, tb))
    kbar1 = 0.5 * dot3(m2a + m2b, kb)
    kbar2 = -0.5 * dot3(m1a + m1b, kb)
    w = transport(ta, tb, ua)
    mref = np.arctan2(dot3(np.stack(cross3(w, ub)), tb), dot3(w, ub))
    taubar = z - z + mref
    return RodReference(x, tbar, ubar, ebar, lbar, kbar1, kbar2, taubar, EI, GJ, EA)
