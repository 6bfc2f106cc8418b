"""The held helix's folded states with error bars from their per-cycle logs (docs/attractor.md 4.5).

Each state is a set of plain runs (``scripts/held_orbit.py --plain --log``) at one drive ``P``: levels of 12, 18
and 24 intervals per turn (98, 146, 194 nodes) at ``rtol`` 1e-9, and one run at ``rtol`` 1e-10 on a level. The logs
are kept in ``docs/data/held/`` (gzipped JSON lines, one per cycle). For each run: the time averages after the
run's transient (``skip`` cycles) of the held force and of the amplitude, with their batch-means standard errors
(:func:`irregular_stats.batch_means`). Then per quantity, as :func:`rodsim.dynamics.attractor._combine` adds them:

* ``levels``: the levels' values (each level's tightest run) extrapolated at order 2 in ``h = 1/K``,
  ``q(h) = q + c h^2``, from the two finest levels (``R``; ``R'`` from the two coarsest), with the estimate
  ``|R - R'|``, when the observed order (solved from the ratio of the levels' differences, non-halving spacings)
  lies within ``ORDER_BAND`` of 2; otherwise the finest level, with the largest difference between levels as its
  estimate (no order to extrapolate at);
* ``tolerance``: ``|q(1e-10) - q(1e-9)|`` on the level that has both;
* ``cycles``: the largest standard error of the runs used, or, where the levels are extrapolated, the extrapolated
  value's (:func:`richardson_se`) if that is larger;
* ``drift``: half the largest change over a run's window (:func:`trend`) that is at least ``DRIFT_T`` of its
  standard errors: a run still drifting has a time average about half that change from where its window ends.

The held force is also given over the unstable steady state's (``-Ft_z`` at zero rates on each level, order 2 in
``h``, extrapolated like the rest; computed here, about 2 s a level). A cycle's ``amplitude`` is the largest
distance of the free end from its steady position within the cycle, so it depends on where the section cuts the
orbit: a crossing that splits a cycle (a near-tangency of the folded free end with the section) gives two shorter
cycles with the two parts' maxima. Cycles shorter than ``SPLIT`` of the median are merged with their neighbour
(the maximum over the two, the periods added) before the amplitude is averaged; the force's period-weighted mean
is the time average over the run and does not depend on the splitting.

    PYTHONPATH=.:scripts python scripts/held_error_bars.py              # every state, the steady forces computed
    PYTHONPATH=.:scripts python scripts/held_error_bars.py --state B15 --no-steady
"""

from __future__ import annotations

import argparse
import math
import os
from dataclasses import dataclass

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

from irregular_stats import ORBIT_SPAN_TOL, batch_means, orbit_means, weighted_mean  # noqa: E402
from irregular_stats import load as _load  # noqa: E402

DATA = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "docs", "data", "held"))
#: the levels' observed order is taken as 2 (and extrapolated at) within this of 2
ORDER_BAND = 1.0
#: a cycle shorter than this fraction of the median period is a split one (merged for the amplitude)
SPLIT = 0.75
BATCHES = 5
#: batches of a run's fitted trend, and the standard errors at which its change counts as a drift (two-sided
#: p = 0.017 for 8 degrees of freedom)
TREND_BATCHES = 10
DRIFT_T = 3.0
#: the levels term's label for an order-2 extrapolation (its value then carries :func:`richardson_se`)
EXTRAPOLATED = "order 2, extrapolated"


@dataclass(frozen=True)
class Run:
    """One plain run: its level (intervals per turn), IDA's tolerance, its log and the transient left out."""

    per_turn: int
    rtol: float
    log: str
    skip: int
    #: crossings per orbit (its time averages over whole-orbit windows); 0: no orbit (every cycle after ``skip``)
    orbit: int = 0
    #: the last cycle used (0: to the log's end): runs compared over one window of cycles
    last: int = 0


