"""Report section: the simulated cases without a steady state - past the loss of stability, or not computed."""

from __future__ import annotations

from collections import defaultdict

from ...status import NOT_STEADY, PERIODIC, STEADY
from .markdown import fmt as _g, table_header
from .section import Section

__all__ = ["section", "unstable"]


def unstable(r) -> bool:
    """A row whose steady state was found and is linearly unstable (a result, not a failure): ``not_steady``
    with the attractor off or unsettled, or ``periodic`` (its attractor computed, issue 21)."""
    return r["status"] in (NOT_STEADY, PERIODIC) and r.get("stable") is False


def _msg(r) -> str:
    """The message, from its attractor part on when it has one (what the attractor found, how far it got)."""
    m = str(r.get("message") or "")
    k = m.find("attractor: ")
    return (m[k:] if k >= 0 else m).replace("|", "/").replace("\n", " ")[:200]


def section(rows, extra=()) -> Section:
    """Failures section: the steady states past the loss of stability (growth rates [1/s], the attractor, its
    status and message), then one table row per simulated case that could not be computed (wall time in s).

    ``extra``: rows of cases the branches added that are not in ``rows`` (the ``loss`` cases at factors of the
    loss of stability, :func:`rodsim.campaign.analysis.added_rows`); they are counted and listed the same way.
    """
    s = Section()
    lines = s.lines
    keys = {r["key"] for r in rows}
    every = list(rows) + [r for r in extra if r["key"] not in keys]
    bad = [r for r in every if not r["theory_only"] and r["status"] != STEADY]
    if not bad:
        lines.append("All simulated cases reached a steady state.\n")
        return s
    past = [r for r in bad if unstable(r)]
    failed = [r for r in bad if not unstable(r)]
    n_sim = len({r["key"] for r in every if not r["theory_only"]})
    counts = defaultdict(int)
    for r in {r["key"]: r for r in bad}.values():
        counts[(r["status"], r.get("attractor") or "-")] += 1
    lines.append(f"{len({r['key'] for r in bad})} of {n_sim} simulated cases have no stable steady state "
                 "(status / attractor: " + ", ".join(f"{st} / {a} {n}" for (st, a), n in sorted(counts.items()))
                 + ").\n")
    if past:
        lines.append(f"### Steady states past the loss of stability ({len(past)}): results, not failures\n")
        lines.append("`periodic`: the attractor computed; `not_steady`: its attractor off or not found "
                     "(`unsettled`: the budget ran out; the message says how far it got).\n")
        lines.extend(table_header(["group", "mode", "h", "alpha", "P", "chi", "growth rate 1/s", "frequency rad/s",
                                   "status", "attractor", "case", "message"]))
        for r in sorted(past, key=lambda r: (r["group"], r["alpha_deg"], r["P"])):
            lines.append(f"| {r['group']} | {r['mode']} | {int(r['handedness']):+d} | {_g(r['alpha_deg'])} | "
                         f"{_g(r['P'])} | {_g(r['chi'])} | {_g(r['growth_rate'], '.4g')} | "
                         f"{_g(r['growth_frequency'], '.4g')} | {r['status']} | {r.get('attractor') or '-'} | "
                         f"{r.get('case_role') or '-'} | {_msg(r)} |")
        lines.append("")
    if not failed:
        lines.append("Every other simulated case reached a linearly stable steady state.\n")
        return s
    lines.append(f"### Cases that could not be computed ({len(failed)})\n")
    lines.extend(table_header(["group", "mode", "h", "alpha", "P", "nodes", "status", "message", "wall s"]))
    for r in sorted(failed, key=lambda r: (r["group"], r["alpha_deg"], r["P"])):
        msg = _msg(r)
        lines.append(f"| {r['group']} | {r['mode']} | {int(r['handedness']):+d} | {_g(r['alpha_deg'])} | {_g(r['P'])} | "
                     f"{r['nodes']} | {r['status']} | {msg} | {_g(r['wall_time_s'])} |")
    lines.append("")
    return s
