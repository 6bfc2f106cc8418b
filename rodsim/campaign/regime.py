"""Where the stiff-filament theory holds along a stiffness branch: limits located to a set accuracy in P.

A branch (:func:`rodsim.continuation.follow_stiffness`) holds extrapolated steady
states at fixed torque and geometry over a range of ``P = M L/EI``. For each
compared quantity (:data:`QUANTITIES`) the relative error against the exact first
order in ``1/EI`` (``Result.theory``, :func:`rodsim.theory.first_order_shape`) is

* ``delta_U``, ``delta_z_L``: ``|sim - first| / |first|``;
* ``end_transverse``: ``|(dx, dy)_sim(L) - (dx, dy)_first(L)| / |(dx, dy)_first(L)|``;
* ``shape``: ``max_s |delta r_sim(s) - delta r_first(s)| / max_s |delta r_first(s)|`` at the reported points,

the same definitions as the campaign table's ``err_*`` columns (:mod:`.analysis`).
Its *floor* is the extrapolation's own error estimate (``Result.error_estimate``)
over the same denominator: the part of the error that is discretisation.

:func:`locate_limits` finds, going up in ``P`` from the stiffest case, the first
``P`` where each error reaches each threshold, and the values of ``P`` where the
simulated ``delta U`` changes sign; each is bracketed by two cases whose ratio
is at most ``1 + tolerance`` (default 2%), adding cases by continuation
(:meth:`rodsim.continuation.Branch.refine`) where the sampled cases bracket it
more loosely. Inside the final bracket the value is interpolated linearly in
``(log P, log err)`` (``(log P, delta U / P)`` for the sign change). Only the
run of steady cases from the smallest ``P`` counts: the first case that is not
steady (past the loss of stability, or a failure) ends it.
"""

from __future__ import annotations

import math

import numpy as np

from ..status import STEADY, UNSTABLE
from .analysis import rel_err

__all__ = ["QUANTITIES", "THRESHOLDS", "TOLERANCE", "FLOOR_MAX", "errors", "locate_limits", "Pool",
           "first_crossing", "refine_root"]

QUANTITIES = ("delta_U", "delta_z_L", "end_transverse", "shape")
THRESHOLDS = (0.01, 0.1)
TOLERANCE = 0.02  # a located P is bracketed by two cases within this ratio - 1
FLOOR_MAX = 1e-3  # the discretisation floor a limit needs (issue 12: at most 0.1%)
MAX_ROUNDS = 12  # refinement cases per located value, at most
_TINY = 1e-300


_rel = rel_err  # |a - b| / |b|, NaN when either is missing or b == 0


def errors(res, fo_shape=None) -> dict:
    """Relative error and floor of each quantity of one steady ``Result`` against the exact first order.

    Parameters
    ----------
    res : rodsim.Result
        With ``theory`` attached (``rodsim.theory.summary``) and, for the floors, ``error_estimate``.
    fo_shape : (N, 3) array, optional
        The first-order ``delta r`` [m] at ``res.s`` (computed when not given).

    Returns
    -------
    dict
        ``{quantity: (error, floor)}`` for :data:`QUANTITIES` (dimensionless; NaN where undefined:
        a case that is not steady, no theory, a first-order value of 0).
    """
    nan = (math.nan, math.nan)
    th = res.theory or {}
    if res.status != STEADY or "delta_U_first_order" not in th:
        return {q: nan for q in QUANTITIES}
    est = res.error_estimate or {}

    def fl(name, den):
        e = est.get(name)
        return math.nan if e is None or not den else float(e) / abs(den)

    out = {}
    fo = th["delta_U_first_order"]
    out["delta_U"] = (_rel(res.delta_U, fo), fl("delta_U", fo))
    fo = th["delta_z_L_first_order"]
    out["delta_z_L"] = (_rel(res.delta_z_L, fo), fl("delta_z_L", fo))
    fx, fy = th["delta_x_L_first_order"], th["delta_y_L_first_order"]
    den = math.hypot(fx, fy)
    if den > 0:
        e = math.hypot(res.delta_x_L - fx, res.delta_y_L - fy) / den
        ex, ey = est.get("delta_x_L"), est.get("delta_y_L")
        f = math.hypot(ex, ey) / den if ex is not None and ey is not None else math.nan
        out["end_transverse"] = (e, f)
    else:
        out["end_transverse"] = nan
    if fo_shape is None:
        fo_shape = first_order_shape_at(res.swimmer, res.s)
    fo_shape = np.asarray(fo_shape, float)
    den = float(np.linalg.norm(fo_shape, axis=1).max())
    if den > 0:
        e = float(np.linalg.norm(np.asarray(res.delta_r) - fo_shape, axis=1).max()) / den
        # the shape's estimate is a max over points and components: sqrt(3) x bounds the point norm
        f = math.sqrt(3.0) * float(est["delta_r"]) / den if est.get("delta_r") is not None else math.nan
        out["shape"] = (e, f)
    else:
        out["shape"] = nan
    return out


