"""IDA on the swimmer's DAE: guarded callbacks, the tolerances, and the one step loop.

:func:`make_ida` builds a SUNDIALS IDA solver (``sksundae``) whose callbacks
never raise (an exception inside them aborts IDA and, with the sparse solver,
can crash at garbage collection: sundials-notes, pitfall 1). :func:`relax`
is the step loop every driver uses (:func:`rodsim.solve.run` from the rigid
helix, the torque continuation's short relaxation runs): after every step it
measures the co-moving shape rate

    rate = max_i |xdot_i| * T_relax / max_i |x_i - x_ref_i|

(:mod:`rodsim.steady.relax`) and stops when it falls below ``rate_tol``,
when (checked every :data:`NEAR_CHECK_EVERY` steps after
:data:`NEAR_CHECK_AFTER` relaxation times) Newton from the current state lands
within :data:`NEAR_DISTANCE` of the deformation (IDA's noise can hold the rate
up at loose tolerances), at ``t_max``, at the wall-clock deadline, at
``max_steps``; ``diverged`` when the state stops being finite, a callback
fails, or an edge turns more than 170 deg from its reference direction (where
the reference frames become singular); ``solver_failed`` with IDA's own message
when IDA stops.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .. import deadline as _deadline
from .. import kernels as _kernels
from ..hydro.base import OPERATOR, SPARSE
from ..jacobian import csr_order  # noqa: F401 - kept importable here (the pattern's CSR order: dae.csr)
from ..status import DIVERGED, NOT_STEADY, SOLVER_FAILED, STEADY, message
from . import krylov as _krylov
from .newton import NewtonResult, newton_steady, succeeded
from .relax import linear_response_size, relaxation_time, shape_roundoff  # noqa: F401 - shape_roundoff: kept importable here

__all__ = ["linear_response_size", "shape_roundoff", "make_ida", "effective_tolerances", "relax", "Relaxation", "Counters", "shape_rate", "max_edge_turn",
           "stop_check", "guarded_residual", "pencil_product"]

ROUNDOFF_MARGIN = 100.0
MAX_EDGE_TURN = math.radians(170.0)
NEAR_CHECK_AFTER = 20.0  # relaxation times before the first near-steady check (the rate test settles by ~15)
NEAR_CHECK_EVERY = 40  # steps between checks
NEAR_DISTANCE = 1e-3  # max|q_ida - q*| / max|q*| accepted as settled
NEAR_NEWTON_ITER = 8


@dataclass
class Counters:
    """IDA's own work: residual and Jacobian evaluations, LU factorisations (its callbacks only)."""

    nfev: int = 0
    njev: int = 0
    nlu: int = 0
    krylov: object = None  # rodsim.steady.krylov.SolveStats of a nonlocal model's GMRES work


def effective_tolerances(dae, numerics) -> tuple[float, float]:
    """``(rtol, atol)`` for IDA: the requested ones, raised to the round-off floor of a stiff rod.

    The shape unknowns are scaled by ``P L``; the bending strains of an edge
    ``h`` long carry round-off ``eps_mach`` against a deformation signal
    ``~P h``, so IDA's error test cannot be met below ``~eps_mach/(P h)``: it
    then shrinks its step without end. Measured (abf, 81 nodes): P = 3.5e-6
    takes 6557 steps at rtol 1e-8 and 639 at 1e-7; P = 3.5e-7 cannot pass at
    1e-8 and takes 409 steps at 1e-6. Hence ``rtol >= 100 eps_mach/(P h)``. The
    steady state itself is Newton-polished, so this costs transient accuracy only.
    """
    floor = ROUNDOFF_MARGIN * np.finfo(float).eps / (dae.eps * dae.h)
    rtol = max(numerics.rtol, floor)
    atol = numerics.atol_value * rtol / numerics.rtol
    return rtol, atol


#: IDA's absolute tolerance on the shape at most this fraction of the linear response max|q_lin| (issue 17)
ATOL_FRACTION = 0.03


