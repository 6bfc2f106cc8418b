"""IDA on the swimmer's DAE past the loss of stability: uniform samples, and a Newton that follows rotations.

The attractor of an unstable swimmer is a large motion in the body frame (the
whirling filament bends its axis by tens of degrees while it spins, docs/attractor.md).
The steady-state engine's IDA (:func:`rodsim.steady.ida.make_ida`) solves each
step's Newton system with the Jacobian of an earlier step (IDA's modified Newton; the
bordered-banded LU is GMRES's preconditioner and the stored matrix gives its
products). When the edges turn, the stiff bending and stretching terms of a stored
Jacobian point the wrong way: measured on the abf attractor at 3 P_c (194 nodes),
IDA then took 2710 steps per period with a Jacobian every step and convergence
failures, 66 s per period. Evaluating the Jacobian at the current Newton iterate
(:data:`POLICIES` ``"iterate"``: the preconditioner refactorised whenever GMRES is
handed a new iterate, so each Newton step is an exact one) brought that to 130-200
steps per period, 4-7 s. Near the steady state the stored Jacobian stays good and
costs a fifth as much per step. Which is cheaper depends on the amplitude (at 0.07 L
on the way to the 1.2 P_c attractor: stored 994 residuals and 107 Jacobians per period,
5.3 s; iterate 104 of each, 2.6 s); ``"auto"`` counts the work of both over short
windows of samples and keeps the cheaper, trying the other again now and then.

:class:`Stepper` samples the trajectory at uniform times (IDA's own interpolant:
states *and* rates, so that the section crossings and time averages between samples
can be interpolated by cubic Hermite polynomials). Every callback is guarded (an
exception or a non-finite value ends the run with a message, never inside IDA), except a
Newton iterate whose orientation leaves its chart (free magnetic motion, ``e_z <= 0``: seen
at 14 deg of tilt after a growth jump, the trial ``x = 4``): that gets a large residual
and IDA retries with a shorter step.
Nonlocal drag (``hydrodynamics = "sbt"``) keeps the engine's IDA (its Jacobian is not
banded).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import numpy as np

from ..hydro.base import OPERATOR
from ..orientation import ChartError
from ..steady.ida import Counters, effective_tolerances, guarded_residual, make_ida, pencil_product, stop_check
from ..steady.krylov import banded_psolve

__all__ = ["Stepper", "Sample", "POLICIES", "AUTO_WINDOW", "StepperFailure", "algebraic_rates"]

POLICIES = ("auto", "stored", "iterate")
#: ``auto``: samples per cost-measuring window, and windows between re-trials of the other policy
AUTO_WINDOW = 16
AUTO_REPROBE = 12
#: ``auto``: more of IDA's Jacobian requests than this within one sample switch to the iterate's at once
AUTO_SETUP_LIMIT = 20
#: IDA's first step after a (re)start, as a fraction of the sample spacing (its own guess is ~1e-6 of a
#: period and costs ~15 doublings at every restart)
FIRST_STEP_FRACTION = 1.0 / 16.0


class StepperFailure(RuntimeError):
    """The integration cannot go on: ``kind`` in ``diverged | solver_failed | deadline``."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class Sample:
    t: float
    y: np.ndarray
    yp: np.ndarray


