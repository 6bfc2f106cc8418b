"""``--eta OUT``: how right the progress line's time left was on a finished campaign run (issue 23, item 4).

The run's own records say when each unit finished (``finished_at``) and how long its worker took
(``worker_wall_s``); the time left is a function of those alone (:meth:`rodsim.campaign.progress.Progress.eta`),
so it is replayed here, unit by unit in the order they finished, for two ways of weighing a unit's
work: its nodes (the former rule) and the cost model's run time (:func:`rodsim.preflight.estimate`, the
rule now). Printed: at each finished unit, the elapsed time, the time left said then, the end it
implies and that end over the run's actual computing time (``runs.jsonl``: its last run, started ->
ended). Theory-only cases weigh nothing under both rules. Run the campaign with a fresh ``--out`` first:

    python -m rodsim campaign --out OUT && python scripts/bench.py --eta OUT
"""

from __future__ import annotations

import json
from pathlib import Path

try:
    from .timing import machine_line
except ImportError:  # pragma: no cover
    machine_line = None


def _units(out: Path):
    from rodsim import preflight
    from rodsim.params import Numerics, Swimmer

    units = []
    for kind in ("cases", "branches"):
        for f in (out / kind).glob("*.json"):
            r = json.loads(f.read_text())
            i = r.get("inputs") or {}
            if (kind == "cases" and r.get("branch")) or i.get("theory_only") or r.get("worker_wall_s") is None:
                continue
            n = len(i["P"]) if kind == "branches" else 1
            sw, nu = Swimmer(**i["swimmer"]), Numerics(**i["numerics"])
            units.append((float(r["finished_at"]), float(r["worker_wall_s"]),
                          preflight.estimate(sw, nu).seconds * n, float(nu.nodes_for(sw) * n)))
    return sorted(units)


def eta_mode(a):
    out = Path(a.eta)
    runs = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines() if line.strip()]
    run = runs[-1]
    t0, total = float(run["started"]), float(run["ended"]) - float(run["started"])
    units = _units(out)
    slots = a.eta_slots
    print(f"the time left replayed on {out} ({len(units)} units with simulations, {slots} slots; the run computed "
          f"for {total:.1f} s, {run.get('computed')} cases)")
    for name, col in (("nodes (before)", 3), ("cost model (now)", 2)):
        todo = sum(u[col] for u in units)
        done = s = 0.0
        print(f"  work = {name}:")
        for k, u in enumerate(units):
            done += u[col]
            s += u[1]
            left = s / done * (todo - done) / slots
            t = u[0] - t0
            if k < 3 or k % max(1, len(units) // 8) == 0 or k == len(units) - 1:
                print(f"    after unit {k + 1:>3} at {t:7.1f} s: ~{left:7.1f} s left -> end {t + left:7.1f} s "
                      f"({(t + left) / total:.2f} of the actual {total:.1f} s)")
