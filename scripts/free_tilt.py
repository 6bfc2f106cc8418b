"""abf in free motion past its loss of stability: one base-level attractor search, each cycle's tilt.

The steady state is continued in P from far below to ``P``, then followed from its unstable mode at one level
(``--intervals-per-turn``, default 24: the default resolution's base level); every cycle prints its period,
free-end amplitude, mean and largest instantaneous tilt (the angle of the lab torque direction from the body's
axis: the orientation chart's concern, docs/attractor.md 2.8.1), U_mean and the cycle-to-cycle change, and the
end the last sample's tilt. Used for abf free at 1.5 P_c, where the swimmer turns over (3.3):

    PYTHONPATH=. python scripts/free_tilt.py --P 18.81 --intervals-per-turn 12 --wall 1500   # 98 nodes
    PYTHONPATH=. python scripts/free_tilt.py --P 18.151 --wall 2400                           # 194 nodes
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
from rodsim.dynamics import section as _section  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--P", type=float, required=True)
    ap.add_argument("--intervals-per-turn", type=int, default=None)
    ap.add_argument("--wall", type=float, default=1500.0, help="budget of the attractor, s")
    args = ap.parse_args()
    sw0, nu, nu1 = case_setup("abf-free", None, args.intervals_per_turn)
    d, y, st, _ = continued(sw0, args.P, nu1)
    lam = complex(st.growth_rate, st.growth_frequency) / d.scales.rate
    print(f"# abf free, {nu1.nodes} nodes, P = {args.P:g}: Re lambda {st.growth_rate:.5g} 1/s, Im lambda "
          f"{st.growth_frequency:.5g} rad/s", flush=True)
    seen = {"max": 0.0, "last": None}
    observe = _section.Observer.observe

    def traced(self, t, yy, yp):  # every sample's tilt (the cycle records only its mean)
        o = observe(self, t, yy, yp)
        seen["max"] = max(seen["max"], o.tilt)
        seen["last"] = (t, o.tilt, float(np.max(o.deviation)))
        return o

    _section.Observer.observe = traced
    t0 = time.perf_counter()

    def on_cycle(c, g, rec):
        print(f"cycle {len(rec.cycles)} t0 {c.t0:.5g} T {c.period:.5g} amplitude {c.amplitude:.4f} L tilt_mean "
              f"{math.degrees(c.tilt_mean):.2f} tilt_max {math.degrees(seen['max']):.2f} U_mean {c.U_mean:.5g} "
              f"change {rec.change:.3g} wall {time.perf_counter() - t0:.0f}", flush=True)
        seen["max"] = 0.0

    a = find_attractor(d.swimmer, nu, d, y, lam, deadline=time.perf_counter() + args.wall, levels=False,
                       on_cycle=on_cycle)
    t, tilt, dev = seen["last"]
    print(f"# last sample: t = {t:.6g}, tilt {math.degrees(tilt):.2f} deg, largest deviation {dev:.4g} L")
    print(f"# {a.kind} ({time.perf_counter() - t0:.0f} s): {a.message}")


if __name__ == "__main__":
    main()