def deformation_atol(dae, numerics, y_rigid) -> float:
    """IDA's absolute tolerance on the shape unknowns, capped by the size of the deformation.

    The unknowns are scaled by ``P L`` on the premise that the deformation is of
    that order, but it can be far smaller: in rotation mode ``P`` is built on
    ``mu omega L^3``, not on the drag torque of a thin helix, and a large
    whirling number damps the deflection. Issue 17 (abf, rotation held,
    ``a = 0``, 1000 rad/s, 101 nodes): ``max|q*| = 2.1e-5``, so the default
    ``atol = 1e-4`` was 5 times the whole deformation.

    What broke is IDA's corrector (``scripts/ida_diagnosis.py``): it accepts a
    Newton iterate once the estimated remaining correction is below 0.33 in the
    weighted norm, about ``0.33 atol`` here, while Newton on this rod converges
    only within a radius of ``2.3e-3 .. 1.3e-2 max|q*|`` (set by the stiff
    stretching, for both presets in every mode, whatever the resolution).
    Iterates far outside it were accepted, the state drifted (edges turned 78
    deg) and the corrector failed, or the steps collapsed. Changing the linear
    solver, the Krylov space, the BDF order, the initial rates or ``max_step``
    did not help.

    So ``atol <= ATOL_FRACTION max|q_lin|`` (1-4 radii), ``q_lin`` being the
    linear response at the rigid helix (one Newton step on ``F(y, 0) = 0`` with
    the DAE's sparse Jacobian), never below the round-off floor of
    :func:`effective_tolerances`. Measured on 48 rotation cases (abf and
    Salmonella, held and free, 51-401 nodes, 15-75 deg): 0.1 leaves 2
    unsettled, 0.03 none, 0.01 takes 5x the steps. Deformations of at least
    ``atol / ATOL_FRACTION`` (magnetic and motor at the presets) keep the
    requested tolerance.
    """
    rtol, atol = effective_tolerances(dae, numerics)
    floor = ROUNDOFF_MARGIN * np.finfo(float).eps / (dae.eps * dae.h)
    q = linear_response_size(dae, y_rigid)
    if not (math.isfinite(q) and q > 0.0):  # singular or no response: keep the requested tolerance
        return atol
    return min(atol, max(ATOL_FRACTION * q, floor))


def make_ida(dae, numerics, t_max: float, drive=None, max_steps: int | None = None,
             atol_abs: float | None = None, counters: Counters | None = None, deadline: float | None = None,
             lag=None):
    """IDA on ``dae`` with guarded callbacks: ``(solver, guard, rtol)``.

    ``atol_abs`` overrides the absolute tolerance on the shape unknowns;
    ``counters`` (a :class:`Counters`) is incremented by the callbacks;
    past ``deadline`` (a ``time.perf_counter()`` value) the callbacks set
    ``guard["late"]`` and hand IDA a harmless system, so that a step that would
    run on (a Jacobian takes seconds at 20000 nodes) ends at once.

    A failure inside a callback (exception, non-finite residual or Jacobian)
    is written to ``guard["bad"]``, IDA is handed a harmless system, and the
    step loop ends the run after that step. ``drive(t)`` scales the torque
    (the switch-on ramp; default 1).

    ``lag`` (:class:`rodsim.steady.krylov.Lag`, nonlocal models): the callbacks see the
    lagged mobility.

    ``U`` and ``omega`` are left out of the local error test (IDASetSuppressAlg
    in effect): they follow the stiff stretching of the clamped edge with a gain
    of order EA/(zeta L), so their round-off alone would fail every error test
    and collapse the step. They stay in the Newton system, and the final state
    is polished by Newton anyway.
    """
    import sksundae as sun

    guard = {"bad": None, "late": False}
    cnt = counters if counters is not None else Counters()

    stopped = stop_check(guard, deadline)

    def evaluate(t, yy, yyp):
        if lag is not None:
            with lag.active():
                return dae.residual(yy, yyp, drive=1.0 if drive is None else drive(t))
        return dae.residual(yy, yyp, drive=1.0 if drive is None else drive(t))

    def resfn(t, yy, yyp, res):
        cnt.nfev += 1
        if stopped():
            res[:] = 0.0
            return
        guarded_residual(res, guard, lambda: evaluate(t, yy, yyp))

    def jacfn(t, yy, yyp, res, cj, JJ):
        cnt.njev += 1
        cnt.nlu += 1  # SUNDIALS factorises every matrix it is given
        got = None if stopped() else _guarded_jacobian(dae, guard, yy, yyp, cj)
        if got is None:
            JJ[:] = 0.0
            JJ[dae.sparsity.indptr[1:] - 1] = 1.0  # keep the matrix non-singular
            return
        JJ[:] = got[2]

    rtol, atol_s = effective_tolerances(dae, numerics)
    if atol_abs is not None:
        atol_s = atol_abs
    atol = np.full(dae.n, atol_s)
    atol[dae.algebraic_idx] = 1e30
    common = dict(
        algebraic_idx=dae.algebraic_idx,
        rtol=rtol,
        atol=atol,
        max_num_steps=numerics.max_steps if max_steps is None else max_steps,
        max_step=t_max / 10.0,
    )
    if numerics.linear_solver == "sparse":
        with warnings.catch_warnings():
            # sksundae notes that its own sparse FD Jacobian is unused: we pass jacfn
            warnings.simplefilter("ignore", UserWarning)
            solver = sun.ida.IDA(resfn, jacfn=jacfn, linsolver="sparse", sparsity=dae.sparsity, **common)
    else:  # GMRES preconditioned by the banded LU, with the model's exact products (IDA_LINEAR)
        linear = IDA_LINEAR[dae.hydro.jacobian](dae, guard, cnt, stopped, lag)
        solver = sun.ida.IDA(resfn, linsolver="gmres", **linear, **common)
    return solver, guard, rtol


