"""Re-based reference frames of the discrete rod, and the twist angles' change of gauge between two of them.

The energy (:mod:`rodsim.rod.energy`) refers each edge's material frame to the reference director
``u_j = P(tbar_j -> t_j) ubar_j``: the parallel transport of a director ``ubar_j`` from a tangent
``tbar_j`` to the current tangent, singular where ``t_j -> -tbar_j``. :func:`rebase` replaces
``(tbar, ubar)`` by the current tangents and reference directors of a configuration ``X`` and keeps
everything else (the reference nodes, lengths and the natural strains ``kbar1, kbar2, taubar``: material
constants). At ``X`` the new and old reference directors coincide, so the same ``theta`` gives the same
material frame, energy and strains there; elsewhere the two gauges differ by the angle
:func:`twist_offset` between the two reference directors about the tangent (zero at ``X``, smooth while
neither reference tangent is antipodal to the current one): ``theta_new = theta_old + offset``.

Forces in the two gauges agree up to a multiple of the twist balance (the chain rule through the offset;
``tests/test_gauge.py``). The viscous twist torque's rate leaves the reference director's own spin out
(:mod:`rodsim.hydro.rft`), so a re-base changes the transient by a term of order
``zeta_r |e| (d psi/dt)``, ``d psi = -(tbar x t) . dt / (1 + tbar . t)``, which shrinks with the turn
from the reference tangent: re-basing before the turn is large makes the frames closer to time-parallel
ones, whose spin is zero.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..helix import cross3, dot3, transport
from .reference import RodReference

__all__ = ["edge_tangents", "edge_turn", "rebase", "twist_offset", "convert_twist"]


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


def rebase(ref: RodReference, X: np.ndarray) -> RodReference:
    """``ref`` with its reference tangents and directors moved to those of the configuration ``X`` (N, 3).

    The natural strains, nodes and lengths are kept; the compiled kernels' arguments
    (:attr:`RodReference.kernel_args`) are formed afresh for the new instance.
    """
    t = np.ascontiguousarray(edge_tangents(X))
    u = _directors(ref, t)
    # renormalised against the transport's round-off, so repeated re-bases do not drift off unit length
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


def convert_twist(dae, y: np.ndarray, ref_from: RodReference, ref_to: RodReference) -> np.ndarray:
    """The state ``y`` of ``dae`` (:class:`rodsim.swimmer.SwimmerDAE`, scaled unknowns) with its twist angles
    taken from ``ref_from``'s gauge to ``ref_to``'s (the same material configuration); ``y`` itself when the
    two are one reference."""
    if ref_from is ref_to:
        return y
    y = np.array(y, float)
    X = dae.unpack(y).X
    off = twist_offset(ref_from, ref_to, X)
    # edge 0 is the clamp's (its angle is not an unknown)
    y[dae.th_idx] = y[dae.th_idx] + off[1:] / dae.eps
    return y