#: the states, each at one drive (1.1 and 1.5 x P_c = 12047 at 98 nodes): A, the inverted helix that the 1.1 P_c
#: search reaches (and that persists down to 0.01 P_c), and B, a second folded state found at 1.5 P_c. Each state
#: is carried up or down in P on its own level: carried to another level at 1.5 P_c, A goes to B within ten cycles
#: (docs/attractor.md 4.5). C: the irregular regime that the perturbed steady state reaches at 1.5 P_c
STATES = {
    "A11": (13252, (Run(12, 1e-9, "held11d9", 400, 9), Run(12, 1e-10, "held11d10", 130, 8),
                    Run(18, 1e-9, "r18", 300, 8), Run(24, 1e-9, "r24", 300, 8))),
    "A15": (18070, (Run(12, 1e-9, "fold15", 100), Run(12, 1e-10, "a98t10", 30),
                    Run(18, 1e-9, "a15r18", 100), Run(24, 1e-9, "f15r24", 100))),
    "B11": (13252, (Run(12, 1e-9, "b11", 50), Run(12, 1e-10, "b11t10", 30), Run(18, 1e-9, "b11r18", 50),
                    Run(24, 1e-9, "b11r24", 50))),
    "B15": (18070, (Run(12, 1e-9, "f15back", 100), Run(12, 1e-10, "b98t10", 100),
                    Run(18, 1e-9, "f15r18", 100), Run(24, 1e-9, "b194", 100))),
    # the irregular regime the perturbed steady state reaches at 1.5 P_c (plain, from the search's approach,
    # held15d's end, 2769 cycles after the steady state): the tolerance pair continued from one state over one window
    # (the two decorrelate by ~200 cycles), the finer levels carried there. The approach itself: C15a, one level
    "C15": (18070, (Run(12, 1e-10, "c98t10", 200, last=594), Run(12, 1e-9, "c98t9", 200, last=594),
                    Run(18, 1e-9, "c15r18", 100), Run(24, 1e-9, "c15r24", 100))),
    "C15a": (18070, (Run(12, 1e-9, "held15d", 300),)),
}


def log_path(name):
    return os.path.join(DATA, name + ".jsonl.gz")


def load(name):
    return _load(log_path(name))


def merged(recs):
    """The cycles with each split one (shorter than ``SPLIT`` of the median) merged into its shorter neighbour."""
    med = float(np.median([c["period"] for c in recs]))
    out = [dict(c) for c in recs]
    k = 0
    while k < len(out):
        if out[k]["period"] < SPLIT * med and len(out) > 1:
            j = k - 1 if k == len(out) - 1 or (k > 0 and out[k - 1]["period"] < out[k + 1]["period"]) else k + 1
            a, b = sorted((k, j))
            out[a] = dict(out[a], period=out[a]["period"] + out[b]["period"],
                          amplitude=max(out[a]["amplitude"], out[b]["amplitude"]))
            del out[b]
            k = a
        else:
            k += 1
    return out


def run_values(run):
    """``{quantity: (mean, standard error)}`` of one run after its transient, and its cycle count."""
    recs = [c for c in load(run.log) if c["cycle"] > run.skip and (not run.last or c["cycle"] <= run.last)]
    if run.orbit:
        # whole orbits: a window's mean is the orbit's time average at any phase; a window off the median span holds
        # a crossing more or fewer (split or lost: not one orbit) and is left out (irregular_stats.orbit_means)
        out = {}
        for q, key in (("force", "force_mean"), ("amplitude", "amplitude")):
            om = np.array(orbit_means(recs, run.orbit, key))
            one = om[np.abs(om[:, 0] - np.median(om[:, 0])) < ORBIT_SPAN_TOL]
            out[q] = batch_means(one[:, 1], one[:, 0], BATCHES)
        out["period"] = (float(np.mean(one[:, 0])) * 2 * math.pi / run.orbit, 0.0)
        return out, len(one) * run.orbit
    w, f = np.array([c["period"] for c in recs]), np.array([c["force_mean"] for c in recs])
    mr = merged(recs)
    wa, a = np.array([c["period"] for c in mr]), np.array([c["amplitude"] for c in mr])
    return dict(force=batch_means(f, w, BATCHES), amplitude=batch_means(a, wa, BATCHES),
                period=(float(np.sum(w)) / len(recs), 0.0),
                trend=dict(force=trend(f, w), amplitude=trend(a, wa))), len(recs)


