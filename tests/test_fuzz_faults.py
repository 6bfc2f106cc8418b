"""Fuzzing, round three (issue 22): input files, output paths, derived overflow, file-system faults, and the
property "any input -> one of the documented outcomes within its time and memory bound".

Classes (the count of inputs tried is printed by the last test, ``pytest -s``; docs/reliability.md):

* ``file type and size``: config and campaign files that are FIFOs, sockets, directories, devices,
  symlinks to them, sparse files of any size around and far above the cap, or short binary/TOML
  garbage: refused in one line (exit 2) or read as a config (valid ones run the stub solver);
* ``output paths``: paths made of existing files, ``/proc``, ``/dev/null``, over-long
  names, missing levels, ``..``: for every output option either one line and exit 2 with nothing
  created, or the check passes and the work starts (a sentinel stops it there);
* ``derived overflow``: one to three swimmer fields at extreme magnitudes (1e-320 .. 1e308, both
  signs): one line naming a field (exit 2), or a swimmer whose DAE, rigid kinematics and theory
  build without an arithmetic error;
* ``file-system faults``: a write failing with ENOSPC, EDQUOT, EIO, EROFS or EFBIG at a random
  point of ``run --export``, ``export``, ``sweep-torque`` and ``campaign``: exit 3 and one line
  (or 0 when the fault lies beyond the last write), no temporary file left, the earlier complete
  outputs unchanged or the new ones complete, every stored record valid;
* ``process property``: real ``rodsim run`` and ``rodsim campaign`` processes (no stubs) on random
  mixtures of the above with small budgets, under an address-space limit (tests/faults.py): exit
  0, 1, 2 or 3, the documented output (one JSON object, or one stderr line), within
  ``1.1 wall_time_max`` plus start-up.

In-process examples run under an address-space limit on this test process (VmSize + 3 GB), so an
unbounded allocation fails the test, not the machine. Default profile: a few dozen examples per
class (about 15 s in all); ``-m slow`` a heavier one.
"""

from __future__ import annotations

import collections
import errno
import json
import math
import os
import re
import socket
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import rodsim.cli as cli
import rodsim.solve
import rodsim.theory
from conftest import small_nodes, tiny_campaign
from faults import inject_write_fault, limited_process, memory_limit, temp_files
from rodsim.params import Numerics, preset
from rodsim.readfile import LIMITS
from rodsim.result import Result

COUNTS: collections.Counter = collections.Counter()

_HC = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
FAST = settings(max_examples=30, deadline=None, suppress_health_check=_HC)
FEW = settings(max_examples=3, deadline=None, suppress_health_check=_HC)
HEAVY = settings(max_examples=400, deadline=None, suppress_health_check=_HC)
PROCS = settings(max_examples=1, deadline=None, suppress_health_check=_HC)
PROCS_HEAVY = settings(max_examples=20, deadline=None, suppress_health_check=_HC)

LINE = re.compile(r"^rodsim( campaign)?: error: .+$")


@pytest.fixture(autouse=True)
def _bounded_memory():
    with memory_limit(3 << 30):
        yield


class Accepted(BaseException):
    """The input passed every check; the work was about to start."""


def _main(argv, capsys):
    capsys.readouterr()
    try:
        rc = cli.main([str(a) for a in argv])
    except SystemExit as e:
        rc = e.code
    except Accepted:
        rc = "accepted"
    out, err = capsys.readouterr()
    return rc, out, err


def _clean_rejection(rc, out, err):
    assert rc == 2, (rc, err)
    assert out == "" and "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and LINE.match(lines[0]) and len(lines[0]) <= 300, err


def _snapshot(root: Path) -> dict:
    out = {}
    for d, dirs, files in os.walk(root):
        for n in dirs + files:
            p = Path(d) / n
            s = p.lstat()
            out[str(p.relative_to(root))] = (s.st_size, s.st_mtime_ns)
    return out


