"""The held rotating helix's orbit past its Hopf point: the attractor search, then Newton on the return map.

Stage ``approach`` runs the level's search (docs/attractor.md 2.4) for ``--wall`` seconds from the unstable
steady state and saves its last crossing state (with its gauge and section plane) to ``--state``; ``continue``
goes on from such a state (saving to ``--out``), ``refine`` goes on from it at another resolution
(``--intervals-per-turn``) or drive (``--P``); ``--plain`` integrates without jumps or extrapolations and
``--log`` writes every cycle's means, for ``scripts/irregular_stats.py`` (docs/attractor.md 4.5). Stage
``newton`` loads it and solves ``P(x) = x`` for the Poincare return map by Newton-Krylov
(:func:`rodsim.dynamics.orbit.periodic_orbit`).

    PYTHONPATH=. python scripts/held_orbit.py approach --P 18070 --wall 1100 --state held15.pkl
    PYTHONPATH=. python scripts/held_orbit.py continue --P 18070 --wall 3600 --state held15.pkl --out held15b.pkl
    PYTHONPATH=. python scripts/held_orbit.py continue --P 13252 --wall 2700 --state held11.pkl --out held11c.pkl \
        --plain --log held11c.jsonl                          # 1.1 P_c from the approach, no extrapolations
    PYTHONPATH=. python scripts/held_orbit.py refine --P 18070 --intervals-per-turn 18 --wall 3600 \
        --state held15c.pkl --out held15r.pkl --plain --log held15r.jsonl   # past 170 deg: in the shape's frames
    PYTHONPATH=. python scripts/held_orbit.py refine --P 12047 --wall 360 --state held11c.pkl --out ramp12047.pkl \
        --plain --log ramp12047.jsonl                        # 1.0 P_c; then on down, each from the one before
    PYTHONPATH=. python scripts/held_orbit.py newton --P 18070 --rtol 1e-8 --state held15.pkl
    PYTHONPATH=. python scripts/held_orbit.py steady --P 120 --newton-max 40 --state ramp120.pkl  # a steady state?
"""

from __future__ import annotations

import argparse
import json
import os
import math
import pickle
import time
import types

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from attractor_trace import PATH  # noqa: E402
from orbit_check import level_search, unstable_level  # noqa: E402
from rodsim.dynamics import orbit as _orbit  # noqa: E402
from rodsim.dynamics.attractor import hopf_multiplier, level_start  # noqa: E402
from rodsim.dynamics.frames import Frames, in_rest_gauge  # noqa: E402
from rodsim.dynamics.orbit import periodic_orbit  # noqa: E402
from rodsim.dynamics.shooting import FD_STEP  # noqa: E402
from rodsim.dynamics.trajectory import follow  # noqa: E402
from rodsim.dynamics.transfer import carry_to_level  # noqa: E402
from rodsim.steady.drive import from_phys, scaled, to_phys  # noqa: E402
from rodsim.steady.start import interpolate_state  # noqa: E402
from rodsim.swimmer import SwimmerDAE  # noqa: E402