#: first-order shapes by (swimmer, s) (:func:`first_order_shape_at`)
_FO_SHAPES: dict = {}


def first_order_shape_at(swimmer, s) -> np.ndarray:
    """:func:`rodsim.theory.first_order_shape` of ``swimmer`` at ``s``, computed once per process for the pair.

    A branch's case needs it twice (its record's shape block, :func:`errors` for the limits); each costs a
    first-order solve (~10 ms, 6% of a continuation case). Read-only: the same array is handed out again.
    """
    from rodsim.theory import first_order_shape

    s = np.ascontiguousarray(s, dtype=float)
    key = (swimmer, s.shape, s.tobytes())
    got = _FO_SHAPES.get(key)
    if got is None:
        if len(_FO_SHAPES) >= 64:
            _FO_SHAPES.clear()
        got = np.asarray(first_order_shape(swimmer, s), float)
        got.flags.writeable = False
        _FO_SHAPES[key] = got
    return got


class Pool:
    """The cases of a branch with their errors, and a way to add one (``evaluate(P) -> Result``)."""

    def __init__(self, results, evaluate=None):
        self._cache: dict = {}
        self.results = list(results)
        self.evaluate = evaluate
        self.added: list = []  # results added by refinement, in the order computed

    def metrics(self, res) -> dict:
        k = id(res)
        if k not in self._cache:
            self._cache[k] = (res, errors(res))
        return self._cache[k][1]

    def run(self) -> tuple[list, object]:
        """``(steady, end)``: the steady cases from the smallest P up to the first that is not, and that one."""
        out = []
        for r in sorted(self.results, key=lambda r: r.P):
            if r.status != STEADY:
                return out, r
            out.append(r)
        return out, None

    def add(self, P: float):
        res = self.evaluate(P)
        self.results.append(res)
        self.added.append(res)
        return res


def first_crossing(u, g):
    """Index ``i`` of the first ``g[i] > 0`` (``g`` sampled at ascending ``u``), None if none; -1 if ``g[0] > 0``."""
    for i, gi in enumerate(g):
        if gi > 0:
            return -1 if i == 0 else i
    return None


def _estimate(u, g, i) -> float:
    """Root in ``(u[i-1], u[i])`` of the quadratic through the bracket and its nearer neighbour (linear fallback)."""
    a, b, ga, gb = u[i - 1], u[i], g[i - 1], g[i]
    lin = a - ga * (b - a) / (gb - ga)
    cand = [j for j in (i - 2, i + 1) if 0 <= j < len(u) and math.isfinite(g[j])]
    if not cand:
        return lin
    j = min(cand, key=lambda j: min(abs(u[j] - a), abs(u[j] - b)))
    xs = np.array([a, b, u[j]])
    ys = np.array([ga, gb, g[j]])
    try:
        c2, c1, c0 = np.polyfit(xs - a, ys, 2)
    except (np.linalg.LinAlgError, ValueError):
        return lin
    roots = np.roots([c2, c1, c0]) if abs(c2) > 0 else np.array([-c0 / c1])
    inside = [float(r.real) + a for r in roots if abs(r.imag) < 1e-12 and 0 < r.real < b - a]
    if len(inside) != 1:
        return lin
    return inside[0]