def _stub_results(monkeypatch):
    def fake_run(swimmer, numerics=None, **kw):
        return Result(swimmer=swimmer, numerics=numerics or Numerics(), status="not_steady", message="stub",
                      U0=1e-6, omega0=1.0, U=1e-6, omega=1.0)

    monkeypatch.setattr(rodsim.solve, "run", fake_run)
    monkeypatch.setattr(rodsim.theory, "summary", lambda sw, **kw: {})


# ------------------------------------------------------------------ file type and size
def _make_input(base: Path, kind: str, size: int, content: bytes, n: int) -> Path:
    p = base / f"in{n}.toml"
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "socket":
        s = socket.socket(socket.AF_UNIX)
        s.bind(str(p))
        s.close()  # the socket file stays
    elif kind == "dir":
        p.mkdir()
    elif kind in ("/dev/zero", "/dev/null", "/dev/urandom"):
        p.symlink_to(kind)
    elif kind == "sparse":
        with open(p, "wb") as f:
            f.write(content)
            f.truncate(max(size, len(content)))
    elif kind == "symlink-fifo":
        q = base / f"fifo{n}"
        os.mkfifo(q)
        p.symlink_to(q)
    else:  # a small regular file
        p.write_bytes(content)
    return p


input_kind = st.sampled_from(["fifo", "socket", "dir", "/dev/zero", "/dev/null", "/dev/urandom", "sparse",
                              "symlink-fifo", "regular"])
sizes = st.one_of(st.integers(0, 4096), st.integers(LIMITS["config"] - 2, LIMITS["config"] + 2),
                  st.integers(LIMITS["config"], 1 << 40))
contents = st.one_of(st.binary(max_size=64), st.sampled_from([b'preset = "abf"\n', b'[swimmer]\nalpha_deg = 30\n',
                                                              b"\x00" * 16, b'name = "x"\n[[group]]\npreset = "abf"\n']))


@FAST
@given(kind=input_kind, size=sizes, content=contents, what=st.sampled_from(["config", "campaign"]))
def test_fuzz_input_file_type_and_size(tmp_path_factory, capsys, monkeypatch, kind, size, content, what):
    COUNTS["file type and size"] += 1
    _stub_results(monkeypatch)
    import rodsim.campaign.runner as runner

    monkeypatch.setattr(runner, "run_campaign", lambda *a, **k: (_ for _ in ()).throw(Accepted()))
    base = tmp_path_factory.mktemp("in")
    p = _make_input(base, kind, size, content, COUNTS["file type and size"])
    t0 = time.monotonic()
    argv = ["run", "--config", p] if what == "config" else ["campaign", p, "--out", base / "o"]
    rc, out, err = _main(argv, capsys)
    assert time.monotonic() - t0 < 10.0  # nothing blocks (FIFO) or reads without end (device, sparse)
    regular = kind in ("regular",) or (kind == "sparse" and max(size, len(content)) <= LIMITS[what])
    if rc == 2:
        _clean_rejection(rc, out, err)
        if not regular:
            assert any(w in err for w in ("not a regular file", "more than", "cannot be read")), err
        assert not (base / "o").exists()
    else:
        assert regular and rc in (0, 1, "accepted"), (kind, rc, err)


# ------------------------------------------------------------------ output paths
_NAME = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00/"), min_size=1, max_size=12)
path_part = st.one_of(_NAME, st.sampled_from(["..", ".", "afile", "adir", "x" * 300, "é", " "]))
# (not /sys: a directory created there as root can be a new cgroup)
path_root = st.sampled_from(["", "/proc/", "/dev/null/", "afile/", "adir/", "/proc/self/"])


@FAST
@given(root=path_root, parts=st.lists(path_part, min_size=1, max_size=3),
       option=st.sampled_from(["run --export", "export --out", "sweep-torque --out", "campaign --out"]))