def _gmres_banded(dae, guard, cnt, stopped, lag):
    """IDA's GMRES for an exact sparse Jacobian: its bordered-banded LU, and products with it."""
    precond, jactimes = BandedGMRES(dae, guard, cnt, stopped).callbacks()
    return dict(krylov_dim=5, precond=precond, jactimes=jactimes)


def _gmres_operator(dae, guard, cnt, stopped, lag):
    """IDA's GMRES for an exact operator (issue 13): the local Jacobian's banded LU, exact products."""
    if cnt.krylov is None:
        cnt.krylov = _krylov.SolveStats()
    precond, jactimes = _krylov.ida_callbacks(dae, guard, cnt, stopped, _guarded_jacobian, cnt.krylov, lag)
    return dict(krylov_dim=_krylov.KRYLOV_DIM, precond=precond, jactimes=jactimes)


def stop_check(guard: dict, deadline: float | None):
    """``stopped()`` for IDA's callbacks: true once a callback failed (``guard["bad"]``) or, with a
    ``deadline`` (a ``time.perf_counter()`` value), once it has passed (then ``guard["late"]``)."""

    def stopped():
        if guard["bad"] is not None or guard["late"]:
            return True
        if deadline is not None and time.perf_counter() > deadline:
            guard["late"] = True
        return guard["late"]

    return stopped


def guarded_residual(res, guard: dict, evaluate, recover=None) -> None:
    """IDA's residual callback body: ``res[:] = evaluate()``, or zeros with the failure in ``guard["bad"]``
    (an exception, or a value that is not finite; the run's status).

    ``recover(e, res)``: called first with an exception; when it returns true it has filled ``res`` and
    the exception is not a failure (the stepper's off-chart iterate).
    """
    try:
        r = evaluate()
    except Exception as e:  # noqa: BLE001 - reported as the run's status
        if recover is not None and recover(e, res):
            return
        guard["bad"] = f"residual raised {type(e).__name__}: {e}"
        res[:] = 0.0
        return
    if not np.isfinite(r).all():
        guard["bad"] = "residual not finite"
        res[:] = 0.0
        return
    res[:] = r


