"""3-vectors of duals (:mod:`.dual`) for the compiled kernels: the operations of :mod:`.vec`, in its order of operations.

A vector is a 3-tuple of duals; ``_r`` marks the operand that is real (a reference tangent or director), which
the complex step it replaces (:mod:`.vec` on complex scalars) keeps real as well.
"""

from __future__ import annotations

from . import dual as d
from ._jit import jit

__all__ = ["add", "sub", "scale", "rscale", "scale_r", "dot", "dot_rd", "dot_dr", "cross", "cross_rd", "cross_dr",
           "transport", "transport_rdr"]


@jit
def add(a, b):
    return (d.add(a[0], b[0]), d.add(a[1], b[1]), d.add(a[2], b[2]))


@jit
def sub(a, b):
    return (d.sub(a[0], b[0]), d.sub(a[1], b[1]), d.sub(a[2], b[2]))


@jit
def scale(c, a):
    """``c a``, ``c`` a dual."""
    return (d.mul(c, a[0]), d.mul(c, a[1]), d.mul(c, a[2]))


@jit
def rscale(c, a):
    """``c a``, ``c`` real."""
    return (d.rmul(c, a[0]), d.rmul(c, a[1]), d.rmul(c, a[2]))


@jit
def scale_r(c, a):
    """``c a``, ``c`` a dual, ``a`` real."""
    return (d.rmul(a[0], c), d.rmul(a[1], c), d.rmul(a[2], c))


@jit
def dot(a, b):
    return d.add(d.add(d.mul(a[0], b[0]), d.mul(a[1], b[1])), d.mul(a[2], b[2]))


@jit
def dot_rd(a, b):
    """``a . b``, ``a`` real."""
    return d.add(d.add(d.rmul(a[0], b[0]), d.rmul(a[1], b[1])), d.rmul(a[2], b[2]))


@jit
def dot_dr(a, b):
    """``a . b``, ``b`` real."""
    return d.add(d.add(d.rmul(b[0], a[0]), d.rmul(b[1], a[1])), d.rmul(b[2], a[2]))


@jit
def cross(a, b):
    return (d.sub(d.mul(a[1], b[2]), d.mul(a[2], b[1])), d.sub(d.mul(a[2], b[0]), d.mul(a[0], b[2])),
            d.sub(d.mul(a[0], b[1]), d.mul(a[1], b[0])))


@jit
def cross_rd(a, b):
    """``a x b``, ``a`` real."""
    return (d.sub(d.rmul(a[1], b[2]), d.rmul(a[2], b[1])), d.sub(d.rmul(a[2], b[0]), d.rmul(a[0], b[2])),
            d.sub(d.rmul(a[0], b[1]), d.rmul(a[1], b[0])))


@jit
def cross_dr(a, b):
    """``a x b``, ``b`` real."""
    return (d.sub(d.rmul(b[2], a[1]), d.rmul(b[1], a[2])), d.sub(d.rmul(b[0], a[2]), d.rmul(b[2], a[0])),
            d.sub(d.rmul(b[1], a[0]), d.rmul(b[0], a[1])))


@jit
def transport(a, b, v):
    """Parallel transport of ``v`` from unit ``a`` to unit ``b`` (:func:`rodsim.kernels.vec.transport`), all duals."""
    c = cross(a, b)
    ab = dot(a, b)
    k = d.div(dot(c, v), d.radd(1.0, ab))
    x = cross(c, v)
    return add(add(scale(ab, v), x), scale(k, c))


@jit
def transport_rdr(a, b, v):
    """:func:`transport` with ``a`` and ``v`` real (a reference tangent and director), ``b`` a dual."""
    c = cross_rd(a, b)
    ab = dot_rd(a, b)
    k = d.div(dot_dr(c, v), d.radd(1.0, ab))
    x = cross_dr(c, v)
    return add(add(scale_r(ab, v), x), scale(k, c))
