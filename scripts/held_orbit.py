"""The held rotating helix's orbit past its Hopf point: the attractor search, then Newton on the return map.

Stage ``approach`` runs the level's search (docs/attractor.md 2.4) for ``--wall`` seconds from the unstable
steady state and saves its last crossing state (with its gauge and section plane) to ``--state``; ``continue``
goes on from such a state (saving to ``--out``); stage
``newton`` loads it and solves ``P(x) = x`` for the Poincare return map by Newton-Krylov
(:func:`rodsim.dynamics.orbit.periodic_orbit`).

    PYTHONPATH=. python scripts/held_orbit.py approach --P 18070 --wall 1100 --state held15.pkl
    PYTHONPATH=. python scripts/held_orbit.py continue --P 18070 --wall 3600 --state held15.pkl --out held15b.pkl
    PYTHONPATH=. python scripts/held_orbit.py newton --P 18070 --rtol 1e-8 --state held15.pkl
"""

from __future__ import annotations

import argparse
import os
import pickle
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from attractor_trace import PATH  # noqa: E402
from orbit_check import level_search, unstable_level  # noqa: E402
from rodsim.dynamics import orbit as _orbit  # noqa: E402
from rodsim.dynamics.attractor import hopf_multiplier  # noqa: E402
from rodsim.dynamics.orbit import periodic_orbit  # noqa: E402
from rodsim.dynamics.shooting import FD_STEP  # noqa: E402
from rodsim.dynamics.trajectory import follow  # noqa: E402


def approach(args, cont=False):
    nu1, d, y, mode = unstable_level(args.case, args.P, args.intervals_per_turn)
    period = mode.period
    st = None
    if cont:
        with open(args.state, "rb") as f:
            st = pickle.load(f)
    print(f"# {args.case}, {nu1.nodes} nodes, P = {args.P:g}: lambda {mode.lam} (DAE units), T {period:.7g}", flush=True)

    def on_cycle(c, g, rec):
        k = len(rec.cycles)
        if k % args.every == 0:
            print(f"cycle {k} amplitude {c.amplitude:.5g} L change {rec.change:.3g} force_mean {c.force_mean:.7g} "
                  f"period {c.period:.7g} t {time.perf_counter() - t0:.0f} s", flush=True)

    t0 = time.perf_counter()
    if st is None:
        la = level_search(d, nu1, y, mode, wall=args.wall, rtol=args.rtol or 1e-8, on_cycle=on_cycle)
    else:  # on from a saved crossing state, in its gauge and on its section
        mu = hopf_multiplier(mode.lam.real, period)
        la = follow(d, nu1, st["y_star"], st["y_cross"], sigma=mode.lam.real, period=st["period"],
                    deadline=time.perf_counter() + args.wall, rtol=args.rtol or st["rtol"], on_cycle=on_cycle,
                    linear_start=False, plane=st["plane"], start_ref=st["ref"], multiplier_prior=mu,
                    multiplier_floor=mu)
    print(f"# {la.kind} after {len(la.cycles)} cycles, {time.perf_counter() - t0:.0f} s: {la.message}", flush=True)
    out = args.out or args.state
    with open(out, "wb") as f:
        pickle.dump(dict(y_cross=la.y_cross, ref=la.ref, plane=la.plane, y_star=la.y_star, P=args.P,
                         rtol=la.rtol_used, period=la.last_cycle.period if la.last_cycle else period,
                         cycles=len(la.cycles) + (st["cycles"] if st else 0), kind=la.kind), f)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage", choices=["approach", "continue", "newton"])
    ap.add_argument("--case", default="rotation", choices=sorted(PATH))
    ap.add_argument("--P", type=float, required=True)
    ap.add_argument("--intervals-per-turn", type=int, default=12)
    ap.add_argument("--wall", type=float, default=900.0)
    ap.add_argument("--rtol", type=float, default=None,
                    help="IDA's tolerance (approach: 1e-8; continue and newton: the state's)")
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--state", required=True)
    ap.add_argument("--out", default=None,
                    help="continue: save the last crossing state here (default --state); newton: the orbit's")
    ap.add_argument("--fd-step", type=float, default=FD_STEP)
    ap.add_argument("--trust", type=float, default=float("inf"), help="newton: a step's size over the amplitude at most")
    ap.add_argument("--newton-max", type=int, default=8)
    ap.add_argument("--samples", type=int, default=None, help="newton: samples per period of a return map (orbit.SAMPLES)")
    args = ap.parse_args()
    if args.samples:
        _orbit.SAMPLES = args.samples
    if args.stage == "approach":
        approach(args)
    elif args.stage == "continue":
        approach(args, cont=True)
    else:
        newton(args)


def newton(args):
    with open(args.state, "rb") as f:
        st = pickle.load(f)
    nu1, d, _, mode = unstable_level(args.case, args.P, args.intervals_per_turn)
    print(f"# {args.case}, {nu1.nodes} nodes, P = {args.P:g}: from a crossing state after {st['cycles']} cycles "
          f"({st['kind']}), rtol {st['rtol']:.2g}", flush=True)
    t0 = time.perf_counter()

    def on_step(it, res, step, m, la):
        c = la.cycles[-1]
        print(f"newton {it} residual {res:.3g} step {step:.3g} krylov {m} amplitude {c.amplitude:.6g} L "
              f"force_mean {c.force_mean:.8g} period {c.period:.8g} U_mean {c.U_mean:.6g} "
              f"t {time.perf_counter() - t0:.0f} s", flush=True)

    sh = periodic_orbit(d, nu1, st["y_star"], st["y_cross"], ref=st["ref"], plane=st["plane"],
                        sigma=mode.lam.real, period=st["period"], rtol=st["rtol"] if args.rtol is None else args.rtol,
                        deadline=time.perf_counter() + args.wall, fd_step=args.fd_step, on_step=on_step,
                        trust=args.trust, newton_max=args.newton_max)
    mu = sh.multipliers
    if sh.converged:
        for k, c in enumerate(sh.level.cycles):
            print(f"plain {k} amplitude {c.amplitude:.7g} L amplitude_s {c.amplitude_s:.7g} force_mean {c.force_mean:.9g} "
                  f"period {c.period:.9g} U_mean {c.U_mean:.8g} after_restart {c.after_restart}")
    print(f"# {sh.message}; {time.perf_counter() - t0:.0f} s; multipliers (largest |mu|) "
          + ", ".join(f"{complex(z):.6g}" for z in mu[:8]), flush=True)
    if args.out:
        with open(args.out, "wb") as f:
            pickle.dump(dict(st, y_cross=sh.x, converged=sh.converged, multipliers=mu, history=sh.history), f)


if __name__ == "__main__":
    main()
