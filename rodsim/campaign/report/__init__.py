"""cases.csv, PNG plots and report.md of one campaign, rebuilt from the stored records.

* :mod:`.regime` (stiffness branches: located limits, the contour figure), :mod:`.angle`,
  :mod:`.stiffness`, :mod:`.convergence`, :mod:`.slenderness`,
  :mod:`.handedness`, :mod:`.failures`, :mod:`.events` (recomputed corrupt
  records, lost cases; from ``runs.jsonl``) - one report section each; a section
  returns a :class:`.section.Section` (markdown lines and figure specs) and
  draws nothing;
* :mod:`.plots` - every matplotlib call (theory as lines, simulation as markers);
  :mod:`.render` draws the figures into PNGs, in parallel processes;
* :mod:`.markdown` - number and table formatting;
* :mod:`.csv` - ``cases.csv``; :mod:`.shapes` - ``shapes/<key>.csv|.vtu``.

Failed cases (not steady, diverged, solver failed, error) are listed and left
out of every error statistic. All numbers in ``report.md`` come from the records.

A campaign may list a section that is not built in under ``analyses``: the
module ``rodsim.campaign.report.<name>`` (or a dotted module path) with a
function ``section(rows, *, records, campaign) -> Section``; ``rows`` are the
table rows of the groups whose ``role`` includes ``<name>`` (or that have no
role). Its ``lines`` come after the built-in sections, its ``headline`` lines
in the headline, its ``figures`` are drawn by :mod:`.plots` (``Figure.draw`` a
function name there) or, when ``Figure.draw`` is a callable, by that callable
(``draw(**data) -> matplotlib Figure``; a module-level function can be drawn in a
helper process, any other callable is drawn in this one).
"""

from __future__ import annotations

import importlib
import inspect
import math
from collections import defaultdict
from pathlib import Path

from rodsim.atomic import batch

from .. import analysis as an
from ..store import Store, atomic_write_text, folder_lock
from . import angle, convergence, events, failures, handedness, regime, slenderness, stiffness
from .csv import write_csv
from .render import Drawing
from .shapes import export_shapes

__all__ = ["write_outputs", "write_csv", "export_shapes"]


def _cpu_s(records) -> float:
    """Worker CPU time [s] summed over the stored tasks (plain cases and branches, which count their cases)."""
    return sum(float(r["worker_cpu_s"]) for r in records.values()
               if r.get("worker_cpu_s") is not None and "branch" not in r)


def _count(rows, col) -> dict:
    """``{value: cases}`` of column ``col`` (a case shared by two groups counted once)."""
    n = defaultdict(int)
    for v in {r["key"]: r[col] for r in rows}.values():
        n[v] += 1
    return n


def _header(campaign, rows, run_info, cpu_s: float = 0.0, loss=()) -> list[str]:
    """Title, description, case and status counts (``loss``: the rows of the cases the branches added at factors
    of the loss of stability, counted apart), code versions, last run, completeness."""
    lines = [f"# Campaign `{campaign.name}`\n", campaign.description.strip() + "\n" if campaign.description else ""]
    main = [r for r in rows if r.get("case_role") != "refinement"]
    n_ref = len(rows) - len(main)
    # a case shared by two groups (one key) has a row in each: count cases, not rows
    main_keys = {r["key"] for r in main}
    n_sim = len({r["key"] for r in main if not r["theory_only"]})
    status = _count(rows, "status")
    total = len({c.key for c in campaign.cases})
    sim_wall = sum(r["wall_time_s"] for r in rows if not r["theory_only"] and math.isfinite(r["wall_time_s"]))
    versions = sorted({f"{r['code_version']} ({r['source_hash']})" for r in rows})
    nb = len(getattr(campaign, "branches", ()))
    lines.append(f"Cases: {len(main_keys)} of {total} stored ({n_sim} simulated, {len(main_keys) - n_sim} theory only"
                 + (f"; {nb} stiffness branches, which added {n_ref} cases to locate limits" if nb else "")
                 + (f" and {len({r['key'] for r in loss})} past the loss of stability (status: "
                    + ", ".join(f"{k} {v}" for k, v in sorted(_count(loss, "status").items())) + ")" if loss else "")
                 + f"); status: {', '.join(f'{k} {v}' for k, v in sorted(status.items()))}. "
                 f"Solver wall time summed over cases: {sim_wall:.1f} s"
                 + (f"; worker CPU time summed over the tasks: {cpu_s:.1f} s" if cpu_s else "")
                 + f". rodsim {', '.join(versions)}.\n")
    if run_info:
        shared = run_info.get("shared", 0)
        lines.append(f"Last run: {run_info.get('computed', 0)} computed, {run_info.get('stored', 0)} taken from the store, "
                     + (f"{shared} stored meanwhile by a concurrent run, " if shared else "")
                     + f"{run_info.get('workers', '?')} worker(s), {run_info.get('wall_time_s', 0):.1f} s wall.\n")
    if len(main_keys) < total:
        lines.append(f"**Incomplete: {total - len(main_keys)} case(s) missing; re-run to compute them.**\n")
    lines.append("Table: [cases.csv](cases.csv) (one row per case). Relative errors are |a - b|/|b| with b the "
                 "reference named in the column (exact first order unless `closed`).\n")
    return lines