def test_fuzz_output_paths(tmp_path_factory, capsys, monkeypatch, root, parts, option):
    COUNTS["output paths"] += 1
    import rodsim.campaign.runner as runner
    import rodsim.continuation as cont

    work = tmp_path_factory.mktemp("out")
    monkeypatch.chdir(work)
    (work / "afile").write_text("x")
    (work / "adir").mkdir()
    stop = lambda *a, **k: (_ for _ in ()).throw(Accepted())  # noqa: E731
    monkeypatch.setattr(rodsim.solve, "run", stop)
    monkeypatch.setattr(cont, "sweep_torque", stop)
    monkeypatch.setattr(runner, "run_campaign", stop)
    target = root + "/".join(parts)
    assume(target.strip())
    n = small_nodes(preset("abf"))
    case = ["--nodes", n, "--set", "extrapolate=false"]
    argv = {"run --export": ["run", *case, "--export", target], "export --out": ["export", *case, "--out", target],
            "sweep-torque --out": ["sweep-torque", *case, "--factors", "1,2", "--out", target],
            "campaign --out": ["campaign", "fig6", "--out", target]}[option]
    before = _snapshot(work)
    rc, out, err = _main(argv, capsys)
    if rc == "accepted":
        from rodsim.outdir import check_output_dir

        check_output_dir(target, "--out")  # accepted: the check agrees
    else:
        _clean_rejection(rc, out, err)
        assert _snapshot(work) == before  # nothing created, nothing touched (the probe restores the times)


# ------------------------------------------------------------------ derived overflow
MAG_FIELDS = ["wavelength", "turns", "filament_radius", "youngs_modulus", "bending_stiffness", "twist_stiffness",
              "viscosity", "head_radius", "torque", "rotation_rate"]
extreme = st.one_of(st.floats(min_value=1e-320, max_value=1e308), st.floats(min_value=-1e308, max_value=-1e-320),
                    st.builds(lambda e: 10.0 ** e, st.integers(-320, 308)))


@FAST
@given(fields=st.dictionaries(st.sampled_from(MAG_FIELDS), extreme, min_size=1, max_size=3),
       mode=st.sampled_from(["magnetic", "motor", "rotation"]))
def test_fuzz_derived_overflow(capsys, monkeypatch, fields, mode):
    COUNTS["derived overflow"] += 1
    _stub_results(monkeypatch)
    argv = ["run", "--set", f"mode={mode}"] + [a for k, v in fields.items() for a in ("--set", f"{k}={v!r}")]
    rc, out, err = _main(argv, capsys)
    if rc == 2:
        _clean_rejection(rc, out, err)
        m = re.match(r"rodsim: error: invalid (\S+) = ", err)
        assert m, err
        return
    assert rc == 1, err  # the stub's not_steady: the swimmer was accepted
    from rodsim import theory
    from rodsim.swimmer import SwimmerDAE

    sw = preset("abf", mode=mode, **fields)
    monkeypatch.undo()
    # accepted: the solver's set-up and the theory work in double precision (head_radius=1e300 raised here)
    dae = SwimmerDAE(sw, Numerics(nodes=max(8, small_nodes(sw)), extrapolate=False))
    U0, w0 = dae.rigid_kinematics()
    assert math.isfinite(U0) and math.isfinite(w0)
    theory.summary(sw)


# ------------------------------------------------------------------ file-system faults
_CACHE: dict = {}


def _real_result():
    """One real small run (cached), for the export's and the sweep's files."""
    if "res" not in _CACHE:
        from rodsim.solve import run

        _CACHE["res"] = run(preset("abf"), Numerics(nodes=small_nodes(preset("abf")), extrapolate=False))
    return _CACHE["res"]


def _tiny_records(tmp_path_factory):
    if "camp" not in _CACHE:
        from conftest import campaign_args, write_file
        from rodsim.cli.campaign import handle

        d = tmp_path_factory.mktemp("camp-ref")
        f = write_file(d, tiny_campaign("[]"))
        assert handle(campaign_args(f, d / "out")) == 0
        _CACHE["camp"] = (f, d / "out")
    return _CACHE["camp"]


