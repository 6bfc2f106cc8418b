"""The held rotating helix's rightmost eigenvalue in the rest gauge and in frames re-based at the steady state.

The twist drag's rate includes the reference director's spin (rodsim/hydro/rft.py, eq. psi_dot), so the two
agree (to the last edge's ghost-rate extrapolation: 2e-3 of Re lambda at 1.1 P_c); before it they did not (the
former rest-gauge P_c = 12431 is the unit of the arguments; the spin-correct one is 0.969 of it, docs/attractor.md
2.9). Prints both at the given multiples of P_c = 12431:

    PYTHONPATH=. python scripts/frames_eigenvalue.py 0.9 1.0 1.1 1.5
"""
import dataclasses
import math
import sys

import numpy as np

import rodsim
from rodsim.params import Numerics
from rodsim.rod import gauge as G
from rodsim.steady import newton_steady
from rodsim.steady import stability as S
from rodsim.steady.drive import from_phys, scaled, to_phys
from rodsim.swimmer import SwimmerDAE

P_C = 12431.0
sw0 = rodsim.preset("abf", mode="rotation", translation="held", head_radius=0.0, rotation_rate=1000.0)
nu = Numerics(intervals_per_turn=12)
nu = dataclasses.replace(nu, intervals_per_turn=nu.per_turn(sw0), extrapolate=False)
nu = dataclasses.replace(nu, nodes=nu.nodes_for(sw0))
targets = [float(a) for a in sys.argv[1:]]
prev = None
path = list(np.geomspace(50, 5e3, 12)) + list(np.geomspace(5e3, max(targets) * P_C, 30))
for P in sorted(set(path) | {f * P_C for f in targets}):
    d = SwimmerDAE(scaled(sw0, P / sw0.P), nu)
    nr = newton_steady(d, d.initial_state() if prev is None else from_phys(d, prev), max_iter=60, reuse=False)
    assert nr.converged
    prev = to_phys(d, nr.y)
    if any(abs(P - f * P_C) < 1e-6 * P for f in targets):
        st0 = S.assess(d, nr.y)
        st1 = S.assess_rebased(d, nr.y)
        rest, X = d.ref, d.unpack(nr.y).X
        print(f"P/P_c {P / P_C:.3f}: rest gauge Re {st0.growth_rate:.6g} Im {st0.growth_frequency:.8g}; frames re-based at the steady state Re {st1.growth_rate:.6g} Im {st1.growth_frequency:.8g} (turn from rest {math.degrees(G.edge_turn(rest, X)):.1f})", flush=True)