def trend(q, w, batches=TREND_BATCHES):
    """``(change, standard error)`` of ``q`` over a run: the least-squares line through the period-weighted means
    of ``batches`` consecutive batches against their period-weighted mean times (exact for ``q`` linear in time),
    its slope times the span of those times; the error from the line's residuals (``batches - 2`` degrees of
    freedom)."""
    n = len(q) // batches
    if n < 1:
        return 0.0, math.nan
    t = np.cumsum(w) - 0.5 * w
    k = [slice(i * n, (i + 1) * n) for i in range(batches)]
    m = np.array([weighted_mean(q[j], w[j]) for j in k])
    tc = np.array([weighted_mean(t[j], w[j]) for j in k])
    x = tc - tc.mean()
    b = float(np.sum(x * (m - m.mean())) / np.sum(x * x))
    r = m - m.mean() - b * x
    se = math.sqrt(float(np.sum(r * r)) / (batches - 2) / float(np.sum(x * x)))
    span = float(tc[-1] - tc[0])
    return b * span, se * span


def drift_term(trends):
    """Half the largest significant change (``|change| >= DRIFT_T`` standard errors) over the runs: a run still
    drifting has a time average about half its window's change away from where its window ends. 0 if none."""
    return max((0.5 * abs(d) for d, e in trends if math.isfinite(e) and abs(d) >= DRIFT_T * e), default=0.0)


def observed_order(h, q):
    """The order ``p`` with ``(h0^p - h1^p) / (h1^p - h2^p)`` equal to the levels' ratio of differences; NaN when
    the differences change sign or the ratio is out of reach."""
    d0, d1 = q[1] - q[0], q[2] - q[1]
    if d0 * d1 <= 0:
        return math.nan
    rho = d0 / d1

    def f(p):
        return (h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p) - rho

    try:
        return brentq(f, 0.05, 12.0)
    except ValueError:
        return math.nan


def _richardson_c(h):
    """``c`` of the order-2 Richardson value ``R = (1 + c) q[-1] - c q[-2]``: ``h[-1]^2 / (h[-2]^2 - h[-1]^2)``
    (9/7 at 18/24 per turn)."""
    return h[-1] ** 2 / (h[-2] ** 2 - h[-1] ** 2)


def richardson(h, q):
    """Order-2 Richardson value of the last two levels."""
    return q[-1] + (q[-1] - q[-2]) * _richardson_c(h)


def richardson_se(h, se):
    """The standard error of :func:`richardson`'s value from independent levels' standard errors ``se``."""
    c = _richardson_c(h)
    return math.hypot((1 + c) * se[-1], c * se[-2])


def levels_term(h, q):
    """``(value, estimate, observed order, how)`` from the levels ``q`` at spacings ``h`` (coarse to fine)."""
    if len(q) < 3:
        return q[-1], math.nan, math.nan, "too few levels"
    p = observed_order(h, q)
    if math.isfinite(p) and abs(p - 2.0) <= ORDER_BAND:
        R, Rc = richardson(h, q), richardson(h[:2], q[:2])
        return R, abs(R - Rc), p, EXTRAPOLATED
    return q[-1], max(abs(q[2] - q[1]), abs(q[1] - q[0])), p, "finest level, largest difference"


