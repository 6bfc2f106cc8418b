"""Print the convergence tables of docs/convergence.md (items 1, 3, 5 of issue 5).

    python scripts/convergence_tables.py          # ~30 s on 2 cores

Steady states by Newton from the rigid helix (equal to rodsim.solve.run to ~1e-15 in U,
tests/test_convergence.py::test_time_stepped_equals_direct_newton). Helpers live in the test module.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import test_convergence as tc  # noqa: E402
from rodsim.params import preset  # noqa: E402


def main():
    np.set_printoptions(linewidth=160)
    print("== 1. discretisation (values SI; orders log2 of successive difference ratios; nan: sign change)")
    for title, kw, Ns in (("abf turns=2 alpha=20", tc.FAST_CASE, tc.ASYM_N), ("abf preset (8 turns, 45 deg)", {}, (41, 81, 161, 321, 641))):
        q = [tc.newton_case(preset("abf", **kw), N) for N in Ns]
        tc.table(title, Ns, {k: [x[k] for x in q] for k in tc.KEYS})
        tc.table(title + ", Richardson with the nominal p = 2", Ns, {k: [x[k] for x in q] for k in tc.KEYS}, p_rich=2.0)
    print("\n  static cantilever (rodsim.rod.energy): tip error vs N = 11..161, edge [0, h] clamped / clamped edge centred on s = 0 (rodsim)")
    Ns = (11, 21, 41, 81, 161)
    for centred in (False, True):
        e = [tc._cantilever_tip(N, centred) - 1 / 3 for N in Ns]
        print("   ", "centred" if centred else "[0, h] ", " ".join(f"{x:+.3e}" for x in e), " orders", np.round(np.log2(np.abs(np.array(e[:-1]) / np.array(e[1:]))), 2))

    print("\n== 3a. stiff limit, N = 81: f = sim/P at P and successive-difference log-log slopes (1: f = a + b P)")
    for name in ("abf", "salmonella"):
        for alpha in (20.0, 45.0, 70.0):
            Ps, v = tc.stiff_series(name, alpha)
            print(f"  {name} alpha={alpha}: P = " + " ".join(f"{p:.2e}" for p in Ps))
            for k, x in v.items():
                print(f"    {k:4s} " + " ".join(f"{y:+.6e}" for y in x) + "  slopes " + " ".join(f"{s:5.2f}" for s in tc.p_slopes(Ps, x)))
    print("\n== 3b. stiff limit vs exact first order: relative error of the P-Richardson value (10 f(P/10) - f(P))/9")
    Ns = (41, 81, 161, 321, 641)
    for name, alpha in (("abf", 20.0), ("abf", 45.0), ("abf", 70.0), ("salmonella", 70.0)):
        e = tc.stiff_to_theory(name, alpha, Ns)
        print(f"  {name} alpha={alpha}, P = {tc.STIFF_FACTORS[name][1:3]} x preset stiffness, N = {Ns}")
        for k, x in e.items():
            p = np.log2(np.abs(x[:-1] / x[1:]))
            print(f"    {k:5s} " + " ".join(f"{y:+.4e}" for y in x) + "  orders " + " ".join(f"{s:5.2f}" for s in p))

    print("\n== 5. rigid limit (P = 1e-7): U/U0_closed - 1, omega/omega0_closed - 1")
    for name, kw, Ns in (("abf", dict(turns=2, alpha_deg=20.0), (21, 41, 81, 161, 321)), ("abf", dict(turns=2, alpha_deg=70.0), (21, 41, 81, 161, 321)),
                         ("abf", {}, (81, 161, 321, 641, 1281)), ("salmonella", {}, (81, 161, 321, 641, 1281))):
        eU, ew, _ = tc.rigid_series(name, Ns, **kw)
        print(f"  {name} {kw} N = {Ns}")
        print("    U     " + " ".join(f"{y:+.4e}" for y in eU) + "  orders " + " ".join(f"{s:5.2f}" for s in tc.orders(eU)))
        print("    omega " + " ".join(f"{y:+.4e}" for y in ew) + "  orders " + " ".join(f"{s:5.2f}" for s in tc.orders(ew)))


if __name__ == "__main__":
    main()
