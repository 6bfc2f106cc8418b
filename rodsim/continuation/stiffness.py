"""Continuation in stiffness: a whole sweep in ``P = M L/EI`` at fixed torque and geometry, extrapolated.

A validation campaign sweeps ``P`` over seven decades for each swimmer and helix
angle. Every case from the rigid helix would cost an IDA transient each;
instead :func:`follow_stiffness` computes the stiffest case (the smallest
``P``) by :func:`rodsim.solve.run`'s path (IDA from the rigid helix, Newton
polish, stability, every level) and each next case by Newton per level from
the previous cases' states (path ``continuation``): the unknowns are scaled by
``P L`` (:mod:`rodsim.swimmer`), so at fixed torque the scaled state is
``q0 + q1 P + ...`` and a secant in ``P`` through the last two states predicts
it to ``O(P^2)``. Each case keeps its own stability check at every level and
its own Richardson extrapolation, so a case past the loss of stability is a
result (``not_steady``, with its growth rate), not a failure. When Newton
fails from both predictors the case is computed from the rigid helix (IDA),
and the branch goes on from whatever succeeded.

The branch cross-checks itself: the last steady case is computed once more by
IDA from the rigid helix, and the two must agree to the Newton tolerance
(:attr:`Branch.cross_check`).

Past the loss of stability (``numerics.attractor = "on"``) a case also gets its
attractor (:func:`rodsim.solve.past_stability`) at the base resolution: the first
from its unstable steady state perturbed along the unstable mode, each next from
the previous case's periodic orbit (continuation in P; one start per branch). No
refined levels for it (the branch's error bars are the steady states'); its status is
then ``periodic`` with the time averages, or ``not_steady`` with the attractor's
verdict (``unsettled``, ``self_contact``).

Each case keeps its own ``wall_time_max`` as a hard budget (:func:`rodsim.solve.bounded`): a case
whose budget runs out inside an operation computed nothing (``not_steady``, path ``none``, null
kinematics, the message saying where it stopped), it is no predictor, and the branch goes on with
the next case. The computation from the rigid helix after failed predictors is :func:`rodsim.solve.run`
with a budget of its own, as before. The attractor past the loss of stability runs after a case's steady part,
on its own budget (``numerics.attractor_wall_time_max``, :func:`rodsim.solve.past_stability`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import solve
from ..kernels.warmup import prepare as prepare_kernels
from ..params import Numerics, Swimmer
from ..result import Result
from ..status import PATH_CONTINUATION, PERIODIC, STABLE, STEADY, UNSTABLE

__all__ = ["follow_stiffness", "Branch", "LOSS_TOL", "LOSS_STEP", "LOSS_JUMPS"]

#: the loss of stability is bracketed by cases LOSS_STEP apart in P, then bisected to a bracket ratio 1 + LOSS_TOL
LOSS_STEP = 1.25
LOSS_TOL = 0.01
#: the loss search follows on past at most this many folds of the steady branch (Branch.locate_loss)
LOSS_JUMPS = 2


@dataclass
class Branch:
    """The cases of one stiffness sweep, in ascending ``P`` (:class:`rodsim.result.Result` each).

    ``cross_check``: ``P`` of the re-computed case, the path it took and the largest relative
    difference of ``U``, ``delta_U`` and ``delta_r`` between continuation and IDA (``None`` when no
    steady case was re-computed). ``wall_time_s`` of the whole branch.
    """

    swimmer: Swimmer
    numerics: Numerics
    results: list = field(default_factory=list)
    cross_check: dict | None = None
    wall_time_s: float = 0.0
    _states: dict = field(default_factory=dict, repr=False)  # P -> [(nodes, y)] of the steady cases
    _orbit: tuple | None = field(default=None, repr=False)  # (Phys, period [s]) of the last periodic attractor

    def refine(self, P: float, theory: bool = True):
        """Add the case at ``P`` by continuation from the computed case nearest in ``log P``; return it."""
        res = _continue(self, self.swimmer.with_P(P), theory)
        self.results.append(res)
        self.results.sort(key=lambda r: r.P)
        return res

    def probe(self, P: float, numerics: Numerics | None = None):
        """The case at ``P`` by continuation, not added to the branch (its states serve as predictors)."""
        keep = self.numerics
        if numerics is not None:
            self.numerics = numerics
        try:
            return _continue(self, self.swimmer.with_P(P), False)
        finally:
            self.numerics = keep

    def locate_loss(self, tol: float = LOSS_TOL, step: float = LOSS_STEP, max_steps: int = 120) -> dict:
        """Where stability is lost: the bracket ``(P_stable, P_unstable)`` of the rightmost eigenvalue's real part
        through 0, from the largest stable case upwards in factors ``step``, then bisected in log P to ``tol``
        (base level only, no attractor). ``{"P_c": ..., "bracket": [a, b], "probes": n}`` or ``{"P_c": None, ...}``.

        The search follows the branch: a probe that continuation could not reach (Newton from the neighbours
        failed; IDA from the rigid helix may then find a steady state of another branch, or none) is not stepped
        past. The step from the last stable case is halved instead, and grows back (x 1.5) after a success. When it
        fails at a step below ``tol`` the followed branch ends there (a fold: a real eigenvalue through 0, or a
        state the steady engine cannot compute). If IDA from the rigid helix found a stable steady state there,
        the rod jumps to it: that state (its levels, by IDA) becomes the branch the search follows on (at most
        :data:`LOSS_JUMPS` times), and the result lists each jump in ``folds`` (``lost`` = [a, b], ``U`` before
        and after [m/s]). Otherwise ``{"P_c": None, "lost": [a, b], "lost_message": ..., ...}``: continuation
        stable at ``a``, not at ``b`` (``b / a <= 1 + tol``).
        """
        nu = dataclasses.replace(self.numerics, extrapolate=False, attractor="off")

        def probe(P):
            """``(True | False | why the branch was not followed, the result)``: unstable, stable by continuation."""
            r = self.probe(P, nu)
            verdict = (r.stability or {}).get("verdict")
            if verdict == UNSTABLE:
                return True, r
            if verdict == STABLE and r.path == PATH_CONTINUATION:
                return False, r
            why = f"{r.status}: {r.message}" if verdict is None else f"path {r.path}, {verdict}: {r.message}"
            return "continuation failed; " + why.replace("\n", " ")[:300], r

        stable = [r for r in self.results if r.status == STEADY]
        if not stable:
            return {"P_c": None, "bracket": None, "probes": 0, "message": "no stable case to start from"}
        last = max(stable, key=lambda r: r.P)
        a, U_a, n = last.P, last.U, 0
        b = None
        folds = []
        h = h_max = math.log(step)  # the step in log P
        h_min = math.log1p(tol)
        while n < max_steps:
            P = a * math.exp(h)
            n += 1
            v, r = probe(P)
            if v is True:
                b = P
                break
            if v is False:
                a, U_a, h = P, r.U, min(h_max, 1.5 * h)
            elif h > h_min:
                h = max(h_min, 0.5 * h)
            elif (r.stability or {}).get("verdict") == STABLE and len(folds) < LOSS_JUMPS and self._jump(P, nu):
                folds.append({"lost": [a, P], "U": [U_a, r.U],
                              "message": f"the steady branch ends between P = {a:.4g} and {P:.4g}; IDA from the "
                                         f"rigid helix finds another stable steady state there (U {U_a:.4g} -> "
                                         f"{r.U:.4g} m/s), followed on"})
                a, U_a, h = P, r.U, h_max
            else:
                return {"P_c": None, "bracket": [a, None], "lost": [a, P], "probes": n, "lost_message": v,
                        "folds": folds,
                        "message": f"stable at P = {a:.4g} by continuation, the branch not followed to P = {P:.4g} "
                                   f"(lost before its stability is: a fold, or a state the steady engine cannot "
                                   f"compute)"}
        if b is None:
            return {"P_c": None, "bracket": [a, None], "probes": n, "folds": folds,
                    "message": f"still stable at P = {a:.4g}"}
        while b / a > 1.0 + tol:
            m = math.sqrt(a * b)
            n += 1
            v, _ = probe(m)
            if v is True:
                b = m
            elif v is False:
                a = m
            else:  # not followed inside the bracket: P_c is not bracketed any closer than (a, b)
                return {"P_c": math.sqrt(a * b), "bracket": [a, b], "probes": n, "folds": folds,
                        "message": f"bracket not refined below {b / a - 1:.2g}: {v[:200]} at P = {m:.4g}"}
        return {"P_c": math.sqrt(a * b), "bracket": [a, b], "probes": n, "folds": folds, "message": ""}

    def _jump(self, P: float, numerics: Numerics) -> bool:
        """Follow on from the steady state at ``P`` by IDA from the rigid helix (past a fold): its levels'
        states replace those of the branch's cases above the grid, so that continuation predicts from it."""
        keep = self.numerics
        self.numerics = numerics
        try:
            _from_rigid(self, self.swimmer.with_P(P), P)
        finally:
            self.numerics = keep
        if P not in self._states:
            return False
        grid = {r.P for r in self.results}
        self._states = {q: v for q, v in self._states.items() if q in grid or q == P}
        return True


