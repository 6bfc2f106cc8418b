"""Re-based reference frames of the discrete rod, and the twist angles' change of gauge between two of them.

The energy (:mod:`rodsim.rod.energy`) refers each edge's material frame to the reference director
``u_j = P(tbar_j -> t_j) ubar_j``: the parallel transport of a director ``ubar_j`` from a tangent
``tbar_j`` to the current tangent, singular where ``t_j -> -tbar_j``. :func:`rebase` replaces
``(tbar, ubar)`` by the current tangents and reference directors of a configuration ``X`` and keeps
everything else (the reference nodes, lengths and the natural strains ``kbar1, kbar2, taubar``: material
constants). The two gauges differ by the angle :func:`twist_offset` between the two reference directors
about each tangent (smooth while neither reference tangent is antipodal to the current one), taken so that
every stencil's twist is kept (:func:`convert_angles`): the same material frames, energy and strains.

Forces in the two gauges agree up to a multiple of the twist balance (the chain rule through the offset;
``tests/test_gauge.py``). The viscous twist torque's rate includes the reference director's own spin
``psi_dot`` (eq. psi_dot of :mod:`rodsim.hydro.rft`), so the DAE's residual is the same function of the
material motion in either gauge once the twist rates are converted too (``thetadot_to = thetadot_from +
psi_dot_from - psi_dot_to``; ``tests/test_spin.py``): a re-base changes nothing but the coordinates, and is
needed only where the transport ``1 / (1 + tbar . t)`` becomes singular (an edge turned towards ``-tbar``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..helix import cross3, dot3, transport
from .reference import RodReference

__all__ = ["convert_angles", "convert_twist", "edge_tangents", "edge_turn", "rebase", "reference_twist", "twist_offset"]


def edge_tangents(X: np.ndarray) -> np.ndarray:
    """Unit tangents ``(N-1, 3)`` of the polyline ``X`` (N, 3)."""
    e = np.diff(np.asarray(X, float), axis=0)
    return e / np.linalg.norm(e, axis=1)[:, None]


def edge_turn(ref: RodReference, X: np.ndarray) -> float:
    """Largest angle (rad) between an edge of ``X`` and its reference tangent ``ref.tbar``."""
    c = np.sum(edge_tangents(X) * ref.tbar, axis=1)
    return float(np.arccos(np.clip(np.min(c), -1.0, 1.0)))


def _directors(ref: RodReference, t: np.ndarray) -> np.ndarray:
    """The reference directors ``P(tbar -> t) ubar`` at tangents ``t`` (N-1, 3)."""
    return np.ascontiguousarray(transport(ref.tbar.T, t.T, ref.ubar.T).T)


def rebase(ref: RodReference, X: np.ndarray, bishop: bool = True) -> RodReference:
    """``ref`` with its reference tangents and directors moved to those of the configuration ``X`` (N, 3).

    The new tangents are ``X``'s; the new directors are space-parallel along ``X`` (Bishop), from the first
    edge's current reference director, so every stencil's reference twist ``m_ref`` is zero at ``X``, as
    it is at the rest state in the rest gauge. (Directors carried over from the old reference instead, each
    transported to its new tangent, keep the angles unchanged at ``X`` but accumulate the holonomy of every
    re-base in ``m_ref``: measured on abf at P = 20, 34 nodes, it grew to 180 deg along the rod after three
    re-bases, where ``m_ref``'s ``atan2`` has its branch cut and the Hessian was not finite.) The natural
    strains, nodes and lengths are kept; the compiled kernels' arguments (:attr:`RodReference.kernel_args`)
    are formed afresh for the new instance. Angles are taken to the new gauge by :func:`convert_twist`.

    ``bishop=False``: each edge's director is the old reference's transported to its new tangent, so the
    angles are unchanged at ``X`` (no conversion) and so is the residual of the DAE there (re-based at every
    sample, the frames are then transported in time; their ``m_ref`` drifts by each edge's holonomy).
    """
    t = np.ascontiguousarray(edge_tangents(X))
    u = _directors(ref, t)
    if bishop:
        for j in range(1, len(t)):
            u[j] = transport(t[j - 1], t[j], u[j - 1])
    # renormalised against the transports' round-off, so repeated re-bases do not drift off unit length
    u -= np.sum(u * t, axis=1)[:, None] * t
    u /= np.linalg.norm(u, axis=1)[:, None]
    return dataclasses.replace(ref, tbar=t, ubar=np.ascontiguousarray(u))


def twist_offset(ref_from: RodReference, ref_to: RodReference, X: np.ndarray) -> np.ndarray:
    """``theta_to - theta_from`` (N-1,) for the same material frames at configuration ``X``.

    The angle about each tangent ``t`` from ``ref_to``'s reference director to ``ref_from``'s, both
    transported to ``t``; defined while ``t`` is antipodal to neither reference tangent.
    """
    t = edge_tangents(X)
    a, b = _directors(ref_to, t), _directors(ref_from, t)
    s = dot3(np.stack(cross3(a.T, b.T)), t.T)
    return np.arctan2(s, dot3(a.T, b.T))


def reference_twist(ref: RodReference, X: np.ndarray) -> np.ndarray:
    """Each interior node's reference twist ``m_ref`` (N-2,) at configuration ``X``: the angle from the transport
    of the previous edge's reference director onto the next tangent to the next edge's (the formula of
    :func:`rodsim.rod.energy.edge_strains`, in ``(-pi, pi]``)."""
    t = edge_tangents(X)
    u = _directors(ref, t)
    ta, tb, ua, ub = t[:-1].T, t[1:].T, u[:-1].T, u[1:].T
    w = transport(ta, tb, ua)
    return np.arctan2(dot3(np.stack(cross3(w, ub)), tb), dot3(w, ub))


def convert_angles(th: np.ndarray, X: np.ndarray, ref_from: RodReference, ref_to: RodReference) -> np.ndarray:
    """The twist angles ``th`` (N-1,) of configuration ``X`` in ``ref_from``'s gauge, in ``ref_to``'s.

    Each edge's angle changes by :func:`twist_offset`, an angle defined modulo ``2 pi``, while the energy reads
    the twist ``tau = theta_b - theta_a + m_ref`` of every stencil as a number. So the first edge takes its
    offset and the others follow along the rod keeping every stencil's ``tau``: ``theta_b' = theta_a' + tau -
    m_ref'``, congruent to ``theta_b + offset_b``: the same material frames, the same energy.
    """
    th = np.asarray(th, float)
    tau = th[1:] - th[:-1] + reference_twist(ref_from, X)
    first = th[0] + twist_offset(ref_from, ref_to, X)[0]
    return np.concatenate([[first], first + np.cumsum(tau - reference_twist(ref_to, X))])


def convert_twist(dae, y: np.ndarray, ref_from: RodReference, ref_to: RodReference) -> np.ndarray:
    """The state ``y`` of ``dae`` (:class:`rodsim.swimmer.SwimmerDAE`, scaled unknowns) with its twist angles
    taken from ``ref_from``'s gauge to ``ref_to``'s (:func:`convert_angles`); ``y`` itself when the two are one
    reference. The clamp's edge keeps its angle 0 (its tangent never moves: offset zero to round-off).
    (Measured: with each offset taken in ``(-pi, pi]``, or nearest a previous crossing, edges of the held helix
    came out ``2 pi`` apart from their neighbours.)"""
    if ref_from is ref_to:
        return y
    y = np.array(y, float)
    st = dae.unpack(y)
    new = convert_angles(st.th, st.X, ref_from, ref_to)
    y[dae.th_idx] = (new[1:] - new[0]) / dae.eps
    return y
