"""The stiff limit P -> 0 in double precision: how far down P a run resolves the deformation.

Prints, for a preset with P lowered (by the bending stiffness, the drive kept, or
by the drive), the status and path of each run, the relative round-off of the
deformation ``eps/(P h max|q_lin|)`` (:func:`rodsim.steady.relax.shape_roundoff`),
``delta_U / (P U0)`` and ``delta_z(L) / (P L)`` with their error estimates, and
their ratios to the exact first order of the theory (``*_first_order``), which
is exact as ``P -> 0``. The table of docs/stiff_limit.md::

    python scripts/stiff_limit.py                      # abf, P = 1e-4 .. 1e-16 by the bending stiffness
    python scripts/stiff_limit.py --preset salmonella
    python scripts/stiff_limit.py --by torque
    python scripts/stiff_limit.py --preset abf --set mode=rotation --set translation=held --set head_radius=0
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from rodsim import Numerics, run  # noqa: E402
from rodsim.config import apply_settings, build_case  # noqa: E402
from rodsim.solve import _resolved  # noqa: E402
from rodsim.steady.relax import shape_roundoff  # noqa: E402
from rodsim.swimmer import SwimmerDAE  # noqa: E402


def _fmt(x, spec=".5g"):
    return "n/a" if x is None or x != x else format(x, spec)


def _ratio(a, b):
    """``a / b``, NaN where either is missing or ``b`` is zero (held translation: ``U0 = 0``)."""
    return a / b if a is not None and b not in (None, 0.0) else float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="abf")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--by", choices=("stiffness", "torque"), default="stiffness",
                    help="lower P by raising the bending stiffness (drive kept) or by lowering the drive")
    ap.add_argument("--exponents", type=int, nargs=2, default=(4, 16), metavar=("FIRST", "LAST"),
                    help="P = 10^-FIRST .. 10^-LAST")
    a = ap.parse_args(argv)
    base, nu = build_case(apply_settings({"preset": a.preset}, a.set))
    print(f"# {a.preset} {' '.join(a.set)}: P lowered by the {a.by}; base level N = "
          f"{_resolved(base, nu).level_nodes(base)[0]}, {nu.levels} levels")
    print("| P | status | path | eps/(P h q_lin) | delta_U/(P U0) | +- | / first order | "
          "delta_z(L)/(P L) | +- | / first order | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for k in range(a.exponents[0], a.exponents[1] + 1):
        P = 10.0 ** -k
        sw = base.with_P(P) if a.by == "stiffness" else _by_drive(base, P)
        num = _resolved(sw, nu)
        d = SwimmerDAE(sw, Numerics(**{**num.to_dict(), "nodes": num.level_nodes(sw)[0], "extrapolate": False}))
        r_off = shape_roundoff(d, d.initial_state(1.0))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = run(sw, nu)
        th, err = res.theory or {}, res.error_estimate or {}
        dU, dz = res.delta_U, res.delta_z_L
        sU, sz = P * res.U0, P * sw.L
        print(f"| {P:.0e} | {res.status} | {res.path} | {r_off:.2g} | {_fmt(_ratio(dU, sU))} | "
              f"{_fmt(_ratio(err.get('delta_U'), sU), '.2g')} | {_fmt(_ratio(dU, th.get('delta_U_first_order')), '.6f')} | "
              f"{_fmt(_ratio(dz, sz))} | {_fmt(_ratio(err.get('delta_z_L'), sz), '.2g')} | "
              f"{_fmt(_ratio(dz, th.get('delta_z_L_first_order')), '.6f')} | {res.wall_time_s:.2f} |", flush=True)
    return 0


def _by_drive(sw, P):
    """``sw`` with its drive (torque, or rotation rate) scaled so that its P is ``P``."""
    from rodsim.steady.drive import scaled

    return scaled(sw, P / sw.P)


if __name__ == "__main__":
    sys.exit(main())