def _states(levels) -> list:
    return [(lv.dae.N, lv.y.copy()) for lv in levels]


def _predictors(branch: Branch, P: float) -> list:
    """Start states for ``P``: the secant through the two nearest steady cases (in P), then the nearest one."""
    known = sorted(branch._states, key=lambda q: abs(math.log(q / P)))
    if not known:
        return []
    out = []
    if len(known) >= 2:
        a, b = sorted(known[:2])
        sa, sb = dict(branch._states[a]), dict(branch._states[b])
        c = (P - a) / (b - a)
        out.append([(N, sa[N] + c * (sb[N] - sa[N])) for N in sa if N in sb])
    out.append(branch._states[known[0]])
    return out


def _settled(levels, n_levels: int) -> bool:
    """Newton converged on every level it tried, and it tried them all or stopped at an unstable one.

    A steady state past the loss of stability is the branch's answer at that ``P`` (``not_steady`` with
    its growth rate); IDA from the rigid helix would only look for it again, and may not settle near it.
    """
    if not levels or not all(lv.newton.get("converged") for lv in levels):
        return False
    return len(levels) == n_levels or (levels[-1].stability or {}).get("verdict") == UNSTABLE


def _continue(branch: Branch, sw: Swimmer, theory: bool):
    t0 = time.perf_counter()
    nu = branch.numerics
    deadline = t0 + nu.wall_time_max

    def from_predictors():
        for start in _predictors(branch, sw.P):
            levels, _ = solve.steady_levels(sw, nu, start=start, deadline=deadline)
            if _settled(levels, len(nu.level_nodes(sw))):
                if all(lv.newton.get("converged") for lv in levels):
                    branch._states[sw.P] = _states(levels)
                return levels
        return None

    levels = solve.bounded(sw, nu, from_predictors, theory=theory, t_start=t0)
    if levels is None:
        # no predictor converged (or no steady case yet): from the rigid helix
        return solve.run(sw, nu, theory=theory)  # its states are not kept: it is no predictor
    if isinstance(levels, Result):  # the case's budget ran out: nothing computed
        return levels
    return solve.result_from_levels(sw, nu, levels, theory=theory, t_start=t0,
                                    attractor=_attractor(branch, sw, nu, levels))


