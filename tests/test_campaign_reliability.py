"""Reliability of campaigns (issue 15): the store, --report-only, concurrent runs, killed processes, Dask faults.

Fast tests use the 4-case, 21-node campaign of ``test_campaign.py`` run in-process.
``-m slow`` adds: kill -9 of a run at random moments then resume, a killed main
process (its workers must go), Ctrl-C, two concurrent runs sharing the work,
and Dask: a loopback ``LocalCluster`` against the local pool, and the faults
(non-Dask listener, closed port, no worker, a scheduler killed mid-run).
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from conftest import campaign_args as _args
from conftest import process_env, tiny_campaign
from conftest import read_table as _table
from conftest import write_file as _write
from rodsim.campaign import executor as ex_mod
from rodsim.campaign.claims import Claims, pid_alive
from rodsim.campaign.definition import load_campaign, parse_campaign
from rodsim.campaign.progress import Progress
from rodsim.campaign.runner import run_campaign
from rodsim.campaign.store import Store, record_checksum
from rodsim.cli.campaign import handle as cmd_campaign

ROOT = Path(__file__).resolve().parents[1]

# no analyses: the report is the header, failures and store events (no plots, so the tests stay fast)
TINY = tiny_campaign("[]")

# 8 cases, a few tenths of a second each: room to kill a run in the middle
EIGHT = TINY.replace('name = "tiny"', 'name = "eight"').replace("P = [0.01, 0.035]",
                                                               "P = [0.001, 0.003, 0.01, 0.035]").replace(
    "nodes = 34", "nodes = 42")








def _env():
    return process_env(MPLBACKEND="Agg")


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, lines
    assert len(lines[0]) <= 300 and "Traceback" not in lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    """The tiny campaign run once, uninterrupted, in-process: (toml, folder)."""
    d = tmp_path_factory.mktemp("ref")
    f = _write(d, TINY)
    assert cmd_campaign(_args(f, d / "out")) == 0
    return f, d / "out"


def _copy_store(ref_out: Path, dst: Path) -> Path:
    dst.mkdir(parents=True)
    shutil.copytree(ref_out / "cases", dst / "cases")
    shutil.copy(ref_out / "campaign.json", dst / "campaign.json")
    return dst


# ------------------------------------------------------------ 1. --report-only
def test_report_only_missing_folder_is_one_line_and_creates_nothing(ref, tmp_path, capsys):
    f, _ = ref
    for out in (tmp_path / "nope", tmp_path / "a" / "b"):
        assert cmd_campaign(_args(f, out, report_only=True)) == 2
        line = _one_line(capsys.readouterr().err)
        assert "--out" in line and "no campaign store" in line
        assert not out.exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    assert cmd_campaign(_args(f, empty, report_only=True)) == 2
    _one_line(capsys.readouterr().err)
    assert list(empty.iterdir()) == []


def test_report_only_exit_status_matches_the_run(ref, tmp_path):
    f, ref_out = ref
    out = _copy_store(ref_out, tmp_path / "o")
    assert cmd_campaign(_args(f, out, report_only=True)) == 0
    # a case missing: the run would exit 1, so must --report-only
    victim = sorted((out / "cases").glob("*.json"))[0]
    victim.unlink()
    assert cmd_campaign(_args(f, out, report_only=True)) == 1
    assert "Incomplete: 1 case(s) missing" in (out / "report.md").read_text()
    # a case not steady (a valid record, written through the store so its checksum is right)
    out2 = _copy_store(ref_out, tmp_path / "o2")
    st = Store(out2)
    p = sorted((out2 / "cases").glob("*.json"))[0]
    rec, why = st.load(p.stem)
    assert why is None
    rec.update(status="not_steady", message="injected: not steady")
    st.write(rec)
    assert cmd_campaign(_args(f, out2, report_only=True)) == 1


# ------------------------------------------------------------ 8. the store
def test_checksum_catches_an_edited_record(ref, tmp_path):
    f, ref_out = ref
    out = _copy_store(ref_out, tmp_path / "o")
    files = sorted((out / "cases").glob("*.json"))
    st = Store(out)
    # edited: valid JSON, every key present and matching, U scaled by 1.5
    rec = json.loads(files[0].read_text())
    rec["result"]["U"] *= 1.5
    files[0].write_text(json.dumps(rec))
    # truncated
    files[1].write_text(files[1].read_text()[:300])
    # foreign: another case's record under this key's name
    files[2].write_text(files[3].read_text())
    why = {p.stem: st.load(p.stem)[1] for p in files}
    assert "checksum" in why[files[0].stem]
    assert "bad JSON" in why[files[1].stem]
    assert "stored key" in why[files[2].stem]
    assert why[files[3].stem] is None
    # an old (schema 1) record has no checksum: not trusted either
    old = json.loads(files[3].read_text())
    old.pop("checksum")
    old["schema"] = 1
    assert st.check(files[3].stem, old) is not None
    # the run recomputes the three, the report lists them, the table is the reference's
    camp = load_campaign(str(f))
    s = run_campaign(camp, out, workers=0, progress=False)
    assert s.stored == 1 and s.computed == 3 and s.recomputed_corrupt == 3
    assert cmd_campaign(_args(f, out)) == 0
    rep = (out / "report.md").read_text()
    assert "Records recomputed because the stored one was corrupt (3)" in rep
    for p in files[:3]:
        assert p.stem in rep
    assert "checksum mismatch" in rep
    assert _table(out / "cases.csv") == _table(ref_out / "cases.csv")
    # a checksum is over the canonical JSON: key order and spacing do not matter
    rec = json.loads(files[0].read_text())
    assert record_checksum(json.loads(json.dumps(rec, indent=2))) == rec["checksum"]


def test_one_campaign_per_folder(ref, tmp_path, capsys):
    f, ref_out = ref
    out = _copy_store(ref_out, tmp_path / "o")
    assert cmd_campaign(_args(f, out, report_only=True)) == 0
    before = {p: p.read_bytes() for p in (out / "cases.csv", out / "report.md")}
    other = _write(tmp_path, TINY.replace('name = "tiny"', 'name = "other"'), "other.toml")
    edited = _write(tmp_path, TINY.replace("alpha_deg = [30.0, 45.0]", "alpha_deg = [30.0, 50.0]"), "edited.toml")
    for g in (other, edited):
        for kw in ({}, {"report_only": True}):
            assert cmd_campaign(_args(g, out, **kw)) == 2
            line = _one_line(capsys.readouterr().err)
            assert "holds campaign 'tiny'" in line and "--out" in line
    assert {p: p.read_bytes() for p in before} == before  # nothing overwritten
    # the same definition, laid out differently with comments, is the same campaign
    same = _write(tmp_path, "# a comment\n" + TINY.replace("nodes = 34", "nodes   =   34  # resolution"),
                  "same.toml")
    assert cmd_campaign(_args(same, out, report_only=True)) == 0
    assert load_campaign(str(same)).definition_hash() == load_campaign(str(f)).definition_hash()


def test_new_code_version_resumes_into_the_same_folder(ref, tmp_path, monkeypatch):
    f, ref_out = ref
    out = _copy_store(ref_out, tmp_path / "o")
    import rodsim.campaign.runner as runner
    import rodsim.campaign.store as store

    real = store.code_version(refresh=True)
    monkeypatch.setattr(runner, "code_version", lambda refresh=False: dict(real, source_hash="0" * 16))
    camp = load_campaign(str(f))
    s = run_campaign(camp, out, workers=0, progress=False)  # not refused: same campaign, newer code
    assert s.stored == 0 and s.computed == 4
    assert len(list((out / "cases").glob("*.json"))) == 8  # the old records stay, valid, for --report-only


def test_worker_record_never_carries_nan(monkeypatch):
    import math

    import numpy as np

    import rodsim.solve
    from rodsim.campaign.store import code_version
    from rodsim.campaign.worker import compute_case

    camp = parse_campaign({"group": [{"preset": "abf", "numerics": {"nodes": 21}, "sweep": {"alpha_deg": [45.0]}}]})
    c = camp.cases[0]
    code = code_version(refresh=True)

    class Fake:
        status, message, s, x, x_ref = "steady", "fake", None, None, None

        def __init__(self, extra):
            self.extra = extra

        def to_dict(self):
            return {"U": float("nan"), "omega": np.float64("inf"), "v": np.array([1.0, np.nan]), **self.extra}

    monkeypatch.setattr(rodsim.solve, "run", lambda *a, **k: Fake({}))
    rec = compute_case(c.inputs, "k", code)
    json.dumps(rec, allow_nan=False)
    assert rec["result"]["U"] is None and rec["result"]["omega"] is None and rec["result"]["v"] == [1.0, None]
    monkeypatch.setattr(rodsim.solve, "run", lambda *a, **k: Fake({"obj": object(), "z": complex(1, math.nan)}))
    rec = compute_case(c.inputs, "k", code)
    json.dumps(rec, allow_nan=False)
    assert rec["status"] == "error" and "not storable" in rec["message"]


# ------------------------------------------------------------ claims: concurrent runs share the work
def _sleeper():
    return subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])


def test_claims_live_dead_and_take_over(tmp_path):
    a, b = Claims(tmp_path / "claims"), Claims(tmp_path / "claims")
    assert a.acquire("k1") and not b.acquire("k1")  # held by a live run (this process)
    a.release("k1")
    assert b.acquire("k1")
    b.release("k1")
    # a claim left by a killed run (dead pid on this host) is taken over at once
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    (tmp_path / "claims" / "k2.claim").write_text(json.dumps({"pid": p.pid, "host": a.host, "token": "x"}))
    assert not pid_alive(p.pid) and a.acquire("k2")
    # a claim from another host is stale only when its heartbeat (mtime) is old
    (tmp_path / "claims" / "k3.claim").write_text(json.dumps({"pid": 1, "host": "elsewhere", "token": "y"}))
    assert not a.acquire("k3")
    old = time.time() - 3600
    os.utime(tmp_path / "claims" / "k3.claim", (old, old))
    assert a.acquire("k3")


def test_run_takes_the_records_of_a_concurrent_run(ref, tmp_path):
    """Every case claimed by another live run: this run computes none and takes the other's records."""
    f, ref_out = ref
    out = tmp_path / "o"
    out.mkdir()
    shutil.copy(ref_out / "campaign.json", out / "campaign.json")
    (out / "cases").mkdir()
    other = _sleeper()
    try:
        host = Claims(out / "claims").host
        (out / "claims").mkdir()
        for p in (ref_out / "cases").glob("*.json"):
            (out / "claims" / f"{p.stem}.claim").write_text(json.dumps({"pid": other.pid, "host": host, "token": "o"}))
        camp = load_campaign(str(f))
        box = {}
        t = threading.Thread(target=lambda: box.update(s=run_campaign(camp, out, workers=0, progress=False,
                                                                        poll_s=0.05)))
        t.start()
        time.sleep(1.0)
        assert t.is_alive()  # waiting for the other run
        for p in (ref_out / "cases").glob("*.json"):  # the other run stores its records, then releases
            shutil.copy(p, out / "cases" / p.name)
            (out / "claims" / f"{p.stem}.claim").unlink()
        t.join(30)
        assert not t.is_alive()
    finally:
        other.kill()
        other.wait()
    s = box["s"]
    assert s.computed == 0 and s.shared == 4 and len(s.records) == 4


