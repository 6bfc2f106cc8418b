"""Load (or compile) the compiled kernels before a run's clock starts.

numba compiles on a function's first call, so without this the first run after an install (or an
edit of a kernel) would spend its compilation inside its solvers, against ``numerics.wall_time_max``:
measured, a first run under load then missed its deadline and ended ``not_steady``.
"""

from __future__ import annotations

import time

import numpy as np

from . import compiled

__all__ = ["prepare"]

_DONE = {"ok": False}


def prepare() -> float:
    """Every compiled kernel called once on a tiny swimmer (the real call path and argument types); seconds taken.

    Once per process; a no-op with the NumPy kernels. :func:`rodsim.solve.run` calls it first.
    """
    if _DONE["ok"] or not compiled():
        return 0.0
    from ..params import Numerics, preset
    from ..swimmer import SwimmerDAE
    from .contact import first_pass_through, pair_distances
    from .guards import largest_norms, min_edge_cosine
    from .sparse import pencil_matvec

    t0 = time.perf_counter()
    _DONE["ok"] = True
    sw, nu = preset("abf"), Numerics(nodes=12)
    d = SwimmerDAE(sw, nu)
    y, yp = d.initial_state(), np.zeros(d.n)
    # the DAE's own RFT: its residual and Jacobian in one compiled call each
    d.residual(y, yp)
    Jy, Jyp = d.jacobian_data(y, yp)
    # every other model's path (and the rod's forces of the inextensible stage): the same DAE's layered residual
    # and Jacobian (the model's loads and jets, the rod's forces and Hessian, the values scattered)
    layered = SwimmerDAE(sw, nu, single_calls=False)
    layered.residual(y, yp)
    layered.jacobian_data(y, yp)
    # IDA's J v, edge-turn and shape-rate checks (rodsim.steady.ida), with the arguments it passes
    indptr, indices, perm = d.csr
    pencil_matvec(indptr, indices, Jy[perm], Jyp[perm], y, 1.0, np.empty(d.n))
    min_edge_cosine(d.ref.x, d.ref.tbar, np.array(y, dtype=float), d.pos_idx, float(d.eps))
    largest_norms(np.array(y, dtype=float), np.array(yp, dtype=float), d.drag_pos_idx)
    # the attractor's self-contact monitor (rodsim.dynamics.contact)
    X, pair = np.ascontiguousarray(d.ref.x, dtype=float), np.array([0], dtype=np.int64)
    dist, off = pair_distances(X, pair, pair + 4)
    first_pass_through(X, X, pair, pair + 4, dist, off, 0.01)
    return time.perf_counter() - t0