ERRNOS = [errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EROFS, errno.EFBIG]


@FEW
@given(fail_at=st.integers(1, 14), err=st.sampled_from(ERRNOS),
       what=st.sampled_from(["run --export", "export", "sweep-torque", "campaign"]))
def test_fuzz_file_system_faults(tmp_path_factory, capsys, monkeypatch, fail_at, err, what):
    COUNTS["file-system faults"] += 1
    import shutil

    from rodsim.campaign.store import Store

    work = tmp_path_factory.mktemp("fs")
    res = _real_result()
    monkeypatch.setattr(rodsim.solve, "run", lambda *a, **k: res)
    n = small_nodes(preset("abf"))
    case = ["--nodes", n, "--set", "extrapolate=false"]
    if what == "campaign":
        f, ref_out = _tiny_records(tmp_path_factory)
        out = work / "o"
        shutil.copytree(ref_out, out)
        for p in sorted((out / "cases").glob("*.json"))[:2]:
            p.unlink()  # two cases to compute (real, 34 nodes), then the table
        monkeypatch.undo()
        argv = ["campaign", f, "--out", out, "--workers", "0", "--quiet"]
    elif what == "sweep-torque":
        out = work / "s"
        argv = ["sweep-torque", *case, "--factors", "1,1.5", "--no-stability", "--out", out]
    else:
        out = work / "e"
        argv = (["run", *case, "--export", out] if what == "run --export" else ["export", *case, "--out", out])
    before = {p.relative_to(out).as_posix(): p.read_bytes() for p in out.rglob("*") if p.is_file()} if out.exists() \
        else {}
    with inject_write_fault(monkeypatch, fail_at=fail_at, err=err) as box:
        rc, o, e = _main(argv, capsys)
    assert temp_files(work) == []
    if box["failed"] == 0:
        assert rc == 0, e
        return
    assert rc == 3 and "Traceback" not in e, (rc, e)
    lines = e.strip().splitlines()
    assert len(lines) == 1 and os.strerror(err) in lines[0], e
    if what == "campaign":
        st_ = Store(out)
        assert all(st_.load(p.stem)[0] is not None for p in (out / "cases").glob("*.json"))
        for name in ("cases.csv", "report.md"):  # the earlier ones, or complete new ones: never a half
            assert (out / name).read_bytes() == before[name] or (out / name).read_bytes().endswith(b"\n")
    elif what != "sweep-torque":
        now = {p.relative_to(out).as_posix(): p.read_bytes() for p in out.rglob("*") if p.is_file()} \
            if out.exists() else {}
        assert now == before  # an export that failed replaced nothing (atomic.batch)


# ------------------------------------------------------------------ the process property
def _documented(p, json_out: bool, t: float, bound: float):
    assert "Traceback" not in p.stderr, p.stderr
    assert p.returncode in (0, 1, 2, 3), (p.returncode, p.stderr[-500:])
    assert t < bound, (t, bound)
    if p.returncode in (2, 3):
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and p.stdout == "", p.stderr
    elif json_out:
        def bad(c):
            raise ValueError(c)

        d = json.loads(p.stdout, parse_constant=bad)
        assert d["status"] in ("steady", "not_steady", "diverged", "solver_failed")
        assert (p.returncode == 0) == (d["status"] == "steady")


settings_text = st.sampled_from([
    "alpha_deg=30", "alpha_deg=89.5", "head_radius=1e300", "head_radius=0", "mode=rotation", "mode=motor",
    "torque=-4.3e-17", "youngs_modulus=1e18", "youngs_modulus=1e3", "hydrodynamics=sbt", "motion=free",
    "turns=2", "viscosity=1e-300", "extrapolate=false", "levels=2", "check_stability=false", "fallback=false",
    "rtol=1e-8", "nodes=26", "nodes=60", "nodes=5000", "wall_time_max=0.3", "wall_time_max=1", "t_max=1e-9"])