def _guarded_jacobian(dae, guard: dict, yy, yyp, cj):
    """``(dF/dy, dF/dyp, dF/dy + cj dF/dyp)`` as CSC data, or ``None`` with the failure in ``guard["bad"]``."""
    try:
        Jy, Jyp = dae.jacobian_data(yy, yyp)
    except Exception as e:  # noqa: BLE001 - reported as the run's status
        guard["bad"] = f"Jacobian raised {type(e).__name__}: {e}"
        return None
    data = Jy + cj * Jyp
    if not np.isfinite(data).all():
        guard["bad"] = "Jacobian not finite"
        return None
    return Jy, Jyp, data


class BandedGMRES:
    """IDA's GMRES callbacks on :class:`rodsim.linalg.BorderedBanded`, one object: :meth:`psetup`,
    :meth:`psolve` and :meth:`jvsolve` share the last setup's Jacobian and its LU.

    The preconditioner is the exact bordered-banded LU of ``dF/dy + cj dF/dyp``
    at IDA's last setup, and ``J v`` uses the same ``dF/dy``, ``dF/dyp`` with
    the current ``cj``: GMRES then converges in one iteration to the solve a
    direct method would give (IDA's modified Newton with a stored Jacobian).
    The LU's storage is made at the first setup. The preconditioner solve is
    :func:`rodsim.steady.krylov.precondition` (identity while ``stopped()`` or before a usable factorisation).
    """

    def __init__(self, dae, guard: dict, cnt: Counters, stopped):
        self.dae, self.guard, self.cnt, self.stopped = dae, guard, cnt, stopped
        self.bb = None
        self.Jy = self.Jyp = None  # the last setup's dF/dy, dF/dyp as CSR values (in ``dae.csr``'s order)
        self.ok = False

    def psetup(self, t, yy, yyp, res, cj):
        dae, cnt = self.dae, self.cnt
        cnt.njev += 1
        got = None if self.stopped() else _guarded_jacobian(dae, self.guard, yy, yyp, cj)
        if got is None:
            self.ok = False
            return
        Jy, Jyp, data = got
        indptr, indices, perm = dae.csr
        # dae.matrix(J).tocsr() without the conversions: the same CSR arrays, so the same products
        self.Jy, self.Jyp = Jy[perm], Jyp[perm]
        cnt.nlu += 1
        if self.bb is None:
            from ..linalg import BorderedBanded

            self.bb = BorderedBanded(dae.sparsity, n_border=dae.n_border)
        self.ok = self.bb.factor(data)
        if not self.ok:
            self.guard["bad"] = "singular Jacobian (banded LU)"

    def psolve(self, t, yy, yyp, res, rvec, zvec, cj, delta):
        _krylov.precondition(self.bb, self.ok, self.guard, self.stopped, rvec, zvec)

    def jvsolve(self, t, yy, yyp, res, v, Jv, cj):
        if self.stopped() or self.Jy is None:
            Jv[:] = v
            return
        pencil_product(self.dae.csr, self.Jy, self.Jyp, v, cj, Jv)

    def callbacks(self):
        """scikit-sundae's ``(precond, jactimes)`` of this object."""
        import sksundae as sun

        return sun.ida.IDAPrecond(self.psetup, self.psolve), sun.ida.IDAJacTimes(None, self.jvsolve)



def pencil_product(csr, dy, dyp, v, cj, Jv) -> None:
    """``Jv = J_y v + cj J_yp v``, the pencil's values ``dy``, ``dyp`` in the CSR order ``csr`` (``dae.csr``):
    the body of every banded IDA's Jacobian-times-vector.

    One compiled call (:func:`rodsim.kernels.sparse.pencil_matvec`) when the kernels are compiled, else SciPy's
    two CSR products: the same sums in the same order.
    """
    indptr, indices, _ = csr
    v = np.array(v, dtype=float)  # a writable copy: IDA's vector is read-only (one kernel signature)
    if _kernels.compiled():
        from ..kernels.sparse import pencil_matvec

        out = np.empty(len(v))
        pencil_matvec(indptr, indices, dy, dyp, v, float(cj), out)
        Jv[:] = out
        return
    import scipy.sparse as sp

    n = len(v)
    A = sp.csr_matrix((dy, indices, indptr), shape=(n, n))
    B = sp.csr_matrix((dyp, indices, indptr), shape=(n, n))
    Jv[:] = A @ v + cj * (B @ v)


