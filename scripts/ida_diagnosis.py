"""Why IDA's corrector failed on issue 17's case, and what the tolerance cap changes.

The case: abf, prescribed rotation 1000 rad/s, held, no head, alpha = 45 deg, 101 nodes (P = 52).
Three tables (``--table 1 2 3``, default all):

1. the step history of the run with IDA's atol not capped by the deformation (the code before the
   fix): time in T_relax, step h, BDF order (from cj h), the weighted norms of IDA's Newton
   corrections in the step, the correction an exact Newton iteration would still make from the
   accepted state (same BDF corrector, same weights), max|q| and the largest edge turn;
2. one factor changed at a time from that run: linear solver, Krylov space, BDF order, corrector
   iterations, initial rates, max_step, tolerances, the cap (``--family``: each change over 12 cases
   of the issue's family, 51-201 nodes and 15-75 deg, counting the runs that settle);
3. Newton's convergence constant ``C`` (error after one exact Newton step ``= C e^2`` from the steady
   state perturbed by ``e`` along smooth shape modes; the median over the perturbations ``e`` in the
   quadratic regime, above round-off) and the radius ``1/C`` against the deformation ``max|q*|``,
   for presets and modes at several resolutions.

    python scripts/ida_diagnosis.py [--table 1 2 3] [--family]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import time
from dataclasses import replace

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.sparse.linalg import splu  # noqa: E402

from rodsim import solve as S  # noqa: E402
from rodsim.params import Numerics, preset  # noqa: E402
from rodsim.steady import ida as I  # noqa: E402
from rodsim.steady import make_ida, newton_steady, relaxation_time  # noqa: E402
from rodsim.steady.drive import rigid_state  # noqa: E402
from rodsim.swimmer import SwimmerDAE  # noqa: E402


def issue17(**kw):
    return preset("abf", mode="rotation", translation="held", head_radius=0.0, alpha_deg=45.0,
                  rotation_rate=1000.0, **kw)


class _Recording(SwimmerDAE):
    """Records the states IDA evaluates the residual at (its Newton iterates)."""

    calls: list

    def residual(self, y, yp, out=None, drive=1.0):
        self.calls.append((np.array(y), np.array(yp)))
        return super().residual(y, yp, out, drive)


def step_history(nodes=101, max_steps=40):
    I.ATOL_FRACTION = math.inf
    sw, nu = issue17(), Numerics(nodes=nodes, extrapolate=False)
    dae = _Recording(sw, nu)
    dae.calls = []
    t_relax = relaxation_time(dae)
    t_max = 200 * t_relax
    y, yp = dae.consistent_rates(rigid_state(dae))
    solver, _, rtol = make_ida(dae, nu, t_max)
    atol = nu.atol_value
    solver.init_step(0.0, y, yp)
    dae.calls.clear()
    q_star = float(np.max(np.abs(newton_steady(SwimmerDAE(sw, nu), rigid_state(dae), max_iter=40).y[dae.pos_idx])))
    print(f"Table 1: step history, {nodes} nodes, rtol = atol = {atol:g} (not capped), max|q*| = {q_star:.2g}, "
          f"T_relax = {t_relax:.3g} (scaled)")
    print(f"{'step':>4s} {'t/T_relax':>10s} {'h/T_relax':>10s} {'order':>5s}  {'IDA corrections (wrms)':28s} "
          f"{'exact Newton still':>18s} {'max|q|':>9s} {'edge turn':>9s}")
    t, y_prev = 0.0, y
    for k in range(max_steps):
        with contextlib.redirect_stdout(io.StringIO()):
            out = solver.step(t_max, method="onestep", tstop=t_max)
        if not out.success:
            print(f"{k + 1:4d}  IDA: {out.message}")
            break
        tn = float(np.atleast_1d(out.t)[-1])
        yy, yyp = np.atleast_2d(out.y)[-1].copy(), np.atleast_2d(out.yp)[-1].copy()
        w = 1.0 / (rtol * np.abs(y_prev) + atol)
        w[dae.algebraic_idx] = 0.0
        wrms = lambda v: float(np.sqrt(np.mean((v * w) ** 2)))  # noqa: E731
        ys = [c[0] for c in dae.calls] + [yy]
        dels = [wrms(b - a) for a, b in zip(ys, ys[1:])]
        h = tn - t
        c0, c1 = (dae.calls[-2], dae.calls[-1]) if len(dae.calls) >= 2 else (dae.calls[-1], (yy, yyp))
        i = int(np.argmax(np.abs(c1[0] - c0[0])))
        cj = (c1[1][i] - c0[1][i]) / (c1[0][i] - c0[0][i])
        # BDF order k has cj h = 1 + 1/2 + ... + 1/k for constant steps
        order = int(np.argmin([abs(cj * h - sum(1.0 / j for j in range(1, m + 1))) for m in range(1, 6)])) + 1
        Jy, Jyp = SwimmerDAE.jacobian_data(dae, yy, yyp)
        d = splu(dae.matrix(Jy + cj * Jyp).tocsc()).solve(-SwimmerDAE.residual(dae, yy, yyp))
        turn = math.degrees(I.max_edge_turn(dae, yy))
        print(f"{k + 1:4d} {tn / t_relax:10.3g} {h / t_relax:10.3g} {order:5d}  {' '.join(f'{x:.3g}' for x in dels):28s} "
              f"{wrms(d):18.3g} {np.max(np.abs(yy[dae.pos_idx])):9.3g} {turn:9.1f}")
        dae.calls.clear()
        t, y_prev = tn, yy
    I.ATOL_FRACTION = _CAP


def one_factor(nodes=101, family=False):
    import sksundae

    orig = sksundae.ida.IDA

    def run_with(over=None, numerics=None, cap=math.inf, yp_zero=False, sw=None):
        over = over or {}
        I.ATOL_FRACTION = cap

        class Patched(orig):
            def __init__(self, resfn, **opts):
                for k, v in over.items():
                    if k == "krylov_dim" and opts.get("linsolver") != "gmres":
                        continue
                    opts[k] = v(opts) if callable(v) else v
                super().__init__(resfn, **opts)

        sksundae.ida.IDA = Patched
        saved = SwimmerDAE.consistent_rates
        if yp_zero:
            SwimmerDAE.consistent_rates = lambda self, y, drive=1.0: (y, np.zeros_like(y))
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                t0 = time.perf_counter()
                nu = replace(numerics or Numerics(nodes=nodes), fallback=False, extrapolate=False)
                r = S.run(sw or issue17(), nu, theory=False)
                return r, time.perf_counter() - t0
        finally:
            sksundae.ida.IDA = orig
            SwimmerDAE.consistent_rates = saved
            I.ATOL_FRACTION = _CAP

    rows = [
        ("atol not capped (before the fix)", {}, None, math.inf, False),
        ("  + sparse direct (SuperLU_MT)", {}, Numerics(nodes=nodes, linear_solver="sparse"), math.inf, False),
        ("  + krylov_dim = 30", {"krylov_dim": 30}, None, math.inf, False),
        ("  + max_order = 2", {"max_order": 2}, None, math.inf, False),
        ("  + max_nonlin_iters = 10", {"max_nonlin_iters": 10}, None, math.inf, False),
        ("  + IDA's own yp0 (calc_initcond)", {"calc_initcond": "yp0", "calc_init_dt": 1e-3}, None, math.inf, False),
        ("  + yp0 = 0 (rates not consistent)", {}, None, math.inf, True),
        ("  + max_step = t_max/100", {"max_step": lambda o: o["max_step"] / 10}, None, math.inf, False),
        ("  + max_step = t_max/1000", {"max_step": lambda o: o["max_step"] / 100}, None, math.inf, False),
        ("  + rtol = atol = 3e-5", {}, Numerics(nodes=nodes, rtol=3e-5), math.inf, False),
        ("  + rtol = atol = 1e-5", {}, Numerics(nodes=nodes, rtol=1e-5), math.inf, False),
        ("  + atol = 1e-6", {}, Numerics(nodes=nodes, atol=1e-6), math.inf, False),
        ("atol capped at 0.03 max|q_lin| (the fix)", {}, None, _CAP, False),
        ("atol capped at 1e-4 max|q_lin| (= rtol)", {}, None, 1e-4, False),
    ]
    if not family:
        print(f"Table 2: one factor at a time, {nodes} nodes (no fallback)")
        print(f"{'run':44s} {'status':14s} {'steps':>6s} {'wall [s]':>8s}  message")
        for name, over, nu, cap, ypz in rows:
            r, wall = run_with(over, nu, cap, ypz)
            print(f"{name:44s} {r.status:14s} {r.steps:6d} {wall:8.2f}  {r.message[:70]}")
        return
    # the same factors over the issue's family: 51-201 nodes, 15-75 deg (all stable), 10 s budget each
    grid = [(n, a) for n in (51, 101, 151, 201) for a in (15.0, 45.0, 75.0)]
    print(f"Table 2b: one factor at a time over issue 17's family ({len(grid)} cases: nodes 51-201, "
          "alpha 15/45/75 deg; all have a stable steady state), wall_time_max = 10 s, no fallback")
    print(f"{'run':44s} {'steady':>6s} {'other':>6s} {'steps (sum)':>11s}")
    for name, over, nu, cap, ypz in rows:
        ok, steps = 0, 0
        for n, a in grid:
            base = nu or Numerics()
            r, _ = run_with(over, replace(base, nodes=n, wall_time_max=10.0), cap, ypz,
                            sw=replace(issue17(), alpha_deg=a))
            ok += r.status == "steady"
            steps += r.steps
        print(f"{name:44s} {ok:6d} {len(grid) - ok:6d} {steps:11d}")


def newton_radius():
    import dataclasses

    cases = [
        ("issue 17 (rotation held, a = 0)", issue17()),
        ("  same at 100 rad/s", dataclasses.replace(issue17(), rotation_rate=100.0)),
        ("abf magnetic (preset)", preset("abf")),
        ("abf magnetic, P = 1", preset("abf", torque=4.3e-17 * 28.5)),
        ("salmonella motor (preset)", preset("salmonella")),
        ("salmonella rotation held", preset("salmonella", mode="rotation", translation="held", rotation_rate=1000.0)),
    ]
    print("Table 3: Newton's convergence radius 1/C (error after one step = C e^2), scaled unknowns")
    print(f"{'case':34s} {'P':>8s} {'N':>4s} {'C':>9s} {'1/C':>9s} {'max|q*|':>9s} {'(1/C)/max|q*|':>14s} "
          f"{'0.33 atol(default)/(1/C)':>24s}")
    for name, sw in cases:
        for n in (51, 201, 401):
            nu = Numerics(nodes=n, extrapolate=False)
            dae = SwimmerDAE(sw, nu)
            ys = newton_steady(dae, rigid_state(dae), max_iter=40).y
            ys = newton_steady(dae, ys, max_iter=40).y
            z = np.zeros(dae.n)
            rng = np.random.default_rng(1)
            s = np.linspace(0.0, 1.0, dae.N - 2)
            pert = np.zeros(dae.n)
            for c in range(3):
                pert[dae.pos_idx[:, c]] = sum(rng.standard_normal() * np.sin((k + 0.5) * math.pi * s) for k in range(3))
            pert /= np.max(np.abs(pert))
            # C from perturbations in the quadratic regime: C e < 0.3, and the error after the step far
            # above Newton's round-off floor (~5 eps_mach/P, measured)
            floor = 5.0 * np.finfo(float).eps / dae.eps
            Cs = []
            for e in np.geomspace(1e-11, 1e-4, 29):
                y0 = ys + e * pert
                Jy, _ = dae.jacobian_data(y0, z)
                y1 = y0 + splu(dae.matrix(Jy).tocsc()).solve(-dae.residual(y0, z))
                e1 = np.max(np.abs(y1 - ys)[:-2])
                if e1 > 1e3 * floor and e1 < 0.3 * e:
                    Cs.append(e1 / e**2)
            C = float(np.median(Cs)) if Cs else math.nan
            q = float(np.max(np.abs(ys[dae.pos_idx])))
            print(f"{name:34s} {sw.P:8.3g} {n:4d} {C:9.3g} {1 / C:9.3g} {q:9.3g} {1 / C / q:14.3g} "
                  f"{0.33 * nu.atol_value * C:24.3g}")


_CAP = I.ATOL_FRACTION


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--table", type=int, nargs="+", default=[1, 2, 3], choices=[1, 2, 3])
    p.add_argument("--family", action="store_true", help="table 2 over the issue's family (about 10 min)")
    a = p.parse_args(argv)
    for k in a.table:
        if k == 2:
            one_factor(family=a.family)
        else:
            {1: step_history, 3: newton_radius}[k]()
        print()


if __name__ == "__main__":
    main()