def _banded_policy_callbacks(dae, guard, cnt, stopped, policy_box):
    """Preconditioner and product callbacks: the stored Jacobian (IDA's setups) or the iterate's."""
    import sksundae as sun

    from ..linalg import BorderedBanded

    bb = BorderedBanded(dae.sparsity, n_border=getattr(dae, "n_border", 2))
    store = {"Jy": None, "Jyp": None, "ok": False, "y": None, "cj": None, "setups": 0}
    csr = getattr(dae, "csr", None)  # the pattern's CSR order (SwimmerDAE); else SciPy's conversions

    def refresh(yy, yyp, cj):
        try:
            Jy, Jyp = dae.jacobian_data(yy, yyp)
        except ValueError as e:
            if _off_chart(e):  # a Newton iterate outside the orientation's chart: keep the last factorisation
                return
            guard["bad"] = f"Jacobian raised ValueError: {e}"
            store["ok"] = False
            return
        except Exception as e:  # noqa: BLE001 - reported as the run's status
            guard["bad"] = f"Jacobian raised {type(e).__name__}: {e}"
            store["ok"] = False
            return
        data = Jy + cj * Jyp
        if not np.all(np.isfinite(data)):
            guard["bad"] = "Jacobian not finite"
            store["ok"] = False
            return
        cnt.njev += 1
        cnt.nlu += 1
        # dae.matrix(J).tocsr()'s values without the conversions (dae.csr's order: the same CSR arrays, so the
        # same products; the conversions were ~5% of the abf 1.2 P_c attractor's profile)
        store["Jy"], store["Jyp"] = (Jy[csr[2]], Jyp[csr[2]]) if csr is not None else (
            dae.matrix(Jy).tocsr(), dae.matrix(Jyp).tocsr())
        store["ok"] = bb.factor(data)
        store["y"], store["cj"] = np.array(yy, float), cj
        if not store["ok"]:
            guard["bad"] = "singular Jacobian (banded LU)"

    def psetup(t, yy, yyp, res, cj):
        store["setups"] += 1
        policy_box.note_setup()
        if stopped():
            store["ok"] = False
            return
        refresh(yy, yyp, cj)

    solve = banded_psolve(bb, store, guard, stopped)

    def psolve(t, yy, yyp, res, rvec, zvec, cj, delta):
        # the current iterate's Jacobian: refactorised whenever GMRES is handed a new iterate
        if not stopped() and policy_box.policy == "iterate" and (store["y"] is None or store["cj"] != cj
                                                                 or not np.array_equal(store["y"], yy)):
            refresh(yy, yyp, cj)
        solve(t, yy, yyp, res, rvec, zvec, cj, delta)

    def jvsolve(t, yy, yyp, res, v, Jv, cj):
        if stopped() or store["Jy"] is None:
            Jv[:] = v
            return
        if csr is None:
            v = np.asarray(v)
            Jv[:] = store["Jy"] @ v + cj * (store["Jyp"] @ v)
            return
        pencil_product(csr, store["Jy"], store["Jyp"], v, cj, Jv)

    return sun.ida.IDAPrecond(psetup, psolve), sun.ida.IDAJacTimes(None, jvsolve)


class _Policy:
    """The Newton policy of one stepper; ``auto`` picks the cheaper one by its work per sample.

    The work of a window of :data:`AUTO_WINDOW` samples is its residuals plus its
    Jacobians (each with its LU) weighted by :func:`jacobian_weight` (counts, not the
    clock: the choice, and so the result, does not depend on the machine's load).
    ``auto`` measures each policy over a window, keeps the cheaper, and tries the other
    again every :data:`AUTO_REPROBE` windows (the cost changes with the amplitude).
    """

    def __init__(self, policy: str, cnt: Counters, weight: float, initial: str | None = None):
        self.requested = policy
        self.policy = (initial or "stored") if policy == "auto" else policy
        self._setups = 0
        self.cnt = cnt
        self.weight = float(weight)
        self.cost = {}
        self._n = 0
        self._w0 = self._work()
        self._windows = 0

    def _work(self) -> float:
        return self.cnt.nfev + self.weight * self.cnt.njev

    def note_setup(self):
        """IDA asked for a Jacobian: with the stored one failing this often within one sample, switch now
        (one sample of a thrashing stored policy took 43205 Jacobians in 390 s, abf at 0.4 L, 50 nodes)."""
        self._setups += 1
        if self.requested == "auto" and self.policy == "stored" and self._setups > AUTO_SETUP_LIMIT:
            self.policy = "iterate"
            self._setups = 0

    def review(self):
        """After each sample: close a window, update the cost of its policy, choose."""
        self._setups = 0
        if self.requested != "auto":
            return
        self._n += 1
        if self._n < AUTO_WINDOW:
            return
        w = self._work()
        self.cost[self.policy] = (w - self._w0) / self._n
        self._n, self._w0 = 0, w
        self._windows += 1
        other = "iterate" if self.policy == "stored" else "stored"
        if other not in self.cost or self._windows % AUTO_REPROBE == 0:
            self.policy = other
        else:
            self.policy = min(self.cost, key=self.cost.get)


