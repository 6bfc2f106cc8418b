"""The campaign store at scale (issue 23): records synced in groups."""

from __future__ import annotations

import tomllib

import rodsim
from rodsim.campaign.definition import parse_campaign

TOML = """
name = "scale"
[[group]]
name = "abf"
preset = "abf"
theory_only = true
[group.sweep]
alpha_deg = [20, 40, 60]
P = [1e-4, 1e-2]
"""


def _campaign():
    return parse_campaign(tomllib.loads(TOML))


def test_records_are_synced_in_groups_and_every_one_by_the_end_of_the_run(tmp_path, monkeypatch):
    # issue 23: two fsyncs per record (its file and its folder) took 12 ms of the main process per case;
    # the store now writes records without them and syncs them in groups (Store.sync): by the end of the
    # run every record has been fsynced once under its final name, and each folder far fewer times
    import os

    import rodsim.atomic as atomic

    files, dirs = [], []
    real_file, real_dir = atomic._fsync_file, atomic._fsync_dir
    monkeypatch.setattr(atomic, "_fsync_file", lambda p: (files.append(os.path.abspath(p)), real_file(p)))
    monkeypatch.setattr(atomic, "_fsync_dir", lambda d: (dirs.append(os.path.abspath(d)), real_dir(d)))
    out = tmp_path / "c"
    summ = rodsim.run_campaign(_campaign(), out, workers=0, report=False)
    assert summ.computed == 6
    recs = sorted(os.path.abspath(p) for p in (out / "cases").glob("*.json"))
    assert len(recs) == 6
    synced = [f for f in files if f.endswith(".json") and "/cases/" in f]
    assert sorted(synced) == recs  # each once, under its final name (not its temporary)
    assert dirs.count(os.path.abspath(out / "cases")) < len(recs)


def test_the_time_left_counts_the_work_left_not_the_cases_left():
    # heaviest first, as the runner orders them: one 400-node case took 40 s of its worker, 9 cases of
    # 100 nodes are left on 2 workers -> 9 * 100 * (40 / 400) / 2 = 45 s. The count-based estimate
    # (elapsed per finished simulation times those left) would say 9 x the elapsed time
    import io
    import re

    from rodsim.campaign.progress import Progress

    buf = io.StringIO()
    pr = Progress("x", total=10, stored=0, stream=buf, sims_todo=10, work_todo=400 + 9 * 100, slots=2)
    pr.add_work(400, 40.0)
    pr.update(sim=True)
    assert pr.eta() == 45.0
    assert re.search(r"~45s left", buf.getvalue())
    pr.drop_work(100)  # one case lost: its work leaves the estimate
    pr.update(failed_delta=1, lost=True, sim=True)
    assert pr.eta() == 40.0
    # theory-only or unmeasured work: the count-based estimate is kept
    q = Progress("y", total=4, stored=0, stream=io.StringIO(), sims_todo=0)
    q.add_work(0, 0.01)
    q.update(sim=False)
    assert 0.0 <= q.eta() < 60.0  # elapsed per case x 3 cases left: finite, from the counts


def test_on_a_terminal_the_line_is_a_tqdm_bar_and_elsewhere_one_line_per_update():
    import io

    import pytest

    from rodsim.campaign.progress import Progress

    pytest.importorskip("tqdm")

    class Tty(io.StringIO):
        def isatty(self):
            return True

    t = Tty()
    pr = Progress("tty", total=3, stored=1, stream=t, sims_todo=2, work_todo=200, slots=1)
    pr.add_work(100, 2.0)
    pr.update(sim=True)
    pr.update(sim=True, final=True)
    out = t.getvalue()
    assert "[tty]" in out and "3/3 cases" in out and "%|" in out  # tqdm's bar
    f = io.StringIO()
    pr = Progress("log", total=3, stored=1, stream=f, sims_todo=2)
    pr.update(sim=True)
    pr.update(sim=True)
    assert len(f.getvalue().splitlines()) == 2 and "\r" not in f.getvalue()


