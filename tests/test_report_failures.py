"""The campaign report's Failures section and header count the cases a branch added past the loss of stability
(issue 21): campaign `instability` had 14 such cases, 12 unsettled, under "All simulated cases reached a steady
state"."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import rodsim
from rodsim.campaign import analysis as an
from rodsim.campaign.report import failures, write_outputs

UNSETTLED_MSG = ("Newton found a steady state, but it is linearly unstable (growth rate 0.05249 1/s at frequency "
                 "180.2 rad/s in the co-moving frame): the transient does not settle on it; attractor: unsettled: "
                 "wall-clock budget reached after 13 cycles (last cycle: amplitude 0.3946 L)")


def _record(status, attractor, message, P):
    sw = dataclasses.asdict(rodsim.preset("abf"))
    return {"inputs": {"swimmer": sw, "numerics": {"nodes": 98}}, "status": status, "message": message,
            "result": {"P": P, "attractor": attractor, "wall_time_s": 1.0,
                       "stability": {"stable": False, "growth_rate": 0.05, "growth_frequency": 180.2}},
            "code": {"rodsim": "test", "source_hash": "0"}}


def _campaign():
    branch = SimpleNamespace(key="b", meta={"group": "abf-free", "role": "stiffness"})
    camp = SimpleNamespace(name="t", description="", cases=[], branches=[branch], analyses=[])
    records = {
        "b": {"result": {"cases": [{"key": "k1", "role": "loss", "P": 13.8}, {"key": "k2", "role": "loss", "P": 18.8},
                                   {"key": "k3", "role": "loss", "P": 20.0}]}},
        "k1": _record("not_steady", "unsettled", UNSETTLED_MSG, 13.8),
        "k2": _record("periodic", "periodic", "periodic orbit: period 0.0238 s after 40 cycles", 18.8),
        "k3": _record("steady", "steady", "IDA state within 1e-6 of the Newton steady state", 20.0),
    }
    return camp, records


def test_the_cases_past_the_loss_are_counted_and_listed_with_status_attractor_and_message():
    camp, records = _campaign()
    loss = an.added_rows(camp, records, "loss")
    assert [r["key"] for r in loss] == ["k1", "k2", "k3"] and {r["case_role"] for r in loss} == {"loss"}
    text = "\n".join(failures.section([], loss).lines)
    assert "All simulated cases reached a steady state" not in text
    assert "2 of 3 simulated cases have no stable steady state" in text
    assert "not_steady / unsettled 1" in text and "periodic / periodic 1" in text
    row = next(ln for ln in text.splitlines() if "| not_steady | unsettled |" in ln)
    assert "attractor: unsettled: wall-clock budget reached after 13 cycles" in row
    # the rows of the campaign's own grid are not counted twice when a branch lists them too
    assert "2 of 3" in "\n".join(failures.section(loss[:1], loss).lines)


def test_the_written_report_does_not_claim_every_case_steady(tmp_path):
    camp, records = _campaign()
    write_outputs(camp, records, tmp_path)
    report = (tmp_path / "report.md").read_text()
    fail = report.split("## Failures", 1)[1]
    assert "All simulated cases reached a steady state" not in fail
    assert "| not_steady | unsettled |" in fail and "| periodic | periodic |" in fail
    assert "3 past the loss of stability (status: not_steady 1, periodic 1, steady 1)" in report