def jacobian_weight(dae) -> float:
    """The cost of one Jacobian and its banded LU in residual evaluations (the ``auto`` policy's weight).

    Measured (abf, one core): residual 3.7, 4.7, 6.4 ms and Jacobian 27, 55, 112 ms at 194, 386,
    770 nodes, the LU a further 10-20 %: about ``N / 40``, at least 6.
    """
    return max(6.0, dae.N / 40.0)


class Stepper:
    """IDA on ``dae`` from a state, sampled every ``dt`` (non-dimensional).

    Parameters
    ----------
    dae : :class:`rodsim.swimmer.SwimmerDAE`.
    numerics : its :class:`rodsim.params.Numerics` (linear solver, step budget).
    rtol : IDA's relative tolerance; ``atol`` its absolute tolerance on the shape unknowns.
    dt : sample spacing.
    deadline : ``time.perf_counter()`` value at which :meth:`advance` raises ``StepperFailure("deadline")``.
    policy : the Newton policy (:data:`POLICIES`); ``initial_policy``: ``auto``'s first choice (a restart
        carries on with the policy chosen before it); ``counters`` accumulate over restarts.
    """

    def __init__(self, dae, numerics, rtol: float, atol: float, dt: float, deadline: float,
                 policy: str = "auto", counters: Counters | None = None, initial_policy: str | None = None):
        if policy not in POLICIES:
            raise ValueError(f"policy {policy!r} not in {POLICIES}")
        self.dae, self.numerics = dae, numerics
        self.rtol, self.atol, self.dt = float(rtol), float(atol), float(dt)
        self.deadline = deadline
        self.counters = counters if counters is not None else Counters()
        self.policy = _Policy(policy, self.counters, jacobian_weight(dae), initial_policy)
        self.solver = None
        self.t = 0.0
        self._k = 0
        self._t0 = 0.0
        self.restarts = 0

    # --- (re)start ---------------------------------------------------------------------------
    def start(self, t0: float, y) -> Sample:
        """Make ``y``'s algebraic unknowns and rates consistent and start IDA at ``t0``."""
        import sksundae as sun

        dae = self.dae
        y = np.array(y, float)
        try:
            y, yp = dae.consistent_rates(y, drive=1.0)
        except (ValueError, RuntimeError, ArithmeticError) as e:
            raise StepperFailure("diverged", f"no consistent rates at t = {t0:.6g}: {e}") from e
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(yp))):
            raise StepperFailure("diverged", f"consistent rates not finite at t = {t0:.6g}")
        yp_obs = algebraic_rates(dae, y, yp, self.dt)
        guard = {"bad": None, "late": False}
        cnt = self.counters
        if dae.hydro.jacobian == OPERATOR:
            nu = _with_tolerances(self.numerics, self.rtol)
            solver, guard, _ = make_ida(dae, nu, 1e6 * self.dt, max_steps=10**8, atol_abs=self.atol, counters=cnt,
                                        deadline=self.deadline)
        else:
            stopped = stop_check(guard, self.deadline)

            def off_chart(e, res):
                if not (isinstance(e, ValueError) and _off_chart(e)):
                    return False
                # a Newton iterate outside the orientation's chart (free magnetic motion, e_z <= 0): a large
                # finite residual fails IDA's convergence test, and IDA retries with a shorter step
                cnt.off_chart = getattr(cnt, "off_chart", 0) + 1
                res[:] = OFF_CHART_RESIDUAL
                return True

            def resfn(t, yy, yyp, res):
                cnt.nfev += 1
                if stopped():
                    res[:] = 0.0
                    return
                guarded_residual(res, guard, lambda: dae.residual(yy, yyp), off_chart)

            rtol, _ = effective_tolerances(dae, _with_tolerances(self.numerics, self.rtol))
            atol = np.full(dae.n, max(self.atol, 0.0))
            atol[dae.algebraic_idx] = 1e30
            precond, jactimes = _banded_policy_callbacks(dae, guard, cnt, stopped, self.policy)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                solver = sun.ida.IDA(resfn, linsolver="gmres", krylov_dim=5, precond=precond, jactimes=jactimes,
                                     algebraic_idx=dae.algebraic_idx, rtol=rtol, atol=atol, max_num_steps=10**8,
                                     first_step=FIRST_STEP_FRACTION * self.dt)
        init = solver.init_step(t0, y, yp)
        if not init.success:
            raise StepperFailure("solver_failed", f"IDA initialisation failed at t = {t0:.6g}: {init.message}")
        self.solver, self.guard = solver, guard
        self.t, self._t0, self._k = t0, t0, 0
        self.restarts += 1
        return Sample(t0, y, yp_obs)

    # --- stepping ----------------------------------------------------------------------------
    def advance(self) -> Sample:
        """The next sample (time ``t0 + k dt``); ``StepperFailure`` when IDA or the state fails, or at the deadline."""
        if self.solver is None:
            raise RuntimeError("start() first")
        self._k += 1
        t_next = self._t0 + self._k * self.dt
        res = self.solver.step(t_next)
        g = self.guard
        if g["bad"] is not None:
            raise StepperFailure("diverged", f"{g['bad']} near t = {t_next:.6g}")
        if g["late"] or time.perf_counter() > self.deadline:
            raise StepperFailure("deadline", f"wall-clock budget reached at t = {self.t:.6g}")
        if not res.success:
            raise StepperFailure("solver_failed", f"IDA: {res.message} (t = {t_next:.6g})")
        y = np.array(np.atleast_2d(res.y)[-1], float)
        yp = np.array(np.atleast_2d(res.yp)[-1], float)
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(yp))):
            raise StepperFailure("diverged", f"state not finite at t = {t_next:.6g}")
        self.t = t_next
        self.policy.review()
        return Sample(t_next, y, yp)

    @property
    def newton_policy(self) -> str:
        return self.policy.policy