def test_a_record_file_is_checked_on_its_bytes_and_edits_are_caught(tmp_path, monkeypatch):
    # issue 23: a record's file is its canonical JSON with the checksum last, so a load checks the bytes
    # and does not serialise the parsed record again (4 ms of a 66 kB main-job record)
    import json

    import rodsim.campaign.store as S

    out = tmp_path / "c"
    rodsim.run_campaign(_campaign(), out, workers=0, report=False)
    st = S.Store(out)
    files = sorted((out / "cases").glob("*.json"))
    recs = {p.stem: st.load(p.stem) for p in files}
    assert all(why is None for _, why in recs.values())
    # the new layout is checked without record_checksum
    calls = []
    real = S.record_checksum
    monkeypatch.setattr(S, "record_checksum", lambda r: (calls.append(1), real(r))[1])
    assert st.load(files[0].stem)[1] is None and not calls
    # an edit that keeps the layout (one value changed in the text): caught on the bytes, then on the record
    text = files[0].read_text()
    rec = json.loads(text)
    assert rec["theory"], "a theory-only record carries numbers to edit"
    edited = text.replace('"status":"theory"', '"status":"error"', 1)
    assert edited != text
    files[0].write_text(edited)
    assert "checksum" in st.load(files[0].stem)[1]
    # a store written before (indented, spaced, checksum in sorted position) still loads, by the record
    old = json.loads(files[1].read_text())
    files[1].write_text(json.dumps(old, sort_keys=True, indent=2))
    calls.clear()
    assert st.load(files[1].stem) == (old, None) and calls


def test_theory_only_cases_go_in_batches_and_a_failing_one_is_lost_alone(tmp_path, monkeypatch):
    # issue 23: one task per theory-only case cost ~90 ms of Dask's round trip against the case's ~10 ms;
    # they now travel in batches (worker.compute_batch); a case whose function raises is lost, not its batch
    import rodsim.campaign.runner as R
    from rodsim.campaign.executor import Executor

    submitted = []

    class Counting(Executor):  # runs in this process, but is not "inline": batching applies
        kind = "pool"
        n_slots = 1

        def submit(self, fn, *args):
            submitted.append(fn.__name__)
            return super().submit(fn, *args)

    monkeypatch.setattr(R, "make_executor", lambda workers=None, scheduler=None: Counting())
    toml = TOML.replace("alpha_deg = [20, 40, 60]", "alpha_deg = [10, 20, 30, 40, 50, 60, 70, 80]").replace(
        "P = [1e-4, 1e-2]", "P = [1e-4, 1e-3, 1e-2]")
    camp = parse_campaign(tomllib.loads(toml))
    victim = camp.cases[5]
    real = R.compute_case

    def flaky(inputs, key, code):
        if inputs == victim.inputs:
            raise MemoryError("injected")
        return real(inputs, key, code)

    monkeypatch.setattr(R, "compute_case", flaky)
    summ = rodsim.run_campaign(camp, tmp_path / "c", report=False, progress=False)
    # 24 cases, window 2: batches of 24 // 8 = 3
    assert len(camp.cases) == 24 and submitted == ["compute_batch"] * 8
    assert summ.computed == 23 and set(summ.lost) == {victim.key} and "MemoryError: injected" in summ.lost[victim.key]
    # the next run computes the lost one
    monkeypatch.setattr(R, "compute_case", real)
    submitted.clear()
    summ = rodsim.run_campaign(camp, tmp_path / "c", report=False, progress=False)
    assert summ.stored == 23 and summ.computed == 1 and submitted == ["compute_case"]


def test_the_time_left_weighs_a_unit_by_the_cost_model():
    # issue 23: counted in nodes, the main job's first estimate read 68 s left of a 243 s run: its SBT cases
    # (dense mobility, ~N^3) weighed like RFT cases of as many nodes. The work is now preflight.estimate's time
    from rodsim import preflight
    from rodsim.campaign.runner import _Unit, _unit_work
    from rodsim.params import Numerics

    toml = TOML.replace("theory_only = true", "theory_only = false") + """
[[group]]
name = "abf_sbt"
preset = "abf"
[group.swimmer]
hydrodynamics = "sbt"
[group.sweep]
alpha_deg = [40]
P = [1e-2]
"""
    camp = parse_campaign(tomllib.loads(toml))
    rft = next(c for c in camp.cases if c.inputs["swimmer"]["hydrodynamics"] == "rft")
    sbt = next(c for c in camp.cases if c.inputs["swimmer"]["hydrodynamics"] == "sbt")
    w = {k: _unit_work(_Unit("case", "k", c, [c])) for k, c in (("rft", rft), ("sbt", sbt))}
    for k, c in (("rft", rft), ("sbt", sbt)):
        sw, nu = rodsim.Swimmer(**c.inputs["swimmer"]), Numerics(**c.inputs["numerics"])
        assert w[k] == preflight.estimate(sw, nu).seconds > 0
    # measured in the main job at load 5-10: an SBT case took 36 s of worker time, an RFT axial one 4.6 s
    assert w["sbt"] > 3 * w["rft"]
    theory = camp.cases[0]
    theory.inputs["theory_only"] = True
    assert _unit_work(_Unit("case", "t", theory, [theory])) == 0.0
