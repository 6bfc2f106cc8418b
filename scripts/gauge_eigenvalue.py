"""A steady state's rightmost eigenvalue in the rest gauge and in frames re-based at that state (any case).

Re-based at the steady state, the reference director's spin ``psi_dot`` (rodsim/hydro/rft.py, eq. psi_dot) vanishes
to first order, so that eigenvalue is the one of the DAE with the spin whatever the code does with it; in the rest
gauge it is the code's own. With the spin in the twist drag the two agree (to the last edge's ghost-rate
extrapolation); without it they differ where the steady edges are turned far from rest (docs/attractor.md 2.9,
4.3: abf free at 75 deg, whose steady edges turn 142-146 deg near P_c). The steady state is continued in P from
far below in ``--steps`` geometric steps (and through every target), at one level (the base level's nodes):

    PYTHONPATH=. python scripts/gauge_eigenvalue.py --case abf-free --alpha 75 --P 28.3 29.3
    PYTHONPATH=. python scripts/gauge_eigenvalue.py --case rotation --steps 200 --P 11900 12047 18070 24094 28000

The second is the held rotating helix's window of instability (docs/attractor.md 4.5).
"""

from __future__ import annotations

import argparse
import math
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from attractor_study import _at, case_setup  # noqa: E402
from rodsim.rod import gauge as G  # noqa: E402
from rodsim.steady import stability as S  # noqa: E402

#: where the continuation starts, per case (P = M L/EI, or mu omega L^4/EI for the held helix)
START = {"abf": 0.01, "abf-free": 0.01, "salmonella": 0.01, "rotation": 50.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="abf-free", choices=sorted(START))
    ap.add_argument("--alpha", type=float, default=None)
    ap.add_argument("--intervals-per-turn", type=int, default=12)
    ap.add_argument("--P", type=float, nargs="+", required=True)
    ap.add_argument("--steps", type=int, default=40, help="continuation steps from the start to the largest P")
    args = ap.parse_args()
    sw0, nu, nu1 = case_setup(args.case, args.alpha, args.intervals_per_turn)
    targets = sorted(args.P)
    path = sorted(set(np.geomspace(START[args.case], targets[-1], args.steps)) | set(targets))
    prev = None
    for P in path:
        d, y, st0, prev = _at(sw0, P, nu1, prev)
        if P not in targets:
            continue
        st1 = S.assess_rebased(d, y)
        X = d.unpack(y).X
        print(f"P {P:g} ({nu1.nodes} nodes): rest gauge Re {st0.growth_rate:.6g} Im {st0.growth_frequency:.8g}; "
              f"re-based at the steady state Re {st1.growth_rate:.6g} Im {st1.growth_frequency:.8g} "
              f"(edges turned up to {math.degrees(G.edge_turn(d.ref, X)):.1f} deg from rest)", flush=True)


if __name__ == "__main__":
    main()