def refine_root(values, add, tol: float = TOLERANCE, first: bool = True, near=None, max_rounds: int = MAX_ROUNDS):
    """Bracket a sign change of ``g(u)``, ``u = ln P``, to ``u_hi - u_lo <= ln(1 + tol)``.

    Parameters
    ----------
    values : callable
        ``values() -> (u, g)``: the current samples, ascending in ``u`` (re-read after every added case).
    add : callable
        ``add(P)``: compute one more case at ``P`` (it shows up in ``values()``).
    tol : float
        Bracket ratio - 1 to reach.
    first : bool
        Follow the first up-crossing (``g`` from <= 0 to > 0); else the sign change nearest to
        ``near`` (a bracket ``(u_lo, u_hi)`` that held it).
    max_rounds : int
        Cases to add at most.

    Returns
    -------
    dict
        ``u_lo``, ``u_hi`` (the final bracket), ``u`` (root interpolated linearly in it),
        ``added`` (cases computed), ``converged`` (bracket within ``tol``); None when the
        samples no longer hold the sign change.
    """
    L = math.log1p(tol)
    added = 0
    widths = []
    target = None
    while True:
        u, g = values()
        if first:
            i = first_crossing(u, g)
            if i is None or i < 1:
                return None
        else:
            ref = target if target is not None else 0.5 * (near[0] + near[1])
            zeros = [k for k in range(len(u)) if g[k] == 0.0 and near[0] <= u[k] <= near[1]]
            if zeros:  # a case exactly at the root
                k = zeros[0]
                return {"u_lo": u[k], "u_hi": u[k], "u": u[k], "added": added, "converged": True}
            brackets = [k for k in range(1, len(u)) if g[k - 1] * g[k] < 0]
            if not brackets:
                return None
            i = min(brackets, key=lambda k: abs(0.5 * (u[k - 1] + u[k]) - ref))
        a, b = u[i - 1], u[i]
        target = 0.5 * (a + b)
        ga, gb = g[i - 1], g[i]
        root = a - ga * (b - a) / (gb - ga) if gb != ga else 0.5 * (a + b)
        if b - a <= L or added >= max_rounds:
            return {"u_lo": a, "u_hi": b, "u": root, "added": added, "converged": b - a <= L}
        widths.append(b - a)
        r = _estimate(u, g, i)
        # a case at the estimate; once a bracket end is that close to the root, one case 0.95 L beyond it
        # closes the bracket (needs the estimate good to 0.95 L - |r - end|)
        if len(widths) >= 3 and widths[-1] > 0.5 * widths[-3]:
            c = 0.5 * (a + b)  # the interpolant is not closing in: bisect
        elif r - a <= 0.75 * L:
            c = a + 0.95 * L
        elif b - r <= 0.75 * L:
            c = b - 0.95 * L
        else:
            c = r
        c = min(max(c, a + 0.02 * (b - a)), b - 0.02 * (b - a))
        add(math.exp(c))
        added += 1


def _g_error(q, thr):
    def g(m):
        e = m[q][0]
        if not math.isfinite(e):
            return math.nan
        return math.log(max(e, _TINY) / thr)

    return g


def _series(pool: Pool, g):
    steady, _ = pool.run()
    u, v = [], []
    for r in steady:
        val = g(r, pool.metrics(r))
        if math.isfinite(val):
            u.append(math.log(r.P))
            v.append(val)
    return u, v


def locate_limits(pool: Pool, thresholds=THRESHOLDS, tol: float = TOLERANCE) -> dict:
    """Every limit and sign change of one branch, located to ``tol`` in P (adding cases through ``pool``).

    Parameters
    ----------
    pool : Pool
        The branch's cases and its ``evaluate(P)``.
    thresholds : sequence of float
        Relative errors whose limits are located.
    tol : float
        Bracket ratio - 1 (0.02: 2% in P).

    Returns
    -------
    dict
        ``limits``: one entry per quantity and threshold (``kind`` ``located``, ``beyond`` (within at
        every steady case), ``absent`` (above already at the smallest P) or ``none``; ``P``, ``P_lo``,
        ``P_hi``, ``chi`` ... and the ``floor`` at the smallest P and at the limit, ``reason``);
        ``sign_changes`` of the simulated delta U (``P``, ``P_lo``, ``P_hi``, ``chi``, ``from_sign``);
        ``floors`` per quantity at the smallest P; ``stability`` (last steady P, the first case that
        is not steady and its growth rate); ``P_min``, ``P_max_steady``, ``chi_per_P``.
    """
    steady, _ = pool.run()
    out = {"limits": [], "sign_changes": [], "floors": {}, "stability": None}
    if not steady:
        out["stability"] = _stability(pool)
        return out
    r0 = steady[0]
    chi_per_P = r0.chi / r0.P
    m0 = pool.metrics(r0)
    out.update(P_min=r0.P, chi_per_P=chi_per_P, floors={q: m0[q][1] for q in QUANTITIES},
               err_at_P_min={q: m0[q][0] for q in QUANTITIES})
    for q in QUANTITIES:
        for thr in thresholds:
            gq = _g_error(q, thr)
            out["limits"].append(_limit(pool, q, thr, tol, lambda r, m, gq=gq: gq(m), chi_per_P))
    # sign changes of the simulated delta U (delta U / P: O(1) over the branch, smooth in log P)
    def gs(r, m):
        return r.delta_U / r.P if math.isfinite(r.delta_U) else math.nan

    u, v = _series(pool, gs)
    nz = [k for k in range(len(u)) if v[k] != 0.0]  # a case exactly at a root is inside its span
    seen = [(a, b) for a, b in zip(nz, nz[1:]) if v[a] * v[b] < 0]
    for k0, k1 in seen:
        span = (u[k0], u[k1])
        res = refine_root(lambda: _series(pool, gs), pool.add, tol, first=False, near=span)
        if res is None:
            continue
        out["sign_changes"].append(_located_entry(res, chi_per_P, from_sign=int(np.sign(v[k0]))))
    steady, _ = pool.run()
    out["P_max_steady"] = steady[-1].P
    out["stability"] = _stability(pool)
    return out