def test_progress_never_shows_negative_time_left():
    import io

    buf = io.StringIO()
    pr = Progress("x", total=4, stored=0, stream=buf, sims_todo=2)
    pr.update(sim=True)
    for _ in range(3):
        pr.update(failed_delta=1, lost=True, sim=False)  # lost theory-only cases
    assert "-" not in buf.getvalue().split("left")[-2].split("~")[-1]
    assert "3 lost" in buf.getvalue()


def test_a_case_whose_worker_keeps_dying_is_tried_twice_then_lost(ref, tmp_path, monkeypatch):
    """Fault injection: one case breaks its worker every time; the others are computed, it is lost with its reason."""
    from concurrent.futures import Future
    from concurrent.futures.process import BrokenProcessPool

    import rodsim.campaign.runner as runner
    from rodsim.campaign.executor import Executor

    f, ref_out = ref
    camp = load_campaign(str(f))
    calls = []

    class Crashing(Executor):
        kind, n_slots = "pool", 2

        def submit(self, fn, inputs, key, code):
            calls.append(key)
            if inputs["swimmer"]["alpha_deg"] == 45.0 and abs(Swimmer_P(inputs) - 0.035) < 1e-9:
                fut = Future()
                fut.set_exception(BrokenProcessPool("injected: worker killed"))
                return fut
            return super().submit(fn, inputs, key, code)

        def explain(self, exc):
            return "a worker process died abruptly (injected)"

        def retryable(self, exc):
            return isinstance(exc, BrokenProcessPool)

    monkeypatch.setattr(runner, "make_executor", lambda workers, scheduler: Crashing())
    s = run_campaign(camp, tmp_path / "o", workers=2, progress=False)
    assert s.computed == 3 and len(s.lost) == 1
    (bad,) = s.lost
    assert calls.count(bad) == 2 and "died abruptly" in s.lost[bad]
    assert not list((tmp_path / "o" / "claims").glob("*.claim"))
    assert Store(tmp_path / "o").runs()[-1]["lost"] == s.lost


