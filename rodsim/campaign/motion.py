"""The ``motion`` analysis of a campaign report: axial against free swimming (issue 16).

Works on the stored records only (like :mod:`.analysis`): each row of
:func:`rodsim.campaign.analysis.build_rows` is joined with its record's free-motion
outputs (``Result.to_dict``: ``motion``, ``U_mean``, ``wobble_angle_deg``,
``orbit_radius``, ``wobble_angle_deg0``, the stability's wobble pair) and theory keys
(``theory.summary``: ``delta_U_first_order_free``, ``wobble_angle_deg_first_order``,
...). The section compares, per preset, against the helix angle and against the
stiffness ``P``: U and delta U of the axial and the free simulation, the first order of
each motion, the printed closed form, and the wobble angle.

Called by :func:`rodsim.campaign.report.write_outputs` when ``"motion"`` is among the
campaign's analyses; :func:`motion_rows` is the table it draws from.
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

from ..status import STEADY
from .analysis import alpha_star, rel_err
from .analysis import finite_or_nan as _num

__all__ = ["motion_rows", "motion_section", "MOTION_COLUMNS"]

#: the record values joined to each row (prefix ``mo_``), and where they come from
MOTION_COLUMNS = {
    "motion": ("inputs", "motion"),
    "U_mean": ("result", "U_mean"),
    "wobble_angle_deg": ("result", "wobble_angle_deg"),
    "wobble_angle_deg0": ("result", "wobble_angle_deg0"),
    "orbit_radius": ("result", "orbit_radius"),
    "orbit_radius0": ("result", "orbit_radius0"),
    "wobble_growth_rate": ("stability", "wobble_growth_rate"),
    "wobble_frequency": ("stability", "wobble_frequency"),
    "verdict": ("stability", "verdict"),
    "th_U0_free": ("theory", "U0_free"),
    "th_delta_U_first_order_free": ("theory", "delta_U_first_order_free"),
    "th_wobble_angle_deg0": ("theory", "wobble_angle_deg0"),
    "th_wobble_angle_deg_first_order": ("theory", "wobble_angle_deg_first_order"),
    "th_delta_wobble_angle_deg_first_order": ("theory", "delta_wobble_angle_deg_first_order"),
    "th_orbit_radius_first_order": ("theory", "orbit_radius_first_order"),
    "th_wobble_re_first_order": ("theory", "wobble_re_first_order"),
}


def _g(v, fmt=".4g"):
    f = _num(v)
    return "-" if not math.isfinite(f) else format(f, fmt)


def motion_rows(rows, records: dict) -> list[dict]:
    """``rows`` (of :func:`~rodsim.campaign.analysis.build_rows`) with the free-motion columns ``mo_*``.

    ``mo_err_delta_U_own``: delta U against the first order of the row's own motion (free: the
    full-tensor first order; axial: the paper's); ``mo_delta_U_fo_own`` that first order.
    """
    out = []
    for r in rows:
        rec = records.get(r["key"]) or {}
        src = {"inputs": (rec.get("inputs") or {}).get("swimmer") or {}, "result": rec.get("result") or {},
               "theory": rec.get("theory") or {},
               "stability": (rec.get("result") or {}).get("stability") or {}}
        m = dict(r)
        for k, (where, name) in MOTION_COLUMNS.items():
            v = src[where].get(name)
            m["mo_" + k] = v if isinstance(v, str) else _num(v)
        if not isinstance(m["mo_motion"], str):
            m["mo_motion"] = "axial"
        free = m["mo_motion"] == "free"
        m["mo_delta_U_fo_own"] = m["mo_th_delta_U_first_order_free"] if free else r.get("th_delta_U_first_order")
        ok = r["status"] == STEADY and not r["theory_only"]
        m["mo_err_delta_U_own"] = rel_err(r.get("delta_U"), m["mo_delta_U_fo_own"]) if ok else math.nan
        out.append(m)
    return out


def _is_stiffness(r) -> bool:
    """A row of a stiffness sweep: its group's name says so (``motion.toml``: ``<preset>-stiffness``)."""
    return "stiffness" in str(r.get("group"))


def _arr(rows, k):
    return np.array([_num(r.get(k)) for r in rows], float)


