"""SUNDIALS' own lines on fd 2 (issue 21): counted into the record, one line on stderr instead of hundreds.

The lines below are the C library's formats, copied from a campaign's output (SUNDIALS 7.9 logger; the
scikit-sundae error handler). They are written at the file-descriptor level (``os.write``, the C library's
``fputs`` to stderr and, buffered, to stdout, as IDA's logger writes them), so the capture is tested where it
matters.
"""

from __future__ import annotations

import ctypes
import json
import os
import sys

import pytest

from rodsim.solverlog import captured, count_lines, summary

PERF = ("[WARNING][rank 0][/home/conda/feedstock_root/build_artifacts/bld/rattler-build_sundials_1788504288/work/"
        "sundials/src/ida/ida_ls.c:1687][idaLsPerf] Warning: at t = 0.198842624694862, poor iterative algorithm "
        "performance. Nonlinear convergence failure rate is 3.\n")
HANDLER = ("\n[IDAHandleFailure, Error: -4] At t = 0.0170194861834588 and h = 4.67482408692017e-10, the corrector "
           "convergence failed repeatedly or with |h| = hmin.\n\n")


def _c_stderr(text: str) -> None:
    """``fputs(text, stderr); fflush(stderr)`` in the C library, as SUNDIALS' logger writes."""
    libc = ctypes.CDLL(None)
    stderr = ctypes.c_void_p.in_dll(libc, "stderr")
    libc.fputs(text.encode(), stderr)
    libc.fflush(stderr)


def _c_stdout_buffered(text: str) -> None:
    """``fputs(text, stdout)`` without a flush: SUNDIALS 7.9's logger writes its warnings to the C library's
    stdout (measured: a campaign run's 1248 ``idaLsPerf`` lines were on its stdout), block-buffered off a terminal."""
    libc = ctypes.CDLL(None)
    stdout = ctypes.c_void_p.in_dll(libc, "stdout")
    libc.fputs(text.encode(), stdout)


def test_count_lines_by_kind_keeps_other_lines():
    kinds, other = count_lines(PERF * 3 + HANDLER + "a Python warning\n")
    assert kinds == {"idaLsPerf": 3, "IDAHandleFailure": 1} and other == "a Python warning\n"
    assert summary(kinds) == "4 lines (idaLsPerf 3, IDAHandleFailure 1)"


def test_captured_counts_c_writes_per_mark_and_passes_the_rest_through(capfd):
    with captured() as cap:
        _c_stderr(PERF)
        os.write(2, PERF.encode())
        print(HANDLER)  # scikit-sundae's handler prints with Python's print (stdout)
        first = cap.mark()
        print("kept", file=sys.stderr)
        _c_stderr(PERF + "[ERROR][rank 0][/x/ida.c:1][IDASolve] t = 1: bad\n")
        second = cap.mark()
        _c_stderr("no newline yet")
    out, err = capfd.readouterr()
    assert first == {"idaLsPerf": 2, "IDAHandleFailure": 1} and second == {"idaLsPerf": 1, "IDASolve": 1}
    assert dict(cap.kinds) == {"idaLsPerf": 3, "IDAHandleFailure": 1, "IDASolve": 1}
    assert out == "" and err == "kept\nno newline yet"  # nothing of the solver's, the rest after the block
    os.write(2, b"after\n")  # fd 2 is the terminal's again
    assert capfd.readouterr().err == "after\n"


def test_captured_counts_the_c_librarys_buffered_stdout_too(capfd):
    with captured() as cap:
        _c_stdout_buffered(PERF * 3)  # still in the C library's buffer when the block ends
    out, err = capfd.readouterr()
    assert dict(cap.kinds) == {"idaLsPerf": 3} and out == "" and err == ""


def test_captured_disabled_or_nested_changes_nothing(capfd):
    with captured(False) as cap:
        os.write(2, PERF.encode())
    assert not cap.active and cap.mark() == {} and capfd.readouterr().err == PERF
    with captured() as outer:
        with captured() as inner:  # the process's fd 2 is taken: the outer capture counts
            os.write(2, PERF.encode())
        assert not inner.active
    assert dict(outer.kinds) == {"idaLsPerf": 1} and capfd.readouterr().err == ""


