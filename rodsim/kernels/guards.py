"""Compiled checks of IDA's step loop (:func:`rodsim.steady.ida.max_edge_turn`, :func:`rodsim.steady.ida.shape_rate`).

After every step the loop checks the largest angle between an edge and its reference tangent
(the reference frames are singular where an edge points backwards) and the co-moving shape rate
(its stopping test); in NumPy each is a dozen array operations on the whole rod, ~0.05-0.1 ms a
step. Here one pass each, with the sums of three products in NumPy's order (``(p0 + p1) + p2``),
so the same digits (tests/test_kernels.py compares them bit for bit).
"""

from __future__ import annotations

import math

from ._jit import jit

__all__ = ["min_edge_cosine", "largest_norms"]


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
        if math.isnan(c):  # as np.min
            return c
        if c < cmin:
            cmin = c
        px0, px1, px2 = x0, x1, x2
    return cmin


@jit
def largest_norms(y, yp, idx):
    """``(max_i |y[idx[i]]|, max_i |yp[idx[i]]|)`` over the rows of ``idx`` (n, 3); NaN propagates (as ``max``)."""
    a = -math.inf
    b = -math.inf
    for i in range(idx.shape[0]):
        p0, p1, p2 = y[idx[i, 0]], y[idx[i, 1]], y[idx[i, 2]]
        q0, q1, q2 = yp[idx[i, 0]], yp[idx[i, 1]], yp[idx[i, 2]]
        na = math.sqrt((p0 * p0 + p1 * p1) + p2 * p2)
        nb = math.sqrt((q0 * q0 + q1 * q1) + q2 * q2)
        if not math.isnan(a) and (math.isnan(na) or na > a):  # a NaN stays, as in max
            a = na
        if not math.isnan(b) and (math.isnan(nb) or nb > b):
            b = nb
    return a, b