def _pairs(rows, axis):
    """``{(preset, axis value, other inputs): {"axial": row, "free": row}}`` of the simulated rows."""
    d = defaultdict(dict)
    for r in rows:
        if r["theory_only"]:
            continue
        key = (r["preset"] or r["group"], round(_num(r[axis]), 9), round(_num(r["P"]), 12),
               round(_num(r["alpha_deg"]), 9))
        d[key][r["mo_motion"]] = r
    return d


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _table(lines, pairs, axis_label, axis):
    other, ofmt = ("alpha_deg", ".4g") if axis == "P" else ("P", ".3g")
    lines.append(f"| preset | {axis_label} | {'alpha [deg]' if axis == 'P' else 'P'} | status axial / free | "
                 "U axial [m/s] | U free [m/s] | delta U axial | delta U free | 1st order axial | 1st order free | "
                 "closed form | free/axial delta U | wobble [deg] (rigid) | orbit radius [m] | wobble pair Re [1/s] |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for key in sorted(pairs):
        a, f = pairs[key].get("axial"), pairs[key].get("free")
        base = f or a
        ratio = (_num(f["delta_U"]) / _num(a["delta_U"])
                 if a and f and a["status"] == f["status"] == STEADY and _num(a["delta_U"]) != 0 else math.nan)
        lines.append(
            f"| {key[0]} | {_g(base[axis])} | {_g(base[other], ofmt)} | {a['status'] if a else '-'} / "
            f"{f['status'] if f else '-'} | {_g(a['U'] if a else None, '.6g')} | {_g(f['U'] if f else None, '.6g')} | "
            f"{_g(a['delta_U'] if a else None)} | {_g(f['delta_U'] if f else None)} | "
            f"{_g(base['th_delta_U_first_order'])} | {_g(f['mo_th_delta_U_first_order_free'] if f else None)} | "
            f"{_g(base['th_delta_U_closed_form'])} | {_g(ratio, '.3g')} | "
            f"{_g(f['mo_wobble_angle_deg'] if f else None)} ({_g(f['mo_wobble_angle_deg0'] if f else None)}) | "
            f"{_g(f['mo_orbit_radius'] if f else None, '.3g')} | {_g(f['mo_wobble_growth_rate'] if f else None, '.3g')} |")
    lines.append("")


def _angle_figure(pre, th, sim, Ps):
    """delta U, the wobble angle and U against the helix angle: theory lines ``th``, axial and free steady
    simulations ``sim`` (``{motion: rows}``), ``Ps`` the simulated P values (title)."""
    plt = _plt()
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2), layout="constrained")
    if th:
        a = _arr(th, "alpha_deg")
        ax[0].plot(a, _arr(th, "th_delta_U_first_order") * 1e6, "-", color="C0", label="first order, axial")
        ax[0].plot(a, _arr(th, "mo_th_delta_U_first_order_free") * 1e6, "-", color="C1", label="first order, free")
        ax[0].plot(a, _arr(th, "th_delta_U_closed_form") * 1e6, "--", color="C2", label="closed form (printed)")
        ax[1].plot(a, _arr(th, "mo_th_wobble_angle_deg0"), "-", color="k", label="rigid free (quadrature)")
        ax[1].plot(a, _arr(th, "mo_th_wobble_angle_deg_first_order"), "-", color="C1",
                   label="first order (from the vectors)")
    for m, c, mk in (("axial", "C0", "s"), ("free", "C1", "o")):
        s = sim[m]
        if not s:
            continue
        a = _arr(s, "alpha_deg")
        ax[0].plot(a, _arr(s, "delta_U") * 1e6, mk, mfc="none", color=c, label=f"simulation, {m}")
        ax[2].plot(a, _arr(s, "U") * 1e6, mk, mfc="none", color=c, label=f"U simulation, {m}")
        if m == "free":
            ax[1].plot(a, _arr(s, "mo_wobble_angle_deg"), mk, mfc="none", color=c, label="simulation, free")
            ax[1].plot(a, _arr(s, "mo_wobble_angle_deg0"), "x", color="k", label="rigid free (discrete)")
    ax[0].axhline(0, color="0.7", lw=0.8)
    ax[0].set_ylabel("delta U [um/s]")
    ax[1].set_ylabel("wobble angle [deg]")
    ax[2].set_ylabel("U [um/s]")
    for x in ax:
        x.set_xlabel("helix angle alpha [deg]")
        x.grid(alpha=0.3)
        x.legend(fontsize=8)
    fig.suptitle(f"{pre}: axial against free swimming, P = {', '.join(Ps)}")
    return fig


