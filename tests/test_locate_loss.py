"""The loss-of-stability search of a stiffness branch (:meth:`rodsim.continuation.Branch.locate_loss`).

Fast tests script the probes (which P is reachable by continuation, where the rightmost eigenvalue crosses)
and check the search's logic; the slow test is the case that used to fail a whole campaign branch: Salmonella
in free motion at 15 deg, whose steady branch ends in a fold (a real eigenvalue through 0) near P = 26.1.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from rodsim.continuation.stiffness import LOSS_TOL, Branch
from rodsim.params import Numerics, preset
from rodsim.status import PATH_CONTINUATION, PATH_IDA, STABLE, STEADY, UNSTABLE


class Scripted(Branch):
    """A branch whose probes answer from ``rule(P, P_prev, jumped) -> (verdict | None, path)``; ``U = 1/P``."""

    def __init__(self, rule):
        super().__init__(preset("abf"), Numerics())
        self.rule, self.calls, self._last, self.jumped = rule, [], 1.0, 0
        self.results = [SimpleNamespace(P=1.0, status=STEADY, U=1.0)]

    def probe(self, P, numerics=None):
        verdict, path = self.rule(P, self._last, self.jumped)
        self.calls.append(P)
        if verdict == STABLE and path == PATH_CONTINUATION:
            self._last = P  # continuation's predictors come from the last case reached
        st = {"verdict": verdict} if verdict else {}
        return SimpleNamespace(stability=st, path=path, status=STEADY if verdict else "diverged", message="m",
                               U=1.0 / P)

    def _jump(self, P, numerics):
        self.jumped += 1
        self._last = P
        return True


def test_a_branch_end_with_nothing_past_it_is_bracketed_from_below_and_reported_lost_not_raised():
    # continuation reaches every P below 10; above it no steady state is computed at all (the old search
    # raised there and failed the whole campaign branch)
    def rule(P, prev, jumped):
        return (STABLE, PATH_CONTINUATION) if P < 10.0 else (None, PATH_IDA)

    out = Scripted(rule).locate_loss()
    a, b = out["lost"]
    assert out["P_c"] is None and a < 10.0 <= b and b / a <= 1.0 + LOSS_TOL * (1 + 1e-12) and out["folds"] == []
    assert "continuation failed" in out["lost_message"] and "not followed" in out["message"]


def test_past_a_fold_the_search_follows_the_stable_state_ida_finds_to_its_p_c():
    # the followed branch ends at 10 (a fold); IDA finds another stable state there, which continuation then
    # follows until its rightmost eigenvalue crosses at 15
    def rule(P, prev, jumped):
        if not jumped:
            return (STABLE, PATH_CONTINUATION) if P < 10.0 else (STABLE, PATH_IDA)
        return (STABLE, PATH_CONTINUATION) if P < 15.0 else (UNSTABLE, PATH_CONTINUATION)

    br = Scripted(rule)
    out = br.locate_loss()
    (fold,) = out["folds"]
    a, b = fold["lost"]
    assert br.jumped == 1 and a < 10.0 <= b and b / a <= 1.0 + LOSS_TOL * (1 + 1e-12)
    assert fold["U"] == [1.0 / a, 1.0 / b]
    lo, hi = out["bracket"]
    assert lo <= 15.0 < hi and hi / lo <= 1.0 + LOSS_TOL and out["message"] == ""


def test_a_step_too_long_for_continuation_is_shortened_and_p_c_still_bracketed():
    # Newton reaches P only within a factor 1.1 of the last case (a long step fails, IDA from the rigid helix
    # then lands on another state); the rightmost eigenvalue crosses at P_c = 20
    P_c = 20.0

    def rule(P, prev, jumped):
        if P / prev > 1.1:
            return STABLE, PATH_IDA
        return (UNSTABLE, PATH_CONTINUATION) if P > P_c else (STABLE, PATH_CONTINUATION)

    br = Scripted(rule)
    out = br.locate_loss()
    a, b = out["bracket"]
    assert a <= P_c < b and b / a <= 1.0 + LOSS_TOL and abs(math.log(out["P_c"] / P_c)) < math.log1p(LOSS_TOL)
    assert len(br.calls) <= 120


def test_an_unstable_probe_found_after_a_shortened_step_brackets_p_c():
    # the branch is reachable only in short steps and loses stability at P_c = 3 before any failure matters
    def rule(P, prev, jumped):
        if P / prev > 1.05:
            return None, PATH_IDA
        return (UNSTABLE, PATH_CONTINUATION) if P > 3.0 else (STABLE, PATH_CONTINUATION)

    out = Scripted(rule).locate_loss()
    a, b = out["bracket"]
    assert a <= 3.0 < b and out["message"] == ""


@pytest.mark.slow
def test_salmonella_free_15_deg_folds_then_loses_stability_on_the_second_branch():
    """The steady branch of Salmonella, free motion, 15 deg, 12 intervals per turn, two levels: continuation
    is stable to P = 26.10 and its real eigenvalue nearest 0 runs -1388, -821, -488 1/s at P = 24.1, 25.9,
    26.07 (lambda^2 linear in P to a fold near 26.14: ``scripts/fold_eigenvalues.py``). Past it IDA finds a
    second stable state (U 2.15e-5 against 2.92e-5 m/s), which continuation follows to a Hopf point between
    P = 30.35 (growth rate -0.13 1/s) and 30.66 (+0.45 1/s), measured in 1 % steps (docs/attractor.md 4.3).
    The old search raised at P = 33 and failed the whole campaign branch."""
    from rodsim.continuation import follow_stiffness

    sw = preset("salmonella", alpha_deg=15.0, motion="free")
    nu = Numerics(intervals_per_turn=12, levels=2, wall_time_max=120.0, attractor="off")
    br = follow_stiffness(sw, nu, [0.01, 0.1], cross_check=False)
    out = br.locate_loss()
    (fold,) = out["folds"]
    a, b = fold["lost"]
    assert 25.5 < a < 26.15 <= b and b / a <= 1.0 + LOSS_TOL * (1 + 1e-12)
    lo, hi = out["bracket"]
    # stable at lo, unstable at hi: the crossing, measured in (30.35, 30.66), lies between them
    assert lo < 30.66 and hi > 30.35 and hi / lo <= 1.0 + LOSS_TOL
