"""Compiled kernels of the self-contact monitor (:mod:`rodsim.dynamics.contact`).

The same formulas as its NumPy code, pair by pair on scalars (one call instead of ~30 array operations per
sample; measured, the monitor was a quarter of abf's attractor at 1.2 P_c, cProfile):

* :func:`pair_distances` - the distances of segment pairs ``(I, J)`` and their closest-point offsets
  (:func:`rodsim.dynamics.contact._segment_distance`);
* :func:`first_pass_through` - the first candidate pair that swapped sides between two shapes
  (:meth:`rodsim.dynamics.contact.ContactMonitor._pass_through`), or -1.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit

__all__ = ["pair_distances", "first_pass_through"]


@jit
def _clip01(x):
    return min(max(x, 0.0), 1.0)


@jit
def _closest(X, i, j, off):
    """Distance of segments ``i`` and ``j`` of the shape ``X`` (N, 3); their closest-point offset into ``off`` (3,)."""
    u0, u1, u2 = X[i + 1, 0] - X[i, 0], X[i + 1, 1] - X[i, 1], X[i + 1, 2] - X[i, 2]
    v0, v1, v2 = X[j + 1, 0] - X[j, 0], X[j + 1, 1] - X[j, 1], X[j + 1, 2] - X[j, 2]
    w0, w1, w2 = X[i, 0] - X[j, 0], X[i, 1] - X[j, 1], X[i, 2] - X[j, 2]
    a = u0 * u0 + u1 * u1 + u2 * u2
    b = u0 * v0 + u1 * v1 + u2 * v2
    c = v0 * v0 + v1 * v1 + v2 * v2
    d = u0 * w0 + u1 * w1 + u2 * w2
    e = v0 * w0 + v1 * w1 + v2 * w2
    den = a * c - b * b
    s = (b * e - c * d) / den if den > 1e-14 * a * c else 0.0
    s = _clip01(s)
    t = _clip01((b * s + e) / c)
    s = _clip01((b * t - d) / a)
    off[0] = w0 + s * u0 - t * v0
    off[1] = w1 + s * u1 - t * v1
    off[2] = w2 + s * u2 - t * v2
    return math.sqrt(off[0] * off[0] + off[1] * off[1] + off[2] * off[2])


@jit
def pair_distances(X, I, J):
    """``(dist, off)``: the distances (n,) of segments ``I[k]``, ``J[k]`` of ``X`` (N, 3) and the offsets (n, 3)
    between their closest points (first minus second)."""
    n = I.shape[0]
    dist = np.empty(n)
    off = np.empty((n, 3))
    for k in range(n):
        dist[k] = _closest(X, I[k], J[k], off[k])
    return dist, off


@jit
def _norm_diff(X, Y, i):
    a, b, c = X[i, 0] - Y[i, 0], X[i, 1] - Y[i, 1], X[i, 2] - Y[i, 2]
    return math.sqrt(a * a + b * b + c * c)


@jit
def first_pass_through(X, Y, I, J, d1, off1, r):
    """The first ``k`` whose segments ``I[k]``, ``J[k]`` swapped sides from shape ``Y`` to ``X`` (N, 3), or -1.

    ``d1``, ``off1``: their distances and closest-point offsets at ``X`` (:func:`pair_distances`). A swap: both
    distances within twice the larger motion of the four nodes plus ``2 r``, the pair's normal ``u x v`` kept
    its direction, the offsets lie along it on both sides and change sign.
    """
    off0 = np.empty(3)
    for k in range(I.shape[0]):
        i, j = I[k], J[k]
        reach = max(max(_norm_diff(X, Y, i), _norm_diff(X, Y, i + 1)),
                    max(_norm_diff(X, Y, j), _norm_diff(X, Y, j + 1))) * 2.0 + 2.0 * r
        if not d1[k] < reach:
            continue
        d0 = _closest(Y, i, j, off0)
        if not d0 < reach:
            continue
        a0, a1, a2 = Y[i + 1, 0] - Y[i, 0], Y[i + 1, 1] - Y[i, 1], Y[i + 1, 2] - Y[i, 2]
        b0, b1, b2 = Y[j + 1, 0] - Y[j, 0], Y[j + 1, 1] - Y[j, 1], Y[j + 1, 2] - Y[j, 2]
        p0, p1, p2 = X[i + 1, 0] - X[i, 0], X[i + 1, 1] - X[i, 1], X[i + 1, 2] - X[i, 2]
        q0, q1, q2 = X[j + 1, 0] - X[j, 0], X[j + 1, 1] - X[j, 1], X[j + 1, 2] - X[j, 2]
        n00, n01, n02 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        n10, n11, n12 = p1 * q2 - p2 * q1, p2 * q0 - p0 * q2, p0 * q1 - p1 * q0
        v0 = n00 * off0[0] + n01 * off0[1] + n02 * off0[2]
        v1 = n10 * off1[k, 0] + n11 * off1[k, 1] + n12 * off1[k, 2]
        nn0 = math.sqrt(n00 * n00 + n01 * n01 + n02 * n02)
        nn1 = math.sqrt(n10 * n10 + n11 * n11 + n12 * n12)
        aligned = n00 * n10 + n01 * n11 + n02 * n12 > 0.5 * nn0 * nn1
        across = abs(v0) >= 0.5 * nn0 * d0 and abs(v1) >= 0.5 * nn1 * d1[k]
        if aligned and across and v0 * v1 < 0.0:
            return k
    return -1
