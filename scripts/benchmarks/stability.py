"""``--stability-lu``: the stability stage on SuperLU against the bordered-banded LU (issue 23).

A default run of each preset is made once, and the stability stage's inputs (the DAE and the steady state)
are kept at every level. ``rodsim.steady.stability.assess`` is then timed at all levels, alternately with
the banded LU (``linalg.BorderedBanded``, complex for the shift ``i omega``) and with SuperLU (the
``n_border`` hook off). The median of ``--stability-repeat`` interleaved repetitions is printed.

    python scripts/bench.py --stability-lu [--stability-repeat 7] [--kernel-cases abf salmonella]
"""

from __future__ import annotations

import statistics
import time

try:
    from .timing import machine_line
except ImportError:  # pragma: no cover
    machine_line = None


def stability_mode(a):
    import rodsim.solve as S
    import rodsim.steady.level as L
    import rodsim.steady.stability as ST
    from rodsim import params

    print(machine_line())
    got = []
    real = ST.verdict

    def spy(dae, y, *args, **kw):
        got.append((dae, y.copy()))
        return real(dae, y, *args, **kw)

    border = ST._border
    patched = [(ST, "verdict", real)] + ([(L, "verdict", L.verdict)] if hasattr(L, "verdict") else [])
    try:
        for mod, name, _ in patched:
            setattr(mod, name, spy)
        for case in [c for c in a.kernel_cases if c in ("abf", "salmonella")]:
            got.clear()
            S.run(params.preset(case))
            ts = {"superlu": [], "banded": []}
            for _ in range(a.stability_repeat):
                for k in ts:
                    ST._border = border if k == "banded" else (lambda dae: None)
                    t0 = time.perf_counter()
                    for dae, y in got:
                        ST.assess(dae, y)
                    ts[k].append(time.perf_counter() - t0)
            ST._border = border
            m = {k: statistics.median(v) for k, v in ts.items()}
            print(f"  {case}: assess at its {len(got)} levels ({', '.join(str(d.n) for d, _ in got)} unknowns), "
                  f"median of {a.stability_repeat} interleaved: SuperLU {m['superlu'] * 1e3:.1f} ms, banded "
                  f"{m['banded'] * 1e3:.1f} ms, ratio {m['superlu'] / m['banded']:.2f}", flush=True)
    finally:
        ST._border = border
        for mod, name, orig in patched:
            setattr(mod, name, orig)
    print(machine_line())
