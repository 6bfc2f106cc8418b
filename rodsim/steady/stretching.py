"""The stretching stage of a steady level (issue 24): its inextensible limit beside its physical state, and
its steady solve's remaining error; a :class:`rodsim.steady.level.Level` in, the same level with them out."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from ..hydro.base import OPERATOR
from ..status import message
from . import inextensible as inx
from .fields import kinematic_fields, steady_fields
from .krylov import jacobian_solver, local_bound_solver
from .level import Level, quantities

__all__ = ["stretching"]


def stretching(lv: Level, numerics, check: bool) -> Level:
    """A steady level with its inextensible limit and its steady solve's remaining error (issue 24).

    The limit ``EA -> infinity`` by the tangent in ``1/EA`` (:func:`rodsim.steady.inextensible.tangent_limit`,
    one linear solve with the steady state's Jacobian); ``stretching = "inextensible"`` makes it the
    level's ``fields`` and keeps the physical ones in ``fields_other`` (and the reverse for
    ``"physical"``: the limit is then the model term of the error budget). ``check``: measure the
    tangent's own error (one Newton solve at 10 EA; the base level of an inextensible run).
    ``time_tolerance``: the change of every quantity under one more Newton update.

    A model whose exact Jacobian is an operator (nonlocal drag: its loads at a new shape cost an
    assembly and an LU) gets the loads only for the reported fields (the limit when it is the model);
    its terms take the kinematics and the shape (:func:`~rodsim.steady.fields.kinematic_fields`), and
    the Newton update's size is bounded by the local preconditioner
    (:func:`~rodsim.steady.krylov.local_bound_solver`) instead of a Krylov solve.
    """
    dae, y = lv.dae, lv.y
    solver = jacobian_solver(dae, y, lv.operator)
    if solver is None:
        return dataclasses.replace(lv, stretch_message=message("stretching_singular"))
    y_inf = inx.tangent_limit(dae, y, solver)
    inext = dae.swimmer.stretching == "inextensible"
    dense = dae.hydro.jacobian == OPERATOR
    bound = local_bound_solver(dae, y) if dense else None
    d = inx.newton_correction(dae, y, bound if bound is not None else solver)

    # the fields of a nearby shape: its kinematics on the level's loads (nonlocal drag), else all of them
    fields_of = functools.partial(kinematic_fields, like=lv.fields) if dense else steady_fields
    phys = lv.fields
    lim = steady_fields(dae, y_inf) if inext or not dense else fields_of(dae, y_inf)
    f1 = fields_of(dae, y + d)
    q0, q1 = lv.quantities(phys), lv.quantities(f1)
    tol = {k: float(np.max(np.abs(np.asarray(q1[k], float) - np.asarray(q0[k], float)))) for k in q0}
    tol["delta_r"] = float(np.max(np.abs(d[dae.pos_idx]))) * dae.eps * dae.scales.length
    if dae.held:
        tol["force_applied"] = abs(f1["force_applied"] - phys["force_applied"])
    if not inext:
        return dataclasses.replace(lv, fields_other=lim, time_tolerance=tol)
    err, msg = None, ""
    if check:
        def qs(dae_, y_):
            f = kinematic_fields(dae_, y_, lim) if dense else steady_fields(dae_, y_)
            out = quantities(f, lv.U0, lv.omega0)
            out["delta_r"] = f["dr"]
            if dae_.held:
                out["force_applied"] = f["force_applied"]
            return out

        err, msg = inx.tangent_error(dae.swimmer, dae.numerics, dae, y, y_inf, qs, newton_tol=numerics.newton_tol)
    return dataclasses.replace(lv, fields=lim, fields_other=phys, time_tolerance=tol, stretch_error=err,
                               stretch_message=msg)