def _stiffness_figure(pre, st):
    """delta U against its own motion's first order, and |delta U| / P, against P (stiffness rows ``st``)."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    for m, c, mk in (("axial", "C0", "s"), ("free", "C1", "o")):
        s = sorted([r for r in st if r["mo_motion"] == m and r["status"] == STEADY], key=lambda r: r["P"])
        if not s:
            continue
        P = _arr(s, "P")
        ax[0].loglog(P, _arr(s, "mo_err_delta_U_own"), mk + "-", mfc="none", color=c,
                     label=f"{m}: delta U vs its own first order")
        ax[1].loglog(P, np.abs(_arr(s, "delta_U") / P), mk + "-", mfc="none", color=c,
                     label=f"|delta U| / P, {m}")
        ax[1].loglog(P, np.abs(_arr(s, "mo_delta_U_fo_own") / P), ":", color=c, label=f"first order, {m}")
    ax[0].set_ylabel("relative difference")
    ax[1].set_ylabel("|delta U| / P [m/s]")
    for x in ax:
        x.set_xlabel("P = M L / EI")
        x.grid(alpha=0.3, which="both")
        x.legend(fontsize=8)
    fig.suptitle(f"{pre}: stiffness sweep, alpha = {', '.join(sorted({_g(r['alpha_deg']) for r in st}))} deg")
    return fig


def motion_section(rows, records: dict, campaign, lines: list, figures: list) -> list[dict]:
    """Append the ``## Axial against free swimming`` section to ``lines`` and its figures to ``figures``, as
    :class:`rodsim.campaign.report.section.Figure` specs (drawn later, :mod:`rodsim.campaign.report.render`);
    return the rows."""
    from .report.section import Figure

    rows = motion_rows(rows, records)
    lines.append("## Axial against free swimming (motion)\n")
    lines.append(
        "Axial: the paper's model (U e_z, omega e_z; the z force and torque balances). Free: all six balances, the "
        "torque fixed in the lab (magnetic) or between head and filament (motor); U is U_mean (the drift along the "
        "rotation axis) and delta U its change from the rigid free swimmer of the same discretisation "
        "(docs/free_motion.md). First order of each motion: the paper's (axial) and the full-tensor one of "
        "rodsim.theory.free (free); closed form: the paper's printed delta U (axial). The wobble angle is the "
        "angle between the rotation axis and the helix axis (rigid: the rigid free swimmer).\n")
    by_pre = defaultdict(list)
    for r in rows:
        by_pre[r["preset"] or r["group"]].append(r)
    star = []
    for pre, rs in sorted(by_pre.items()):
        ang = [r for r in rs if not _is_stiffness(r)]
        if not ang:
            continue
        th = sorted([r for r in ang if r["theory_only"]], key=lambda r: r["alpha_deg"])
        sim = {m: sorted([r for r in ang if not r["theory_only"] and r["status"] == STEADY and r["mo_motion"] == m],
                         key=lambda r: r["alpha_deg"]) for m in ("axial", "free")}
        if th:
            a = _arr(th, "alpha_deg")
            star.append((pre, "first order, axial", alpha_star(a, _arr(th, "th_delta_U_first_order"))))
            star.append((pre, "first order, free", alpha_star(a, _arr(th, "mo_th_delta_U_first_order_free"))))
            star.append((pre, "closed form (printed)", alpha_star(a, _arr(th, "th_delta_U_closed_form"))))
        for m in ("axial", "free"):
            if sim[m]:
                star.append((pre, f"simulation, {m}", alpha_star(_arr(sim[m], "alpha_deg"), _arr(sim[m], "delta_U"))))
        Ps = sorted({_g(r["P"], ".3g") for r in ang if not r["theory_only"]})
        name = f"motion_angle_{pre}.png"
        figures.append(Figure(name, _angle_figure, dict(pre=pre, th=th, sim=sim, Ps=Ps)))
        lines.append(f"### {pre}: against the helix angle\n\n![{pre} axial vs free]({name})\n")
        _table(lines, _pairs(ang, "alpha_deg"), "alpha [deg]", "alpha_deg")
    if star:
        lines.append("### Sign-change angle alpha* of delta U (interpolated roots)\n")
        lines.append("| preset | from | alpha* [deg] |")
        lines.append("|---|---|---|")
        for pre, what, roots in star:
            lines.append(f"| {pre} | {what} | {', '.join(f'{x:.2f}' for x in roots) if roots else 'none in range'} |")
        lines.append("")
    for pre, rs in sorted(by_pre.items()):
        st = [r for r in rs if _is_stiffness(r) and not r["theory_only"]]
        if not st:
            continue
        name = f"motion_stiffness_{pre}.png"
        figures.append(Figure(name, _stiffness_figure, dict(pre=pre, st=st)))
        lines.append(f"### {pre}: against the stiffness\n\n![{pre} stiffness, axial vs free]({name})\n")
        _table(lines, _pairs(st, "P"), "P", "P")
        for m in ("axial", "free"):
            s = sorted([r for r in st if r["mo_motion"] == m and r["status"] == STEADY], key=lambda r: r["P"])
            within = None
            for r in s:  # from the stiffest up: the last P before the first miss
                if not _num(r["mo_err_delta_U_own"]) <= 0.1:
                    break
                within = r["P"]
            lines.append(f"* {m}: delta U within 10% of its own first order from the stiffest case up to P = "
                         f"{_g(within, '.3g') if within is not None else 'none'} (steady cases {len(s)} of "
                         f"{len([r for r in st if r['mo_motion'] == m])}).")
        lines.append("")
    return rows
