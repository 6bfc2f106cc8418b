"""The reference helix and its discretisation.

Centreline (eq. centreline): ``r0(s) = (R0 cos(2 pi s/Lam), h R0 sin(2 pi s/Lam), P0 s/Lam)``
for ``s`` in ``[0, L]``; nodes are equally spaced in arclength, so the edges
are chords of equal length.
"""

from __future__ import annotations

import numpy as np

__all__ = ["centreline", "frenet_frame", "transport", "parallel_transport", "bishop_frames", "dot3", "cross3"]


def centreline(s, R0, Lam, h, pitch):
    """Points ``r0(s)`` of the reference helix (eq. centreline), shape ``(len(s), 3)``."""
    s = np.asarray(s, dtype=float)
    ph = 2.0 * np.pi * s / Lam
    return np.stack([R0 * np.cos(ph), h * R0 * np.sin(ph), pitch * s / Lam], axis=-1)


def frenet_frame(s, alpha, Lam, h):
    """``(d1, d2, d3)`` of the reference helix (normal, binormal, tangent), each ``(len(s), 3)``."""
    s = np.asarray(s, dtype=float)
    ph = 2.0 * np.pi * s / Lam
    sa, ca = np.sin(alpha), np.cos(alpha)
    d3 = np.stack([-sa * np.sin(ph), h * sa * np.cos(ph), ca * np.ones_like(ph)], axis=-1)
    d1 = np.stack([-np.cos(ph), -h * np.sin(ph), np.zeros_like(ph)], axis=-1)
    d2 = np.stack([h * ca * np.sin(ph), -ca * np.cos(ph), h * sa * np.ones_like(ph)], axis=-1)
    return d1, d2, d3


def transport(a, b, v):
    """Parallel transport of ``v`` by the minimal rotation taking unit ``a`` to unit ``b``.

    ``P(a -> b) v = (a.b) v + (a x b) x v + ((a x b).v / (1 + a.b)) (a x b)``, the one
    implementation every module uses. Vectors are *components first*: arrays of
    shape ``(3, ...)`` (real or complex: the complex-step Hessian goes through
    it) or tuples of three components (arrays or :class:`rodsim.rod.jet.Jet`);
    the result has the container type of ``v``.
    """
    c = cross3(a, b)
    ab = dot3(a, b)
    k = dot3(c, v) / (1.0 + ab)
    cxv = cross3(c, v)
    out = tuple(ab * v[m] + cxv[m] + k * c[m] for m in range(3))
    return np.stack(out) if isinstance(v, np.ndarray) else out


def dot3(a, b):
    """``a . b`` of two vectors given components first (arrays ``(3, ...)`` or 3-tuples)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross3(a, b):
    """``a x b`` of two vectors given components first, as a 3-tuple."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def parallel_transport(a, b, v):
    """:func:`transport` for rows: ``a``, ``b``, ``v`` of shape ``(n, 3)``."""
    return transport(np.asarray(a).T, np.asarray(b).T, np.asarray(v).T).T


def bishop_frames(x, u0_hint):
    """Edge tangents and space-parallel reference directors of a polyline.

    Parameters
    ----------
    x : (N, 3) node positions.
    u0_hint : (3,) a vector not parallel to the first edge; its part normal
        to the first tangent is the first director.

    Returns
    -------
    t, u : (N-1, 3) unit tangents and directors ``u_j`` (``u_j . t_j = 0``,
        ``u_{j+1} = P(t_j -> t_{j+1}) u_j``).
    """
    e = np.diff(x, axis=0)
    t = e / np.linalg.norm(e, axis=1, keepdims=True)
    # Without a loop over edges: any field f_j normal to t_j, the angle psi_j from f_j
    # to the transported f_{j-1}, and u_j = f_j turned by theta_0 + sum_{k <= j} psi_k
    # (transport is a rotation, so it carries the angle of u_{j-1} from f_{j-1} along)
    ex = np.array([1.0, 0.0, 0.0])
    ey = np.array([0.0, 1.0, 0.0])
    a = np.where((np.abs(t[:, 0]) < 0.9)[:, None], ex, ey)
    f = a - np.sum(a * t, axis=1, keepdims=True) * t
    f /= np.linalg.norm(f, axis=1, keepdims=True)
    g = np.cross(t, f)
    w = parallel_transport(t[:-1], t[1:], f[:-1])
    psi = np.arctan2(np.sum(w * g[1:], axis=1), np.sum(w * f[1:], axis=1))
    u0 = u0_hint - np.dot(u0_hint, t[0]) * t[0]
    theta0 = np.arctan2(np.dot(u0, g[0]), np.dot(u0, f[0]))
    theta = theta0 + np.concatenate([[0.0], np.cumsum(psi)])
    u = np.cos(theta)[:, None] * f + np.sin(theta)[:, None] * g
    return t, u