def max_edge_turn(dae, y) -> float:
    """Largest angle between an edge and its reference tangent.

    The reference director is the parallel transport from the reference tangent,
    singular when an edge points backwards (``1 + t . tbar -> 0``).
    """
    if _kernels.compiled():
        from ..kernels.guards import min_edge_cosine  # the same digits in one pass (after every IDA step)

        c = min_edge_cosine(dae.ref.x, dae.ref.tbar, np.array(y, dtype=float), dae.pos_idx, float(dae.eps))
        return float(np.arccos(np.clip(c, -1.0, 1.0)))
    X = dae.unpack(y).X
    e = np.diff(X, axis=0)
    c = np.sum(e * dae.ref.tbar, axis=1) / np.linalg.norm(e, axis=1)
    return float(np.arccos(np.clip(np.min(c), -1.0, 1.0)))


def shape_rate(dae, y, yp, t_relax: float) -> float:
    """``max|xdot| T_relax / max|x - x_ref|`` over the nodes with drag (``inf`` at the reference itself).

    The outer ghost node beyond the free end is algebraic: IDA's rate for it means nothing.
    """
    if _kernels.compiled():  # the same digits in one pass (after every IDA step)
        from ..kernels.guards import largest_norms

        qn, qdn = largest_norms(np.array(y, dtype=float), np.array(yp, dtype=float), dae.drag_pos_idx)
    else:
        q = y[dae.drag_pos_idx]
        qd = yp[dae.drag_pos_idx]
        qn = np.sqrt(np.sum(q * q, axis=1)).max()
        qdn = np.sqrt(np.sum(qd * qd, axis=1)).max()
    if qn == 0.0:
        return math.inf
    return float(qdn * t_relax / qn)


def _near_steady(dae, y, newton_tol: float):
    """Newton from ``y``: ``(NewtonResult, distance, scale)``; ``(None, inf, nan)`` when it fails.

    ``distance = max|q - q*| / max|q*|`` (shape unknowns), ``scale = max|q*|``;
    :func:`relax` accepts ``distance <= NEAR_DISTANCE``.

    The shape-rate test reads IDA's rates, which carry its error-control noise:
    at loose tolerances, once the physical transient has decayed (e.g. salmonella
    at alpha = 20 deg, P = 0.04: decay rate 81 1/s, settled after 0.1 s) the rate
    can stay at that noise (0.3) to ``t_max``. A state this close to a steady
    state that then passes the stability check is where the transient ends.
    """
    if dae.hydro.lagging:
        # a model held at one shape is cheap: the lagged Newton decides; the exact one confirms
        from .newton import newton_krylov

        nl = newton_krylov(dae, y, tol=newton_tol, max_iter=NEAR_NEWTON_ITER, lagged_only=True)
        if not succeeded(nl):
            return None, math.inf, math.nan
        q = nl.y[dae.pos_idx]
        if float(np.max(np.abs(y[dae.pos_idx] - q))) > 2.0 * NEAR_DISTANCE * float(np.max(np.abs(q))):
            return nl, math.inf, float(np.max(np.abs(q)))
        start = nl.y
    else:
        start = y
    nr = newton_steady(dae, start, tol=newton_tol, max_iter=NEAR_NEWTON_ITER)
    if not succeeded(nr):
        return None, math.inf, math.nan
    q_star = nr.y[dae.pos_idx]
    scale = float(np.max(np.abs(q_star)))
    if scale == 0.0:
        return None, math.inf, math.nan
    return nr, float(np.max(np.abs(y[dae.pos_idx] - q_star))) / scale, scale


