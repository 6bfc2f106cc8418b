"""First-order forward-mode differentiation for batches of 3-vectors.

The residual needs only gradients, and most of its cost is Python overhead
per array operation. Carrying whole 3-vectors per operation (value ``(n, 3)``,
gradient ``(n, 3, k)``) cuts the operation count about threefold against the
component-wise :class:`rodsim.rod.jet.Jet`; the two give the same numbers
(``tests/test_rod.py``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["S", "V", "seed_vectors"]


class S:
    """A scalar per stencil: value ``(n,)``, gradient ``(n, k)``."""

    __slots__ = ("v", "g")
    __array_ufunc__ = None

    def __init__(self, v, g):
        self.v, self.g = v, g

    def __add__(self, o):
        if isinstance(o, S):
            return S(self.v + o.v, self.g + o.g)
        return S(self.v + o, self.g)

    __radd__ = __add__

    def __sub__(self, o):
        if isinstance(o, S):
            return S(self.v - o.v, self.g - o.g)
        return S(self.v - o, self.g)

    def __rsub__(self, o):
        return S(o - self.v, -self.g)

    def __neg__(self):
        return S(-self.v, -self.g)

    def __mul__(self, o):
        if isinstance(o, S):
            return S(self.v * o.v, self.v[:, None] * o.g + o.v[:, None] * self.g)
        o = np.asarray(o)
        return S(self.v * o, self.g * (o[:, None] if o.ndim else o))

    __rmul__ = __mul__

    def inv(self):
        r = 1.0 / self.v
        return S(r, -(r * r)[:, None] * self.g)

    def __truediv__(self, o):
        if isinstance(o, S):
            return self * o.inv()
        return self * (1.0 / np.asarray(o))

    def sqrt(self):
        r = np.sqrt(self.v)
        return S(r, (0.5 / r)[:, None] * self.g)

    def sin(self):
        return S(np.sin(self.v), np.cos(self.v)[:, None] * self.g)

    def cos(self):
        return S(np.cos(self.v), -np.sin(self.v)[:, None] * self.g)


def atan2(y: S, x: S) -> S:
    r2 = x.v * x.v + y.v * y.v
    return S(np.arctan2(y.v, x.v), (x.v / r2)[:, None] * y.g - (y.v / r2)[:, None] * x.g)


class V:
    """A 3-vector per stencil: value ``(n, 3)``, gradient ``(n, 3, k)`` (``g`` None: a constant)."""

    __slots__ = ("v", "g")
    __array_ufunc__ = None

    def __init__(self, v, g=None):
        self.v, self.g = v, g

    def __add__(self, o):
        return V(self.v + o.v, _add(self.g, o.g))

    def __sub__(self, o):
        return V(self.v - o.v, _add(self.g, None if o.g is None else -o.g))

    def scale(self, s):
        """``s * self`` for a scalar ``s`` (S or array)."""
        if isinstance(s, S):
            g = s.v[:, None, None] * self.g if self.g is not None else 0.0
            g = g + self.v[:, :, None] * s.g[:, None, :]
            return V(self.v * s.v[:, None], g)
        s = np.asarray(s)
        sv = s[:, None] if s.ndim else s
        return V(self.v * sv, None if self.g is None else self.g * (s[:, None, None] if s.ndim else s))

    def dot(self, o) -> S:
        v = np.einsum("ij,ij->i", self.v, o.v)
        g = 0.0
        if self.g is not None:
            g = g + np.einsum("ijk,ij->ik", self.g, o.v)
        if o.g is not None:
            g = g + np.einsum("ij,ijk->ik", self.v, o.g)
        return S(v, g)

    def cross(self, o) -> "V":
        v = _cross(self.v, o.v)
        g = None
        if self.g is not None:
            g = _cross(self.g, o.v[:, :, None])
        if o.g is not None:
            t = _cross(self.v[:, :, None], o.g)
            g = t if g is None else g + t
        return V(v, g)


def _cross(a, b):
    """Cross product along axis 1 (``np.cross`` costs several times more in axis juggling)."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=1)


def _add(a, b):
    if a is None:
        return b
    if b is None:
        return a
    return a + b


def seed_vectors(vals: np.ndarray, layout) -> list:
    """Independent variables from columns of ``vals`` (n, k): ``layout`` lists 3 (a vector) or 1 (a scalar) per group."""
    n, k = vals.shape
    out, c = [], 0
    for m in layout:
        if m == 3:
            g = np.zeros((n, 3, k))
            g[:, 0, c], g[:, 1, c + 1], g[:, 2, c + 2] = 1.0, 1.0, 1.0
            out.append(V(vals[:, c : c + 3], g))
        else:
            g = np.zeros((n, k))
            g[:, c] = 1.0
            out.append(S(vals[:, c], g))
        c += m
    return out
