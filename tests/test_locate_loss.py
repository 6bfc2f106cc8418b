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
    """A branch whose probes answer from ``rule(P, P_prev) -> (verdict | None, path)``."""

    def __init__(self, rule):
        super().__init__(preset("abf"), Numerics())
        self.rule, self.calls, self._last = rule, [], 1.0
        self.results = [SimpleNamespace(P=1.0, status=STEADY)]

    def probe(self, P, numerics=None):
        verdict, path = self.rule(P, self._last)
        self.calls.append(P)
        if verdict == STABLE and path == PATH_CONTINUATION:
            self._last = P  # continuation's predictors come from the last case reached
        st = {"verdict": verdict} if verdict else {}
        return SimpleNamespace(stability=st, path=path, status=STEADY if verdict else "diverged", message="m")


def test_a_fold_is_bracketed_from_below_and_reported_lost_not_raised():
    # continuation reaches every P below the fold at 10; above it IDA finds another stable branch up to 12,
    # then nothing: the old search stepped onto the other branch and raised at the first P it could not compute
    def rule(P, prev):
        if P < 10.0:
            return STABLE, PATH_CONTINUATION
        return (STABLE, PATH_IDA) if P < 12.0 else (None, PATH_IDA)

    out = Scripted(rule).locate_loss()
    a, b = out["lost"]
    assert out["P_c"] is None and a < 10.0 <= b and b / a <= 1.0 + LOSS_TOL * (1 + 1e-12)
    assert "continuation failed" in out["lost_message"] and "not followed" in out["message"]


def test_a_step_too_long_for_continuation_is_shortened_and_p_c_still_bracketed():
    # Newton reaches P only within a factor 1.1 of the last case (a long step fails, IDA from the rigid helix
    # then lands on another state); the rightmost eigenvalue crosses at P_c = 20
    P_c = 20.0

    def rule(P, prev):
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
    def rule(P, prev):
        if P / prev > 1.05:
            return None, PATH_IDA
        return (UNSTABLE, PATH_CONTINUATION) if P > 3.0 else (STABLE, PATH_CONTINUATION)

    out = Scripted(rule).locate_loss()
    a, b = out["bracket"]
    assert a <= 3.0 < b and out["message"] == ""


@pytest.mark.slow
def test_salmonella_free_15_deg_branch_is_lost_at_its_fold_without_error():
    """The steady branch of Salmonella, free motion, 15 deg, 12 intervals per turn, two levels: continuation
    is stable to P = 26.10 and its real eigenvalue nearest 0 runs -1388, -821, -488 1/s at P = 24.1, 25.9,
    26.07 (lambda^2 linear in P to a fold near 26.14, docs/attractor.md 4.3): the search reports the branch
    lost there, where the old one raised at P = 33."""
    from rodsim.continuation import follow_stiffness

    sw = preset("salmonella", alpha_deg=15.0, motion="free")
    nu = Numerics(intervals_per_turn=12, levels=2, wall_time_max=120.0, attractor="off")
    br = follow_stiffness(sw, nu, [0.01, 0.1], cross_check=False)
    out = br.locate_loss()
    a, b = out["lost"]
    assert out["P_c"] is None and 25.5 < a < 26.2 and b / a <= 1.0 + LOSS_TOL * (1 + 1e-12)