_HEADLINE_INTRO = (
    "Per preset and quantity, over the swept angles the most restrictive one: the largest P "
    "(and chi) for which the simulation stays within 1% / 10% of the exact first-order theory. "
    "`none: err e already at P` means the error at the smallest P that reached a steady state "
    "is above the threshold (see the resolution table for the discretisation part of it).\n")


BUILTIN = ("regime", "angle", "stiffness", "convergence", "slenderness", "handedness")


def _plugin(name: str, rows, records, campaign, out=None):
    """The section of a module named in ``analyses`` (see the module docstring); a failing one is a note.

    A section whose ``section`` takes ``out`` (the output folder) draws its own figures there.
    """
    from ..definition import section_module_name
    from .section import Section

    try:
        mod = importlib.import_module(section_module_name(name))
        kw = {"out": out} if "out" in inspect.signature(mod.section).parameters else {}
        sec = mod.section(rows, records=records, campaign=campaign, **kw)
        if not isinstance(sec, Section):
            raise TypeError(f"section() returned {type(sec).__name__}, not a Section")
        return sec
    except Exception as e:  # noqa: BLE001 - a colleague's section must not take the report down
        return Section(lines=[f"## {name}\n", f"Section `{name}` could not be built: {type(e).__name__}: {e}\n"])


def write_outputs(campaign, records: dict, out: str | Path, *, run_info: dict | None = None,
                  export: bool = False, draw_workers: int | None = None) -> dict:
    """Rebuild ``cases.csv``, the plots and ``report.md`` of ``campaign`` in ``out`` under the folder lock.

    Parameters
    ----------
    campaign : rodsim.campaign.Campaign
        The campaign (its cases carry their keys).
    records : dict
        ``{key: record}`` of the stored cases; cases without one are reported missing.
    out : path-like
        The campaign folder.
    run_info : dict, optional
        ``computed``, ``stored``, ``shared`` (stored meanwhile by a concurrent run),
        ``workers``, ``wall_time_s`` [s] of the run that just finished (the report's
        "Last run" line).
    export : bool
        Also write each case's shape (:func:`.shapes.export_shapes`).
    draw_workers : int, optional
        Processes that draw the figures (:class:`.render.Drawing`, this one included); default: the
        CPUs this process may use; 1: all in this process. The files are the same either way.

    Returns
    -------
    dict
        ``rows`` (the table), ``stiffness`` (breakdown entries or None), ``shapes`` (count written).

    Raises
    ------
    rodsim.atomic.OutputError
        When a file cannot be written (disk full, read-only): then none of the new files
        replaces the old ones (:func:`rodsim.atomic.batch`): the earlier table, plots and
        report stay as they were, together.
    """
    out = Path(out)
    with folder_lock(out), batch():
        rows = an.build_rows(campaign, records)
        write_csv(rows, out / "cases.csv")
        loss = an.added_rows(campaign, records, "loss")
        lines = _header(campaign, rows, run_info, _cpu_s(records), loss)
        sections = []
        regime_section = None
        if "regime" in campaign.analyses:
            regime_section = regime.section(an.for_analysis(rows, "regime"), records, campaign)
            sections.append(regime_section)
        if "angle" in campaign.analyses:
            sections.append(angle.section(an.for_analysis(rows, "angle")))
        stiff_section = None
        if "stiffness" in campaign.analyses:
            stiff_section = stiffness.section(an.for_analysis(rows, "stiffness"))
            sections.append(stiff_section)
        if "convergence" in campaign.analyses:
            sections.append(convergence.section(an.for_analysis(rows, "convergence")))
        if "slenderness" in campaign.analyses:
            sections.append(slenderness.section(an.for_analysis(rows, "slenderness")))
        if "handedness" in campaign.analyses:
            sections.append(handedness.section(an.for_analysis(rows, "handedness"), records))
        for name in campaign.analyses:
            if name not in BUILTIN:
                sections.append(_plugin(name, an.for_analysis(rows, name), records, campaign, out))
        tab = next((s.table for s in sections if s.table is not None), None)
        if any(s.headline for s in sections):
            lines.append("## Regime of validity (headline)\n")
            located = any(s.headline for s in sections if s is regime_section)
            for s in sections:
                if s.headline:
                    if s is stiff_section:
                        if located:  # the regime section's limits are located; these are only interpolated
                            continue
                        lines.append(_HEADLINE_INTRO)
                    lines.extend(s.headline)
                    lines.append("")
        for s in sections:
            lines.extend(s.lines)
        lines.append("## Failures\n")
        lines.extend(failures.section(rows, loss).lines)
        lines.extend(events.section(campaign, records, Store(out).runs()).lines)
        with Drawing(draw_workers) as drawing:  # every figure, in parallel processes
            drawing.draw([fig for s in sections for fig in s.figures], out)
        atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
        n_shapes = export_shapes(records, out) if export else 0
    return {"rows": rows, "stiffness": tab, "shapes": n_shapes}
