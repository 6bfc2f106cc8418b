"""Robustness sweep: does every case with a stable steady state end ``steady``? (issue 17)

For each case family (preset x actuation mode, rotation held and free, and the
issue's head-less held rotation), each helix angle and each resolution, the
bending stiffness is set so that ``P = M L/EI`` (rotation mode: ``mu omega
L^4/EI``) takes values from 1e-6 to just below the loss of stability, at the
preset's torque (rotation mode: 1000 rad/s). Each case is run by
:func:`rodsim.solve.run` with default numerics except ``extrapolate = False``:
IDA's robustness is a question about the base level (the only one IDA solves),
so each listed node count is one base level. ``--extrapolate`` runs the default
path instead (three levels, the refined ones by Newton from the interpolated
coarser level, each checked for stability), ``--nodes`` then being the base
levels. Each case is checked independently:

* truth: the steady state by Newton with continuation in the drive from the
  rigid helix (:func:`rodsim.steady.fallback.continuation_steady`, then a Newton
  polish) and its linear stability (:func:`rodsim.steady.assess`, the check
  ``run`` applies); with ``--extrapolate`` at every level's resolution;
* cross-check of a ``steady`` result: reached by IDA (``path = "ida"``), it
  must equal the continuation state; reached by the fallback, it must equal
  the end of a separate IDA run at tight tolerances (rtol 1e-6) without
  fallback (the transient followed closely), or, when that run does not
  settle in its budget either, Newton started from where it got to; a refined
  level must equal the continuation state at its resolution.

Verdicts: ``ok`` (steady and stable, or not steady and unstable; states agree),
``MISS`` (a stable steady state exists, the run did not end steady),
``MISMATCH`` (the states differ by more than the agreement limit),
``unconfirmed`` (steady and stable, no independent path reached it), ``FALSE``
(reported steady but the continuation state is unstable or not found),
``none`` (no steady state found by either).

The loss of stability per family and angle is bracketed first by
:func:`rodsim.continuation.sweep_torque` (stability on, at ``--limit-nodes``);
the largest P of the grid is ``P_TOP_FRACTION`` times the interpolated Hopf
point (or the end of the scan when stability is not lost there).
``--limits-from FILE`` takes them from a saved run instead.

    python scripts/robustness.py [--nodes 51 75 101 151 201 301 401] [--alphas 15 30 45 60 75]
                                 [--families abf-magnetic ...] [--workers 2] [--markdown FILE] [--json FILE]
                                 [--baseline] [--extrapolate] [--limits-from FILE] [--wall-time-max S]

``--baseline`` runs the solver with the issue-17 changes switched off, for
comparison: IDA's atol not capped by the deformation
(``rodsim.steady.ida.ATOL_FRACTION = inf``), Newton's stall accepted at the
old absolute bound alone (``rodsim.steady.newton.STALL_ROUNDOFF = inf``), no
fallback (``numerics.fallback = false``). The independent checks run with the
fixed code. ``--from-json FILE`` reprints the table from a saved run.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import io
import json
import math
import os
import statistics
import sys
import time
from dataclasses import replace

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402

from rodsim import solve as _solve  # noqa: E402
from rodsim.continuation import sweep_torque  # noqa: E402
from rodsim.params import Numerics, preset  # noqa: E402
from rodsim.steady import assess, newton_steady  # noqa: E402
from rodsim.steady import ida as _ida  # noqa: E402
from rodsim.steady import newton as _newton  # noqa: E402
from rodsim.steady.fallback import continuation_steady, drive_factory  # noqa: E402
from rodsim.swimmer import SwimmerDAE  # noqa: E402

FAMILIES = {
    "abf-magnetic": dict(preset="abf"),
    "abf-rotation-free": dict(preset="abf", mode="rotation", translation="free", rotation_rate=1000.0),
    "abf-rotation-held": dict(preset="abf", mode="rotation", translation="held", rotation_rate=1000.0),
    "abf-rotation-held-nohead": dict(preset="abf", mode="rotation", translation="held", rotation_rate=1000.0,
                                     head_radius=0.0),
    "salmonella-motor": dict(preset="salmonella"),
    "salmonella-rotation-free": dict(preset="salmonella", mode="rotation", translation="free", rotation_rate=1000.0),
    "salmonella-rotation-held": dict(preset="salmonella", mode="rotation", translation="held", rotation_rate=1000.0),
}
NODES = (51, 75, 101, 151, 201, 301, 401)
ALPHAS = (15.0, 30.0, 45.0, 60.0, 75.0)
P_MIN = 1e-6
P_SCAN_MAX = {"magnetic": 1e3, "motor": 1e3, "rotation": 1e4}  # end of the stability scan
P_TOP_FRACTION = 0.8  # the grid's largest P: this fraction of the Hopf point at the limit resolution
# two Newton-converged states of the same equations differ at round-off; a different root, or a state
# that is not converged, differs at O(1). The round-off of a shape x_ref + P L q is about eps_mach L in
# position, amplified by 1/h in the strains: relative to the deformation, eps_mach/(P h max|q|)
# (effective_tolerances), large for a very stiff rod (P = 1e-6: 1e-3). Limit: the larger of AGREE
# and ROUNDOFF_FACTOR times that floor.
AGREE = 1e-6
ROUNDOFF_FACTOR = 10.0
TIGHT_RTOL = 1e-6


def base_swimmer(family: str, alpha: float):
    kw = dict(FAMILIES[family])
    return preset(kw.pop("preset"), alpha_deg=alpha, **kw)


def with_P(sw, P: float):
    """``sw`` with the bending stiffness that gives ``P`` at its drive (:meth:`rodsim.Swimmer.with_P`; GJ = EI)."""
    return sw.with_P(P)


def quiet_c_stdout():
    """scikit-sundae prints SUNDIALS' error messages on stdout: drop them."""
    return contextlib.redirect_stdout(io.StringIO())


