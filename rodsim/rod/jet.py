"""Vectorised second-order forward-mode differentiation over stencils.

A :class:`Jet` carries, for a batch of ``n`` stencils, a value ``v`` (n,),
its gradient ``g`` (n, k) and optionally its Hessian ``H`` (n, k, k) with
respect to ``k`` local variables. Arithmetic propagates them exactly (chain
rule), so the energies and loads written once with ordinary expressions give
exact gradients and Jacobians to round-off: no finite differences, no
hand-expanded second derivatives to get wrong. Vectors are tuples of three
Jets (or plain arrays).
"""

from __future__ import annotations

import numpy as np

__all__ = ["Jet", "seed", "sqrt", "sin", "cos", "atan2", "dot", "cross", "vadd", "vsub", "vscale"]


class Jet:
    __slots__ = ("v", "g", "H")
    # make ``ndarray * Jet`` defer to Jet.__rmul__ instead of building object arrays
    __array_ufunc__ = None

    def __init__(self, v, g, H=None):
        self.v = v
        self.g = g
        self.H = H

    # --- helpers ---------------------------------------------------------
    @staticmethod
    def _outer(a, b):
        return a[:, :, None] * b[:, None, :]

    def _unary(self, f0, f1, f2):
        g = f1[:, None] * self.g
        H = None
        if self.H is not None:
            H = f1[:, None, None] * self.H + f2[:, None, None] * self._outer(self.g, self.g)
        return Jet(f0, g, H)

    # --- arithmetic ------------------------------------------------------
    def __add__(self, o):
        if isinstance(o, Jet):
            H = None if self.H is None else self.H + o.H
            return Jet(self.v + o.v, self.g + o.g, H)
        return Jet(self.v + o, self.g, self.H)

    __radd__ = __add__

    def __neg__(self):
        return Jet(-self.v, -self.g, None if self.H is None else -self.H)

    def __sub__(self, o):
        if isinstance(o, Jet):
            H = None if self.H is None else self.H - o.H
            return Jet(self.v - o.v, self.g - o.g, H)
        return Jet(self.v - o, self.g, self.H)

    def __rsub__(self, o):
        return (-self) + o

    def __mul__(self, o):
        if isinstance(o, Jet):
            g = self.v[:, None] * o.g + o.v[:, None] * self.g
            H = None
            if self.H is not None:
                gg = self._outer(self.g, o.g)
                H = self.v[:, None, None] * o.H + o.v[:, None, None] * self.H + gg + gg.transpose(0, 2, 1)
            return Jet(self.v * o.v, g, H)
        o = np.asarray(o)
        if o.ndim == 0:
            return Jet(self.v * o, self.g * o, None if self.H is None else self.H * o)
        return Jet(self.v * o, self.g * o[:, None], None if self.H is None else self.H * o[:, None, None])

    __rmul__ = __mul__

    def reciprocal(self):
        r = 1.0 / self.v
        return self._unary(r, -r * r, 2.0 * r * r * r)

    def __truediv__(self, o):
        if isinstance(o, Jet):
            return self * o.reciprocal()
        return self * (1.0 / np.asarray(o))

    def __rtruediv__(self, o):
        return self.reciprocal() * o

    def __pow__(self, p):
        if p == 2:
            return self * self
        raise NotImplementedError("only ** 2")


def seed(values: np.ndarray, k: int, second: bool) -> list[Jet]:
    """Independent variables: column ``i`` of ``values`` (n, k) becomes a Jet with unit gradient ``e_i``."""
    n = values.shape[0]
    eye = np.eye(k)
    H = np.zeros((n, k, k)) if second else None
    out = []
    for i in range(k):
        g = np.broadcast_to(eye[i], (n, k))
        out.append(Jet(values[:, i], g, H))
    return out


def _v(a):
    return a.v if isinstance(a, Jet) else a


def sqrt(a):
    if not isinstance(a, Jet):
        return np.sqrt(a)
    r = np.sqrt(a.v)
    return a._unary(r, 0.5 / r, -0.25 / (r * a.v))


def sin(a):
    if not isinstance(a, Jet):
        return np.sin(a)
    s, c = np.sin(a.v), np.cos(a.v)
    return a._unary(s, c, -s)


def cos(a):
    if not isinstance(a, Jet):
        return np.cos(a)
    s, c = np.sin(a.v), np.cos(a.v)
    return a._unary(c, -s, -c)


def atan2(y, x):
    """``atan2(y, x)`` with exact first and second derivatives."""
    if not isinstance(y, Jet) and not isinstance(x, Jet):
        return np.arctan2(y, x)
    yv, xv = _v(y), _v(x)
    r2 = xv * xv + yv * yv
    v = np.arctan2(yv, xv)
    # d/dy = x/r2, d/dx = -y/r2
    ty, tx = xv / r2, -yv / r2
    k = (y if isinstance(y, Jet) else x).g.shape[1]
    n = v.shape[0]
    zg = np.zeros((n, k))
    gy = y.g if isinstance(y, Jet) else zg
    gx = x.g if isinstance(x, Jet) else zg
    g = ty[:, None] * gy + tx[:, None] * gx
    second = (y.H if isinstance(y, Jet) else x.H) is not None
    H = None
    if second:
        zH = np.zeros((n, k, k))
        Hy = y.H if isinstance(y, Jet) else zH
        Hx = x.H if isinstance(x, Jet) else zH
        r4 = r2 * r2
        tyy = -2.0 * xv * yv / r4
        txx = 2.0 * xv * yv / r4
        txy = (yv * yv - xv * xv) / r4
        o = Jet._outer
        H = (
            ty[:, None, None] * Hy
            + tx[:, None, None] * Hx
            + tyy[:, None, None] * o(gy, gy)
            + txx[:, None, None] * o(gx, gx)
            + txy[:, None, None] * (o(gx, gy) + o(gy, gx))
        )
    return Jet(v, g, H)


# --- 3-vectors as tuples ---------------------------------------------------
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def vadd(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def vsub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def vscale(a, c):
    return (a[0] * c, a[1] * c, a[2] * c)