def Swimmer_P(inputs):
    from rodsim.params import Swimmer

    return Swimmer(**inputs["swimmer"]).P


# ------------------------------------------------------------ Dask: malformed addresses (no network)
@pytest.mark.parametrize("addr", ["notanaddress", "tls://127.0.0.1:1", "tcp://127.0.0.1", "http://127.0.0.1:1",
                                  "tcp://127.0.0.1:99999", "tcp://127.0.0.1:1\n2", "::1:8786"])
def test_malformed_scheduler_is_one_line(tmp_path, capsys, addr):
    pytest.importorskip("distributed")
    f = _write(tmp_path, TINY)
    t0 = time.monotonic()
    assert cmd_campaign(_args(f, tmp_path / "o", workers=None, scheduler=addr)) == 2
    assert time.monotonic() - t0 < 5
    line = _one_line(capsys.readouterr().err)
    assert "--scheduler" in line and "\n" not in line
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------ slow: kill -9, killed main, Ctrl-C
def _valid(out):
    st = Store(out)
    return {p.stem for p in (out / "cases").glob("*.json") if st.load(p.stem)[0] is not None}


@pytest.mark.slow
def test_kill9_at_random_moments_then_resume_is_bit_identical(tmp_path):
    f = _write(tmp_path, EIGHT, "eight.toml")
    ref_out = tmp_path / "ref"
    assert cmd_campaign(_args(f, ref_out, workers=1)) == 0
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "rodsim", "campaign", str(f), "--out", str(out), "--workers", "2", "--quiet"]
    rng = random.Random(15)
    figures = []
    for moment in range(3):
        n0 = len(_valid(out)) if (out / "cases").is_dir() else 0
        proc = subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
        # a random moment once the run has started computing (1 to 3 new records), or a random delay
        target = n0 + rng.randint(1, 3)
        deadline = time.monotonic() + 120
        delay = rng.uniform(0.0, 0.4)
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "cases").is_dir() and len(list((out / "cases").glob("*.json"))) >= target:
                time.sleep(delay)
                break
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        n1 = len(_valid(out))
        figures.append((moment, n0, n1))
        assert all(Store(out).load(p.stem)[0] is not None for p in (out / "cases").glob("*.json"))
    camp = load_campaign(str(f))
    s = run_campaign(camp, out, workers=1, progress=False)
    assert s.stored == figures[-1][2] and s.computed == 8 - s.stored and not s.corrupt
    assert cmd_campaign(_args(f, out)) == 0
    assert _table(out / "cases.csv") == _table(ref_out / "cases.csv")
    print("kill -9 figures (moment, valid before, valid after):", figures, "recomputed on resume:", s.computed)