@contextlib.contextmanager
def before_fix():
    """The issue-17 changes switched off inside this block: atol not capped, the old Newton stall rule."""
    saved = _ida.ATOL_FRACTION, _newton.STALL_ROUNDOFF
    _ida.ATOL_FRACTION, _newton.STALL_ROUNDOFF = math.inf, math.inf
    try:
        yield
    finally:
        _ida.ATOL_FRACTION, _newton.STALL_ROUNDOFF = saved


# --- stability limits ----------------------------------------------------------------


def limit(args):
    """Bracket the loss of stability of one family at one angle: ``(family, alpha, P_top, note)``."""
    family, alpha, nodes = args
    sw = base_swimmer(family, alpha)
    P_scan = P_SCAN_MAX[sw.mode]
    with quiet_c_stdout():
        s = sweep_torque(sw, Numerics(nodes=nodes, extrapolate=False, wall_time_max=300.0),
                         P_values=list(np.geomspace(1e-2, P_scan, 25)), stop_at_unstable=True, ida_fallback=False)
    if s.P_hopf is not None:
        return family, alpha, P_TOP_FRACTION * s.P_hopf, f"Hopf at P = {s.P_hopf:.3g}"
    if s.P_lost is not None:
        return family, alpha, P_TOP_FRACTION * s.P_steady_max, f"branch lost beyond P = {s.P_steady_max:.3g}"
    return family, alpha, P_scan, f"stable up to the scan's end P = {P_scan:g}"


def P_grid(sw, P_top: float) -> list:
    """1e-6, 1e-3, the preset's own P (or the geometric mean of 1e-3 and the top), the top."""
    mid = sw.P if 1e-3 < sw.P < P_top else math.sqrt(1e-3 * P_top)
    return sorted({P_MIN, 1e-3, mid, P_top})


# --- one case ------------------------------------------------------------------------


def _rel_diff(dr, dr_check) -> float:
    """``max|dr - dr_check| / max|dr_check|`` over the reported points (displacements from the reference,
    formed without the cancellation of ``x - x_ref``)."""
    dr, dr_check = np.asarray(dr, float), np.asarray(dr_check, float)
    scale = float(np.max(np.linalg.norm(dr_check, axis=1)))
    return float(np.max(np.linalg.norm(dr - dr_check, axis=1))) / max(scale, 1e-300)


def _dr(dae, y):
    """Displacements of the reported points at state ``y`` (metres)."""
    return dae.point_displacements_of(dae.unpack(y).dX) * dae.scales.length


def _agree_limit(dae, y) -> float:
    q_max = float(np.max(np.abs(y[dae.pos_idx])))
    floor = np.finfo(float).eps / (dae.eps * dae.h * max(q_max, 1e-300))
    return max(AGREE, ROUNDOFF_FACTOR * floor)


def independent(sw, nu):
    """Steady state by continuation + polish, and its stability: ``(dae, y or None, stable or None, message)``."""
    fb = continuation_steady(drive_factory(sw, nu), newton_tol=nu.newton_tol)
    dae = SwimmerDAE(sw, nu)
    if not fb.converged:
        return dae, None, None, fb.message
    nr = newton_steady(dae, fb.y, tol=nu.newton_tol)
    y = nr.y if nr.converged else fb.y
    return dae, y, assess(dae, y).stable, fb.message


