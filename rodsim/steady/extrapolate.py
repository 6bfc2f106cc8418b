"""Richardson extrapolation over refined resolutions: the numbers behind every reported error bar.

The discretisation (:mod:`rodsim.swimmer`: clamped edge centred on ``s = 0``, last
edge centred on the free end ``s = L``, midpoint drag cells, DER bending on Voronoi
lengths) is symmetric at both ends, so the error of every steady-state quantity ``q``
expands in even powers of the node spacing ``h = L/(N - 2)``::

    q(h) = q + c2 h^2 + c4 h^4 + O(h^6)                                    (1)

(measured: ``scripts/accuracy_study.py --section ladder``, ``docs/convergence.md``;
the former free end, a node at ``s = L`` with a half drag cell, added ``h^3`` terms
that dominated delta U of stiff rods). A run (:func:`rodsim.solve.run`) solves at
``h0, h0/2, h0/4`` and combines the levels ``q0, q1, q2`` (:func:`combine`):

* extrapolated value ``R = q2 + (q2 - q1)/3`` (eliminates ``h^2``; error ``O(h^4)``,
  the order the expansion (1) predicts, measured 3.7-4.1);
* error estimate ``E = |R - R'| / 15``, ``R' = q1 + (q1 - q0)/3`` (the ``h^4`` term of
  ``R`` from the two Richardson values; asymptotically the actual error, measured
  ratio estimate/actual 0.5-1.06), widened to ``|R - q2|`` where the levels are not yet
  asymptotic (:func:`h4_share` beyond :data:`H4_SHARE_MAX`, below);
* observed order ``p = log2(|q1 - q0| / |q2 - q1|)`` (2 when (1) holds).

*When the levels are asymptotic.* ``E`` is exact for levels that follow the two leading
terms of (1), whatever their sizes; it needs the next term to be small, i.e. the ``h^4``
term not comparable to the ``h^2`` term even on the coarsest level. The levels give that
ratio, ``x = c4 h0^2 / c2 = 16 (rho - 4) / (5 (16 - rho))`` with ``rho = (q1 - q0)/(q2 - q1)``
(:func:`h4_share`), and the estimate is trusted for ``|x| <= 1/2``. The observed order is a
lopsided measure of the same thing: ``x = +1/2`` is ``p = 2.49``, but ``x = -1/2`` (an
``h^4`` term opposing the ``h^2`` one) is already ``p = 0.83``, and ``p = 1.5`` only
``x = -0.29``; the former band ``|p - 2| <= 1/2`` kept the tolerance on one side and
refused levels with a 30% ``h^4`` term on the other (issue 24: Salmonella's SBT delta U
at 12/24/48 per turn, ``p = 1.49``, ``x = -0.29``, whose estimate fell back to 36x the
actual error; its ``R'``-differences on 12 .. 96 per turn fall at order 5.4, i.e. the
coarse level's extra term decays faster than ``h^4`` and ``|R - R'|/15`` bounds it).

With two levels ``R = q1 + (q1 - q0)/3`` and ``E = |R - q1|`` (no observed order).
Shapes are compared at the base level's reported arclengths, the finer levels
interpolated there by local 6-point Lagrange polynomials (:func:`lagrange_at`, error
``O(h^6)``, below the extrapolation's ``O(h^4)``). Refined levels start Newton from
the coarser steady state interpolated by cubic splines (:func:`rodsim.steady.start.interpolate_state`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["combine", "combine_tail", "h4_share", "lagrange_at", "ladder", "Ladder", "RATIO",
           "ORDER", "ORDER_BAND", "H4_SHARE_MAX", "EXTRAPOLATED_ORDER", "TAIL_RATIO_MAX"]

RATIO = 2  # h_{k+1} = h_k / 2
ORDER = 2  # leading order of the expansion (1)
EXTRAPOLATED_ORDER = 2 * ORDER
ORDER_BAND = 0.5  # the former criterion (|observed order - 2| <= ORDER_BAND); kept for its readers
#: ``|h4_share|`` beyond this: the levels are not asymptotic and the estimate falls back to ``|R - q_finest|``
H4_SHARE_MAX = 0.5
#: :func:`combine_tail` (nonlocal drag): the ratio of successive differences its bound assumes
TAIL_RATIO_MAX = 0.8


def lagrange_at(s_src, v_src, s_out, npts: int = 6):
    """Local ``npts``-point Lagrange interpolation of ``v_src`` (M, ...) from ``s_src`` to ``s_out``."""
    s_src = np.asarray(s_src, float)
    s_out = np.asarray(s_out, float)
    v_src = np.asarray(v_src, float)
    M = len(s_src)
    i0 = np.clip(np.searchsorted(s_src, s_out) - npts // 2, 0, M - npts)
    idx = i0[:, None] + np.arange(npts)
    S = s_src[idx]
    w = np.ones_like(S)
    for j in range(npts):
        for m in range(npts):
            if m != j:
                w[:, j] *= (s_out - S[:, m]) / (S[:, j] - S[:, m])
    return np.einsum("kj,kj...->k...", w, v_src[idx])


def h4_share(rho: float) -> float:
    """``x = c4 h0^2 / c2``: the ``h^4`` term over the ``h^2`` term of (1) on the coarsest of three levels
    whose differences have the ratio ``rho = (q1 - q0)/(q2 - q1)`` (halving ``h``); ``inf`` at ``rho = 16``.

    From ``q_k = q + c2 h_k^2 + c4 h_k^4``: ``rho = (192 + 240 x)/(48 + 15 x)``.
    """
    if not math.isfinite(rho):
        return math.inf
    den = 5.0 * (16.0 - rho)
    return 16.0 * (rho - 4.0) / den if den != 0.0 else math.inf


def combine(v):
    """``(R, E, p)``: Richardson value, error estimate and observed order from levels ``v`` (coarse to fine).

    ``v`` holds 2 or 3 floats or arrays (the shape: the estimate and order are then
    max-norm scalars). ``p`` is NaN with two levels or when the differences change sign.
    """
    v = [np.asarray(x, float) for x in v]
    shape = v[0].ndim > 0
    r = RATIO**ORDER
    R = v[-1] + (v[-1] - v[-2]) / (r - 1)

    def norm(a):
        return float(np.max(np.abs(a))) if shape else abs(float(a))

    if len(v) < 3:
        return (R if shape else float(R)), norm(R - v[-1]), math.nan
    Rc = v[-2] + (v[-2] - v[-3]) / (r - 1)
    d0, d1 = v[1] - v[0], v[2] - v[1]
    if shape:
        n0, n1 = norm(d0), norm(d1)
        p = math.log(n0 / n1) / math.log(RATIO) if n0 > 0 and n1 > 0 else math.nan
        rho = n0 / n1 if n1 > 0 else math.inf
    else:
        p = math.log(abs(float(d0) / float(d1))) / math.log(RATIO) if float(d0) * float(d1) > 0 else math.nan
        rho = float(d0) / float(d1) if float(d1) != 0.0 else math.inf
    e = norm(R - Rc) / (RATIO ** (2 * ORDER) - 1)
    if not abs(h4_share(rho)) <= H4_SHARE_MAX:
        e = max(e, norm(R - v[-1]))
    return (R if shape else float(R)), e, p


def combine_tail(v):
    """``(q_finest, E, p)`` for levels whose error has no clean power of ``h`` (nonlocal drag, issue 13).

    The regularized-Stokeslet line (:class:`rodsim.hydro.sbt.SBT`) carries a force layer of
    width ``eps`` at each end. Until ``h`` is well below ``eps`` (beyond every affordable
    resolution) the levels change by differences ``d_k`` whose ratio wanders and whose size
    can grow again where ``h`` passes ``eps`` (observed orders -2.9 to 5,
    docs/hydrodynamics.md): the ``h^2`` Richardson value is not valid, and its fallback
    ``|R - q_finest|`` underestimated the actual error by up to 14x. Here the value is the
    finest level and the estimate a geometric tail at the slowest ratio seen on the ladders,

        E = max(|d_{last}|, |d_{last-1}|) rho / (1 - rho),   rho = TAIL_RATIO_MAX = 0.8   (E = 4 max|d|)

    (measured on abf 45 deg and Salmonella 39.5/45 deg from 6 to 192 intervals per turn: E
    covers the actual error of every 3-level window with h <= 5 eps at the base). ``p`` as
    :func:`combine` (NaN when the differences change sign). Arrays (the shape) use max norms.
    """
    v = [np.asarray(x, float) for x in v]
    shape = v[0].ndim > 0

    def norm(a):
        return float(np.max(np.abs(a))) if shape else abs(float(a))

    q = v[-1] if shape else float(v[-1])
    d = [norm(v[k] - v[k - 1]) for k in range(max(1, len(v) - 2), len(v))]
    p = math.nan
    if len(v) >= 3:
        d0, d1 = v[-2] - v[-3], v[-1] - v[-2]
        same = True if shape else float(d0) * float(d1) > 0
        if d[0] > 0 and d[1] > 0 and same:
            p = math.log(d[0] / d[1]) / math.log(RATIO)
    rho = TAIL_RATIO_MAX
    return q, max(d) * rho / (1.0 - rho), p


@dataclass(frozen=True)
class Ladder:
    """The levels extrapolated (:func:`ladder`): per name its ``values``, ``errors`` (estimates) and observed
    ``orders`` (``None`` unless three levels); the rigid ``resistance`` matrices and their error estimates."""

    values: dict
    errors: dict
    orders: dict | None
    resistance: dict
    resistance_error: dict


def ladder(records, names, resistances, combine_=combine) -> Ladder:
    """Every value of the levels' ``records`` (coarsest first, :meth:`rodsim.steady.level.Level.record`)
    extrapolated by ``combine_`` (:func:`combine` or :func:`combine_tail`).

    The columns: ``names``; ``delta_r``, the shapes with the finer levels' interpolated to the base level's
    points (:func:`lagrange_at`); ``force_applied`` where the records carry it. ``resistances``: the levels'
    dicts of rigid (6, 6) resistance matrices, extrapolated entrywise.
    """
    s0 = records[0]["s"]
    columns = {q: [r[q] for r in records] for q in names}
    columns["delta_r"] = [records[0]["dr"]] + [lagrange_at(r["s"], r["dr"], s0) for r in records[1:]]
    if "force_applied" in records[0]:
        columns["force_applied"] = [r["force_applied"] for r in records]
    values, errors, orders = {}, {}, ({} if len(records) == 3 else None)
    for q, column in columns.items():
        values[q], errors[q], p = combine_(column)
        if orders is not None:
            orders[q] = p
    R, E = {}, {}
    for key in resistances[0]:
        R[key], E[key] = np.zeros((6, 6)), np.zeros((6, 6))
        for i in range(6):
            for j in range(6):
                R[key][i, j], E[key][i, j], _ = combine_([m[key][i, j] for m in resistances])
    return Ladder(values, errors, orders, R, E)
