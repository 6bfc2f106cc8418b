"""Per-call cost of the attractor's hot kernels: the rod's Hessian, the DAE's Jacobian and residual, the contact monitor.

abf at P = 4.09 (1.2 P_c), the steady state at 24 intervals per turn (194 nodes) and a whirling perturbation of
it; each figure the best of 5 repeats of ``--number`` calls. Run it in two checkouts beside each other for a
ratio (a machine's absolute times are its own)::

    PYTHONPATH=. python scripts/bench_kernels.py            # this checkout
    (cd OLD && PYTHONPATH=. python /path/to/scripts/bench_kernels.py)
"""

from __future__ import annotations

import argparse
import os
import sys
import timeit
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from attractor_study import _at, case_setup  # noqa: E402
from rodsim.dynamics.contact import ContactMonitor  # noqa: E402
from rodsim.kernels.residual import unpack  # noqa: E402
from rodsim.kernels.rod import hessian  # noqa: E402


def best(f, number):
    f()
    return min(timeit.repeat(f, number=number, repeat=5)) / number


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals-per-turn", type=int, default=24)
    ap.add_argument("--number", type=int, default=400)
    args = ap.parse_args()
    sw0, nu, nu1 = case_setup("abf", None, args.intervals_per_turn)
    prev = None
    for P in np.geomspace(4.09 / 80, 4.09, 8):
        d, y, st, prev = _at(sw0, P, nu1, prev)
    rng = np.random.default_rng(0)
    y = y + 1e-4 * rng.standard_normal(y.shape)
    yp = 1e-3 * rng.standard_normal(y.shape)
    X, dX, th, _, _ = unpack(np.array(y), np.array(yp), d.pos_idx, d.th_idx, d.ref.x, float(d.eps))

    def jac():
        d._jacobian_memo = None
        return d.jacobian_data(y, yp)

    # the monitor on a whirl of the steady shape: the free end swings by 0.3 L over 64 samples
    s = np.asarray(d.s, float)
    mon = ContactMonitor(s, d.swimmer.filament_radius / d.swimmer.L, d.a)  # as rodsim.dynamics.trajectory
    shapes = [X + 0.3 * np.outer((s / s[-1]) ** 2, [np.cos(2 * np.pi * k / 64), np.sin(2 * np.pi * k / 64), 0.0])
              for k in range(64)]
    it = iter(range(10 ** 9))

    def monitor():
        return mon.check(shapes[next(it) % 64])

    print(f"# abf, {d.N} nodes; seconds per call (best of 5 x {args.number})")
    for name, f in [("hessian", lambda: hessian(dX, th, *d.ref.kernel_args)), ("jacobian_data", jac),
                    ("residual", lambda: d.residual(y, yp)), ("contact monitor (one sample)", monitor)]:
        print(f"{name:30s} {best(f, args.number) * 1e3:9.4f} ms")


if __name__ == "__main__":
    main()