def _load(path):
    """A saved run's JSON (``.json`` or ``.json.gz``, as kept in ``docs/data/``)."""
    import gzip
    with (gzip.open(path, "rt") if str(path).endswith(".gz") else open(path)) as f:
        return json.load(f)


def _options(args):
    family, alpha, nodes, P, baseline, *rest = args
    opts = dict(rest[0]) if rest and isinstance(rest[0], dict) else {}
    if rest and not isinstance(rest[0], dict):  # the old layout's 6th element: wall_time_max
        opts["wall_time_max"] = rest[0]
    return family, alpha, nodes, P, baseline, opts


def case(args):
    """Run one case and check it: a dict (JSON-able).

    ``args = (family, alpha, nodes, P, baseline[, options])``, ``options`` a dict with
    ``wall_time_max`` (s) and ``extrapolate`` (bool, default False: one level at ``nodes``).
    """
    family, alpha, nodes, P, baseline, opts = _options(args)
    extrapolate = bool(opts.get("extrapolate", False))
    sw = with_P(base_swimmer(family, alpha), P)
    nu = Numerics(nodes=nodes, extrapolate=extrapolate, fallback=not baseline,
                  **({"wall_time_max": opts["wall_time_max"]} if opts.get("wall_time_max") else {}))
    level_nodes = nu.level_nodes(sw)
    with quiet_c_stdout():
        t0 = time.perf_counter()
        with before_fix() if baseline else contextlib.nullcontext():
            res = _solve.run(sw, nu, theory=False)
        wall = time.perf_counter() - t0
        t1 = time.perf_counter()
        inds = [independent(sw, replace(nu, nodes=N, extrapolate=False)) for N in level_nodes]
        wall_ind = time.perf_counter() - t1
    row = dict(family=family, alpha=alpha, nodes=nodes, P=P, chi=float(res.chi), extrapolate=extrapolate,
               level_nodes=level_nodes, status=res.status, path=res.path, message=res.message, steps=res.steps,
               wall=wall, wall_independent=wall_ind,
               independent_found=all(y is not None for _, y, _, _ in inds),
               independent_stable=_all_stable([s for _, _, s, _ in inds]),
               independent_message="; ".join(m for _, _, _, m in inds),
               ida_status=res.fallback.get("ida_status", res.status), check=None, check_diff=None,
               agree_limit=None, level_checks=[], verdict=None)
    steady = res.status == "steady"
    levels = res.levels if res.levels else ({"nodes": nodes, "dr": res.dr},)
    if steady:
        checks = []  # (level nodes, what, diff, limit)
        for k, ((dae, y, _, _), lv) in enumerate(zip(inds, levels)):
            if y is None:
                continue
            lim = _agree_limit(dae, y)
            if k == 0 and res.path != "ida":
                continue  # the fallback's base state: checked against time stepping below
            checks.append((dae.N, "continuation", _rel_diff(lv["dr"], _dr(dae, y)), lim))
        if res.path != "ida":
            what, diff = _fallback_check(sw, nu, res, levels[0]["dr"], row)
            if diff is not None:
                dae0, y0 = inds[0][0], inds[0][1]
                lim = _agree_limit(dae0, y0) if y0 is not None else AGREE
                checks.insert(0, (dae0.N, what, diff, lim))
        row["level_checks"] = [dict(nodes=n, check=w, diff=d, limit=lim) for n, w, d, lim in checks]
        complete = len(checks) == len(level_nodes)
        if checks:
            n, w, d, lim = max(checks, key=lambda c: c[2] / c[3])
            row["check"] = w if len(level_nodes) == 1 else f"{w} (worst level: N = {n})"
            row["check_diff"], row["agree_limit"] = (d, lim) if complete else (None, None)
            if not complete:
                row["check"] += "; not every level checked"
    if not row["independent_found"]:
        row["verdict"] = "FALSE" if steady else "none"
    elif row["independent_stable"] is True:
        if not steady:
            row["verdict"] = "MISS"
        elif row["check_diff"] is None:
            row["verdict"] = "unconfirmed"  # steady and stable, but no independent path reached it
        else:
            row["verdict"] = "ok" if row["check_diff"] <= row["agree_limit"] else "MISMATCH"
    elif row["independent_stable"] is False:
        row["verdict"] = "FALSE" if steady else "ok"
    else:
        row["verdict"] = "unresolved (stability not computed)"
    return row


