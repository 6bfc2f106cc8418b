"""abf in free motion past its loss of stability: every section crossing of one long base-level run, dumped.

The base level (one resolution, no refined levels) follows the attractor from the unstable steady state at
``P`` with the default accelerations, and every cycle's observables (period, U_mean, omega_mean, tilt_mean,
amplitude, the section coordinate) and its closing crossing state are written to ``--out`` (npz, rewritten
after every cycle, so an interrupted run keeps what it had). Analysed offline by
``scripts/free_torus.py`` (docs/attractor.md 4.1).

    PYTHONPATH=. timeout 3000 nice -n 10 python scripts/free_crossings.py --P 14.52 --wall 2700 --out FILE.npz

``--plain-from FILE.npz --rtol R --max-cycles N`` integrates plainly from that dump's last crossing instead
(no jumps, no extrapolation, no acceptance): the crossings' own scatter and lines at a given tolerance.
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from attractor_study import case_setup, continued  # noqa: E402
from rodsim.dynamics import find_attractor  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--P", type=float, default=14.52, help="P (1.2 x the Richardson P_c 12.1 by default)")
    ap.add_argument("--wall", type=float, default=2700.0, help="budget of the attractor, s")
    ap.add_argument("--max-cycles", type=int, default=4000)
    ap.add_argument("--out", required=True)
    ap.add_argument("--plain-from", default=None,
                    help="an earlier dump: integrate plainly (no jumps, no extrapolation, no acceptance) from its "
                         "last crossing for --max-cycles cycles at --rtol")
    ap.add_argument("--rtol", type=float, default=None)
    args = ap.parse_args()
    sw0, nu, nu1 = case_setup("abf-free")
    d, y, st, _ = continued(sw0, args.P, nu1)
    lam = complex(st.growth_rate, st.growth_frequency) / d.scales.rate
    print(f"# abf free, {nu1.nodes} nodes, P = {args.P:g}: Re lambda {st.growth_rate:.6g} 1/s, Im lambda "
          f"{st.growth_frequency:.6g} rad/s", flush=True)
    keys = ("t0", "period", "U_mean", "w_mean", "tilt_mean", "amplitude", "amplitude_s", "radius", "after_restart",
            "change", "multiplier", "extrapolations", "jumps", "rtol", "wall")
    rows, ys = [], []
    t_start = time.perf_counter()

    def on_cycle(c, g, rec):
        rows.append((c.t0, c.period, c.U_mean, c.w_mean, c.tilt_mean, c.amplitude, c.amplitude_s, c.radius,
                     float(c.after_restart), rec.change, rec.multiplier, rec.extrapolations, rec.jumps,
                     rec.rtol_used if math.isfinite(rec.rtol_used) else math.nan, time.perf_counter() - t_start))
        ys.append(np.array(c.y_cross))
        k = len(rows)
        if k <= 10 or k % 10 == 0:
            print(f"cycle {k} amp {c.amplitude:.5g} tilt {math.degrees(c.tilt_mean):.4f} U {c.U_mean:.6g} "
                  f"T {c.period:.6g} change {rec.change:.3g} x {rec.extrapolations} slow {rec.slow_steps} j {rec.jumps} "
                  f"wall {time.perf_counter() - t_start:.0f}", flush=True)
        tmp = args.out + ".tmp.npz"
        np.savez(tmp, rows=np.array(rows), keys=np.array(keys), y_cross=np.array(ys), y_star=np.array(y),
                 pos_idx=d.pos_idx, th_idx=d.th_idx, P=args.P, lam=np.array([lam.real, lam.imag]),
                 speed=d.scales.speed, rate=d.scales.rate, length=d.scales.length)
        os.replace(tmp, args.out)

    if args.plain_from:
        from rodsim.dynamics import trajectory as tr
        from rodsim.dynamics.attractor import ATTRACTOR_RTOL

        z = np.load(args.plain_from)
        tr._after_cycle = lambda *a, **k: None  # plain integration: every cycle goes on
        la = tr.follow(d, nu1, y, z["y_cross"][-1], sigma=lam.real, period=float(z["rows"][-1, 1]),
                       deadline=time.perf_counter() + args.wall, rtol=args.rtol or ATTRACTOR_RTOL, linear_start=False,
                       max_cycles=args.max_cycles, keep_last=False, on_cycle=on_cycle)
        print(f"# plain from {args.plain_from} at rtol {args.rtol}: {la.message}")
        return
    a = find_attractor(d.swimmer, nu, d, y, lam, deadline=time.perf_counter() + args.wall, levels=False,
                       on_cycle=on_cycle)
    print(f"# {a.kind} ({time.perf_counter() - t_start:.1f} s): {a.message}")


if __name__ == "__main__":
    main()