def _descendants(pid):
    kids = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                st = Path(f"/proc/{d}/stat").read_text()
                kids.setdefault(int(st[st.rindex(")") + 2:].split()[1]), []).append(int(d))
            except (OSError, ValueError):
                continue
    out, todo = [], [pid]
    while todo:
        c = kids.get(todo.pop(), [])
        out += c
        todo += c
    return out


def _running(pid):
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


# two cases that each run to their 20 s budget (tight tolerances at 401 nodes)
LONG = """
name = "long"
analyses = ["stiffness"]
[numerics]
wall_time_max = 20.0
rtol = 1e-10
atol = 1e-14
nodes = 401
[[group]]
name = "salmonella"
preset = "salmonella"
[group.sweep]
alpha_deg = [12.5, 20.0]
P = [0.1]
"""


@pytest.mark.slow
def test_killed_main_process_takes_its_workers_along(tmp_path):
    f = _write(tmp_path, LONG, "long.toml")
    proc = subprocess.Popen([sys.executable, "-m", "rodsim", "campaign", str(f), "--out", str(tmp_path / "o"),
                             "--workers", "2", "--quiet"], cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        desc = []
        while time.monotonic() < deadline and len(desc) < 3:  # forkserver (+ resource tracker) + 2 workers
            time.sleep(0.5)
            desc = _descendants(proc.pid)
        assert len(desc) >= 3, desc
        time.sleep(1.0)  # the workers are inside a case
        os.kill(proc.pid, signal.SIGKILL)  # the main process only
        proc.wait()
        t0 = time.monotonic()
        while time.monotonic() - t0 < 10 and any(_running(d) for d in desc):
            time.sleep(0.05)
        gone_after = time.monotonic() - t0
        alive = [d for d in desc if _running(d)]
        print(f"workers gone {gone_after:.2f} s after the main process was killed")
        assert not alive and gone_after < 5
    finally:
        with __import__("contextlib").suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.mark.slow
def test_a_killed_worker_is_replaced_and_its_case_retried(tmp_path):
    f = _write(tmp_path, EIGHT, "eight.toml")
    ref_out = tmp_path / "ref"
    assert cmd_campaign(_args(f, ref_out, workers=1)) == 0
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "rodsim", "campaign", str(f), "--out", str(out),
                             "--workers", "2"], cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        victim = None
        while time.monotonic() < deadline and victim is None and proc.poll() is None:
            # a pool worker: a grandchild (main -> forkserver -> worker) that has computed something
            for child in _descendants(proc.pid):
                if _descendants(child):
                    victim = _descendants(child)[0]
            time.sleep(0.05)
        assert victim is not None
        os.kill(victim, signal.SIGKILL)
        _, err = proc.communicate(timeout=120)
    finally:
        with __import__("contextlib").suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    (run,) = Store(out).runs()
    assert run["retried"] and not run["lost"] and run["computed"] == 8
    assert all("died abruptly" in why for why in run["retried"].values())
    assert _table(out / "cases.csv") == _table(ref_out / "cases.csv")
    print(f"killed worker: {len(run['retried'])} case(s) in flight retried, all 8 stored")