def _all_stable(flags):
    """Every level stable -> True; any unstable -> False; otherwise None (undecided or not found)."""
    if any(f is False for f in flags):
        return False
    return True if all(f is True for f in flags) else None


def _fallback_check(sw, nu, res, dr_base, row):
    """Cross-check of a base state found by the fallback: a tight IDA run without fallback, or Newton
    from where that run got to. ``(what, relative difference)`` or ``(None, None)``."""
    nu0 = replace(nu, nodes=nu.level_nodes(sw)[0], extrapolate=False, rtol=TIGHT_RTOL, fallback=False)
    with quiet_c_stdout():
        levels, rel = _solve.steady_levels(sw, nu0)
    lv = levels[0]
    row["tight_status"] = lv.status
    if lv.status == "steady":
        return "tight IDA", _rel_diff(dr_base, _dr(lv.dae, lv.y))
    y_last = rel.y if rel is not None else None
    if y_last is not None and np.all(np.isfinite(y_last)):
        # the transient does not settle in the budget even closely followed: Newton from where it
        # got to must reach the same state
        nr = newton_steady(lv.dae, y_last, tol=nu.newton_tol, max_iter=40)
        if nr.converged:
            return (f"Newton from the tight IDA's last state ({lv.status}, "
                    f"{res.fallback.get('ida_distance', math.nan):.2g} away)"), _rel_diff(dr_base, _dr(lv.dae, nr.y))
    return None, None


# --- table ---------------------------------------------------------------------------


def table(rows, limits=None, title="rodsim robustness sweep") -> str:
    out = [f"# {title}", ""]
    if limits:
        out += ["Loss of stability (largest P of the grid = "
                f"{P_TOP_FRACTION:g} x the Hopf point):", "", "| family | alpha | P_top | note |", "|---|---|---|---|"]
        out += [f"| {f} | {a:g} | {p:.3g} | {n} |" for f, a, p, n in limits]
        out.append("")
    fams = sorted({r["family"] for r in rows}, key=list(FAMILIES).index)
    out += ["| family | cases | steady | not_steady | diverged | solver_failed | path ida / fallback | "
            "verdict ok | MISS | MISMATCH | unconfirmed | FALSE | none | wall sum [s] | median | max | "
            "independent wall sum [s] |",
            "|---|" + "---|" * 16]
    for f in fams + ["all"]:
        rs = [r for r in rows if f == "all" or r["family"] == f]
        st = collections.Counter(r["status"] for r in rs)
        vd = collections.Counter(r["verdict"] for r in rs)
        paths = collections.Counter(r["path"] for r in rs if r["status"] == "steady")
        w = [r["wall"] for r in rs]
        out.append(
            f"| {f} | {len(rs)} | {st['steady']} | {st['not_steady']} | {st['diverged']} | {st['solver_failed']} | "
            f"{paths['ida']} / {sum(v for k, v in paths.items() if k != 'ida')} | {vd['ok']} | {vd['MISS']} | "
            f"{vd['MISMATCH']} | {vd['unconfirmed']} | {vd['FALSE']} | {vd['none']} | {sum(w):.1f} | "
            f"{statistics.median(w):.2f} | "
            f"{max(w):.1f} | {sum(r['wall_independent'] for r in rs):.1f} |"
        )
    checked = [r for r in rows if r["check_diff"] is not None]
    if checked:
        worst = max(checked, key=lambda r: r["check_diff"] / r["agree_limit"])
        big = [r for r in checked if r["P"] >= 1e-3]
        out += ["", (f"Cross-checks: {len(checked)}; relative shape difference at most "
                     f"{max(r['check_diff'] for r in big):.2e} for P >= 1e-3 (limit {AGREE:g}), " if big else
                     f"Cross-checks: {len(checked)}; ")
                + f"at most {worst['check_diff'] / worst['agree_limit']:.2g} of the agreement limit overall "
                f"(worst: {worst['family']}, {worst['alpha']:g} deg, {worst['nodes']} nodes, P = {worst['P']:.3g}: "
                f"{worst['check_diff']:.2e} against {worst['agree_limit']:.2e})."]
    fb = [r for r in rows if r["status"] == "steady" and r["path"] != "ida"]
    out += ["", f"Cases that needed the fallback ({len(fb)}):", ""]
    if fb:
        out += ["| family | alpha | nodes | P | path | time stepping | check | diff | wall [s] |", "|---|" + "---|" * 8]
        out += [f"| {r['family']} | {r['alpha']:g} | {r['nodes']} | {r['P']:.3g} | {r['path']} | "
                f"{_short(r['message'])} | {r['check']} | {_g(r['check_diff'])} | {r['wall']:.2f} |" for r in fb]
    bad = [r for r in rows if r["verdict"] not in ("ok",)]
    out += ["", f"Cases not ok ({len(bad)}):", ""]
    if bad:
        out += ["| family | alpha | nodes | P | chi | status | verdict | message | independent |", "|---|" + "---|" * 8]
        out += [f"| {r['family']} | {r['alpha']:g} | {r['nodes']} | {r['P']:.3g} | {r['chi']:.3g} | {r['status']} | "
                f"{r['verdict']} | {r['message'][:140]} | {r['independent_message'][:80]} "
                f"(stable: {r['independent_stable']}) |" for r in bad]
    return "\n".join(out) + "\n"


