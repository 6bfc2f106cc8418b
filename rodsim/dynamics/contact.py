"""Self-contact: the model has none, so a filament that reaches itself (or the head) is no physical state.

The rod is a chain of segments of radius ``r`` (the filament radius); two parts of it
touch when segments far apart along the rod come within ``2 r``, and the rod touches the
head (a sphere of radius ``a`` centred at ``(0, 0, -a)``) when a point beyond the clamp
comes within ``a + r`` of its centre. Neither is modelled: the drag and the elastic
forces would let the rod pass through itself. :func:`gap` measures both at one shape;
:class:`ContactMonitor` also catches a pass-through between two samples (two segments
whose closest points swap sides: the sign of ``(u x v) . (p_i - p_j)`` flips while they
are closer than the distance the rod moved).

"Far apart along the rod": segment centres at least :data:`MIN_ARCLENGTH_RADII` radii
apart in arclength (and not adjacent). Nearer segments are at a distance set by the
node spacing and the curvature, not by contact: a rod bent to its tightest plausible
radius (the helix's own, 1.1 um = 22 r for abf) keeps points 10 r apart in arclength
9.9 r apart in space.

Cost: the segment pairs are screened by chunks of :data:`CHUNK` segments (bounding
spheres), so only chunks closer than the threshold are examined segment by segment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import kernels

__all__ = ["gap", "Gap", "ContactMonitor", "MIN_ARCLENGTH_RADII", "CHUNK"]

#: segments closer than this many filament radii in arclength (centre to centre) are not tested
MIN_ARCLENGTH_RADII = 10.0
#: segments per screening chunk
CHUNK = 8


@dataclass(frozen=True)
class Gap:
    """The smallest clearances of one shape (lengths in the shape's units).

    ``self_gap``: distance between the closest far-apart segments minus ``2 r``;
    ``pair``: their indices; ``head_gap``: distance of the closest point beyond the clamp
    from the head's centre minus ``a + r`` (``inf`` without a head).
    """

    self_gap: float
    pair: tuple | None
    head_gap: float

    @property
    def contact(self) -> bool:
        return self.self_gap < 0.0 or self.head_gap < 0.0


def _pair_distances(X, I, J):
    """Distances (n,) of the segments ``I[k]``, ``J[k]`` of the shape ``X`` and their closest-point offsets (n, 3):
    compiled where the kernels are (:func:`rodsim.kernels.contact.pair_distances`)."""
    if kernels.compiled():
        from ..kernels import contact as K
        return K.pair_distances(np.ascontiguousarray(X, dtype=float), np.asarray(I, np.int64), np.asarray(J, np.int64))
    u = X[1:] - X[:-1]
    return _segment_distance(X[I], u[I], X[J], u[J])


def _segment_distance(P0, u, Q0, v):
    """Distances between segments ``P0 + s u`` and ``Q0 + t v`` (s, t in [0, 1]), rows paired; and the closest-point offsets."""
    w0 = P0 - Q0
    a = np.einsum("ij,ij->i", u, u)
    b = np.einsum("ij,ij->i", u, v)
    c = np.einsum("ij,ij->i", v, v)
    d = np.einsum("ij,ij->i", u, w0)
    e = np.einsum("ij,ij->i", v, w0)
    den = a * c - b * b
    safe = np.where(den > 1e-14 * a * c, den, 1.0)
    s = np.where(den > 1e-14 * a * c, (b * e - c * d) / safe, 0.0)
    s = np.clip(s, 0.0, 1.0)
    t = np.clip((b * s + e) / c, 0.0, 1.0)
    s = np.clip((b * t - d) / a, 0.0, 1.0)
    off = w0 + s[:, None] * u - t[:, None] * v
    return np.sqrt(np.einsum("ij,ij->i", off, off)), off


class _Pairs:
    """The far-apart segment pairs of a rod and their screening chunks (static: set by the arclengths alone).

    Pairs ``(i, j)``, ``i + 2 <= j``, with centres at least ``min_ds`` apart in arclength, sorted by
    their chunk pair ``(i // CHUNK, j // CHUNK)`` (row-major) and then by ``i``, ``j``; a shape's
    candidates are then the slices of the chunk pairs within reach (no Python loop per chunk pair:
    that loop was 60% of an attractor's time at 194-770 nodes, abf at 1.2 P_c, cProfile).
    """

    def __init__(self, s_nodes, min_ds):
        s = np.asarray(s_nodes, float)
        n = len(s) - 1
        s_mid = 0.5 * (s[:-1] + s[1:])
        self.n, self.nc = n, max(1, -(-n // CHUNK))
        i, j = np.triu_indices(n, k=2)
        keep = s_mid[j] - s_mid[i] >= min_ds
        i, j = i[keep].astype(np.int32), j[keep].astype(np.int32)
        pid = (i // CHUNK).astype(np.int64) * self.nc + j // CHUNK
        order = np.lexsort((j, i, pid))
        self.I, self.J = i[order], j[order]
        self.counts = np.bincount(pid, minlength=self.nc * self.nc)
        self.offsets = np.concatenate([[0], np.cumsum(self.counts)[:-1]])
        # the nodes of each chunk: segments k .. k + CHUNK - 1 and their end nodes (clipped: repeats change nothing)
        self.window = np.minimum(np.arange(0, n, CHUNK)[:, None] + np.arange(CHUNK + 1)[None, :], n)

    def chunk_max(self, v):
        """The largest of the node values ``v`` (N,) over each chunk's nodes."""
        return np.max(np.asarray(v, float)[self.window], axis=1)

    def candidates(self, X, reach):
        """The pairs whose chunks' bounding spheres are within ``reach`` at the shape ``X``: ``(I, J)``.

        ``reach``: a number, or one per chunk (a chunk pair is then within the larger of its two).
        """
        pts = X[self.window]
        c = 0.5 * (pts.min(axis=1) + pts.max(axis=1))
        rad = np.max(np.linalg.norm(pts - c[:, None, :], axis=2), axis=1)
        D = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=2) - rad[:, None] - rad[None, :]
        reach = np.asarray(reach, float)
        if reach.ndim:
            reach = np.maximum(reach[:, None], reach[None, :])
        sel = np.flatnonzero(np.triu(D <= reach).ravel())
        cnt = self.counts[sel]
        tot = int(cnt.sum())
        if tot == 0:
            return np.zeros(0, int), np.zeros(0, int)
        rep = np.repeat(self.offsets[sel] - np.cumsum(cnt) + cnt, cnt) + np.arange(tot)
        return self.I[rep].astype(int), self.J[rep].astype(int)


def _gap(X, pairs, s_nodes, r, a, reach):
    """:func:`gap` with the static pairs given; also returns the candidate pairs ``(I, J)`` and their distances
    and closest-point offsets ``(dist, off)`` (the pass-through test's at this shape)."""
    I, J = pairs.candidates(X, reach)
    self_gap, pair = math.inf, None
    dist = off = None
    if len(I):
        dist, off = _pair_distances(X, I, J)
        k = int(np.argmin(dist))
        self_gap, pair = float(dist[k] - 2.0 * r), (int(I[k]), int(J[k]))
    head_gap = math.inf
    if a > 0.0:
        beyond = s_nodes > MIN_ARCLENGTH_RADII * r
        if np.any(beyond):
            head_gap = float(np.min(np.linalg.norm(X[beyond] - np.array([0.0, 0.0, -a]), axis=1)) - (a + r))
    return Gap(self_gap, pair, head_gap), (I, J, dist, off)


def gap(X, s_nodes, r, a=0.0, reach=None) -> Gap:
    """The clearances of the rod with nodes ``X`` (N, 3) at arclengths ``s_nodes``, radius ``r``, head radius ``a``.

    ``reach``: only segment pairs whose screening chunks are within this distance are
    measured (default ``2 r``): a larger clearance is then reported as ``inf``.
    """
    X = np.asarray(X, float)
    s_nodes = np.asarray(s_nodes, float)
    reach = 2.0 * r if reach is None else float(reach)
    return _gap(X, _Pairs(s_nodes, MIN_ARCLENGTH_RADII * r), s_nodes, r, a, reach)[0]


def _passed(i, j) -> str:
    return f"self-contact: segments {int(i)} and {int(j)} passed through each other between samples"


class ContactMonitor:
    """Contact along a trajectory: :func:`gap` at every sample, and pass-throughs between samples.

    ``check(X)`` returns ``None`` or a one-line description of the first contact.
    """

    def __init__(self, s_nodes, r, a=0.0):
        self.s = np.asarray(s_nodes, float)
        self.r, self.a = float(r), float(a)
        self.prev = None
        self.closest = math.inf  # smallest clearance seen (self or head), over the filament radius
        self._pairs = _Pairs(self.s, MIN_ARCLENGTH_RADII * self.r)

    def reset(self):
        """Forget the previous shape (a restart from a changed state is no motion)."""
        self.prev = None

    def check(self, X) -> str | None:
        X = np.asarray(X, float)
        step = np.zeros(len(X)) if self.prev is None else np.linalg.norm(X - self.prev, axis=1)
        # one screening for both tests, each chunk pair within twice the larger motion of its two chunks plus 2 r:
        # every pair the pass-through test can flag (both distances within twice its own nodes' motion plus 2 r)
        # and every contact (< 2 r) is among them; the closest clearance is measured over these pairs
        g, cand = _gap(X, self._pairs, self.s, self.r, self.a, 2.0 * self._pairs.chunk_max(step) + 2.0 * self.r)
        self.closest = min(self.closest, g.self_gap / self.r, g.head_gap / self.r)
        if g.self_gap < 0.0:
            return (f"self-contact: segments {g.pair[0]} and {g.pair[1]} are {g.self_gap + 2 * self.r:.3g} apart "
                    f"(< 2 r = {2 * self.r:.3g}, lengths in L)")
        if g.head_gap < 0.0:
            return f"the filament reaches the head: clearance {g.head_gap:.3g} (< 0, lengths in L)"
        msg = self._pass_through(X, *cand) if self.prev is not None else None
        self.prev = X.copy()
        return msg

    def _pass_through(self, X, I, J, d1=None, off1=None):
        """Two far-apart segments (of the candidates ``I``, ``J``, at distances ``d1`` with closest-point offsets
        ``off1`` in ``X``: :func:`_gap`'s) that swapped sides since the previous sample."""
        if not len(I):
            return None
        Y = self.prev
        if d1 is None:
            d1, off1 = _pair_distances(X, I, J)
        if kernels.compiled():
            from ..kernels import contact as K
            k = int(K.first_pass_through(np.ascontiguousarray(X, dtype=float), np.ascontiguousarray(Y, dtype=float),
                                         np.asarray(I, np.int64), np.asarray(J, np.int64),
                                         np.ascontiguousarray(d1, dtype=float), np.ascontiguousarray(off1, dtype=float),
                                         self.r))
            return None if k < 0 else _passed(I[k], J[k])
        u0, u1 = Y[1:] - Y[:-1], X[1:] - X[:-1]
        # the two segments' own motion bounds how close they came between the samples
        step = np.linalg.norm(X - Y, axis=1)
        reach = np.max(np.stack([step[I], step[I + 1], step[J], step[J + 1]]), axis=0) * 2.0 + 2.0 * self.r
        # only pairs within reach now can be flagged (``near`` below): the rest are left out before the previous
        # shape's distances are measured (the same pairs flagged, in the same order)
        keep = np.flatnonzero(d1 < reach)
        if not len(keep):
            return None
        I, J, d1, off1, reach = I[keep], J[keep], d1[keep], off1[keep], reach[keep]
        d0, off0 = _segment_distance(Y[I], u0[I], Y[J], u0[J])
        n0 = np.cross(u0[I], u0[J])
        n1 = np.cross(u1[I], u1[J])
        v0 = np.einsum("ij,ij->i", n0, off0)
        v1 = np.einsum("ij,ij->i", n1, off1)
        near = (d0 < reach) & (d1 < reach)
        nn0, nn1 = np.linalg.norm(n0, axis=1), np.linalg.norm(n1, axis=1)
        aligned = np.einsum("ij,ij->i", n0, n1) > 0.5 * nn0 * nn1  # the pair's normal kept its direction
        # the closest points' offset along the pair's normal on both sides (a crossing, not a slide past an end)
        across = (np.abs(v0) >= 0.5 * nn0 * d0) & (np.abs(v1) >= 0.5 * nn1 * d1)
        flip = near & aligned & across & (v0 * v1 < 0.0)
        if np.any(flip):
            k = int(np.flatnonzero(flip)[0])
            return _passed(I[k], J[k])
        return None
