"""``--campaign-scale``: the campaign machinery at 10^4 cases (issue 23, item 2).

The cases are theory-only (``theory_only = true``: :func:`rodsim.theory.summary` per case, ~10 ms of
the worker's own time, no simulation), so that the figures are the machinery's: claims, store, the
executor's round trips, bookkeeping, resume and report. A grid of helix angle x P over the ``abf``
preset gives ``--scale-cases`` distinct cases (default 10^4).

Each executor runs in a driver process of its own (``rodsim.run_campaign`` called in it, so that its
peak memory, ``VmHWM``, is the main process's alone, the workers excluded):

* ``inline``: ``workers = 0``, the cases in the driver itself (no executor: the bookkeeping's floor);
* ``pool``: the local process pool, ``--scale-workers`` processes;
* ``localcluster``: a ``dask.distributed.LocalCluster`` of as many single-threaded worker processes,
  started in the driver, its address passed as ``scheduler``;
* ``dask``: a real ``dask scheduler`` and ``dask worker --nworkers N --nthreads 1`` started as
  processes on 127.0.0.1.

Printed per executor: wall time of the first run, the cases' own time (the records'
``worker_wall_s``), the overhead per case, peak memory of the main process, the store (files, bytes),
the resume with the whole store present (a second ``run_campaign`` in a fresh driver: nothing left
to compute; the call alone, imports excluded), and the report (``write_outputs``: table, plots,
report.md). Overhead per case: ``(wall x slots - own) / cases``, the slot time a case occupies beyond
its own computation (slots: 1 inline, else the worker count).

    python scripts/bench.py --campaign-scale [--scale-cases 10000] [--scale-workers 2]
                                             [--scale-modes inline pool localcluster dask]
                                             [--scale-baseline OLD_CHECKOUT]   # before/after, alternately
"""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

try:
    from .timing import machine_line
except ImportError:  # pragma: no cover - run as a worker script
    machine_line = None

ROOT = Path(__file__).resolve().parents[2]
MODES = ("inline", "pool", "localcluster", "dask")

_DRIVER = r"""
import json, os, sys, time
t_import = time.perf_counter()
from rodsim.campaign.definition import load_campaign
from rodsim.campaign.runner import run_campaign
from rodsim.campaign.report import write_outputs
t_import = time.perf_counter() - t_import
toml, out, mode, workers, address, report = sys.argv[1:7]
workers = int(workers)
camp = load_campaign(toml)
cluster = None
kw = {}
if mode == "inline":
    kw["workers"] = 0
elif mode == "pool":
    kw["workers"] = workers
elif mode == "localcluster":
    from dask.distributed import LocalCluster
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    kw["scheduler"] = cluster.scheduler_address
else:
    kw["scheduler"] = address
t0 = time.perf_counter()
summ = run_campaign(camp, out, progress=False, **kw)
wall = time.perf_counter() - t0
own = sum(float(r.get("worker_wall_s") or 0.0) for r in summ.records.values())
t_rep = None
if report == "1":
    t1 = time.perf_counter()
    write_outputs(camp, summ.records, out)
    t_rep = time.perf_counter() - t1
hwm = None
with open("/proc/self/status") as f:
    for line in f:
        if line.startswith("VmHWM:"):
            hwm = int(line.split()[1]) / 1024.0
if cluster is not None:
    cluster.close()
print(json.dumps({"wall": wall, "own": own, "computed": summ.computed, "stored": summ.stored,
                  "failed": summ.failed, "lost": len(summ.lost), "total": summ.total, "report_s": t_rep,
                  "hwm_MB": hwm, "import_s": t_import, "slots": 1 if mode == "inline" else workers}))
"""