@dataclass
class Relaxation:
    """Outcome of :func:`relax` (non-dimensional times; ``y``, ``yp`` the last accepted step).

    ``status`` in :data:`rodsim.status.CASE` (``steady | not_steady | diverged | solver_failed``); ``newton``:
    the near-steady Newton solve that ended the run, when one did.
    """

    status: str
    message: str
    y: np.ndarray
    yp: np.ndarray
    t: float
    steps: int
    rate: float
    rtol: float
    counters: Counters
    newton: NewtonResult | None = None
    reason: str = ""  # "t_max" when the run ended there (the fallback respects a t_max the user set)
    times: list = field(default_factory=list)
    rates: list = field(default_factory=list)
    samples: list = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.status == STEADY


def relax(dae, numerics, y0, *, t_max: float, deadline: float, rate_tol: float, max_steps: int | None = None,
          drive=None, near_checks: bool = True, transient_samples: int = 0, on_step=None,
          time_unit: float = 1.0, yp0=None) -> Relaxation:
    """Step ``dae`` with IDA from the shape ``y0`` (rates made consistent) until it is steady.

    Parameters
    ----------
    dae : :class:`rodsim.swimmer.SwimmerDAE`.
    numerics : :class:`rodsim.params.Numerics` (tolerances, linear solver, Newton tolerance).
    y0 : initial state (scaled unknowns); ``U``, ``omega`` and the rates are made consistent
        (:meth:`~rodsim.swimmer.SwimmerDAE.consistent_rates`) unless ``yp0`` is given.
    yp0 : the rates of a consistent start ``(y0, yp0)`` (the relax stage's, :mod:`rodsim.steady.start`).
    t_max : end time (non-dimensional).
    deadline : ``time.perf_counter()`` value at which to stop.
    rate_tol : steady when the shape rate falls below it.
    max_steps : step budget (default ``numerics.max_steps``).
    drive : ``drive(t)`` in [0, 1], the switch-on ramp of the torque (default 1).
    near_checks : try Newton from the current state now and then (see the module doc).
    transient_samples : keep about this many states, log-spaced from 1e-3 to ~20 ``T_relax``.
    on_step : ``on_step(t_SI, rate)`` after every step; ``time_unit`` converts ``t`` to seconds.
    """
    max_steps = numerics.max_steps if max_steps is None else int(max_steps)
    t_relax = relaxation_time(dae)
    # the solver first (its tolerances and callbacks need no state), then the consistent start it begins from
    # (given, or made here)
    cnt = Counters()
    lag = None
    if dae.hydro.lagging and numerics.lagged_mobility and not transient_samples:
        lag = _krylov.Lag(dae)
    atol_now = deformation_atol(dae, numerics, dae.initial_state(1.0))
    solver, guard, rtol = make_ida(dae, numerics, t_max, drive=drive, max_steps=max_steps, counters=cnt,
                                   deadline=deadline, lag=lag, atol_abs=atol_now)
    _deadline.check("while setting up the run")
    if yp0 is None:
        y, yp = dae.consistent_rates(np.array(y0, float), drive=1.0 if drive is None else drive(0.0))
    else:
        y, yp = np.array(y0, float), np.array(yp0, float)
    if lag is not None:
        lag.refresh(y)
    _deadline.check("while setting up the run")
    out = Relaxation(NOT_STEADY, "", y.copy(), yp.copy(), 0.0, 0, math.inf, rtol, cnt)
    init = solver.init_step(0.0, y, yp)
    if not init.success:
        out.status, out.message = SOLVER_FAILED, message("ida_init_failed", ida=init.message)
        return out
    ts = time_unit
    last_near, near_every, retightened = 0, NEAR_CHECK_EVERY, False
    sample_growth = (2e4) ** (1.0 / max(transient_samples - 1, 1))
    next_sample = 0.0
    if transient_samples:
        out.samples.append((0.0, y.copy()))
        next_sample = 1e-3 * t_relax
    t = 0.0
    while True:
        res = solver.step(t_max, method="onestep", tstop=t_max)
        if guard["late"] and guard["bad"] is None:
            out.status, out.message = NOT_STEADY, message("ida_late", wall_time_max=numerics.wall_time_max, t=t * ts,
                                                          rate=out.rate)
            break
        if guard["bad"] is not None:
            out.status, out.message = DIVERGED, message("ida_callback_failed", why=guard["bad"], t=t * ts)
            break
        if not res.success:
            out.status, out.message = SOLVER_FAILED, message("ida_failed", ida=res.message, t=t * ts)
            break
        out.steps += 1
        t = float(np.atleast_1d(res.t)[-1])
        yy = np.atleast_2d(res.y)[-1]
        yyp = np.atleast_2d(res.yp)[-1]
        if not (np.isfinite(yy).all() and np.isfinite(yyp).all()):
            out.status, out.message = DIVERGED, message("ida_not_finite", t=t * ts)
            break
        out.y, out.yp, out.t = yy.copy(), yyp.copy(), t
        if lag is not None:
            lag.update(yy)
        turn = max_edge_turn(dae, yy)
        if turn > MAX_EDGE_TURN:
            out.status, out.message = DIVERGED, message("ida_edge_turned", turn=math.degrees(turn), t=t * ts,
                                                        limit=math.degrees(MAX_EDGE_TURN))
            break
        rate = out.rate = shape_rate(dae, yy, yyp, t_relax)
        out.rates.append(rate)
        out.times.append(t)
        if on_step is not None:
            on_step(t * ts, rate)
        if transient_samples and t >= next_sample:
            out.samples.append((t, yy.copy()))
            next_sample = max(next_sample * sample_growth, t * 1.0001)
        if rate < rate_tol:
            out.status, out.message = STEADY, message("ida_steady", rate=rate, rate_tol=rate_tol, t=t * ts)
            break
        if near_checks and t > NEAR_CHECK_AFTER * t_relax and out.steps - last_near >= near_every:
            last_near = out.steps
            nr, dist, q_scale = _near_steady(dae, yy, numerics.newton_tol)
            # a Newton that fails from here costs NEAR_NEWTON_ITER Jacobians: back off
            near_every = NEAR_CHECK_EVERY if nr is not None else min(2 * near_every, 16 * NEAR_CHECK_EVERY)
            if nr is not None and dist <= NEAR_DISTANCE:
                out.newton = nr
                out.status, out.message = STEADY, message("ida_near_steady", distance=dist, t=t * ts, rate=rate)
                break
            if nr is not None and not retightened and atol_now > rtol * q_scale:
                # atol (default: rtol) turned out loose against the size of the deformation,
                # and IDA's noise floor with it: go on from here with atol = rtol max|q*|
                retightened = True
                atol_now = rtol * q_scale
                if lag is not None:
                    lag.refresh(yy)
                y_c, yp_c = dae.consistent_rates(yy, drive=1.0 if drive is None else drive(t))
                solver, guard, rtol = make_ida(dae, numerics, t_max, drive=drive, atol_abs=atol_now,
                                               max_steps=max(max_steps - out.steps, 10), counters=cnt,
                                               deadline=deadline, lag=lag)
                init = solver.init_step(t, y_c, yp_c)
                if not init.success:
                    out.status, out.message = SOLVER_FAILED, message("ida_reinit_failed", ida=init.message)
                    break
        if t >= t_max * (1 - 1e-12):
            out.status, out.message = NOT_STEADY, message("ida_t_max", t_max=t_max * ts, rate=rate)
            out.reason = "t_max"
            break
        if out.steps >= max_steps:
            out.status, out.message = NOT_STEADY, message("ida_max_steps", max_steps=max_steps, t=t * ts, rate=rate)
            break
        if time.perf_counter() > deadline:
            out.status, out.message = NOT_STEADY, message("ida_late", wall_time_max=numerics.wall_time_max, t=t * ts,
                                                          rate=rate)
            break
    out.rtol = rtol
    return out


#: IDA's linear solver for each kind of Jacobian (:attr:`rodsim.hydro.base.HydroModel.jacobian`),
#: ``numerics.linear_solver = "banded"``
IDA_LINEAR = {SPARSE: _gmres_banded, OPERATOR: _gmres_operator}
