"""Where a stiffness branch's continuation ends: the real eigenvalue nearest 0 along the branch (a fold).

Follows the steady branch of campaign `instability`'s Salmonella free-motion case at 15 deg (12 intervals per
turn, base level) by continuation in P, in short steps near the end, and prints at each P the swimming speed,
the rightmost eigenvalue (what the stability check decides on) and the real eigenvalue nearest 0 (dense QZ of
the pencil), until continuation no longer reaches the next P (docs/attractor.md 4.3):

    PYTHONPATH=. python scripts/fold_eigenvalues.py [alpha_deg]

A fold (saddle-node) shows as that real eigenvalue running to 0 with lambda^2 about linear in P; the last
column is the P where the line through the last two values of lambda^2 reaches 0.
"""
import dataclasses
import sys

import numpy as np

import rodsim
from rodsim import solve
from rodsim.continuation import follow_stiffness
from rodsim.params import Numerics
from rodsim.status import PATH_CONTINUATION
from rodsim.steady.stability import growth_rate

alpha = float(sys.argv[1]) if len(sys.argv) > 1 else 15.0
sw = rodsim.preset("salmonella", alpha_deg=alpha, motion="free")
nu = Numerics(intervals_per_turn=12, levels=2, wall_time_max=120.0, attractor="off")
br = follow_stiffness(sw, nu, [0.01, 0.1], cross_check=False)
nu0 = dataclasses.replace(nu, extrapolate=False)
P, prev = 0.1, None
print(f"{'P':>9} {'U [m/s]':>12} {'rightmost [1/s]':>22} {'real nearest 0 [1/s]':>21} {'fold at (lambda^2 line)':>24}")
while P < 200.0:
    P *= 1.1 if P < 20 else (1.01 if P < 25.8 else 1.001)
    r = br.probe(P, nu0)
    if r.path != PATH_CONTINUATION:
        print(f"{P:9.6g} continuation does not reach it ({r.path}: {r.status}, U = {r.U:.6g} m/s: {r.message[:90]})")
        break
    if P < 24.0 or P not in br._states:  # below the end, or a level not converged (no state kept)
        continue
    lv, _ = solve.steady_levels(sw.with_P(P), nu0, start=br._states[P])
    dae, y = lv[0].dae, lv[0].y
    lam = np.asarray(growth_rate(dae, y, dense_max=10**6, all_eigenvalues=True))
    lam = lam[np.isfinite(lam)] / dae.scales.time
    right = lam[np.argmax(lam.real)]
    real = lam[np.abs(lam.imag) <= 1e-9 * np.abs(lam).max()].real
    near = real[np.argmin(np.abs(real))]
    fold = ""
    if prev is not None and prev[1] ** 2 != near ** 2:
        fold = f"{P + near ** 2 * (P - prev[0]) / (prev[1] ** 2 - near ** 2):.5g}"
    print(f"{P:9.6g} {r.U:12.6g} {right.real:10.4g}{right.imag:+11.4g}j {near:21.5g} {fold:>24}")
    prev = (P, near)
