"""Report section ``instability``: past the loss of stability (issue 21, docs/attractor.md).

Works on the stored records only. A branch with ``loss_factors`` (``validation/campaigns/instability.toml``)
locates where its steady state loses stability (``P_c``, bracketed to 1 %) and adds one case at each
factor of ``P_c`` (role ``loss``), computed by continuation and followed to its attractor
(:mod:`rodsim.dynamics`). The section tabulates, per group and helix angle, what replaces the steady
state there: the attractor, its period against ``2 pi/|Im lambda|``, the free end's amplitude, the
time-averaged speed against the unstable steady one and against the rigid helix, the time-averaged
``delta U`` against the first order, the mean tilt (free motion), and for a held rotating helix the mean
holding force. Figures: mean speed and amplitude against ``P/P_c`` per group, and the held force against
the rotation rate through the buckling.
"""

from __future__ import annotations

import math

from ..analysis import finite_or_nan as _f
from .markdown import fmt
from .section import Section

__all__ = ["section", "instability_rows"]


def _g(v, spec=".4g"):
    return fmt(v, spec)


def instability_rows(campaign, records: dict) -> list[dict]:
    """One row per case of a branch with a located loss of stability (its grid cases and its ``loss`` cases)."""
    from .. import analysis as an

    rows = []
    for b, brec in an.branch_records(campaign, records):
        res_b = (brec or {}).get("result") or {}
        loss = res_b.get("loss")
        if not loss:
            continue
        Pc = _f(loss.get("P_c"))
        for c in res_b.get("cases") or []:
            rec = records.get(c.get("key"))
            if rec is None:
                continue
            res = rec.get("result") or {}
            sw = rec["inputs"]["swimmer"]
            th = rec.get("theory") or {}
            det = res.get("attractor_detail") or {}
            P = _f(res.get("P"))
            fm = res.get("force_mean")
            rows.append(dict(
                key=c.get("key"), group=b.meta.get("group"), mode=sw.get("mode"), motion=sw.get("motion", "axial"),
                alpha_deg=_f(sw.get("alpha_deg")), role=c.get("role"), P=P, P_c=Pc,
                P_over_Pc=P / Pc if Pc == Pc and Pc else math.nan, status=rec.get("status"),
                attractor=res.get("attractor"), U=_f(res.get("U")), U0=_f(res.get("U0")),
                # unsettled: the result keeps the steady U_mean; the attractor's last cycle is the provisional one
                U_mean=_f(det.get("U_mean") if res.get("attractor") == "unsettled" and det.get("provisional")
                          else res.get("U_mean")),
                U_mean_err=_f((res.get("error_estimate") or {}).get("U_mean")),
                delta_U_mean=_f(res.get("delta_U_mean")), delta_U_first_order=_f(th.get("delta_U_first_order")),
                period=_f(res.get("period")), period_linear=_f((det.get("mode") or {}).get("period_linear")),
                amplitude=_f(res.get("amplitude")), L=_f(sw.get("wavelength")) * _f(sw.get("turns")),
                tilt=_f(res.get("tilt_mean_deg")), force=_f(fm) if fm is not None else _f(res.get("force_applied")),
                force_steady=_f(res.get("force_applied")),
                rotation_rate=_f(sw.get("rotation_rate")), cycles=res.get("cycles"),
                wall=_f(rec.get("worker_wall_s")), message=(det.get("message") or rec.get("message") or "")[:160]))
    return rows


def _unlocated(campaign, records: dict) -> list:
    """``(group, alpha_deg, message)``: each fold the loss search jumped past, and each branch whose search found
    no ``P_c`` (the steady branch lost before its stability: :meth:`rodsim.continuation.Branch.locate_loss`)."""
    from .. import analysis as an

    out = []
    for b, brec in an.branch_records(campaign, records):
        loss = ((brec or {}).get("result") or {}).get("loss")
        if not loss:
            continue
        sw = (brec.get("inputs") or {}).get("swimmer") or {}
        g, alpha = b.meta.get("group"), _f(sw.get("alpha_deg"))
        for fold in loss.get("folds") or []:
            out.append((g, alpha, f"fold: {fold.get('message', '')}"[:300]))
        if loss.get("P_c") is None:
            out.append((g, alpha, f"P_c not located: {loss.get('message') or ''}"[:300]))
    return sorted(out, key=lambda t: (str(t[0]), t[1]))