def _g(v):
    return "" if v is None else f"{v:.2e}"


def _short(msg: str) -> str:
    i = msg.find("(time stepping: ")
    return (msg[i + 16:].split(")")[0] if i >= 0 else msg)[:110]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--nodes", type=int, nargs="+", default=list(NODES))
    p.add_argument("--alphas", type=float, nargs="+", default=list(ALPHAS))
    p.add_argument("--families", nargs="+", default=list(FAMILIES), choices=list(FAMILIES))
    p.add_argument("--P", type=float, nargs="+", help="P values (default: 1e-6 .. just below the loss of stability)")
    p.add_argument("--limit-nodes", type=int, default=101, help="resolution of the stability scan")
    p.add_argument("--limits-from", metavar="FILE", help="take the stability limits from a saved run's JSON")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--baseline", action="store_true",
                   help="the issue-17 changes switched off: atol not capped, old Newton stall rule, no fallback")
    p.add_argument("--extrapolate", action="store_true",
                   help="the default extrapolated run (3 levels from each --nodes) instead of one level")
    p.add_argument("--wall-time-max", type=float, help="numerics.wall_time_max of each run (default: Numerics')")
    p.add_argument("--markdown", metavar="FILE")
    p.add_argument("--json", metavar="FILE")
    p.add_argument("--from-json", metavar="FILE", help="reprint the table of a saved run")
    a = p.parse_args(argv)
    if a.from_json:
        d = _load(a.from_json)
        text = table(d["rows"], d.get("limits"), d.get("title", "rodsim robustness sweep"))
        print(text)
        if a.markdown:
            open(a.markdown, "w").write(text)
        return 0
    import multiprocessing as mp

    t0 = time.perf_counter()
    pool = mp.get_context("spawn").Pool(a.workers) if a.workers > 1 else None
    mapper = pool.map if pool else map
    opts = {"extrapolate": a.extrapolate}
    if a.wall_time_max:
        opts["wall_time_max"] = a.wall_time_max
    try:
        if a.P:
            limits = None
            jobs = [(f, al, n, P, a.baseline, opts) for f in a.families for al in a.alphas for P in a.P
                    for n in a.nodes]
        else:
            if a.limits_from:
                saved = {(f, float(al)): (f, float(al), pt, note)
                         for f, al, pt, note in _load(a.limits_from)["limits"]}
                missing = [(f, al) for f in a.families for al in a.alphas if (f, al) not in saved]
                if missing:
                    p.error(f"--limits-from: no limit for {missing}")
                limits = [saved[(f, al)] for f in a.families for al in a.alphas]
            else:
                limits = sorted(mapper(limit, [(f, al, a.limit_nodes) for f in a.families for al in a.alphas]),
                                key=lambda t: (list(FAMILIES).index(t[0]), t[1]))
            jobs = [(f, al, n, P, a.baseline, opts) for f, al, P_top, _ in limits
                    for P in P_grid(base_swimmer(f, al), P_top) for n in a.nodes]
        rows = list(mapper(case, jobs))
    finally:
        if pool:
            pool.close()
            pool.join()
    title = "rodsim robustness sweep" + (" (baseline: the issue-17 changes switched off)" if a.baseline else "") + (
        " (default extrapolated run, 3 levels)" if a.extrapolate else "")
    text = table(rows, limits, title) + f"\n{len(rows)} cases, {time.perf_counter() - t0:.0f} s wall with {a.workers} workers.\n"
    print(text)
    if a.markdown:
        open(a.markdown, "w").write(text)
    if a.json:
        json.dump({"title": title, "limits": limits, "rows": rows, "argv": sys.argv,
                   "wall_s": time.perf_counter() - t0}, open(a.json, "w"), indent=1)
    return 0 if all(r["verdict"] in ("ok", "none") for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
