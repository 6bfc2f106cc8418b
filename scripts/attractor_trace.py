"""One attractor search traced cycle by cycle (docs/attractor.md 2.4, 2.5): amplitude, growth against Re lambda,
cycle-to-cycle change, jumps, IDA's tolerance.

The steady state is continued in P from far below (no location of P_c: give P), then followed from its unstable
mode at one level. Used for the held rotating helix at 1.5 P_c and abf axial at 15 deg, 1.1 P_c:

    PYTHONPATH=. python scripts/attractor_trace.py --case rotation --P 18646.5 --wall 90          # 12 intervals per turn
    PYTHONPATH=. python scripts/attractor_trace.py --case abf --alpha 15 --P 10.48 --wall 150
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from attractor_study import case_setup, continued  # noqa: E402
from rodsim.dynamics import find_attractor  # noqa: E402
from rodsim.dynamics import trajectory as _trajectory  # noqa: E402
from rodsim.dynamics.contact import gap  # noqa: E402
from rodsim.steady.ida import max_edge_turn  # noqa: E402

#: the continuation's path (P from far below up to the bracket; then fine steps to the target)
PATH = {"rotation": (50.0, 5e3, 12, 24), "abf": (0.05, 5.0, 10, 12), "salmonella": (0.01, 0.5, 10, 12),
        "abf-free": (0.05, 8.0, 10, 8)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="rotation", choices=sorted(PATH))
    ap.add_argument("--P", type=float, required=True)
    ap.add_argument("--alpha", type=float, default=None)
    ap.add_argument("--intervals-per-turn", type=int, default=12)
    ap.add_argument("--wall", type=float, default=90.0, help="budget of the attractor, s")
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--every", type=int, default=20, help="print the first 16 cycles, then every this many")
    ap.add_argument("--far-edge-turn", type=float, default=None,
                    help="override trajectory.FAR_EDGE_TURN (the far jumps' edge-turn limit, of MAX_EDGE_TURN)")
    ap.add_argument("--shape", action="store_true", help="also print the largest edge turn and the self-gap")
    args = ap.parse_args()
    if args.far_edge_turn is not None:
        _trajectory.FAR_EDGE_TURN = args.far_edge_turn
    sw0, nu, nu1 = case_setup(args.case, args.alpha, args.intervals_per_turn)
    d, y, st, _ = continued(sw0, args.P, nu1, PATH[args.case])
    lam = complex(st.growth_rate, st.growth_frequency) / d.scales.rate
    print(f"# {args.case}, {nu1.nodes} nodes, P = {args.P:g}: Re lambda {st.growth_rate:.6g} 1/s, "
          f"Re lambda T = {2 * math.pi * lam.real / abs(lam.imag):.3g}", flush=True)

    def on_cycle(c, g, rec):
        k = len(rec.cycles)
        if k <= 16 or k % args.every == 0:
            print(f"cycle {k} amplitude {c.amplitude:.4g} L growth/Re_lambda "
                  f"{g / lam.real if math.isfinite(g) else g:.4g} change {rec.change:.3g} jumps {rec.jumps} "
                  f"rtol {rec.rtol_used:.2g} tightenings {rec.tightenings} refused {rec.refusals} "
                  f"far jumps {rec.far_jumps} extrapolations {rec.extrapolations} force_mean {c.force_mean:.7g} "
                  f"period {c.period:.7g}" + (_shape(rec) if args.shape else ""), flush=True)

    def _shape(rec):
        dae, y = rec.dae, rec.y_cross
        X = dae.points(dae.unpack(y).X)
        g = gap(X, dae.s, dae.swimmer.filament_radius / dae.scales.length, dae.a)
        fr = rec.frames
        return (f" edge_turn {math.degrees(max_edge_turn(dae, y)):.1f} deg (from rest "
                f"{math.degrees(fr.rest_turn(y)):.1f}, at re-bases up to {math.degrees(fr.rest_turn_max):.1f}) rebases "
                f"{fr.rebases} anchor_rebases {fr.anchor_rebases} self_gap/r "
                f"{g.self_gap / (dae.swimmer.filament_radius / dae.scales.length):.3g} end {X[-1].round(3).tolist()}")

    t = time.perf_counter()
    a = find_attractor(d.swimmer, nu, d, y, lam, deadline=time.perf_counter() + args.wall, levels=False,
                       rtol=args.rtol, on_cycle=on_cycle)
    m = a.mode
    print(f"# {a.kind} ({time.perf_counter() - t:.1f} s, {time.process_time():.1f} s CPU of the process, load "
          f"{open('/proc/loadavg').read().split()[0]}): {a.message}")
    print(f"# growth measured {m.get('growth_measured')} 1/s over {m.get('growth_cycles')} cycles "
          f"(Re lambda {m['growth_rate']:.6g})")


if __name__ == "__main__":
    main()