@pytest.mark.slow
def test_ctrl_c_is_one_line(tmp_path):
    f = _write(tmp_path, LONG, "long.toml")
    proc = subprocess.Popen([sys.executable, "-m", "rodsim", "campaign", str(f), "--out", str(tmp_path / "o"),
                             "--workers", "2", "--quiet"], cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(_descendants(proc.pid)) < 3:
        time.sleep(0.3)
    time.sleep(1.0)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal sends to the whole foreground group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    line = _one_line(err)
    assert "interrupted" in line


@pytest.mark.slow
def test_two_runs_of_one_campaign_share_the_work(tmp_path):
    f = _write(tmp_path, EIGHT, "eight.toml")
    ref_out = tmp_path / "ref"
    assert cmd_campaign(_args(f, ref_out, workers=1)) == 0
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "rodsim", "campaign", str(f), "--out", str(out), "--workers", "1", "--quiet"]
    procs = [subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL) for _ in range(2)]
    assert [p.wait(timeout=300) for p in procs] == [0, 0]
    runs = Store(out).runs()
    assert len(runs) == 2
    computed = [r["computed"] for r in runs]
    assert sum(computed) == 8, computed  # each case computed once, by one of the two runs
    assert _table(out / "cases.csv") == _table(ref_out / "cases.csv")
    assert not list((out / "claims").glob("*.claim"))


# ------------------------------------------------------------ slow: Dask
@pytest.fixture
def dask_env():
    distributed = pytest.importorskip("distributed")
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    return distributed