@PROCS
@given(sets=st.lists(settings_text, max_size=5), as_json=st.booleans(),
       config=st.sampled_from([None, "/dev/zero", "dir", "fifo", "good"]),
       export=st.sampled_from([None, "/proc/x", "ok", "afile"]))
def test_fuzz_process_run_documented_outcome(tmp_path_factory, sets, as_json, config, export):
    COUNTS["process property: rodsim run"] += 1
    _run_property(tmp_path_factory, sets, as_json, config, export)


def _run_property(tmp_path_factory, sets, as_json, config, export):
    work = tmp_path_factory.mktemp("p")
    (work / "afile").write_text("x")
    argv = ["run", "--nodes", "34", "--set", "wall_time_max=2"]
    for s in sets:
        argv += ["--set", s]
    if as_json:
        argv.append("--json")
    if config == "dir":
        argv += ["--config", work]
    elif config == "fifo":
        os.mkfifo(work / "f.toml")
        argv += ["--config", work / "f.toml"]
    elif config == "good":
        (work / "c.toml").write_text('preset = "salmonella"\n[numerics]\nnodes = 26\n')
        argv += ["--config", work / "c.toml"]
    elif config:
        argv += ["--config", config]
    if export:
        argv += ["--export", export]
    budgets = [float(s.split("=")[1]) for s in ["wall_time_max=2"] + sets if s.startswith("wall_time_max")]
    # one run: its budget (the last given), 10% of it, one bounded operation and the interpreter's start-up and
    # theory (measured 2-6 s under load on this 2-core machine): 30 s of slack
    bound = 1.1 * budgets[-1] + 30.0
    t0 = time.monotonic()
    p = limited_process(argv, cwd=work, timeout=bound + 60)
    _documented(p, as_json, time.monotonic() - t0, bound)


campaign_group = st.fixed_dictionaries({
    "preset": st.sampled_from(["abf", "salmonella"]),
    "alpha": st.lists(st.sampled_from([15.0, 45.0, 60.0, 95.0]), min_size=1, max_size=2, unique=True),
    "nodes": st.sampled_from([26, 34, 50, 6000]),
    "hydro": st.sampled_from(["rft", "sbt"]),
    "theory_only": st.booleans(),
})


@PROCS
@given(groups=st.lists(campaign_group, min_size=1, max_size=2), out=st.sampled_from(["o", "/proc/o", "afile"]),
       wall=st.sampled_from([0.5, 2.0]))
def test_fuzz_process_campaign_documented_outcome(tmp_path_factory, groups, out, wall):
    COUNTS["process property: rodsim campaign"] += 1
    _campaign_property(tmp_path_factory, groups, out, wall)


def _campaign_property(tmp_path_factory, groups, out, wall):
    work = tmp_path_factory.mktemp("c")
    (work / "afile").write_text("x")
    text = f'name = "fz"\nanalyses = []\n[numerics]\nwall_time_max = {wall}\nextrapolate = false\n'
    for i, g in enumerate(groups):
        text += (f'[[group]]\nname = "g{i}"\npreset = "{g["preset"]}"\ntheory_only = {str(g["theory_only"]).lower()}'
                 f'\n[group.numerics]\nnodes = {g["nodes"]}\n[group.swimmer]\nhydrodynamics = "{g["hydro"]}"\n'
                 f'[group.sweep]\nalpha_deg = {g["alpha"]}\n')
    (work / "fz.toml").write_text(text)
    cases = sum(len(g["alpha"]) for g in groups)
    bound = cases * (1.1 * wall + 5.0) + 40.0  # each case in its budget, plus start-up and the report
    t0 = time.monotonic()
    p = limited_process(["campaign", "fz.toml", "--out", out, "--workers", "0", "--quiet"], cwd=work,
                        timeout=bound + 60)
    _documented(p, False, time.monotonic() - t0, bound)
    if p.returncode in (0, 1):
        assert (work / out / "report.md").is_file()
    elif p.returncode == 2 and out == "o":
        assert not (work / "o").exists() or (work / "o" / "campaign.json").exists()


