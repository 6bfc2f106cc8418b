"""Compiled scatter-add of the Jacobian's values into its CSC slots, part by part.

:meth:`rodsim.swimmer.SwimmerDAE.jacobian_data` sums every entry into its slot (``np.bincount``
over the concatenated values); here the parts are added in the same order without being
concatenated (or scaled into new arrays) first, so each slot gets the same sum, in the same order.
"""

from __future__ import annotations

import numpy as np

from ._jit import jit

__all__ = ["scatter_times", "scatter_scaled", "scatter_parts"]


@jit
def scatter_times(out, slots, offset, vals, c):
    """``out[slots[offset + i]] += vals[i] * c``; returns the next offset."""
    for i in range(vals.shape[0]):
        out[slots[offset + i]] += vals[i] * c
    return offset + vals.shape[0]


@jit
def scatter_scaled(out, slots, offset, g, scale, repeats):
    """``(g * scale).ravel()`` (``g`` (n, k), ``scale`` (k,)) added ``repeats`` times in a row; returns the
    next offset."""
    for _ in range(repeats):
        for i in range(g.shape[0]):
            for k in range(g.shape[1]):
                out[slots[offset]] += g[i, k] * scale[k]
                offset += 1
    return offset


def scatter_parts(slots, size: int, parts) -> np.ndarray:
    """``np.bincount(slots, weights=values, minlength=size)`` for the values given as parts ``(v, scale, repeats)``
    (:meth:`rodsim.swimmer.SwimmerDAE._values`: ``values`` is ``(v * scale).ravel()`` repeated, part after part):
    the same products and the same sums in the same order, without forming the values."""
    out = np.zeros(size)
    k = 0
    for v, s, reps in parts:
        v = np.ascontiguousarray(v, dtype=float)
        if np.ndim(s) == 0:
            for _ in range(reps):
                k = scatter_times(out, slots, k, v.ravel(), float(s))
        else:
            k = scatter_scaled(out, slots, k, v.reshape(len(v), -1), np.ascontiguousarray(s, dtype=float), reps)
    return out