#: the residual handed to IDA at a Newton iterate outside the orientation's chart (fails the convergence test)
OFF_CHART_RESIDUAL = 1e12


def _off_chart(e: Exception) -> bool:
    """The free magnetic swimmer's orientation left its chart (``SwimmerDAE._orientation``)."""
    return isinstance(e, ChartError) or "left the chart" in str(e)


def algebraic_rates(dae, y, yp, dt: float):
    """``yp`` with the rates of the algebraic unknowns (``U``, ``omega``, the ghost node) filled in.

    :meth:`~rodsim.swimmer.SwimmerDAE.consistent_rates` leaves them zero (IDA does not need
    them); the observables at a (re)start do: the free end's rate involves the ghost node.
    They are the difference quotient of the consistent algebraic unknowns along the rates
    over ``1e-3 dt``. Failures leave them zero.
    """
    yp = np.array(yp, float)
    h = 1e-3 * dt
    try:
        y2 = np.array(y, float) + h * yp
        y2, _ = dae.consistent_rates(y2, drive=1.0)
    except (ValueError, RuntimeError, ArithmeticError):
        return yp
    d = (y2[dae.algebraic_idx] - np.asarray(y)[dae.algebraic_idx]) / h
    if np.all(np.isfinite(d)):
        yp[dae.algebraic_idx] = d
    return yp


def _with_tolerances(numerics, rtol):
    import dataclasses

    return dataclasses.replace(numerics, rtol=float(rtol), atol=None)


def default_atol(rtol: float, amplitude: float) -> float:
    """IDA's absolute tolerance on the shape unknowns for a motion of ``amplitude`` (scaled units): ``rtol`` of it."""
    return float(rtol) * max(float(amplitude), 1e-300) if math.isfinite(amplitude) else float(rtol)
