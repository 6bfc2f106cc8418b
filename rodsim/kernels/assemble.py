"""The swimmer's sparse Jacobian values in one compiled call, when its drag is the DAE's own RFT.

:meth:`rodsim.swimmer.SwimmerDAE.jacobian_data` sums its entries into the CSC slots part by part
(:func:`rodsim.assembly.values`: the rod's Hessian times ``-eps``, then each drag jet's
gradient times its stencil's column scales, as many times as it feeds rows, then the border);
through the Python layers that is ~0.3-0.7 ms a call on a few hundred nodes, as much as the
Hessian's arithmetic. :func:`rft_jacobian` computes the same jets by the same kernels and adds
the same products in the same order (the layout's ``plan`` says which parts,
:class:`rodsim.assembly.Layout`), so every slot gets the same sum; any other model goes
through :func:`rodsim.kernels.scatter.scatter_parts`.
"""

from __future__ import annotations

import numpy as np

from ._jit import jit
from .couple import force_jets as couple_force_jets
from .couple import spin, spin_jets
from .drag import edge_jets, node_jets
from .residual import unpack
from .rod import hessian
from .scatter import scatter_scaled, scatter_times

__all__ = ["rft_jacobian", "rft_jacobian_slots"]


@jit
def rft_jacobian(y, yp, pos_idx, th_idx, xref, eps, V, Om, wtm, wtp, wlm, wlp, emask, zp, rho, zr, e0, tbar, ubar,
                 ebar, lbar, kbar1, kbar2, taubar, EI, GJ, EA, ghost, plan, nscale, escale, border, slots, size):
    """The slot sums (``size``,) of ``dF/dy`` and ``dF/dyp`` (:meth:`rodsim.swimmer.SwimmerDAE.jacobian_data`).

    ``plan``: the parts in order, rows ``(source, component, repeats)``, the sources numbered as in
    :data:`rodsim.assembly.SOURCES` (``F, Tq, T, Qa, Qb, Tt``: 0 .. 5)."""
    X, dX, th, Xd, thd = unpack(y, yp, pos_idx, th_idx, xref, eps)
    psid = spin(e0, tbar, dX, Xd, ghost)
    for j in range(psid.shape[0]):
        thd[j] = thd[j] + psid[j]
    Fv, Fg, Qv, Qg = node_jets(X, Xd, V, Om, wtm, wtp, wlm, wlp, zp, rho)
    Tv, Tg10, Sv, Sg10 = edge_jets(X, thd, Om, zr, emask)
    Tg, Sg = spin_jets(e0, tbar, dX, Xd, Tg10, Sg10, ghost)
    cv, cg = couple_force_jets(e0, tbar, dX, Tv, Tg)
    _, ev = hessian(dX, th, e0, tbar, ubar, ebar, lbar, kbar1, kbar2, taubar, EI, GJ, EA)
    out = np.zeros(size)
    k = scatter_times(out, slots, 0, ev, -eps)
    neg = np.empty(escale.shape[0])
    for c in range(escale.shape[0]):
        neg[c] = -escale[c]
    for p in range(plan.shape[0]):
        src, c, reps = plan[p, 0], plan[p, 1], plan[p, 2]
        if src == 0:
            k = scatter_scaled(out, slots, k, Fg[c], nscale, reps)
        elif src == 1:
            k = scatter_scaled(out, slots, k, Qg[c], nscale, reps)
        elif src == 2:
            k = scatter_scaled(out, slots, k, Tg, escale, reps)
        elif src == 3:
            k = scatter_scaled(out, slots, k, cg[c], neg, reps)
        elif src == 4:
            k = scatter_scaled(out, slots, k, cg[c], escale, reps)
        else:
            k = scatter_scaled(out, slots, k, Sg[c], escale, reps)
    scatter_times(out, slots, k, border, 1.0)
    return out


def rft_jacobian_slots(dae, y, yp, kin, border) -> np.ndarray:
    """``np.bincount(dae._slot_all, weights=dae._values(y, yp), minlength=2 nnz + 1)`` by :func:`rft_jacobian`, the
    same sums in the same order, for a DAE whose model is its own RFT (the DAE's gate, ``_single_call``).

    ``kin``: the kinematics at ``y`` (``dae.kinematics_of``), ``border``: the kinematic rows' values there
    (``dae._border_entries``); the DAE's layout is read as data (``dae.jacobian_layout``,
    :class:`rodsim.assembly.Layout`: the stencils' scales, the ``plan``, the slots).
    """
    size = 2 * dae.nnz + 1
    y = np.array(y, dtype=float)  # writable copies: IDA's vectors are read-only (one kernel signature)
    yp = np.zeros(dae.n) if yp is None else np.array(yp, dtype=float)
    # the same state asked again (measured: 4 of a default run's 31 Jacobians, the stability check's and
    # the inextensible stage's at each level's steady state): the last sums, kept read-only
    key = y.tobytes() + yp.tobytes()
    memo = dae._jacobian_memo
    if memo is not None and memo[0] == key:
        return memo[1]
    lay = dae.jacobian_layout
    (_, nscale, _), (_, escale, _) = lay.maps
    V, Om = kin[0], kin[1]
    border = np.array(border, dtype=float)
    hy = dae.hydro
    J = rft_jacobian(y, yp, dae.pos_idx, dae.th_idx, dae.ref.x, float(dae.eps), V, Om, *hy._weights(dae.N),
                     float(hy.zeta_perp), float(hy.rho), float(hy.zeta_r), *dae.ref.kernel_args,
                     dae.FREE_END != "node", lay.plan,
                     np.ascontiguousarray(nscale, dtype=float), np.ascontiguousarray(escale, dtype=float), border,
                     lay.slot_all, size)
    J.flags.writeable = False  # callers read the values (every one copies what it keeps)
    dae._jacobian_memo = (key, J)
    return J