def _located_entry(res, chi_per_P, **extra) -> dict:
    P, lo, hi = math.exp(res["u"]), math.exp(res["u_lo"]), math.exp(res["u_hi"])
    d = {"P": P, "P_lo": lo, "P_hi": hi, "width": hi / lo - 1.0, "chi": P * chi_per_P, "chi_lo": lo * chi_per_P,
         "chi_hi": hi * chi_per_P, "refined": res["added"], "converged": res["converged"]}
    d.update(extra)
    return d


def _limit(pool, q, thr, tol, g, chi_per_P) -> dict:
    u, v = _series(pool, g)
    steady, end = pool.run()
    ent = {"quantity": q, "threshold": thr, "kind": "none", "P": None, "reason": ""}
    if not u:
        ent["reason"] = "no steady case with a finite error"
        return ent
    m0 = pool.metrics(steady[0])
    e0, f0 = m0[q]
    ent.update(err_at_P_min=e0, floor=f0, P_min=steady[0].P)
    i = first_crossing(u, v)
    if i == -1:
        ent["kind"] = "absent"
        why = (f"the discretisation floor {f0:.2g} is above {thr:g}" if f0 > thr else
               f"the error is {e0:.3g} already at the smallest P = {steady[0].P:.3g} with a floor of {f0:.2g}: "
               "simulation and first order differ as P -> 0")
        ent["reason"] = why
        return ent
    if i is None:
        ent["kind"] = "beyond"
        last = steady[-1]
        emax = max(math.exp(x) * thr for x in v)
        if end is None:
            ent["reason"] = f"within {thr:g} at every case up to the sweep's end P = {last.P:.3g} (largest error {emax:.3g})"
        else:
            gr = (end.stability or {}).get("growth_rate")
            why = (f"loss of stability between P = {last.P:.3g} and {end.P:.3g}" +
                   (f" (growth rate {gr:.3g} 1/s)" if gr is not None and math.isfinite(gr) and gr > 0 else "")
                   if (end.stability or {}).get("verdict") == UNSTABLE else
                   f"a case that could not be computed at P = {end.P:.3g} ({end.status})")
            ent["reason"] = f"within {thr:g} up to the {why} (largest error {emax:.3g})"
        ent["P"] = last.P
        ent["chi"] = last.P * chi_per_P
        return ent
    res = refine_root(lambda: _series(pool, g), pool.add, tol, first=True)
    if res is None:  # the refinement moved the crossing out of the steady run (stability lost before it)
        return _limit(pool, q, thr, tol, g, chi_per_P)
    ent.update(_located_entry(res, chi_per_P))
    ent["kind"] = "located"
    # the floor where the limit is: the discretisation part of the error there
    near = min(pool.run()[0], key=lambda r: abs(math.log(r.P / ent["P"])))
    ent["floor_at_limit"] = pool.metrics(near)[q][1]
    return ent


def _stability(pool: Pool) -> dict:
    steady, end = pool.run()
    d = {"last_steady_P": steady[-1].P if steady else None, "first_not_steady_P": None, "status": None,
         "verdict": None, "growth_rate": None, "growth_frequency": None, "P_zero_growth": None}
    if end is None:
        return d
    st = end.stability or {}
    d.update(first_not_steady_P=end.P, status=end.status, verdict=st.get("verdict"),
             growth_rate=st.get("growth_rate"), growth_frequency=st.get("growth_frequency"))
    # where the rightmost eigenvalue crosses 0: interpolated in log P between the two cases (not refined)
    if steady and st.get("verdict") == UNSTABLE:
        g0 = (steady[-1].stability or {}).get("growth_rate")
        g1 = st.get("growth_rate")
        if g0 is not None and g1 is not None and g0 < 0 < g1:
            a, b = math.log(steady[-1].P), math.log(end.P)
            d["P_zero_growth"] = math.exp(a - g0 * (b - a) / (g1 - g0))
    return d