def approach(args, cont=False):
    st, y0 = None, None
    if cont:
        st = saved_state(args, same_drive=cont is True)
    # continue goes on at the state's own level (refine at --intervals-per-turn)
    per_turn = st.get("intervals_per_turn", 12) if cont is True else args.intervals_per_turn
    if cont == "refine":
        nu1, d, y, mode, y0, ref0, plane0 = refine(args, st)
    else:
        nu1, d, y, mode = unstable_level(args.case, args.P, per_turn)
    period = mode.period
    print(f"# {args.case}, {nu1.nodes} nodes, P = {args.P:g}: lambda {mode.lam} (DAE units), T {period:.7g}", flush=True)

    log = open(args.log, "a") if args.log else None

    def on_cycle(c, g, rec):
        k = len(rec.cycles)
        if log is not None:  # one JSON line per cycle: the statistics of an irregular regime (docs/attractor.md 4.5)
            log.write(json.dumps(dict(cycle=k, t0=c.t0, period=c.period, amplitude=c.amplitude,
                                      amplitude_s=c.amplitude_s, force_mean=c.force_mean, U_mean=c.U_mean,
                                      change=rec.change, radius=c.radius, after_restart=c.after_restart)) + "\n")
            log.flush()
        if k % args.every == 0:
            print(f"cycle {k} amplitude {c.amplitude:.5g} L change {rec.change:.3g} force_mean {c.force_mean:.7g} "
                  f"period {c.period:.7g} t {time.perf_counter() - t0:.0f} s", flush=True)

    t0 = time.perf_counter()
    if st is None:
        la = level_search(d, nu1, y, mode, wall=args.wall, rtol=args.rtol or 1e-8, on_cycle=on_cycle,
                          accelerate=not args.plain)
    else:  # on from a saved crossing state, in its gauge and on its section
        mu = hopf_multiplier(mode.lam.real, period)
        y_star, y_start, ref, plane = ((st["y_star"], st["y_cross"], st["ref"], st["plane"]) if y0 is None
                                       else (y, y0, ref0, plane0))
        la = follow(d, nu1, y_star, y_start, sigma=mode.lam.real, period=st["period"],
                    deadline=time.perf_counter() + args.wall, rtol=args.rtol or st["rtol"], on_cycle=on_cycle,
                    linear_start=False, plane=plane, start_ref=ref, multiplier_prior=mu,
                    multiplier_floor=mu, accelerate=not args.plain)
    if log is not None:
        log.close()
    print(f"# {la.kind} after {len(la.cycles)} cycles, {time.perf_counter() - t0:.0f} s: {la.message}", flush=True)
    out = args.out or args.state
    with open(out, "wb") as f:
        pickle.dump(dict(y_cross=la.y_cross, ref=la.ref, plane=la.plane, y_star=la.y_star, P=args.P,
                         rtol=la.rtol_used, intervals_per_turn=per_turn,
                         period=la.last_cycle.period if la.last_cycle else period,
                         cycles=len(la.cycles) + (st["cycles"] if st else 0), kind=la.kind), f)


def saved_state(args, same_drive=True):
    """The crossing state saved in ``--state``; ``same_drive``: at ``--P`` (only ``refine`` carries it to another)."""
    try:
        with open(args.state, "rb") as f:
            st = pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError) as e:
        raise SystemExit(f"held_orbit: --state {args.state!r} is not a saved crossing state: {e}")
    if same_drive and args.P != st["P"]:
        raise SystemExit(f"held_orbit: --P {args.P:g} is not the state's P = {st['P']:g}: {args.stage} goes on at the "
                         f"state's drive; refine carries it to another")
    return st


