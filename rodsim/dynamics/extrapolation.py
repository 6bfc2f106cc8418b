"""Shortcuts to the attractor that keep it the attractor: growth jumps and vector extrapolation of the return map.

**Why they are needed.** At ``1.2 P_c`` (abf) the unstable mode grows at ``26 1/s``
while the body frame turns at ``2.1e4 rad/s``: an e-folding takes 130 rotation periods
and the amplitude saturates ~12 e-foldings above a linear start; the cycle then
attracts at about ``2 Re lambda`` (a further ~130 periods per digit). Each period of
the large attractor costs IDA 130-200 steps (docs/attractor.md). Integrating all of
that is hours; two shortcuts make it minutes, and neither changes what is found (the
result is accepted only when plain integration over whole cycles confirms it):

* **Growth jumps** (:func:`jump_factor`). While the deviation from the unstable
  steady state grows at the linear rate (per-cycle rate within
  :data:`LINEAR_BAND` of ``Re lambda``), it *is* the linear mode, and multiplying it
  by a factor skips ``ln(factor)/Re lambda`` of integration exactly. Jumps stop where
  the growth departs from linear (at most :data:`JUMP_MAX` per cycle, never beyond the
  saturation amplitude that a Landau fit ``g = Re lambda + c A^2`` of the measured
  cycles predicts, :func:`landau_amplitude`).
* **Reduced-rank extrapolation** (:func:`rre`) of the return map on the Poincare
  section. Near a periodic orbit the crossing states obey ``x_{k+1} - x* ~ M (x_k -
  x*)``; the monodromy's multipliers of the whirling orbit are ``1`` (the phase, removed
  by the section), ``~exp(-2 Re lambda T)`` (the amplitude, 0.98 at 1.2 P_c) and a pair at
  ``|exp(lambda_2 T)| = 0.18`` from the next lab-fixed mode, all others below ``1e-5``
  (the spectrum of the steady state at P = 4.09, 101 nodes). A few crossings therefore
  determine ``x*``: RRE takes ``x_0 .. x_{k+1}``, finds ``gamma`` with ``sum gamma = 1``
  minimising ``|sum gamma_j (x_{j+1} - x_j)|`` and returns ``sum gamma_j x_{j+1}``
  (for a linear map with ``k`` non-negligible multipliers, exact; Sidi 1986). The
  integration restarts from it; a candidate that shrinks the amplitude towards the
  steady state (a fixed point of the same map) or leaves the previous amplitude by
  more than :data:`RRE_AMPLITUDE_BAND` is refused.
"""

from __future__ import annotations

import math

import numpy as np

from .. import orientation as _chart

__all__ = ["rre", "jump_factor", "far_jump_factor", "landau_jump_factor", "landau_amplitude", "scale_deviation", "keep_edge_lengths", "edge_lengths",
           "with_edge_lengths", "LINEAR_BAND", "JUMP_MAX",
           "RRE_AMPLITUDE_BAND", "RRE_RANK", "NONLINEAR_BAND"]

#: the growth is linear while the per-cycle rate is within this fraction of Re lambda
LINEAR_BAND = 0.05
#: a cycle whose growth is below (1 - this) Re lambda shows the nonlinearity (enters the Landau fit's trust)
NONLINEAR_BAND = 0.005
#: the largest factor of one growth jump
JUMP_MAX = 8.0
#: a growth jump never goes beyond this fraction of the Landau saturation amplitude (when one is predicted)
JUMP_SATURATION_FRACTION = 0.8
#: the largest factor of one growth jump beyond the small-amplitude ceiling (:func:`far_jump_factor`): there the
#: deviation is no longer the linear mode's shape, and each jump is followed by a transient before its growth is
#: measured again
JUMP_FAR_MAX = 2.0
#: an extrapolated section state must keep its deviation from the steady state within this factor
#: (up or down) of the last crossing's
RRE_AMPLITUDE_BAND = 2.0
#: differences used by one extrapolation (k + 1 of them; rank k). The return map's slow multipliers are the
#: amplitude's (0.98) and the 0.18 pair, which has decayed to 1e-3 over the four cycles an extrapolation waits
RRE_RANK = 2


