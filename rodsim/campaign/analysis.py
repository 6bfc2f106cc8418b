"""Tidy table, relative errors, sign-change angles, fitted slopes, breakdown points.

Everything here works on the stored records (via :func:`build_rows`), never
on live solver objects, so tables and plots can be rebuilt at any time.
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

from ..status import STEADY

__all__ = [
    "finite_or_nan",
    "build_rows",
    "branch_records",
    "added_rows",
    "FLOOR_COLS",
    "FLOOR_OF",
    "rel_err",
    "alpha_star",
    "crossing",
    "fit_slope",
    "first_flip",
    "QUANTITIES",
    "QUANTITY_LABEL",
    "stiffness_table",
    "mirror_checks",
    "drive_sign",
    "column",
    "steady",
    "by_preset",
    "COLUMNS",
]

# quantity -> (simulation column, exact-first-order column, label)
QUANTITIES = {
    "delta_U": ("delta_U", "th_delta_U_first_order", "delta U"),
    "delta_z_L": ("delta_z_L", "th_delta_z_L_first_order", "delta z(L)"),
    "end_transverse": (None, None, "end transverse (delta x(L), delta y(L))"),
    "shape": (None, None, "delta r(s), max over s"),
}

_SW_COLS = ["mode", "handedness", "alpha_deg", "turns", "wavelength", "filament_radius", "youngs_modulus",
            "bending_stiffness", "twist_stiffness", "viscosity", "head_radius", "torque", "rotation_rate",
            "translation", "hydrodynamics"]
_NU_COLS = ["nodes", "rtol", "atol", "t_max", "wall_time_max", "steady_tol", "max_steps", "newton_tol"]
_RES_COLS = ["U0", "omega0", "U", "omega", "omega_head", "delta_U", "delta_omega", "delta_x_L", "delta_y_L",
             "delta_z_L", "torque_applied"]
_TH_COLS = ["U0", "omega0", "delta_U_first_order", "delta_U_closed_form", "delta_U_corrected", "delta_U_genform",
            "delta_U_small_head", "delta_omega_first_order", "delta_x_L_first_order", "delta_y_L_first_order",
            "delta_z_L_first_order", "delta_z_L_closed_form", "delta_z_L_closed_form_exact", "delta_x_L_closed_form",
            "delta_y_L_closed_form", "delta_z_L_corrected"]
_STAT_COLS = ["steps", "nfev", "njev", "wall_time_s", "t_final", "shape_rate"]
# past the loss of stability (issue 21): the attractor and its time averages (null for a steady case)
_ATTR_COLS = ["period", "U_mean", "delta_U_mean", "amplitude", "cycles"]
# the extrapolated quantities whose discretisation error a run estimates (Result.error_estimate)
_EST_COLS = ["U0", "omega0", "U", "omega", "omega_head", "delta_U", "delta_omega", "delta_x_L", "delta_y_L",
             "delta_z_L", "torque_applied", "delta_r"]
# err_<quantity> -> floor_<quantity>: the discretisation part of that relative error
FLOOR_COLS = ["floor_delta_U", "floor_delta_z_L", "floor_end_transverse", "floor_shape"]

COLUMNS = (["campaign", "group", "role", "preset", "key", "theory_only"] + _SW_COLS
           + ["L", "R0", "R0_over_L", "EI", "GJ", "P", "P_target", "chi", "U_hat"] + _NU_COLS
           + ["status", "message"] + _RES_COLS
           + ["shape_sim_max", "shape_fo_max", "shape_diff_max"] + ["th_" + c for c in _TH_COLS]
           + ["err_U0", "err_delta_U", "err_delta_U_closed", "err_delta_U_closed_vs_first_order",
              "err_delta_U_corrected_vs_first_order", "err_end_transverse_closed_vs_first_order", "err_delta_omega",
              "err_delta_z_L", "err_delta_z_L_closed", "err_delta_z_L_closed_vs_first_order", "err_end_transverse",
              "err_shape"]
           + ["err_est_" + c for c in _EST_COLS] + ["err_est_rel_" + c for c in _EST_COLS] + FLOOR_COLS
           + ["branch", "case_role", "path"]
           + _STAT_COLS + ["newton_U_rel_diff", "stable", "growth_rate", "growth_frequency", "code_version",
                           "source_hash"]
           + ["attractor"] + _ATTR_COLS + ["err_est_delta_U_mean"])


def column(rows, k) -> np.ndarray:
    """Column ``k`` of ``rows`` as a float array (NaN where missing); units those of the column."""
    return np.array([np.nan if r.get(k) is None else float(r[k]) for r in rows], float)


def steady(rows) -> list[dict]:
    """The simulated rows that reached a steady state (the only ones any error statistic uses)."""
    return [r for r in rows if not r["theory_only"] and r["status"] == STEADY]


def by_preset(rows) -> dict:
    """``{preset (or group when there is none): rows}``, sorted by name."""
    d = defaultdict(list)
    for r in rows:
        d[r["preset"] or r["group"]].append(r)
    return dict(sorted(d.items()))


def for_analysis(rows, name):
    """Rows of groups whose ``role`` includes ``name`` (a group without a role serves every analysis)."""
    return [r for r in rows if not r.get("role") or name in str(r["role"]).split(",")]


def rel_err(a, b):
    """``|a - b| / |b|`` (NaN when either is missing or ``b == 0``)."""
    if a is None or b is None:
        return math.nan
    a, b = float(a), float(b)
    if not (math.isfinite(a) and math.isfinite(b)) or b == 0.0:
        return math.nan
    return abs(a - b) / abs(b)


def _num(v):
    return math.nan if v is None else v


def finite_or_nan(v) -> float:
    """``float(v)``, or NaN when ``v`` is missing, not a number or not finite (a record's optional field)."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        return math.nan
    return x if math.isfinite(x) else math.nan


def build_rows(campaign, records: dict) -> list[dict]:
    """One row per case of ``campaign`` that has a record (campaign order), then the cases its branches
    added to locate limits (``case_role`` ``refinement``), branch by branch in ascending P."""
    rows = []
    for c in campaign.cases:
        rec = records.get(c.key)
        if rec is not None:
            rows.append(_row(campaign, c.meta, c.key, rec))
    return rows + added_rows(campaign, records, "refinement")


def added_rows(campaign, records: dict, role: str) -> list[dict]:
    """The rows of the cases the branches added with ``role`` (``refinement``: to locate limits; ``loss``: at
    factors of the loss of stability, issue 21), branch by branch in ascending P (``case_role`` = ``role``)."""
    rows = []
    for b in getattr(campaign, "branches", ()):
        brec = records.get(b.key)
        if brec is None:
            continue
        listing = (brec.get("result") or {}).get("cases") or []
        extra = [(ent, records.get(ent.get("key"))) for ent in listing if ent.get("role") == role]
        for ent, rec in sorted((x for x in extra if x[1] is not None), key=lambda x: x[0].get("P") or 0.0):
            meta = dict(b.meta, P_target=ent.get("P"), axis_P=ent.get("P"), case_role=role)
            rows.append(_row(campaign, meta, ent["key"], rec))
    return rows


def branch_records(campaign, records: dict) -> list[tuple]:
    """``[(BranchSpec, branch record or None)]`` of ``campaign``."""
    return [(b, records.get(b.key)) for b in getattr(campaign, "branches", ())]


def _row(campaign, meta: dict, key: str, rec: dict) -> dict:
    """The table row of one case record (SI; ``meta`` from its :class:`.definition.CaseSpec`)."""
    from rodsim.params import Swimmer

    c_meta = meta
    sw = Swimmer(**rec["inputs"]["swimmer"])
    nu = rec["inputs"]["numerics"]
    res = rec.get("result") or {}
    th = rec.get("theory") or {}
    met = rec.get("metrics") or {}
    r = {"campaign": campaign.name, "group": c_meta.get("group"), "role": c_meta.get("role", ""),
         "preset": c_meta.get("preset"),
         "key": key, "theory_only": bool(rec["inputs"].get("theory_only"))}
    sd = rec["inputs"]["swimmer"]
    for k in _SW_COLS:
        r[k] = sd.get(k)
    omega0 = res.get("omega0", th.get("omega0"))
    r.update(L=sw.L, R0=sw.R0, R0_over_L=sw.R0 / sw.L, EI=sw.EI, GJ=sw.GJ, P=sw.P, P_target=c_meta.get("P_target"),
             chi=sw.chi(omega0) if omega0 is not None else math.nan, U_hat=sw.U_hat)
    for k in _NU_COLS:
        r[k] = nu.get(k)
    r["status"], r["message"] = rec["status"], rec["message"]
    for k in _RES_COLS:
        r[k] = _num(res.get(k))
    for k in ("shape_sim_max", "shape_fo_max", "shape_diff_max"):
        r[k] = _num(met.get(k))
    for k in _TH_COLS:
        r["th_" + k] = _num(th.get(k))
    ok = rec["status"] == STEADY
    nan = math.nan

    def e(a, b, need_sim=True):
        return rel_err(r[a], r[b]) if (ok or not need_sim) else nan

    r["err_U0"] = e("U0", "th_U0")
    r["err_delta_U"] = e("delta_U", "th_delta_U_first_order")
    r["err_delta_U_closed"] = e("delta_U", "th_delta_U_closed_form")
    r["err_delta_U_closed_vs_first_order"] = e("th_delta_U_closed_form", "th_delta_U_first_order", False)
    r["err_delta_U_corrected_vs_first_order"] = e("th_delta_U_corrected", "th_delta_U_first_order", False)
    den = math.hypot(r["th_delta_x_L_first_order"], r["th_delta_y_L_first_order"])
    r["err_end_transverse_closed_vs_first_order"] = (
        math.hypot(r["th_delta_x_L_closed_form"] - r["th_delta_x_L_first_order"],
                   r["th_delta_y_L_closed_form"] - r["th_delta_y_L_first_order"]) / den if den > 0 else math.nan)
    r["err_delta_omega"] = e("delta_omega", "th_delta_omega_first_order")
    r["err_delta_z_L"] = e("delta_z_L", "th_delta_z_L_first_order")
    r["err_delta_z_L_closed"] = e("delta_z_L", "th_delta_z_L_closed_form")
    r["err_delta_z_L_closed_vs_first_order"] = e("th_delta_z_L_closed_form", "th_delta_z_L_first_order", False)
    if ok:
        dx, dy = r["delta_x_L"] - r["th_delta_x_L_first_order"], r["delta_y_L"] - r["th_delta_y_L_first_order"]
        den = math.hypot(r["th_delta_x_L_first_order"], r["th_delta_y_L_first_order"])
        r["err_end_transverse"] = math.hypot(dx, dy) / den if den > 0 else nan
        r["err_shape"] = (r["shape_diff_max"] / r["shape_fo_max"]
                          if r["shape_fo_max"] and r["shape_fo_max"] > 0 else nan)
    else:
        r["err_end_transverse"] = r["err_shape"] = nan
    for k in _STAT_COLS:
        r[k] = _num(res.get(k))
    r["newton_U_rel_diff"] = _num((res.get("newton") or {}).get("U_rel_diff"))
    stab = res.get("stability") or {}
    r["stable"] = stab.get("stable")
    r["growth_rate"] = _num(stab.get("growth_rate"))
    r["growth_frequency"] = _num(stab.get("growth_frequency"))
    r["attractor"] = res.get("attractor")
    # past the loss of stability every attractor's own columns; a steady run is its own attractor (nan there), but
    # another steady state the swimmer settled on (docs/attractor.md 2.5) has its values and bars
    own = r["attractor"] not in (None, "steady") or (r["attractor"] == "steady" and rec["status"] != STEADY)
    for k in _ATTR_COLS:
        # U_mean is also free motion's mean speed of a steady state: kept as the run reports it
        r[k] = _num(res.get(k)) if k == "U_mean" or own else math.nan
    r["err_est_delta_U_mean"] = (_num((res.get("error_estimate") or {}).get("delta_U_mean"))
                                 if r["attractor"] == "periodic" or (own and r["attractor"] == "steady") else math.nan)
    r["code_version"] = rec["code"].get("rodsim")
    r["source_hash"] = rec["code"].get("source_hash")
    _estimates(r, res, ok)
    r["branch"] = c_meta.get("branch")
    r["case_role"] = c_meta.get("case_role")
    r["path"] = res.get("path")
    for k, v in c_meta.items():
        if k.startswith("axis_") and k not in r:
            r[k] = v
    return r


def _estimates(r: dict, res: dict, ok: bool) -> None:
    """``err_est_<q>`` (absolute, SI), ``err_est_rel_<q>`` (over |q|) and the ``floor_*`` of the ``err_*``
    columns (the estimate over the same first-order denominator); NaN without an extrapolation."""
    est = (res.get("error_estimate") or {}) if ok else {}
    for k in _EST_COLS:
        e = est.get(k)
        r["err_est_" + k] = _num(e)
        if k == "delta_r":
            v = r.get("shape_sim_max")
        else:
            v = r.get(k)
        r["err_est_rel_" + k] = (float(e) / abs(v) if e is not None and v is not None and math.isfinite(v) and v != 0
                                 else math.nan)

    def over(e, den):
        return float(e) / abs(den) if e is not None and den is not None and math.isfinite(den) and den != 0 else math.nan

    r["floor_delta_U"] = over(est.get("delta_U"), r["th_delta_U_first_order"])
    r["floor_delta_z_L"] = over(est.get("delta_z_L"), r["th_delta_z_L_first_order"])
    ex, ey = est.get("delta_x_L"), est.get("delta_y_L")
    den = math.hypot(r["th_delta_x_L_first_order"], r["th_delta_y_L_first_order"])
    r["floor_end_transverse"] = over(math.hypot(ex, ey), den) if ex is not None and ey is not None else math.nan
    # the shape's estimate is a max over points and components: sqrt(3) x bounds the point norm
    dr = est.get("delta_r")
    r["floor_shape"] = over(math.sqrt(3.0) * dr, r["shape_fo_max"]) if dr is not None else math.nan


def _cubic_root(x, y, i):
    """Root in ``[x[i], x[i+1]]`` of the cubic through the (up to) 4 points around the bracket."""
    lo, hi = max(0, i - 1), min(len(x), i + 3)
    xs, ys = np.asarray(x[lo:hi], float), np.asarray(y[lo:hi], float)
    a, b = float(x[i]), float(x[i + 1])
    # linear interpolation first
    lin = a - float(y[i]) * (b - a) / (float(y[i + 1]) - float(y[i]))
    if len(xs) < 3 or len(np.unique(xs)) < len(xs):
        return lin
    h = b - a
    coef = np.polyfit((xs - a) / h, ys, len(xs) - 1)
    g = np.poly1d(coef)

    def f(t):
        return g(t / h)

    fa, fb = f(0.0), f(b - a)
    if fa == 0.0:
        return a
    if fa * fb > 0:
        return lin
    lo_, hi_ = 0.0, b - a
    for _ in range(200):  # bisection on the interpolant (robust, plenty fast)
        mid = 0.5 * (lo_ + hi_)
        fm = f(mid)
        if fa * fm <= 0:
            hi_ = mid
        else:
            lo_, fa = mid, fm
        if hi_ - lo_ < 1e-13 * max(1.0, abs(b - a)):
            break
    return a + 0.5 * (lo_ + hi_)


def alpha_star(alpha, f) -> list[float]:
    """Sign changes of ``f(alpha)``: roots interpolated by a local cubic (4 points around each bracket).

    NaN entries are dropped; ``alpha`` is sorted first. Returns all roots, ascending.
    """
    a = np.asarray(alpha, float)
    y = np.asarray(f, float)
    m = np.isfinite(a) & np.isfinite(y)
    a, y = a[m], y[m]
    order = np.argsort(a)
    a, y = a[order], y[order]
    roots = []
    for i in range(len(a) - 1):
        if y[i] == 0.0:
            roots.append(float(a[i]))
        elif y[i] * y[i + 1] < 0:
            roots.append(float(_cubic_root(a, y, i)))
    if len(a) and y[-1] == 0.0:
        roots.append(float(a[-1]))
    return roots


def crossing(P, err, thr):
    """Where ``err(P)`` first exceeds ``thr`` going up in P.

    Returns ``(P_max_ok, kind)``: ``kind`` is ``"cross"`` (P_max_ok is the log-log
    interpolated crossing between the last point within ``thr`` and the first above),
    ``"never"`` (within ``thr`` at every P: P_max_ok is the largest P),
    ``"floor"`` (already above ``thr`` at the smallest P: P_max_ok is None), or
    ``"none"`` (no usable point).
    """
    P = np.asarray(P, float)
    e = np.asarray(err, float)
    m = np.isfinite(P) & np.isfinite(e) & (P > 0)
    P, e = P[m], e[m]
    if not len(P):
        return None, "none"
    o = np.argsort(P)
    P, e = P[o], e[o]
    if e[0] > thr:
        return None, "floor"
    for i in range(1, len(P)):
        if e[i] > thr:
            e0, e1 = max(e[i - 1], 1e-300), e[i]
            t = (math.log(thr) - math.log(e0)) / (math.log(e1) - math.log(e0))
            t = min(max(t, 0.0), 1.0)
            return float(math.exp(math.log(P[i - 1]) + t * (math.log(P[i]) - math.log(P[i - 1])))), "cross"
    return float(P[-1]), "never"


def fit_slope(P, err, e_max=1.0, above=2.0):
    """Least-squares slope of log err vs log P on the rising branch.

    The branch: points from the P of the smallest error on, with ``err < e_max`` and at
    least ``above`` x the smallest error (so a resolution floor does not flatten the fit), the
    minimum itself included when the next point is already that far above it (needs 3 points). Returns ``(slope, P_lo, P_hi, n)``; slope NaN if
    fewer than 3 points.
    """
    P = np.asarray(P, float)
    e = np.asarray(err, float)
    m = np.isfinite(P) & np.isfinite(e) & (P > 0) & (e > 0)
    P, e = P[m], e[m]
    if len(P) < 3:
        return math.nan, math.nan, math.nan, 0
    o = np.argsort(P)
    P, e = P[o], e[o]
    i0 = int(np.argmin(e))
    sel = np.zeros(len(P), bool)
    for j in range(i0, len(P)):
        if e[j] >= e_max:
            break
        # above the floor: at least 3x the smallest error (the minimum itself for a pure power law)
        sel[j] = e[j] >= above * e[i0] or j == i0 and (j + 1 < len(P) and e[j + 1] >= above * e[i0])
    idx = np.flatnonzero(sel)
    if len(idx) < 3:
        return math.nan, (float(P[idx[0]]) if len(idx) else math.nan), (float(P[idx[-1]]) if len(idx) else math.nan), len(idx)
    k, _ = np.polyfit(np.log(P[idx]), np.log(e[idx]), 1)
    return float(k), float(P[idx[0]]), float(P[idx[-1]]), len(idx)


def first_flip(P, sim, th):
    """Smallest P at which ``sim/th`` is negative (sign) and outside [0.1, 10] (order of magnitude)."""
    P = np.asarray(P, float)
    s = np.asarray(sim, float)
    t = np.asarray(th, float)
    m = np.isfinite(P) & np.isfinite(s) & np.isfinite(t) & (t != 0)
    P, ratio = P[m], s[m] / t[m]
    o = np.argsort(P)
    P, ratio = P[o], ratio[o]
    sign = next((float(p) for p, r in zip(P, ratio) if r < 0), None)
    mag = next((float(p) for p, r in zip(P, ratio) if not (0.1 <= abs(r) <= 10)), None)
    return sign, mag


_ERR_COL = {"delta_U": "err_delta_U", "delta_z_L": "err_delta_z_L", "end_transverse": "err_end_transverse",
            "shape": "err_shape"}
# err_* column -> its floor column
FLOOR_OF = {"err_delta_U": "floor_delta_U", "err_delta_z_L": "floor_delta_z_L",
            "err_end_transverse": "floor_end_transverse", "err_shape": "floor_shape"}
# quantity -> its name in the report's tables and plot titles
QUANTITY_LABEL = {"delta_U": "delta U", "delta_z_L": "delta z(L)", "end_transverse": "end transverse deflection",
                  "shape": "delta r(s) (max over s)"}


def stiffness_table(rows, thresholds=(0.01, 0.1)):
    """Per (preset, alpha, quantity): breakdown P and chi, slope, sign/magnitude flips.

    Only steady simulated rows count. chi at a breakdown P is interpolated from
    chi/P of the rows (chi is proportional to P at fixed geometry and torque).
    """
    groups = defaultdict(list)
    for r in rows:
        if r["theory_only"] or r["status"] != STEADY:
            continue
        groups[(r["preset"] or r["group"], r["mode"], float(r["alpha_deg"]))].append(r)
    out = []
    for (pre, mode, al), rs in sorted(groups.items()):
        rs = sorted(rs, key=lambda r: r["P"])
        P = [r["P"] for r in rs]
        chi_per_P = float(np.nanmedian([r["chi"] / r["P"] for r in rs]))
        for q, col in _ERR_COL.items():
            err = [r[col] for r in rs]
            ent = {"preset": pre, "mode": mode, "alpha_deg": al, "quantity": q, "n": len(rs),
                   "P_min": P[0], "P_max": P[-1], "err_at_P_min": err[0], "chi_per_P": chi_per_P}
            for thr in thresholds:
                p_ok, kind = crossing(P, err, thr)
                tag = f"{int(round(thr * 100))}pct"
                ent[f"P_{tag}"] = p_ok
                ent[f"chi_{tag}"] = None if p_ok is None else p_ok * chi_per_P
                ent[f"kind_{tag}"] = kind
            k, plo, phi, n = fit_slope(P, err)
            ent.update(slope=k, slope_P_lo=plo, slope_P_hi=phi, slope_n=n)
            if q in ("delta_U", "delta_z_L"):
                simc, thc, _ = QUANTITIES[q]
                sgn, mag = first_flip(P, [r[simc] for r in rs], [r[thc] for r in rs])
            else:
                sgn, mag = None, None
            ent.update(P_sign_flip=sgn, P_order_flip=mag)
            out.append(ent)
    return out


def drive_sign(r) -> int:
    """Sign of a row's drive: the rotation rate in rotation mode, else the torque."""
    v = r["rotation_rate"] if r["mode"] == "rotation" else r["torque"]
    return 1 if float(v) > 0 else -1


def mirror_checks(rows, records) -> list[dict]:
    """Pairs left(+drive) with right(-drive) (exact mirror images) and left(+) with right(+) (same drive).

    Parameters
    ----------
    rows : list of dict
        Table rows (:func:`build_rows`); only steady simulated ones are paired.
    records : dict
        ``{key: record}``, for the stored shapes.

    Returns
    -------
    list of dict
        One entry per left-handed case: ``left``, ``mirror`` and ``same`` rows (or None), and the
        relative differences ``U_mirror_err``, ``omega_mirror_err``, ``shape_mirror_err`` (max over
        the nodes of the mirrored shape difference over max |delta r|), ``ref_mirror_err`` and the
        ``mirror_matrix`` that maps the reference centrelines onto each other.
    """
    by = {}
    for r in rows:
        if r["theory_only"] or r["status"] != STEADY:
            continue
        k = (r["group"], r["mode"], r["translation"], float(r["alpha_deg"]), round(math.log10(r["P"]), 6))
        by[(k, int(r["handedness"]), drive_sign(r))] = r
    out = []
    for (k, h, s), rl in sorted(by.items(), key=lambda t: str(t[0])):
        if h != -1:
            continue
        rm = by.get((k, 1, -s))  # mirror image
        rs = by.get((k, 1, s))  # same drive
        ent = {"k": k, "sign": s, "left": rl, "mirror": rm, "same": rs}
        if rm is not None:
            a, b = records[rl["key"]].get("shape"), records[rm["key"]].get("shape")
            if a and b:
                xa, xb = np.array(a["x"]), np.array(b["x"])
                xra, xrb = np.array(a["x_ref"]), np.array(b["x_ref"])
                best = None
                for M in (np.diag([1, -1, 1]), np.diag([-1, 1, 1])):
                    d = np.abs(xrb @ M - xra).max()
                    if best is None or d < best[0]:
                        best = (d, M)
                d_ref, M = best
                drmax = np.linalg.norm(xa - xra, axis=1).max()
                ent["ref_mirror_err"] = d_ref / max(np.abs(xra).max(), 1e-300)
                ent["shape_mirror_err"] = np.linalg.norm(xb @ M - xa, axis=1).max() / max(drmax, 1e-300)
                ent["mirror"] = rm
                ent["mirror_matrix"] = "y -> -y" if M[1, 1] < 0 else "x -> -x"
            ent["U_mirror_err"] = rel_err(rl["U"], rm["U"])
            ent["omega_mirror_err"] = rel_err(-rl["omega"], rm["omega"])
        out.append(ent)
    return out
