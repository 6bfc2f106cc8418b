"""Robustness (issue 17): a subset of ``scripts/robustness.py`` (the full grid: 980 cases).

Every case whose steady state is stable must end ``steady``, at a state equal to an independent solve
(Newton with continuation from the rigid helix for a time-stepping result; a tight-tolerance IDA run, or
IDA's own last state, for a fallback result); a case whose steady state is unstable must not. Each
family of the script runs at two (resolution, angle) pairs and two stiffnesses (P = 1e-3 and 0.8 times
the Hopf point measured at 101 nodes), plus the issue's case at the resolutions it named. IDA solves
the base level only, so these run one level (``extrapolate = False``); the issue's case also runs the
default extrapolated path (three levels, the refined ones by Newton), each level checked.

Agreement limit (``robustness.AGREE`` and the round-off term): two Newton-converged states of the same
discrete equations differ at round-off, measured at most ~1e-8 relative over the full sweep for
P >= 1e-3 (docs/robustness.md); a different root or an unconverged state differs at O(1).
"""

from __future__ import annotations

import pytest

from conftest import load_script

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def rb():
    return load_script("robustness.py", "robustness_script")


PAIRS = ((75, 30.0), (301, 60.0))


def _check(rows):
    bad = [r for r in rows if r["verdict"] != "ok"]
    assert not bad, "\n".join(
        f"{r['family']} {r['alpha']:g} deg N={r['nodes']} P={r['P']:.3g}: {r['status']} ({r['verdict']}): {r['message']}"
        for r in bad)
    for r in rows:
        if r["status"] == "steady":
            assert r["check_diff"] is not None and r["check_diff"] <= r["agree_limit"]


@pytest.mark.parametrize("family", [
    "abf-magnetic", "abf-rotation-free", "abf-rotation-held", "abf-rotation-held-nohead",
    "salmonella-motor", "salmonella-rotation-free", "salmonella-rotation-held",
])
def test_family(rb, family):
    rows = []
    for nodes, alpha in PAIRS:
        _, _, P_top, _ = rb.limit((family, alpha, 101))
        for P in (1e-3, P_top):
            rows.append(rb.case((family, alpha, nodes, P, False)))
    _check(rows)
    # below the loss of stability at the scan's resolution, the steady states here are all stable
    assert all(r["status"] == "steady" for r in rows if r["P"] == 1e-3)


def test_issue17_resolutions(rb):
    # the issue's case (P = 52 at 1000 rad/s): a stable steady state at every resolution, reached by IDA
    sw = rb.base_swimmer("abf-rotation-held-nohead", 45.0)
    rows = [rb.case(("abf-rotation-held-nohead", 45.0, n, sw.P, False)) for n in (51, 101, 201, 401)]
    _check(rows)
    assert all(r["status"] == "steady" and r["path"] == "ida" for r in rows)


def test_issue17_default_extrapolated_path(rb):
    # the default run (three levels from 51 and 101 base nodes): the base level by IDA, the refined
    # levels by Newton; every level steady, stable and equal to the continuation state at its resolution
    sw = rb.base_swimmer("abf-rotation-held-nohead", 45.0)
    rows = [rb.case(("abf-rotation-held-nohead", 45.0, n, sw.P, False, {"extrapolate": True})) for n in (51, 101)]
    _check(rows)
    for r in rows:
        assert r["status"] == "steady" and r["path"] == "ida"
        assert [c["nodes"] for c in r["level_checks"]] == r["level_nodes"] and len(r["level_nodes"]) == 3