def rre(xs, rank: int | None = None):
    """Reduced-rank extrapolation of the sequence ``xs`` (a list of vectors, oldest first): ``(x*, gamma)``.

    Uses the last ``rank + 2`` vectors (``rank`` default :data:`RRE_RANK`, at most ``len(xs) - 2``).
    """
    xs = [np.asarray(x, float) for x in xs]
    k = min(RRE_RANK if rank is None else int(rank), len(xs) - 2)
    if k < 1:
        raise ValueError("rre needs at least three vectors")
    X = np.array(xs[-(k + 2):])
    U = np.diff(X, axis=0).T  # (n, k + 1): u_j = x_{j+1} - x_j
    uk = U[:, -1]
    W = U[:, :-1] - uk[:, None]
    scale = max(float(np.max(np.abs(U))), 1e-300)
    c, *_ = np.linalg.lstsq(W / scale, -uk / scale, rcond=1e-12)
    gamma = np.concatenate([c, [1.0 - float(np.sum(c))]])
    return (X[1:].T @ gamma), gamma


def landau_amplitude(amplitudes, rates, sigma) -> float:
    """The saturation amplitude ``A`` where a least-squares fit ``g = sigma + c A^2`` of the cycles' growth
    rates vanishes: ``sqrt(-sigma / c)``; ``inf`` when the fit gives ``c >= 0`` (no saturation in reach).

    ``amplitudes``, ``rates``: the cycles' amplitudes and per-cycle growth rates (same units as ``sigma``).
    """
    A2 = np.asarray(amplitudes, float) ** 2
    g = np.asarray(rates, float) - sigma
    den = float(A2 @ A2)
    if not den > 0:
        return math.inf
    c = float(A2 @ g) / den
    if not c < 0:
        return math.inf
    return math.sqrt(-sigma / c)


def jump_factor(rate: float, sigma: float, amplitude: float, saturation: float, ceiling: float) -> float:
    """The growth-jump factor after a cycle of measured growth ``rate`` at ``amplitude`` (1: no jump).

    Jump only while the cycle grew at the linear rate (:data:`LINEAR_BAND`), by at most
    :data:`JUMP_MAX`, and never beyond ``JUMP_SATURATION_FRACTION`` of the predicted
    ``saturation`` amplitude nor beyond ``ceiling`` (e.g. a fraction of the filament length).
    """
    if not (sigma > 0 and math.isfinite(rate) and abs(rate / sigma - 1.0) <= LINEAR_BAND and amplitude > 0):
        return 1.0
    target = min(JUMP_MAX * amplitude, ceiling, JUMP_SATURATION_FRACTION * saturation)
    return max(1.0, target / amplitude)


def far_jump_factor(rate: float, rate_linear: float, amplitude: float, saturation: float) -> float:
    """The growth-jump factor beyond the small-amplitude ceiling (1: no jump).

    There the growth is compared with ``rate_linear``, the rate the same integration measured in the linear
    regime (IDA's damping per cycle, proportional to its tolerance, can hold it a few percent below
    ``Re lambda``: measured 0.962 at the held rotating helix's 1.5 P_c, docs/attractor.md 2.4), not with
    ``Re lambda``. Jump while the cycle grew no slower than :data:`LINEAR_BAND` below it, by at most
    :data:`JUMP_FAR_MAX`, and never beyond ``JUMP_SATURATION_FRACTION`` of the predicted ``saturation``.
    A growth that slows (the Landau law's saturation ahead) stops the jumps; one that speeds up (a subcritical
    branch: the held rotating helix at 1.1 P_c grew at 1.05 of its linear rate at 0.20 L and 1.08 at 0.39 L) does
    not, because no saturation is ahead that a jump could overshoot before the growth shows it.
    """
    if not (rate_linear > 0 and math.isfinite(rate) and rate / rate_linear >= 1.0 - LINEAR_BAND
            and amplitude > 0):
        return 1.0
    target = min(JUMP_FAR_MAX * amplitude, JUMP_SATURATION_FRACTION * saturation)
    return max(1.0, target / amplitude)


def landau_jump_factor(rate: float, sigma: float, amplitude: float, saturation: float, band: float) -> float:
    """The growth-jump factor towards a predicted ``saturation`` amplitude beyond the linear regime (1: no jump).

    Jump to ``JUMP_SATURATION_FRACTION`` of ``saturation`` (by at most :data:`JUMP_MAX`) when that is more than
    1.5 times the ``amplitude``, and only on a cycle whose growth ``rate`` is within ``band`` (relative) of
    ``sigma``: a cycle the Landau law ``g = sigma + c A^2`` can describe. A rate outside it is a restart's
    transient, not a measurement of where the orbit is. Measured why: abf in free motion at 98 nodes, 1.2 P_c,
    jumped by 8 from 0.051 L to 0.46 L (saturation 1.28 L fitted to cycles at 0.04-0.05 L); two cycles later, at
    0.39 L and growing at 1.58 sigma (the jump's transient), it jumped by 2.6 more, and IDA's corrector failed at
    the restart (h = 8.7e-11). Without the second jump the level is periodic at 0.78 L after 143 cycles.
    """
    if not (sigma > 0 and math.isfinite(rate) and math.isfinite(saturation) and amplitude > 0
            and abs(rate / sigma - 1.0) < band):
        return 1.0
    target = JUMP_SATURATION_FRACTION * saturation
    return min(JUMP_MAX, target / amplitude) if target > 1.5 * amplitude else 1.0