def campaign_toml(n: int) -> str:
    """A theory-only campaign of ``n`` distinct cases: helix angle x P over the abf preset."""
    na = max(1, int(round(math.sqrt(n))))
    nP = max(1, n // na)
    return f"""name = "scale"
description = "machinery benchmark: {na * nP} theory-only cases (helix angle x P, abf)"
analyses = ["angle", "stiffness"]
[[group]]
name = "abf"
preset = "abf"
theory_only = true
[group.sweep]
alpha_deg = {{linspace = [10, 80, {na}]}}
P = {{logspace = [-7, 0, {nP}]}}
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(root=ROOT):
    return dict(os.environ, PYTHONPATH=str(root), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")


def _drive(toml, out, mode, workers, address="", report=False, timeout=3600, root=ROOT):
    p = subprocess.run([sys.executable, "-c", _DRIVER, str(toml), str(out), mode, str(workers), address,
                        "1" if report else "0"], env=_env(root), capture_output=True, text=True, timeout=timeout,
                       cwd=str(root))
    if p.returncode != 0:
        raise RuntimeError(f"{mode}: driver failed:\n{p.stderr[-2000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def _store_size(out: Path):
    files = size = 0
    for dirpath, _, names in os.walk(out):
        for nm in names:
            files += 1
            size += os.path.getsize(os.path.join(dirpath, nm))
    return files, size


class _DaskProcesses:
    """``dask scheduler`` and ``dask worker`` as processes on loopback."""

    def __init__(self, workers: int, root=ROOT):
        port = _free_port()
        self.address = f"tcp://127.0.0.1:{port}"
        dask_cli = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
        env = _env(root)  # the workers import the tree under test (else: another code version, error records)
        self.sched = subprocess.Popen(dask_cli + ["--host", "127.0.0.1", "--port", str(port), "--dashboard-address",
                                                  ":0", "--no-show"], env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL)
        time.sleep(2.0)
        self.work = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", self.address,
                                      "--nworkers", str(workers), "--nthreads", "1", "--no-dashboard"],
                                     env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=str(root))

    def close(self):
        for p in (self.work, self.sched):
            p.terminate()
        for p in (self.work, self.sched):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


def scale_mode(a):
    print(machine_line())
    n_req = a.scale_cases
    # with --scale-baseline: each executor run in the old checkout, then in this tree (before / after)
    trees = [("base", Path(a.scale_baseline).resolve()), ("this", ROOT)] if a.scale_baseline else [("this", ROOT)]
    modes = [(m, t) for m in a.scale_modes for t in trees]
    rows = []
    with tempfile.TemporaryDirectory(prefix="rodsim-scale-") as tmp:
        toml = Path(tmp) / "scale.toml"
        toml.write_text(campaign_toml(n_req))
        for mode, (tree, root) in modes:
            out = Path(tmp) / f"out-{mode}-{tree}"
            cluster = _DaskProcesses(a.scale_workers, root) if mode == "dask" else None
            try:
                addr = cluster.address if cluster else ""
                first = _drive(toml, out, mode, a.scale_workers, addr, root=root)
                files, size = _store_size(out)
                resume = _drive(toml, out, mode, a.scale_workers, addr, report=True, root=root)
            finally:
                if cluster:
                    cluster.close()
            if a.scale_baseline:
                mode = f"{mode}/{tree}"
            n = first["total"]
            over = (first["wall"] * first["slots"] - first["own"]) / max(first["computed"], 1)
            rows.append((mode, n, first, files, size, resume, over))
            print(f"  {mode}: {n} cases, first run {first['wall']:.1f} s (computed {first['computed']}, "
                  f"lost {first['lost']}), own {first['own']:.1f} s, overhead/case {over * 1e3:.1f} ms; "
                  f"resume {resume['wall']:.2f} s (stored {resume['stored']}); report {resume['report_s']:.1f} s; "
                  f"peak {first['hwm_MB']:.0f} MB; store {files} files {size / 1e6:.1f} MB   {machine_line()}",
                  flush=True)
    print(f"\ncampaign machinery at scale: theory-only cases (abf, helix angle x P), {a.scale_workers} workers")
    print(f"{'executor':<13}{'cases':>7}{'wall s':>9}{'own s':>8}{'ovh ms/case':>13}{'main MB':>9}"
          f"{'files':>7}{'store MB':>10}{'resume s':>10}{'resume MB':>10}{'report s':>10}")
    for mode, n, first, files, size, resume, over in rows:
        print(f"{mode:<13}{n:>7}{first['wall']:>9.1f}{first['own']:>8.1f}{over * 1e3:>13.1f}{first['hwm_MB']:>9.0f}"
              f"{files:>7}{size / 1e6:>10.1f}{resume['wall']:>10.2f}{resume['hwm_MB']:>10.0f}"
              f"{resume['report_s']:>10.1f}")
    print("targets (issue 23): overhead <= 20 ms per case over its own time; resume <= 5 s for 10^4 records")
    print(machine_line())