def refine(args, st):
    """The saved crossing state ``st`` carried to ``--intervals-per-turn`` (a finer or coarser level) and ``--P`` (another
    drive): that level's steady state plus the saved deviation from its own, each edge its steady length times the
    state's stretch (:func:`rodsim.dynamics.attractor.level_start`), then followed like ``continue``. Below P_c
    this follows the folded regime down in P: it persists (hysteresis) or decays to the steady state. A state the
    rest gauge cannot hold (an edge past ``MAX_EDGE_TURN`` from rest: the folded regime) goes to another resolution
    in the Bishop gauge of its shape (:func:`rodsim.dynamics.transfer.carry_to_level`), after it is carried to the new
    P on its own level (physical units, as above)."""
    nu1, d, y, mode = unstable_level(args.case, args.P, args.intervals_per_turn)
    if args.intervals_per_turn == st.get("intervals_per_turn", 12):
        # one discretisation, another drive: the state in its own frames and on its own section (no rest gauge
        # needed, so also past MAX_EDGE_TURN), through physical units: the unknowns are displacements and twists
        # over eps = P and kinematics in the drive's units (rodsim.steady.drive). Carried as they are, IDA could
        # not start (consistent-rate residual 0.44 at P = 12047 from a state of 13252).
        dc = SwimmerDAE(scaled(d.swimmer, st["P"] / args.P), d.numerics)
        y0 = from_phys(d, to_phys(dc, st["y_cross"]))
        print(f"# {args.case}: {d.N} nodes, from P = {st['P']:g} to P = {args.P:g}", flush=True)
        return nu1, d, y, mode, y0, st["ref"], st["plane"]
    _, dc, y_c, _ = unstable_level(args.case, st["P"], st.get("intervals_per_turn", 12))
    fr = Frames(dc, st["y_star"], st["ref"])
    yc = in_rest_gauge(types.SimpleNamespace(frames=fr, ref=st["ref"]), st["y_cross"])
    if yc is None:
        # past the rest gauge's reach (an edge beyond MAX_EDGE_TURN from rest: the folded regime): the state in the
        # Bishop gauge of its own shape, which every level can build (rodsim.dynamics.transfer)
        yc = st["y_cross"]
        if args.P != st["P"]:  # first to the new drive on the state's own level, through physical units
            _, dc_p, y_c, _ = unstable_level(args.case, args.P, st.get("intervals_per_turn", 12))
            yc, dc = from_phys(dc_p, to_phys(dc, yc)), dc_p
        y0, ref0 = carry_to_level(dc, yc, st["ref"], d, y_c, y)
        print(f"# {args.case}: from {dc.N} nodes at P = {st['P']:g} to {d.N} nodes at P = {args.P:g}, in the "
              f"shape's own frames (edges up to {math.degrees(fr.rest_turn(st['y_cross'])):.0f} deg from rest)",
              flush=True)
        return nu1, d, y, mode, y0, ref0, st["plane"]
    dev = interpolate_state(dc, yc, d) - interpolate_state(dc, st["y_star"], d)
    y0 = level_start(dc, yc, st["y_star"], d, y, dev)
    print(f"# {args.case}: from {dc.N} nodes at P = {st['P']:g} to {d.N} nodes at P = {args.P:g}", flush=True)
    return nu1, d, y, mode, y0, None, st["plane"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage", choices=["approach", "continue", "refine", "newton", "steady"])
    ap.add_argument("--case", default="rotation", choices=sorted(PATH))
    ap.add_argument("--P", type=float, required=True)
    ap.add_argument("--intervals-per-turn", type=int, default=12,
                    help="approach, refine: the level (continue, newton, steady: the state's own)")
    ap.add_argument("--wall", type=float, default=900.0)
    ap.add_argument("--rtol", type=float, default=None,
                    help="IDA's tolerance (approach: 1e-8; continue and newton: the state's)")
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--plain", action="store_true",
                    help="approach, continue, refine: plain integration, no jumps or extrapolations (trajectory.follow(accelerate=False))")
    ap.add_argument("--log", default=None, help="approach, continue: append one JSON line per cycle to this file")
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
    elif args.stage == "refine":
        approach(args, cont="refine")
    elif args.stage == "steady":
        steady(args)
    else:
        newton(args)


def steady(args):
    """Is the saved crossing state near a body-frame steady state?  Damped Newton on ``F(y, 0) = 0`` from it, in the
    Bishop gauge of its shape (the rest gauge's Newton cannot hold a folded state); each step backtracked until the
    max-norm residual falls and no node moves more than 0.02 L. Prints the residual per step and the Jacobian's
    smallest singular values (a singular one: a family of steady states)."""
    from scipy.sparse.linalg import splu

    from rodsim.rod import gauge as _g

    st = saved_state(args)
    _, d, _, _ = unstable_level(args.case, args.P, st.get("intervals_per_turn", 12))
    ref = _g.rebase(d.ref, d.unpack(st["y_cross"]).X)
    y = _g.convert_twist(d, st["y_cross"], st["ref"], ref)
    d.ref, z = ref, np.zeros_like(y)
    for k in range(args.newton_max):
        r = d.residual(y, z)
        J = d.matrix(d.jacobian_data(y, z)[0]).tocsc()
        step = splu(J).solve(-r)
        X, lam = d.unpack(y).X, 1.0
        while lam > 1e-6:
            yt = y + lam * step
            moved = float(np.max(np.linalg.norm(d.unpack(yt).X - X, axis=1)))
            if moved <= 0.02 and np.max(np.abs(d.residual(yt, z))) < (1 - 1e-4 * lam) * np.max(np.abs(r)):
                break
            lam /= 2
        y = yt
        print(f"steady {k} residual {np.max(np.abs(r)):.4e} damping {lam:.3g} moved {moved:.3e} L "
              f"end {np.round(d.unpack(y).X[-1], 4)}", flush=True)
        if np.max(np.abs(r)) < 1e-10:
            break
    sv = np.linalg.svd(J.toarray(), compute_uv=False)
    print(f"# residual {np.max(np.abs(d.residual(y, z))):.4e}; Jacobian singular values: smallest "
          + ", ".join(f"{v:.3g}" for v in sv[-4:]) + f", largest {sv[0]:.3g}", flush=True)


def newton(args):
    st = saved_state(args)
    nu1, d, _, mode = unstable_level(args.case, args.P, st.get("intervals_per_turn", 12))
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
