"""Past the loss of stability: the attractor of each case at multiples of its critical P (docs/attractor.md).

For each case the loss of stability ``P_c`` is located at the base resolution (the sign change of the
rightmost eigenvalue's real part, bracketed by a torque sweep and bisected), then at each factor of
``P_c`` the steady state is found by Newton (continuation from the sweep), its unstable mode computed and
the attractor followed (rodsim.dynamics.find_attractor). Printed per case and factor: P, Re lambda,
|Im lambda|, the growth measured from the perturbation, the attractor, its period against
2 pi/|Im lambda|, the free end's amplitude, U_mean against the steady U, delta U_mean against the first
order, the cycles and the wall time; with ``--levels`` the refined levels and the tolerance check too
(error estimates: the columns ``err(...)``). The held rotating helix (``--case rotation``) adds the
rotation rate at the preset's stiffness that gives that P (P = mu omega L^4/EI at fixed omega, EI
scaled), the steady holding force and the attractor's mean holding force. ``--fit`` adds the bifurcation type:
the squared amplitude against P - P_c (a supercritical Hopf: linear, through P_c). ``--json FILE`` writes each
attractor's record (its levels with their cycles and values, the error terms).

    python scripts/attractor_study.py --case abf --factors 1.05,1.1,1.2 [--levels] [--intervals-per-turn 24]
    cases: abf (axial, magnetic), abf-free, salmonella (motor), rotation (abf's helix, held, no head)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import rodsim  # noqa: E402
from rodsim.dynamics import find_attractor  # noqa: E402
from rodsim.params import Numerics  # noqa: E402
from rodsim.steady import newton_steady  # noqa: E402
from rodsim.steady import stability as S  # noqa: E402
from rodsim.steady.drive import from_phys, scaled, to_phys  # noqa: E402
from rodsim.steady.fields import steady_fields  # noqa: E402
from rodsim.swimmer import SwimmerDAE  # noqa: E402

CASES = {
    "abf": lambda: rodsim.preset("abf"),
    "abf-free": lambda: rodsim.preset("abf", motion="free"),
    "salmonella": lambda: rodsim.preset("salmonella"),
    "rotation": lambda: rodsim.preset("abf", mode="rotation", translation="held", head_radius=0.0,
                                      rotation_rate=1000.0),
}
#: where to look for the loss of stability (P range of the bracketing sweep)
P_RANGE = {"abf": (2.0, 6.0), "abf-free": (8.0, 20.0), "salmonella": (0.4, 1.6), "rotation": (5e3, 1e5)}


def _at(sw0, P, nu, prev=None):
    """Steady state at ``P`` by Newton (full), from the previous physical state: ``(dae, y, stability, phys)``."""
    sw = scaled(sw0, P / sw0.P)
    d = SwimmerDAE(sw, nu)
    y0 = d.initial_state() if prev is None else from_phys(d, prev)
    nr = newton_steady(d, y0, max_iter=60, reuse=False)
    if not nr.converged:
        raise RuntimeError(f"Newton failed at P = {P:g}: {nr.message}")
    return d, nr.y, S.assess(d, nr.y), to_phys(d, nr.y)


def continued(sw0, P, nu, path=(0.05, 8.0, 10, 8)):
    """The steady state at ``P`` by continuation from far below (``_at``'s result there): ``path = (lo, mid, n1,
    n2)`` takes ``n1`` log-spaced steps from ``lo`` to ``mid``, then ``n2`` from ``mid`` to ``P`` (abf free's by
    default)."""
    lo, mid, n1, n2 = path
    prev = None
    for p in list(np.geomspace(lo, mid, n1)) + list(np.geomspace(mid, P, n2)):
        d, y, st, prev = _at(sw0, p, nu, prev)
    return d, y, st, prev


def critical_P(sw0, nu, lo, hi, bisect=12):
    """``P_c``: the rightmost eigenvalue's real part through zero, by continuation from small P and bisection."""
    prev = None
    for P in np.geomspace(lo / 100, lo, 12):  # continuation up to the bracket's lower end
        _, _, _, prev = _at(sw0, P, nu, prev)
    d, y, st, ph_lo = _at(sw0, lo, nu, prev)
    if st.growth_rate > 0:
        raise RuntimeError(f"already unstable at P = {lo:g}")
    ph = ph_lo
    P = lo
    while P < hi:
        P *= 1.15
        d, y, st, ph = _at(sw0, P, nu, ph)
        if st.growth_rate > 0:
            break
    else:
        raise RuntimeError(f"still stable at P = {hi:g}")
    a, b = P / 1.15, P
    pa = ph_lo
    for _ in range(bisect):
        m = math.sqrt(a * b)
        _, _, st, pm = _at(sw0, m, nu, pa)
        if st.growth_rate > 0:
            b = m
        else:
            a, pa = m, pm
    return math.sqrt(a * b), pa