def test_captured_restores_fd2_when_the_block_raises(capfd):
    with pytest.raises(RuntimeError), captured():
        os.write(2, PERF.encode())
        raise RuntimeError("inside IDA")
    os.write(2, b"after\n")
    assert capfd.readouterr().err == "after\n"


def test_campaign_case_records_the_count_and_prints_one_line(monkeypatch, capfd):
    """A case whose solver prints (the real solve, with SUNDIALS-format lines written on fd 2 around it):
    the record's ``solver_warnings`` has the count, stderr has one line naming it."""
    import rodsim.solve
    from rodsim.campaign.definition import parse_campaign
    from rodsim.campaign.store import code_version
    from rodsim.campaign.worker import compute_case

    real = rodsim.solve.run

    def printing_run(*a, **k):
        _c_stderr(PERF * 5)
        res = real(*a, **k)
        print(HANDLER)
        return res

    camp = parse_campaign({"group": [{"preset": "abf", "numerics": {"nodes": 34}, "sweep": {"alpha_deg": [45.0]}}]})
    c = camp.cases[0]
    monkeypatch.setattr(rodsim.solve, "run", printing_run)
    rec = compute_case(c.inputs, "k" * 24, code_version(refresh=True))
    json.dumps(rec, allow_nan=False)
    assert rec["status"] == "steady" and rec["solver_warnings"] == {"idaLsPerf": 5, "IDAHandleFailure": 1}
    out, err = capfd.readouterr()
    lines = err.splitlines()
    assert len(lines) == 1 and "6 lines (idaLsPerf 5, IDAHandleFailure 1)" in lines[0] and "solver_warnings" in lines[0]
    monkeypatch.setattr(rodsim.solve, "run", real)
    rec = compute_case(c.inputs, "k" * 24, code_version())
    assert rec["solver_warnings"] == {} and capfd.readouterr().err == ""


def test_run_quiet_counts_them_in_one_line(monkeypatch, capfd):
    import rodsim.solve
    from rodsim.cli import main

    real = rodsim.solve.run

    def printing_run(*a, **k):
        _c_stderr(PERF * 4)
        return real(*a, **k)

    monkeypatch.setattr(rodsim.solve, "run", printing_run)
    assert main(["run", "--json", "--quiet", "--set", "numerics.nodes=34"]) == 0
    out, err = capfd.readouterr()
    assert "U" in json.loads(out)
    assert err.splitlines() == ["rodsim run: SUNDIALS printed 4 lines (idaLsPerf 4), not shown (--quiet)"]
    assert main(["run", "--json", "--set", "numerics.nodes=34"]) == 0  # without --quiet: all of them shown
    assert capfd.readouterr().err.count("idaLsPerf") == 4


@pytest.mark.slow
def test_a_case_known_to_print_them_has_its_count_in_the_record(capfd):
    """The held rotating helix at 1.5 P_c (campaign ``instability``'s set-up, 12 per turn; its attractor search
    printed 92 ``idaLsPerf`` lines in 150 s at load 3): the count is in the record, stdout holds nothing of it,
    stderr one line. (The case was 2 P_c, P = 24878, which printed 20 before the reference spin; with the spin it
    is past the held helix's window of instability, a stable steady state: docs/attractor.md 4.5.)"""
    import rodsim
    from rodsim.campaign.store import code_version
    from rodsim.campaign.worker import compute_case
    from rodsim.params import Numerics

    sw = rodsim.preset("abf", mode="rotation", translation="held", head_radius=0.0,
                       rotation_rate=1000.0).with_P(1.5 * 12047.0)
    nu = Numerics(intervals_per_turn=12, levels=2, wall_time_max=120.0, attractor_wall_time_max=150.0)
    rec = compute_case({"swimmer": sw.to_dict(), "numerics": nu.to_dict(), "theory_only": False}, "h" * 24,
                       code_version(refresh=True))
    out, err = capfd.readouterr()
    n = rec["solver_warnings"].get("idaLsPerf", 0)
    assert n > 0 and out == ""
    assert err.splitlines() == [f"rodsim: case hhhhhhhhhhhh (alpha_deg = 45): SUNDIALS printed {n} lines "
                                f"(idaLsPerf {n}); counted in the record's solver_warnings"]