@pytest.mark.slow
def test_dask_loopback_cluster_matches_local_pool(dask_env, tmp_path):
    f = _write(tmp_path, EIGHT, "eight.toml")
    t0 = time.perf_counter()
    with dask_env.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None) as cl:
        rc = cmd_campaign(_args(f, tmp_path / "dask", workers=None, scheduler=cl.scheduler_address))
    t_dask = time.perf_counter() - t0
    assert rc == 0
    t0 = time.perf_counter()
    assert cmd_campaign(_args(f, tmp_path / "local", workers=2)) == 0
    t_local = time.perf_counter() - t0
    a, b = _table(tmp_path / "dask" / "cases.csv"), _table(tmp_path / "local" / "cases.csv")
    assert len(a) == 8 and a == b  # bit-identical numbers
    print(f"dask loopback {t_dask:.1f} s (cluster start included), local pool {t_local:.1f} s, 8 cases")


def _free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


@pytest.mark.slow
def test_dask_non_dask_listener_and_closed_port_end_quickly(dask_env, tmp_path, capsys, monkeypatch):
    # the defaults (20 s, measured in docs/campaigns.md) shortened to keep the slow set short
    monkeypatch.setattr(ex_mod, "CONNECT_TIMEOUT_S", 5.0)
    f = _write(tmp_path, TINY)
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    conns = []

    def accept():
        while True:
            try:
                conns.append(srv.accept()[0])
            except OSError:
                return

    threading.Thread(target=accept, daemon=True).start()
    try:
        for addr, what in ((f"tcp://127.0.0.1:{srv.getsockname()[1]}", "does not speak"),
                           (f"tcp://127.0.0.1:{_free_port()}", "cannot connect")):
            t0 = time.monotonic()
            assert cmd_campaign(_args(f, tmp_path / "o", workers=None, scheduler=addr)) == 2
            dt = time.monotonic() - t0
            line = _one_line(capsys.readouterr().err)
            assert "--scheduler" in line and what in line and dt < 5.0 + 5.0 + 10.0
            assert not (tmp_path / "o").exists()
            print(f"{what}: {dt:.1f} s")
    finally:
        srv.close()
        for c in conns:
            c.close()


def _scheduler(port, env):
    return subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                             "--port", str(port), "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def _wait_port(port, timeout=30.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise AssertionError(f"no scheduler on port {port}")


@pytest.mark.slow
def test_dask_scheduler_without_workers_ends(dask_env, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(ex_mod, "WORKERS_TIMEOUT_S", 3.0)
    f = _write(tmp_path, TINY)
    port = _free_port()
    sched = _scheduler(port, _env())
    try:
        _wait_port(port)
        t0 = time.monotonic()
        assert cmd_campaign(_args(f, tmp_path / "o", workers=None, scheduler=f"tcp://127.0.0.1:{port}")) == 2
        dt = time.monotonic() - t0
    finally:
        os.killpg(sched.pid, signal.SIGKILL)
        sched.wait()
    line = _one_line(capsys.readouterr().err)
    assert "--scheduler" in line and "no worker" in line and "dask worker" in line and dt < 3.0 + 15
    assert not (tmp_path / "o").exists()
    print(f"no workers: {dt:.1f} s with a {ex_mod.WORKERS_TIMEOUT_S:g} s wait")


@pytest.mark.slow
def test_dask_scheduler_killed_mid_run(dask_env, tmp_path):
    f = _write(tmp_path, EIGHT, "eight.toml")
    port = _free_port()
    env = _env()
    sched = _scheduler(port, env)
    _wait_port(port)
    work = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", f"tcp://127.0.0.1:{port}",
                             "--nworkers", "1", "--nthreads", "1", "--no-dashboard"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    out = tmp_path / "o"
    try:
        run = subprocess.Popen([sys.executable, "-m", "rodsim", "campaign", str(f), "--out", str(out),
                                "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet"], cwd=ROOT, env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and run.poll() is None:
            if (out / "cases").is_dir() and list((out / "cases").glob("*.json")):
                break
            time.sleep(0.02)
        os.killpg(sched.pid, signal.SIGKILL)
        t0 = time.monotonic()
        _, err = run.communicate(timeout=90)
        dt = time.monotonic() - t0
    finally:
        for p in (sched, work):
            with __import__("contextlib").suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
    line = _one_line(err)
    assert "--scheduler" in line and "lost" in line and dt < 60
    assert run.returncode == 1
    rep = (out / "report.md").read_text()
    assert "Incomplete" in rep and "stopped early: the connection to the scheduler was lost" in rep
    print(f"scheduler killed: clear error {dt:.1f} s later")