def steady_forces(P, per_turn):
    """The unstable steady state's held force (trace units) on each level: the observable the logs' ``force_mean``
    averages (:class:`rodsim.dynamics.section.Observer`), at the steady state and zero rates."""
    from orbit_check import unstable_level

    from rodsim.dynamics.section import Observer

    out = []
    for K in per_turn:
        _, d, y, _ = unstable_level("rotation", P, K)
        out.append(Observer(d, y).observe(0.0, y, np.zeros_like(y)).force)
    return out


def report(name, steady=True):
    P, runs = STATES[name]
    print(f"## state {name}, P = {P:g}")
    missing = [r.log for r in runs if not os.path.exists(log_path(r.log))]
    if missing:
        print(f"# no log in {DATA} for: {', '.join(missing)} (left out)")
        runs = tuple(r for r in runs if r.log not in missing)
    print("# per turn, nodes, rtol, log, cycles used, held force +- se, amplitude (L) +- se, mean time between "
          "crossings over 2 pi (the rotation period), then (no orbit) the change of force and amplitude over the run "
          "+- se (trend)")
    vals = {}
    for r in runs:
        v, n = run_values(r)
        vals[r] = v
        print(f"{r.per_turn} {8 * r.per_turn + 2} {r.rtol:.0e} {r.log} {n} {v['force'][0]:.8g} +- {v['force'][1]:.2g} "
              f"{v['amplitude'][0]:.7g} +- {v['amplitude'][1]:.2g} {v['period'][0] / (2 * math.pi):.4f}"
              + ("".join(f" {d:+.2g}+-{e:.2g}" for d, e in v["trend"].values()) if "trend" in v else ""))
    per_turn = sorted({r.per_turn for r in runs})
    h = [1.0 / K for K in per_turn]
    on = {K: sorted((r for r in runs if r.per_turn == K), key=lambda r: r.rtol) for K in per_turn}
    # the tolerance term's pair: the tightest and loosest runs of the first level that has two
    pair = next((rs for rs in on.values() if len(rs) > 1), None)
    res = {}
    for q in ("force", "amplitude"):
        # each level's value: its tightest run
        R, e_lv, p, how = levels_term(h, [vals[on[K][0]][q][0] for K in per_turn])
        e_t = abs(vals[pair[0]][q][0] - vals[pair[-1]][q][0]) if pair else math.nan
        e_c = max(v[q][1] for v in vals.values())
        if how == EXTRAPOLATED:
            # the extrapolated value carries its levels' standard errors, amplified (richardson_se)
            e_c = max(e_c, richardson_se(h, [vals[on[K][0]][q][1] for K in per_turn]))
        e_d = drift_term([v["trend"][q] for v in vals.values() if "trend" in v])
        total = e_lv + e_t + e_c + e_d
        res[q] = (R, total)
        bar = f"+- {total:.2g}" if math.isfinite(total) else "(no error bar: a level or the tolerance run missing)"
        print(f"{q}: {R:.8g} {bar} (levels {e_lv:.2g}: {how}, observed order {p:.3g}; tolerance {e_t:.2g}; "
              f"cycles {e_c:.2g}; drift {e_d:.2g})")
    if steady:
        Fs = steady_forces(P, per_turn)
        Rs, e_s, p_s, how = levels_term(h, Fs)
        F, eF = res["force"]
        ratio = F / Rs
        e_ratio = abs(ratio) * (eF / abs(F) + (e_s if math.isfinite(e_s) else 0.0) / abs(Rs))
        print("steady held force per level " + ", ".join(f"{x:.8g}" for x in Fs)
              + f": {Rs:.8g} +- {e_s:.2g} ({how}, order {p_s:.3g})")
        print(f"held force / steady: {ratio:.5g} +- {e_ratio:.2g}")
    return res


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--state", choices=sorted(STATES), action="append", help="one state (repeatable); default all")
    ap.add_argument("--no-steady", action="store_true", help="skip the steady forces (the levels' DAEs)")
    args = ap.parse_args()
    for name in args.state or sorted(STATES):
        report(name, steady=not args.no_steady)


if __name__ == "__main__":
    main()
