"""Compiled guards of IDA's step loop (:func:`rodsim.steady.ida.max_edge_turn`).

After every step the loop checks the largest angle between an edge and its reference tangent
(the reference frames are singular where an edge points backwards); in NumPy that is a dozen
array operations on the whole rod, ~0.1 ms a step. Here one pass over the edges, with the sums
of each edge's three products in NumPy's order (``(p0 + p1) + p2``), so the same digits.
"""

from __future__ import annotations

import math

from ._jit import jit

__all__ = ["min_edge_cosine"]


@jit
def min_edge_cosine(xref, tbar, y, pos_idx, eps):
    """``min_j (e_j . tbar_j) / |e_j|`` for the nodes ``x = x_ref + eps y[pos_idx]`` (nodes 0, 1 clamped)."""
    N = xref.shape[0]
    cmin = math.inf
    px0, px1, px2 = xref[0, 0], xref[0, 1], xref[0, 2]
    for i in range(1, N):
        if i >= 2:
            k = i - 2
            x0 = xref[i, 0] + eps * y[pos_idx[k, 0]]
            x1 = xref[i, 1] + eps * y[pos_idx[k, 1]]
            x2 = xref[i, 2] + eps * y[pos_idx[k, 2]]
        else:
            x0, x1, x2 = xref[i, 0], xref[i, 1], xref[i, 2]
        e0, e1, e2 = x0 - px0, x1 - px1, x2 - px2
        j = i - 1
        d = (e0 * tbar[j, 0] + e1 * tbar[j, 1]) + e2 * tbar[j, 2]
        n = math.sqrt((e0 * e0 + e1 * e1) + e2 * e2)
        c = d / n
        if not c >= cmin:  # NaN propagates, as np.min does
            cmin = c
        px0, px1, px2 = x0, x1, x2
    return cmin