def section(rows, *, records, campaign, out=None) -> Section:
    """The ``## Past the loss of stability`` section and its figures."""
    sec = Section()
    data = instability_rows(campaign, records)
    L = sec.lines
    L.append("## Past the loss of stability (instability)\n")
    if not data:
        L.append("No branch with a located loss of stability in this campaign.\n")
        return sec
    L.append("Each branch follows the steady state in P = M L/EI (rotation mode: mu omega L^4/EI) by continuation, "
             "locates P_c where the rightmost eigenvalue's real part crosses zero (bracket 1 %), and computes the "
             "cases at factors of P_c by continuation, each followed in time from its unstable steady state (or the "
             "previous factor's orbit) to its attractor (docs/attractor.md). U_mean and delta U_mean are time "
             "averages over the periodic orbit; the error estimate combines the levels, IDA's tolerance and the "
             "cycle-to-cycle change. `unsettled`: the budget ran out before two cycles agreed (the values are "
             "the last cycle's, provisional).\n")
    L.append("| group | alpha [deg] | P_c | P/P_c | attractor | T / (2 pi/Im lambda) | amplitude / L | "
             "U_mean / U - 1 | U_mean [m/s] | delta U_mean / first order | tilt [deg] | force [N] | cycles |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    loss = sorted((r for r in data if r["role"] == "loss"), key=lambda r: (r["group"], r["alpha_deg"], r["P"]))
    for r in loss:
        per = r["period"] / r["period_linear"] if r["period_linear"] == r["period_linear"] and r["period"] == r[
            "period"] else math.nan
        err = "" if not math.isfinite(r["U_mean_err"]) else f" +- {r['U_mean_err']:.2g}"
        ratio = (r["delta_U_mean"] / r["delta_U_first_order"]) if r["delta_U_first_order"] else math.nan
        L.append(f"| {r['group']} | {_g(r['alpha_deg'], 'g')} | {_g(r['P_c'])} | {_g(r['P_over_Pc'], '.3g')} | "
                 f"{r['attractor'] or r['status']} | {_g(per, '.6g')} | {_g(r['amplitude'] / r['L'], '.3g')} | "
                 f"{_g(r['U_mean'] / r['U'] - 1 if r['U'] else math.nan, '.3g')} | {_g(r['U_mean'], '.5g')}{err} | "
                 f"{_g(ratio, '.3g')} | {_g(r['tilt'], '.3g')} | {_g(r['force'], '.4g')} | {r['cycles'] or '-'} |")
    L.append("")
    bad = [r for r in loss if r["attractor"] not in ("periodic",)]
    for r in bad:
        L.append(f"* {r['group']}, alpha = {_g(r['alpha_deg'], 'g')} deg, P = {_g(r['P'])}: {r['attractor'] or r['status']}: "
                 f"{r['message']}")
    unlocated = _unlocated(campaign, records)
    for g, alpha, msg in unlocated:
        L.append(f"* {g}, alpha = {_g(alpha, 'g')} deg: {msg}")
    if bad or unlocated:
        L.append("")
    groups = sorted({r["group"] for r in data})
    for g in groups:
        rg = [r for r in data if r["group"] == g]
        if any(r["mode"] == "rotation" for r in rg):
            name = sec.figure(f"instability_force_{g}.png", "instability_force", rows=rg, group=g)
            L.append(f"![held force against the rotation rate, {g}]({name})\n")
        name = sec.figure(f"instability_{g}.png", "instability_speed", rows=rg, group=g)
        L.append(f"![mean speed and amplitude against P/P_c, {g}]({name})\n")
    return sec