def _from_rigid(branch: Branch, sw: Swimmer, P: float):
    """The levels at ``P`` by :func:`rodsim.solve.run`'s path (``(levels, relaxation)``), their states kept
    when all are steady."""
    nu = branch.numerics
    levels, rel = solve.steady_levels(sw, nu, deadline=time.perf_counter() + nu.wall_time_max)
    if all(lv.status == STEADY for lv in levels) and len(levels) == len(nu.level_nodes(sw)):
        branch._states[P] = _states(levels)
    return levels, rel


def _attractor(branch: Branch, sw: Swimmer, nu: Numerics, levels):
    """The attractor past the loss of stability, from the branch's last periodic orbit when it has one."""
    from ..steady.drive import from_phys, to_phys

    base = levels[0]
    y0 = period = None
    if branch._orbit is not None:
        y0, period = from_phys(base.dae, branch._orbit[0]), branch._orbit[1] / base.dae.scales.time
    att = solve.past_stability(sw, nu, levels, y_start=y0, period_guess=period, levels_too=False)
    if att is not None and att.kind == PERIODIC and att.y_cross is not None:
        branch._orbit = (to_phys(base.dae, att.y_cross), att.values["period"])
    elif att is not None:
        branch._orbit = None
    return att


def follow_stiffness(swimmer: Swimmer, numerics: Numerics | None = None, P_values=(), *, theory: bool = True,
                     cross_check: bool = True, progress=None) -> Branch:
    """Steady states of ``swimmer`` at the stiffnesses that give ``P_values`` (torque and geometry kept).

    Parameters
    ----------
    swimmer : rodsim.Swimmer
        The base case; its stiffness (``youngs_modulus`` or ``bending_stiffness``) is replaced per ``P``
        (:meth:`rodsim.Swimmer.with_P`).
    numerics : rodsim.Numerics
        Resolution and tolerances of every case (``extrapolate`` applies per case).
    P_values : sequence of float
        ``P = M L/EI`` (> 0), in any order; computed in ascending order.
    theory : attach :func:`rodsim.theory.summary` to each result.
    cross_check : re-compute the last steady case by IDA from the rigid helix and compare.
    progress : optional callable ``(Result)`` after each case.

    Returns
    -------
    Branch
    """
    numerics = numerics or Numerics()
    prepare_kernels()  # compiled kernels loaded (or compiled) before the first case's clock starts
    t0 = time.perf_counter()
    br = Branch(swimmer, numerics)
    for P in sorted(float(p) for p in P_values):
        sw = swimmer.with_P(P)
        if not br._states:
            out = solve.bounded(sw, numerics, lambda sw=sw, P=P: _from_rigid(br, sw, P), theory=theory)
            if isinstance(out, Result):  # the case's budget ran out: nothing computed
                res = out
            else:
                levels, rel = out
                res = solve.result_from_levels(sw, numerics, levels, rel, theory=theory,
                                               attractor=_attractor(br, sw, numerics, levels))
        else:
            res = _continue(br, sw, theory)
        br.results.append(res)
        if progress is not None:
            progress(res)
    steady = [r for r in br.results if r.status == STEADY and r.path == PATH_CONTINUATION]
    if cross_check and steady:
        r = steady[-1]
        ref = solve.run(r.swimmer, numerics, theory=False)
        diffs = [abs(r.U - ref.U) / abs(ref.U), abs(r.delta_U - ref.delta_U) / max(abs(ref.delta_U), 1e-300),
                 float(np.max(np.abs(r.delta_r - ref.delta_r)) / max(np.max(np.abs(ref.delta_r)), 1e-300))]
        br.cross_check = {"P": r.P, "ida_status": ref.status, "max_rel_diff": max(diffs) if ref.success else None}
    br.wall_time_s = time.perf_counter() - t0
    return br
