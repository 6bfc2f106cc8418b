"""Where the steady state loses stability (the whirling limit), axial against free motion.

For the abf preset (alpha = 45 deg) the torque is raised (``rodsim.continuation.sweep_torque``,
Newton from the previous steady state) at one resolution, the sign change of the rightmost
eigenvalue's real part is bracketed and then bisected (geometrically in P) to ``--bisect``
steps. Printed per motion and resolution: P_hopf, the crossing eigenvalue's frequency over the
rotation rate, and, in free motion, the share of the orientation unknowns in its eigenvector
(the wobble pair carries ~0.3; a pure shape mode ~0.03).

    python scripts/free_whirling.py [--intervals-per-turn 12 24 48] [--bisect 10]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.sparse.linalg import splu  # noqa: E402

import rodsim  # noqa: E402
from rodsim.continuation import sweep_torque  # noqa: E402
from rodsim.params import Numerics  # noqa: E402
from rodsim.steady import newton_steady  # noqa: E402
from rodsim.steady import stability as S  # noqa: E402
from rodsim.swimmer import SwimmerDAE  # noqa: E402


def _at(sw0, P, nu, y_prev=None, d_prev=None):
    sw = dataclasses.replace(sw0, torque=sw0.torque * P / sw0.P)
    d = SwimmerDAE(sw, nu)
    if y_prev is None:
        y0 = d.initial_state()
    else:
        st = d_prev.unpack(y_prev)
        y0 = d.pack_state(d.ref.x + st.dX, st.th, y_prev[d_prev.kin_idx] * d_prev.kin_units / d.kin_units)
    # full Newton: with chord steps (the default reuse) the step from the state at P = 2.51 to 3.17
    # raised the residual 0.2 -> 5e6 -> 1e21 and diverged; full Newton converges in 6
    nr = newton_steady(d, y0, max_iter=40, reuse=False)
    if not nr.converged:
        raise RuntimeError(f"Newton failed at P = {P:g}: {nr.message}")
    st = S.assess(d, nr.y)
    return d, nr.y, st


def _share(d, y, lam_nd):
    A, B = S.pencil(d, y)
    lu = splu((A + lam_nd * B).astype(complex).tocsc(), permc_spec="NATURAL")
    v = np.random.default_rng(0).standard_normal(d.n) + 0j
    for _ in range(3):
        v = lu.solve(B.astype(complex) @ v)
        v /= np.linalg.norm(v)
    return float(np.linalg.norm(v[d.ie]) / np.linalg.norm(v)) if d.ie is not None else math.nan


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--intervals-per-turn", type=int, nargs="+", default=[12, 24, 48])
    ap.add_argument("--bisect", type=int, default=10)
    a = ap.parse_args()
    print("abf, alpha = 45 deg: P_hopf (rightmost real part crosses 0), one resolution each (no extrapolation)")
    print(f"{'motion':6s} {'N':>5s} {'P_hopf':>9s} {'Im/omega':>9s} {'orient. share':>13s}  bracket growth rates [1/s]")
    for motion in ("axial", "free"):
        sw0 = rodsim.preset("abf", motion=motion)
        for ipt in a.intervals_per_turn:
            nu = Numerics(intervals_per_turn=ipt, extrapolate=False)
            sweep = sweep_torque(sw0, nu, P_values=list(np.geomspace(1.0, 40.0, 9)), ida_fallback=False,
                                 stop_at_unstable=True)
            pts = [p for p in sweep.points if p.verdict in ("stable", "unstable")]
            lo = max((p.P for p in pts if p.verdict == "stable"), default=None)
            hi = min((p.P for p in pts if p.verdict == "unstable"), default=None)
            if lo is None or hi is None:
                print(f"{motion:6s} {'?':>5s} no bracket in P = 1..40 ({sweep.message})")
                continue
            d, y, st = _at(sw0, lo, nu)
            g_lo, g_hi = st.growth_rate, None
            for _ in range(a.bisect):
                mid = math.sqrt(lo * hi)
                dm, ym, sm = _at(sw0, mid, nu, y, d)
                if sm.verdict == "unstable":
                    hi, g_hi = mid, sm.growth_rate
                else:
                    lo, g_lo, d, y = mid, sm.growth_rate, dm, ym
            d, y, st = _at(sw0, lo, nu, y, d)
            lam_nd = complex(st.growth_rate, st.growth_frequency) / d.scales.rate
            share = _share(d, y, lam_nd)
            w = d.rotation_rate(y) * d.scales.rate
            print(f"{motion:6s} {d.N:5d} {math.sqrt(lo * hi):9.4f} {st.growth_frequency / w:9.5f} {share:13.3f}  "
                  f"[{g_lo:.3g}, {g_hi if g_hi is not None else float('nan'):.3g}]", flush=True)


if __name__ == "__main__":
    main()