def case_setup(case: str, alpha_deg=None, intervals_per_turn=None):
    """The case's swimmer (``alpha_deg`` replacing its helix angle), its numerics with the intervals per turn
    resolved, and those numerics at one level (the base level's nodes, no extrapolation)."""
    sw0 = CASES[case]()
    if alpha_deg is not None:
        sw0 = dataclasses.replace(sw0, alpha_deg=alpha_deg)
    nu = Numerics(intervals_per_turn=intervals_per_turn)
    nu = dataclasses.replace(nu, intervals_per_turn=nu.per_turn(sw0))
    return sw0, nu, dataclasses.replace(nu, nodes=nu.nodes_for(sw0), extrapolate=False)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="abf", choices=sorted(CASES))
    ap.add_argument("--factors", default="1.05,1.1,1.2,1.5")
    ap.add_argument("--levels", action="store_true", help="refined levels and the tolerance check (error estimates)")
    ap.add_argument("--intervals-per-turn", type=int, default=None)
    ap.add_argument("--alpha", type=float, default=None)
    ap.add_argument("--wall", type=float, default=1800.0, help="budget per attractor, s")
    ap.add_argument("--fit", action="store_true", help="the squared amplitude against P - P_c")
    ap.add_argument("--json", default=None, help="write every attractor's record (levels, error terms) to this file")
    args = ap.parse_args()
    sw0, nu, nu1 = case_setup(args.case, args.alpha, args.intervals_per_turn)
    t0 = time.perf_counter()
    Pc, ph = critical_P(sw0, nu1, *P_RANGE[args.case])
    held = sw0.mode == "rotation"
    extra = (f"; critical rotation rate at the preset's stiffness {sw0.rotation_rate * Pc / sw0.P:.5g} rad/s"
             if held else "")
    print(f"# {args.case}: {sw0.mode}, {sw0.motion}, alpha = {sw0.alpha_deg:g} deg, base {nu1.nodes} nodes; "
          f"P_c = {Pc:.5g}{extra} ({time.perf_counter() - t0:.1f} s)")
    print("# factor P Re_lambda[1/s] Im_lambda[rad/s] growth_measured attractor period[s] T/T_lin amplitude[m] "
          "amplitude/L U_mean[m/s] U_steady U_mean/U-1 delta_U_mean delta_U_first_order err(dU_mean) cycles wall[s] "
          "err(period) err(amplitude) err(U_mean) tilt_mean[deg] err(tilt) rotation_rate[rad/s] force_steady[N] "
          "force_mean[N] err(force_mean)")
    rows, records = [], []
    for f in [float(x) for x in args.factors.split(",")]:
        P = f * Pc
        d, y, st, ph = _at(sw0, P, nu1, ph)
        lam = complex(st.growth_rate, st.growth_frequency) / d.scales.rate
        t1 = time.perf_counter()
        a = find_attractor(d.swimmer, nu, d, y, lam, deadline=time.perf_counter() + args.wall, levels=args.levels)
        w = time.perf_counter() - t1
        v, e, m = a.values, a.error_estimate or {}, a.mode
        U = d.unpack(y).U * d.scales.speed
        th = rodsim.theory.summary(d.swimmer)
        T_lin = m.get("period_linear")
        row = (f, P, m["growth_rate"], m["frequency"], m.get("growth_measured"), a.kind, v.get("period"),
               (v["period"] / T_lin) if v.get("period") and T_lin else None, v.get("amplitude"),
               v["amplitude"] / d.swimmer.L if v.get("amplitude") else None, v.get("U_mean"), U,
               (v["U_mean"] / U - 1) if v.get("U_mean") and U else None, v.get("delta_U_mean"),
               th.get("delta_U_first_order"), e.get("delta_U_mean"), a.cycles, w, e.get("period"),
               e.get("amplitude"), e.get("U_mean"), v.get("tilt_mean_deg"), e.get("tilt_mean_deg"),
               sw0.rotation_rate * P / sw0.P if held else None,
               steady_fields(d, y)["force_applied"] if held else None, v.get("force_mean"), e.get("force_mean"))
        rows.append(row)
        print(" ".join("nan" if x is None else (f"{x:.6g}" if isinstance(x, float) else str(x)) for x in row),
              flush=True)
        if a.kind != "periodic":
            print(f"#   {a.message}")
        records.append(dict(case=args.case, factor=f, P=P, P_c=Pc, U_steady=U, **a.to_dict()))
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(records, fh, indent=1, default=float)
    if args.fit:
        pts = [(r[1], r[8]) for r in rows if r[8]]
        if len(pts) >= 2:
            P_, A_ = np.array(pts).T
            c = np.polyfit(P_ - Pc, A_**2, 1)
            print(f"# A^2 = {c[0]:.4g} (P - P_c) + {c[1]:.3g}: the line meets A = 0 at P = {Pc - c[1] / c[0]:.5g} "
                  f"(P_c = {Pc:.5g}); A^2/(P - P_c) per point: "
                  + ", ".join(f"{a**2 / (p - Pc):.4g}" for p, a in pts))


if __name__ == "__main__":
    main()
