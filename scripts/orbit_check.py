"""The search's accepted orbit against the fixed point of its return map (docs/attractor.md 2.10).

One level of the attractor search as :func:`rodsim.dynamics.find_attractor` runs it (the Hopf floor on the tail),
then Newton-Krylov on the return map from its last crossing state (:func:`rodsim.dynamics.orbit.periodic_orbit`):
how far the accepted orbit is from the fixed point, against the ``cycles`` error term the search reports.

    PYTHONPATH=. python scripts/orbit_check.py --case abf --P 4.136                        # 24 per turn: 194 nodes
    PYTHONPATH=. python scripts/orbit_check.py --case abf --P 4.136 --intervals-per-turn 6
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from attractor_study import case_setup, continued  # noqa: E402
from attractor_trace import PATH  # noqa: E402
from rodsim.dynamics.attractor import _cycle_change, _level_values, _steady_scale, hopf_multiplier  # noqa: E402
from rodsim.dynamics.mode import start_state, unstable_mode  # noqa: E402
from rodsim.dynamics.orbit import periodic_orbit  # noqa: E402
from rodsim.dynamics.trajectory import START_FRACTION, follow  # noqa: E402

QUANTITIES = ("U_mean", "omega_mean", "amplitude", "period", "force_mean")


def unstable_level(case, P, intervals_per_turn=None, alpha=None):
    """The case's base level at ``P``: its numerics, DAE, steady state (continued in P along ``PATH``) and
    unstable mode."""
    sw0, _, nu1 = case_setup(case, alpha, intervals_per_turn)
    d, y, st, _ = continued(sw0, P, nu1, PATH[case])
    return nu1, d, y, unstable_mode(d, y, complex(st.growth_rate, st.growth_frequency) / d.scales.rate)


def level_search(d, nu1, y, mode, *, wall, rtol, on_cycle=None, accelerate=True):
    """The level's search from the perturbed start as :func:`rodsim.dynamics.find_attractor` runs it (the Hopf
    normal form's multiplier as prior and floor of the tail); ``accelerate=False`` integrates plainly from there."""
    mu = hopf_multiplier(mode.lam.real, mode.period)
    y0 = start_state(d, y, mode, START_FRACTION * _steady_scale(d, y), sign=1.0)
    return follow(d, nu1, y, y0, sigma=mode.lam.real, period=mode.period, deadline=time.perf_counter() + wall,
                  rtol=rtol, on_cycle=on_cycle, multiplier_prior=mu, multiplier_floor=mu, accelerate=accelerate)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="abf", choices=sorted(PATH))
    ap.add_argument("--P", type=float, required=True)
    ap.add_argument("--alpha", type=float, default=None)
    ap.add_argument("--intervals-per-turn", type=int, default=None)
    ap.add_argument("--rtol", type=float, default=1e-6, help="the search's (attractor.ATTRACTOR_RTOL)")
    ap.add_argument("--wall", type=float, default=900.0)
    args = ap.parse_args()
    nu1, d, y, mode = unstable_level(args.case, args.P, args.intervals_per_turn, args.alpha)
    mu = hopf_multiplier(mode.lam.real, mode.period)
    t0 = time.perf_counter()
    la = level_search(d, nu1, y, mode, wall=args.wall, rtol=args.rtol)
    t1 = time.perf_counter()
    print(f"# {args.case}, {d.N} nodes, P = {args.P:g}: search {la.kind} after {len(la.cycles)} cycles, {t1 - t0:.1f} s "
          f"(multiplier {la.multiplier:.5g}, Hopf floor {mu:.5g}, tail {la.tail_factor:.4g}): {la.message}")
    if la.kind != "periodic":
        return
    v0 = _level_values(d, la)
    term = _cycle_change(d, la)
    sh = periodic_orbit(d, nu1, y, la.y_cross, ref=la.ref, plane=la.plane, sigma=mode.lam.real,
                        period=la.last_cycle.period, rtol=la.rtol_used, deadline=time.perf_counter() + args.wall)
    print(f"# Newton-Krylov {time.perf_counter() - t1:.1f} s: {sh.message}; multipliers "
          + ", ".join(f"{complex(z):.6g}" for z in sh.multipliers[:4]))
    if not sh.converged:
        return
    v1 = _level_values(d, sh.level)
    print("# quantity search fixed_point |difference| cycles_term difference/term")
    for k in QUANTITIES:
        if v0.get(k) is None or v1.get(k) is None:
            continue
        diff = abs(v1[k] - v0[k])
        t = term.get(k, float("nan"))
        print(f"{k} {v0[k]:.10g} {v1[k]:.10g} {diff:.3g} {t:.3g} {diff / t if t else float('inf'):.3g}")


if __name__ == "__main__":
    main()
