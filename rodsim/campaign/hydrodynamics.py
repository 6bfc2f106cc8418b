"""Report section of the ``hydrodynamics`` campaign (issue 13): RFT against SBT, and which error dominates.

:func:`section` turns the campaign's table rows (:func:`rodsim.campaign.analysis.build_rows`, which
carry ``hydrodynamics``) into markdown lines and figures. :func:`augment_rows` first adds the
discretisation error estimates of each case from its stored record (``ee_<quantity>``) and the
end's transverse deflection. Cases are paired by (group, angle): the RFT and the SBT run of the
same swimmer.

Per pair and quantity ``q`` (U0, U, delta U, delta z(L), |delta r_perp(L)|):

* asymptotic error ``|q_RFT - q_first order|`` (both RFT: the paper's model; U's first order is
  the simulation's U0 plus the exact first-order delta U; U0 has none);
* hydrodynamic-model error ``|q_SBT - q_RFT|`` (both simulated, each at its default resolution);
* the larger one "dominates"; a model difference within :data:`RESOLVED` times the two error
  estimates (summed) is "unresolved".

Both runs of a pair must be of the same filament (``stretching``, issue 24: the campaigns compare in
the theory's inextensible limit), so that the model error is the hydrodynamics' alone.

The campaign report's section ``hydrodynamics`` (:mod:`rodsim.campaign.report.hydrodynamics`) calls
:func:`section` with a list for its figure specs, which the report draws with the others.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..status import STEADY

__all__ = ["augment_rows", "pairs", "section", "QUANTITIES", "dominant", "RESOLVED"]

#: a model difference counts as resolved when it exceeds this many times the two runs' error estimates (summed)
RESOLVED = 3.0

#: (key, label, first-order column or None)
QUANTITIES = (
    ("U0", "U0 [m/s]", None),
    ("U", "U [m/s]", "U_first_order"),
    ("delta_U", "delta U [m/s]", "th_delta_U_first_order"),
    ("delta_z_L", "delta z(L) [m]", "th_delta_z_L_first_order"),
    ("end_perp", "|delta r_perp(L)| [m]", "th_end_perp_first_order"),
)


def _f(v):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return math.nan
    return v


def augment_rows(rows, records: dict | None = None) -> list[dict]:
    """Copies of ``rows`` with ``end_perp``, its first order, ``U_first_order`` and (from ``records``,
    keyed by the row's ``key``) the error estimates ``ee_U0``, ``ee_U``, ``ee_delta_U``,
    ``ee_delta_z_L``, ``ee_end_perp`` (the max of the x and y estimates)."""
    out = []
    for r in rows:
        r = dict(r)
        r["end_perp"] = math.hypot(_f(r.get("delta_x_L")), _f(r.get("delta_y_L")))
        r["th_end_perp_first_order"] = math.hypot(_f(r.get("th_delta_x_L_first_order")),
                                                  _f(r.get("th_delta_y_L_first_order")))
        r["U_first_order"] = _f(r.get("U0")) + _f(r.get("th_delta_U_first_order"))
        r.setdefault("hydrodynamics", "rft")
        ee = {}
        if records is not None and r.get("key") in records:
            res = (records[r["key"]] or {}).get("result") or {}
            ee = res.get("error_estimate") or {}
        for q in ("U0", "U", "delta_U", "delta_z_L"):
            r[f"ee_{q}"] = _f(ee.get(q))
        r["ee_end_perp"] = max(_f(ee.get("delta_x_L")), _f(ee.get("delta_y_L")))
        out.append(r)
    return out


def pairs(rows) -> list[tuple[dict, dict]]:
    """``(rft_row, sbt_row)`` for every (group, alpha) that has both, in the rows' order."""
    by = defaultdict(dict)
    order = []
    for r in rows:
        k = (r.get("group"), _f(r.get("alpha_deg")))
        if k not in by:
            order.append(k)
        by[k][r.get("hydrodynamics", "rft")] = r
    return [(by[k]["rft"], by[k]["sbt"]) for k in order if "rft" in by[k] and "sbt" in by[k]]


def dominant(rft: dict, sbt: dict, q: str, fo: str | None):
    """``(asymptotic error, model error, verdict)`` for quantity ``q`` of one pair (absolute, SI)."""
    e_asym = abs(_f(rft.get(q)) - _f(rft.get(fo))) if fo else math.nan
    e_model = abs(_f(sbt.get(q)) - _f(rft.get(q)))
    disc = np.nansum([_f(rft.get(f"ee_{q}")), _f(sbt.get(f"ee_{q}"))])
    if not (rft.get("status") == STEADY and sbt.get("status") == STEADY):
        return e_asym, e_model, "not steady"
    if math.isfinite(e_model) and e_model <= RESOLVED * disc:
        verdict = f"unresolved (model difference within {RESOLVED:g}x the error estimates)"
    elif not math.isfinite(e_asym):
        verdict = "model"
    else:
        verdict = "asymptotic" if e_asym > e_model else "model"
    return e_asym, e_model, verdict


def _pm(v, e):
    v, e = _f(v), _f(e)
    if not math.isfinite(v):
        return "n/a"
    return f"{v:.4g}" + (f" ± {e:.1g}" if math.isfinite(e) and e > 0 else "")


def _group_figure(g, ps):
    """One group's figure: the values under both hydrodynamics with their error bars (top), and the magnitudes
    that decide which error dominates (bottom, relative to |RFT|): asymptotic and model error beside the two
    error estimates (the bars of the top row, which are mostly too small to see there). ``ps``: its pairs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = (QUANTITIES[1], QUANTITIES[2], QUANTITIES[3], QUANTITIES[4])
    al = np.array([_f(p[0].get("alpha_deg")) for p in ps])
    fig, axs = plt.subplots(2, len(shown), figsize=(4.2 * len(shown), 6.6), sharex=True, layout="tight")
    for j, (q, label, fo) in enumerate(shown):
        ax, bx = axs[0, j], axs[1, j]
        for which, mk, name in ((0, "o-", "RFT"), (1, "s-", "SBT")):
            v = np.array([_f(p[which].get(q)) for p in ps])
            e = np.array([_f(p[which].get(f"ee_{q}")) for p in ps])
            ax.errorbar(al, v, yerr=np.where(np.isfinite(e), e, 0.0), fmt=mk, ms=4, capsize=3, label=name)
        if fo:
            ax.plot(al, [_f(p[0].get(fo)) for p in ps], "k--", lw=1, label="first order (RFT)")
        ax.set_title(label)
        ax.axhline(0.0, color="0.7", lw=0.5)
        ref = np.array([abs(_f(p[0].get(q))) for p in ps])
        ref = np.where(ref > 0, ref, np.nan)
        ea = np.array([dominant(a, b, q, fo)[0] for a, b in ps]) / ref
        em = np.array([dominant(a, b, q, fo)[1] for a, b in ps]) / ref
        if fo:
            bx.semilogy(al, ea, "k^-", ms=4, label="asymptotic |RFT - first order|")
        bx.semilogy(al, em, "mD-", ms=4, label="model |SBT - RFT|")
        for which, mk, name in ((0, "o:", "RFT error estimate"), (1, "s:", "SBT error estimate")):
            e = np.array([_f(p[which].get(f"ee_{q}")) for p in ps]) / ref
            bx.semilogy(al, e, mk, ms=4, label=name)
        bx.set_xlabel("helix angle [deg]")
        bx.set_ylabel("relative to |RFT|")
    axs[0, 0].legend(fontsize=7)
    axs[1, 0].legend(fontsize=7)
    fig.suptitle(f"{g}: RFT and SBT (top: values with their error bars; bottom: which error dominates)")
    return fig


def figure_specs(prs) -> list:
    """One :class:`rodsim.campaign.report.section.Figure` per group of the pairs ``prs`` (:func:`_group_figure`)."""
    from .report.section import Figure

    groups = defaultdict(list)
    for a, b in prs:
        groups[a.get("group")].append((a, b))
    return [Figure(f"hydrodynamics_{g}.png", _group_figure,
                   dict(g=g, ps=sorted(ps, key=lambda p: _f(p[0].get("alpha_deg")))))
            for g, ps in groups.items()]


def section(rows, out: str | Path | None = None, figures: list | None = None) -> tuple[list[str], list[Path]]:
    """Markdown lines (and PNG figures in ``out``, when given) comparing RFT and SBT.

    ``rows``: table rows with ``hydrodynamics`` (best through :func:`augment_rows`, for the
    error estimates). Returns ``(lines, figure paths)``. ``figures``: a list to which the figures
    are appended as specs (:func:`figure_specs`, drawn later; their paths relative to the
    report's folder), instead of being drawn into ``out``.
    """
    prs = pairs(rows)
    lines = ["## Hydrodynamics: RFT against SBT\n",
             "Each swimmer under Lighthill's RFT (the paper's model, a head without interaction) and under "
             "slender-body theory (the second-kind form of issue 24, the head interacting by Faxen's laws), "
             "each at its own default resolution, both of the same filament (the campaign's `stretching`); "
             "± the error estimate (Richardson over three levels for both; the regularized segments of issue 13, "
             "`sbt-rss`: finest level with a geometric-tail bound). `first order` is the paper's exact first "
             "order (RFT).\n"]
    if not prs:
        lines.append("No case has both an RFT and an SBT run.\n")
        return lines, []
    head = "| case | alpha | P | " + " | ".join(f"{lab} RFT | SBT" for _, lab, _ in QUANTITIES) + \
           " | delta U first order |"
    lines.append(head)
    lines.append("|" + "---|" * (3 + 2 * len(QUANTITIES) + 1))
    for a, b in prs:
        cells = [str(a.get("group")), f"{_f(a.get('alpha_deg')):g}", f"{_f(a.get('P')):.3g}"]
        for q, _, _ in QUANTITIES:
            cells += [_pm(a.get(q), a.get(f"ee_{q}")), _pm(b.get(q), b.get(f"ee_{q}"))]
        cells.append(_pm(a.get("th_delta_U_first_order"), math.nan))
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("### Which error dominates\n")
    lines.append("Asymptotic error: |RFT simulation - first order| (the stiff-filament expansion's own error). "
                 "Model error: |SBT - RFT| (both simulated). Relative to |RFT simulation|; the larger one "
                 f"dominates (`unresolved`: the model difference is within {RESOLVED:g}x the two error estimates).\n")
    qs = QUANTITIES[1:]
    lines.append("| case | alpha | P | chi | " + " | ".join(f"{lab}: asymptotic / model" for _, lab, _ in qs) + " |")
    lines.append("|" + "---|" * (4 + len(qs)))
    tally = defaultdict(lambda: defaultdict(int))
    for a, b in prs:
        cells = [str(a.get("group")), f"{_f(a.get('alpha_deg')):g}", f"{_f(a.get('P')):.3g}",
                 f"{_f(a.get('chi')):.3g}"]
        for q, _, fo in qs:
            ea, em, v = dominant(a, b, q, fo)
            ref = abs(_f(a.get(q))) or math.nan
            tag = {"asymptotic": "**A**", "model": "**M**"}.get(v, "u" if v.startswith("unresolved") else "-")
            cells.append(f"{ea / ref:.2g} / {em / ref:.2g} {tag}")
            tally[q][v.split(" ")[0]] += 1
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("**A**: asymptotic error dominates; **M**: model error dominates; u: unresolved.\n")
    for q, lab, _ in qs:
        t = tally[q]
        lines.append(f"* {lab}: " + ", ".join(f"{k} {n}" for k, n in sorted(t.items())) + " (of the pairs)")
    lines.append("")
    figs = []
    if figures is not None or out is not None:
        specs = figure_specs(prs)
        if figures is not None:
            figures.extend(specs)
            figs = [Path(f.file) for f in specs]
        else:
            from ..atomic import atomic_write_png

            figs = [atomic_write_png(Path(out) / f.file, f.draw(**f.data)) for f in specs]
        for p in figs:
            lines.append(f"![{p.stem}]({p.name})\n")
    return lines, figs