# ------------------------------------------------------------------ heavier profile
@pytest.mark.slow
@HEAVY
@given(kind=input_kind, size=sizes, content=contents, what=st.sampled_from(["config", "campaign"]))
def test_fuzz_input_file_type_and_size_heavy(tmp_path_factory, capsys, monkeypatch, kind, size, content, what):
    test_fuzz_input_file_type_and_size.hypothesis.inner_test(tmp_path_factory, capsys, monkeypatch, kind, size,
                                                             content, what)


@pytest.mark.slow
@HEAVY
@given(fields=st.dictionaries(st.sampled_from(MAG_FIELDS), extreme, min_size=1, max_size=3),
       mode=st.sampled_from(["magnetic", "motor", "rotation"]))
def test_fuzz_derived_overflow_heavy(capsys, monkeypatch, fields, mode):
    test_fuzz_derived_overflow.hypothesis.inner_test(capsys, monkeypatch, fields, mode)


@pytest.mark.slow
@settings(max_examples=40, deadline=None, suppress_health_check=_HC)
@given(fail_at=st.integers(1, 14), err=st.sampled_from(ERRNOS),
       what=st.sampled_from(["run --export", "export", "sweep-torque", "campaign"]))
def test_fuzz_file_system_faults_heavy(tmp_path_factory, capsys, monkeypatch, fail_at, err, what):
    test_fuzz_file_system_faults.hypothesis.inner_test(tmp_path_factory, capsys, monkeypatch, fail_at, err, what)


@pytest.mark.slow
@HEAVY
@given(root=path_root, parts=st.lists(path_part, min_size=1, max_size=3),
       option=st.sampled_from(["run --export", "export --out", "sweep-torque --out", "campaign --out"]))
def test_fuzz_output_paths_heavy(tmp_path_factory, capsys, monkeypatch, root, parts, option):
    test_fuzz_output_paths.hypothesis.inner_test(tmp_path_factory, capsys, monkeypatch, root, parts, option)


@pytest.mark.slow
@PROCS_HEAVY
@given(sets=st.lists(settings_text, max_size=5), as_json=st.booleans(),
       config=st.sampled_from([None, "/dev/zero", "dir", "fifo", "good"]),
       export=st.sampled_from([None, "/proc/x", "ok", "afile"]))
def test_fuzz_process_run_documented_outcome_heavy(tmp_path_factory, sets, as_json, config, export):
    COUNTS["process property: rodsim run (heavy)"] += 1
    _run_property(tmp_path_factory, sets, as_json, config, export)


@pytest.mark.slow
@settings(max_examples=10, deadline=None, suppress_health_check=_HC)
@given(groups=st.lists(campaign_group, min_size=1, max_size=2), out=st.sampled_from(["o", "/proc/o", "afile"]),
       wall=st.sampled_from([0.5, 2.0]))
def test_fuzz_process_campaign_documented_outcome_heavy(tmp_path_factory, groups, out, wall):
    COUNTS["process property: rodsim campaign (heavy)"] += 1
    _campaign_property(tmp_path_factory, groups, out, wall)


def test_zz_fault_fuzz_counts():
    """Print how many inputs each class tried (``pytest -s``; with ``-m "slow or not slow"`` the heavy profiles'
    examples are counted in their class, the process properties apart)."""
    total = sum(COUNTS.values())
    print("\nfault fuzz inputs tried: " + json.dumps(dict(sorted(COUNTS.items())), indent=1) + f"\ntotal {total}")
    if COUNTS:
        assert total > 0