def _edges(dae, y):
    X = dae.unpack(y).X
    return X, np.diff(X, axis=0)


def _rebuild(dae, kin, X0, edges, th):
    """Unknowns with node 0 at ``X0`` and the given edge vectors (clamped nodes unchanged), twists ``th``,
    kinematic block ``kin``."""
    X = np.vstack([X0[None, :], X0[None, :] + np.cumsum(edges, axis=0)])
    return dae.pack_state(X, th, np.asarray(kin, float))


def _turn(a, b, factor):
    """Unit vectors ``a`` (rows) turned towards unit vectors ``b`` by ``factor`` times the angle between them."""
    k = np.cross(a, b)
    sin = np.linalg.norm(k, axis=1)
    cos = np.einsum("ij,ij->i", a, b)
    phi = np.arctan2(sin, cos) * factor
    kk = np.where(sin[:, None] > 0, k / np.where(sin > 0, sin, 1.0)[:, None], 0.0)
    return (a * np.cos(phi)[:, None] + np.cross(kk, a) * np.sin(phi)[:, None]
            + kk * (np.einsum("ij,ij->i", kk, a) * (1 - np.cos(phi)))[:, None])


def scale_deviation(dae, y_star, y, factor: float) -> np.ndarray:
    """``y`` with its deviation from ``y_star`` scaled by ``factor`` on the rod's edges (a growth jump).

    Each edge of ``y_star`` is turned by ``factor`` times the angle that takes it to ``y``'s
    edge (about the same axis) and given ``y``'s length; the twists scale linearly, and so
    does the kinematic block except the orientation of magnetic free motion (the unstable
    wobble pair lives there), which turns like an edge (so it stays a unit vector). A
    linear scaling of the node positions would stretch the edges by the square of the
    turn (measured: 4.5e-4 at a 0.016 L free-end deviation of abf) and start a stiff
    stretching transient that the first samples then carry.

    Raises ``ValueError`` when the turned orientation leaves its chart (:func:`rodsim.orientation.coords`).
    """
    Xs, es = _edges(dae, y_star)
    X, e = _edges(dae, y)
    ls, l = np.linalg.norm(es, axis=1), np.linalg.norm(e, axis=1)
    rot = _turn(es / ls[:, None], e / l[:, None], factor)
    th_s, th = dae.unpack(y_star).th, dae.unpack(y).th
    ks, k = np.asarray(y_star, float)[dae.kin_idx], np.asarray(y, float)[dae.kin_idx]
    kin = ks + factor * (k - ks)  # the algebraic ones are made consistent at the restart
    if dae.ie is not None:
        j = np.searchsorted(dae.kin_idx, dae.ie)
        es_, e_ = dae.kinematics_of(ks)[2], dae.kinematics_of(k)[2]
        en = _turn(es_[None, :], e_[None, :], factor)[0]
        try:
            kin[j] = _chart.coords(en, dae.ref.e_chart)
        except _chart.ChartError as err:
            raise ValueError(f"the scaled orientation leaves its chart: {err}") from None
    return _rebuild(dae, kin, X[0], rot * l[:, None], th_s + factor * (th - th_s))


def edge_lengths(dae, y) -> np.ndarray:
    """The lengths of the rod's ``N - 1`` edges in ``y`` (scaled units)."""
    return np.linalg.norm(_edges(dae, y)[1], axis=1)


def with_edge_lengths(dae, y, lengths) -> np.ndarray:
    """``y`` with each edge rescaled to ``lengths`` (directions, twists and the kinematic block kept)."""
    X, e = _edges(dae, y)
    l = np.asarray(lengths, float)
    return _rebuild(dae, np.asarray(y, float)[dae.kin_idx], X[0], e / np.linalg.norm(e, axis=1)[:, None] * l[:, None],
                    dae.unpack(y).th)


def keep_edge_lengths(dae, y, y_lengths) -> np.ndarray:
    """``y`` with each edge rescaled to its length in ``y_lengths`` (directions and twists kept)."""
    return with_edge_lengths(dae, y, edge_lengths(dae, y_lengths))
