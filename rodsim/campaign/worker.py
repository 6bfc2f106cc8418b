"""One case, computed in a worker process: simulation + theory -> a JSON-safe record.

Imported by pool workers (spawn/forkserver) and by Dask workers. Everything
that touches SUNDIALS is built here, inside the worker.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import signal
import sys
import time
import traceback

from rodsim.threads import single_threaded

# single-threaded BLAS/OpenMP before numpy/sksundae load (rodsim.threads)
single_threaded()

from rodsim.deadline import WallTimeExceeded, within  # noqa: E402
from rodsim.preflight import ResourceRefused  # noqa: E402
from rodsim.status import BRANCH, ERROR, STEADY, THEORY  # noqa: E402

from rodsim.solverlog import captured, summary  # noqa: E402

from .store import SCHEMA, case_key, clean, code_version  # noqa: E402

__all__ = ["compute_case", "compute_branch", "init_worker"]

# the result fields kept in a record (arrays of the shape are stored under "shape")
_RESULT_DROP = ("swimmer", "numerics", "theory")


#: a stiffness branch's hard wall-time budget counts this many cases added to locate limits (the default
#: campaign adds about 16 per branch)
BRANCH_REFINE_BUDGET = 40
#: exit status of a pool worker that could not initialise (its reason went to the pool's error queue)
EXIT_INIT_FAILED = 76


def init_worker(main_pid: int | None = None, main_start: int | None = None, errq=None) -> None:
    """Pool initializer: single-threaded BLAS/OpenMP, Ctrl-C left to the main process, parent watchdog.

    Parameters
    ----------
    main_pid, main_start : int, optional
        The campaign's main process and its start time; when given, this
        worker ends as soon as that process is gone (:mod:`.watchdog`).
    errq : multiprocessing.SimpleQueue, optional
        Where a failure to initialise is reported, in one line, before the worker
        exits with :data:`EXIT_INIT_FAILED` (the pool names it when it gives up:
        :meth:`.executor.Executor.health`), instead of a traceback on stderr.
    """
    try:
        single_threaded(force=True)
        # Ctrl-C reaches the whole process group: the main process stops the pool; a worker that
        # raised KeyboardInterrupt too would print a traceback each
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        except (ValueError, OSError):  # pragma: no cover - not the main thread
            pass
        if main_pid is not None:
            from .watchdog import watch_parent

            watch_parent(int(main_pid), main_start)
        import rodsim.solve  # noqa: F401 - a worker that cannot import the solver cannot run a case
    except BaseException as e:  # noqa: BLE001 - reported to the main process, then this worker ends
        if errq is not None:
            text = str(e).strip().splitlines()
            try:
                errq.put(f"a worker could not start ({type(e).__name__}{': ' + text[0] if text else ''})"[:300])
            except Exception:  # noqa: BLE001 - the exit status still tells the probe
                pass
        os._exit(EXIT_INIT_FAILED)




def _say_warnings(cases) -> None:
    """One line on stderr per case whose solver printed (``[(key, swimmer inputs, counts), ...]``): the lines
    themselves were counted into the record's ``solver_warnings`` (:mod:`rodsim.solverlog`)."""
    for key, sw, kinds in cases:
        if kinds:
            where = ", ".join(f"{k} = {sw[k]:.4g}" for k in ("alpha_deg", "P") if isinstance(sw.get(k), (int, float)))
            print(f"rodsim: case {key[:12]}{' (' + where + ')' if where else ''}: SUNDIALS printed "
                  f"{summary(kinds)}; counted in the record's solver_warnings", file=sys.stderr, flush=True)


def _json_safe(rec: dict) -> dict:
    """``rec`` if it serialises as strict JSON (no NaN, no foreign objects), else an ``error`` record."""
    try:
        json.dumps(rec, allow_nan=False)
        return rec
    except (TypeError, ValueError) as e:
        keep = {k: rec.get(k) for k in ("schema", "key", "inputs", "code", "theory", "host", "pid")}
        try:
            json.dumps(keep, allow_nan=False)
        except (TypeError, ValueError):
            keep["theory"] = None
        return dict(keep, status=ERROR, message=f"record not storable as JSON: {type(e).__name__}: {e}"[:500],
                    result=None, metrics={}, shape=None)


def _shape_block(res, sw, theory_mod):
    import numpy as np

    if res.s is None or res.x is None or res.x_ref is None:
        return None, {}
    s = np.asarray(res.s, float)
    dr = np.asarray(res.delta_r, float)  # extrapolated when the run was
    from .regime import first_order_shape_at

    fo = first_order_shape_at(sw, s)
    diff = np.linalg.norm(dr - fo, axis=1)
    fo_norm = np.linalg.norm(fo, axis=1)
    metrics = {
        "shape_diff_max": float(diff.max()),
        "shape_fo_max": float(fo_norm.max()),
        "shape_sim_max": float(np.linalg.norm(dr, axis=1).max()),
    }
    block = {"s": s, "x_ref": np.asarray(res.x_ref, float), "x": np.asarray(res.x_ref, float) + dr,
             "dr_first_order": fo}
    return block, metrics


def _new_record(inputs: dict, key: str, code: dict) -> dict:
    return {
        "schema": SCHEMA,
        "key": key,
        "inputs": inputs,
        "code": code,
        "status": ERROR,
        "message": "",
        "result": None,
        "theory": None,
        "metrics": {},
        "shape": None,
        "host": platform.node(),
        "pid": os.getpid(),
    }


def _fill(rec: dict, res, sw, theory_mod) -> None:
    """The result of a run into a record: kinematics, status, error estimates, shape and its metrics.

    Not yet JSON-safe: every caller cleans the whole record once (:func:`rodsim.jsonsafe.clean`) when it is done.
    """
    d = res.to_dict()
    for k in _RESULT_DROP:
        d.pop(k, None)
    rec["result"] = d
    rec["status"], rec["message"] = res.status, res.message
    rec["shape"], rec["metrics"] = _shape_block(res, sw, theory_mod)


def _checksummed_case(rec: dict) -> tuple[dict, str]:
    """A branch's case record (JSON-safe) with its ``checksum``, and its file text: one serialisation
    checks, hashes and writes it.

    As :func:`_json_safe` then :func:`.store.record_checksum` (a record that is not strict JSON becomes an
    ``error`` record), without serialising it twice (~2-4 ms each for a main-job record); the text goes to
    the main process with the record (:meth:`.store.Store.put`), which then does not serialise it again.
    """
    from .store import _checksummed

    try:
        cs, text = _checksummed(rec)
    except (TypeError, ValueError):
        rec = _json_safe(rec)
        cs, text = _checksummed(rec)
    rec["checksum"] = cs
    return rec, text


def compute_case(inputs: dict, key: str, code: dict) -> dict:
    """Run one case; never raises for a failing case (status ``error`` with the message instead).

    ``inputs`` = ``{"swimmer": {...}, "numerics": {...}, "theory_only": bool}``; ``key`` and
    ``code`` are what the caller expects (the record keeps this process's own code version,
    so a worker running other code produces a record that fails validation).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    mine = code_version()
    rec = _new_record(inputs, key, mine)
    if mine != code:
        rec["message"] = f"worker code version {mine} differs from the campaign's {code}"
        rec["key"] = case_key(inputs, mine)
        return _json_safe(clean(rec))
    try:
        from rodsim import theory
        from rodsim.params import Numerics, Swimmer

        sw = Swimmer(**inputs["swimmer"])
        nu_kw = dict(inputs["numerics"])
        nu = Numerics(**nu_kw)
        try:
            rec["theory"] = clean(theory.summary(sw))
        except Exception as e:  # theory failing is recorded, the simulation still runs
            rec["theory"] = {}
            rec["theory_error"] = f"{type(e).__name__}: {e}"
        if inputs.get("theory_only"):
            rec["status"], rec["message"] = THEORY, "theory only (no simulation)"
        else:
            from rodsim.solve import run

            with captured() as cap:
                try:
                    res = run(sw, nu, theory=False)
                finally:
                    rec["solver_warnings"] = cap.mark()
            _fill(rec, res, sw, theory)
    except ResourceRefused:
        # not enough memory here and now (other workers, other programs): the case is lost, not stored,
        # and a later run tries it again (the campaign's own preflight refused what can never fit)
        raise
    except Exception as e:
        rec["status"] = ERROR
        tb = traceback.format_exc().strip().splitlines()
        rec["message"] = f"{type(e).__name__}: {e}".replace("\n", " ")[:500]
        rec["traceback"] = tb[-12:]
    rec["worker_wall_s"] = time.perf_counter() - t0
    rec["worker_cpu_s"] = time.process_time() - c0
    rec["finished_at"] = time.time()
    _say_warnings([(key, inputs.get("swimmer") or {}, rec.get("solver_warnings"))])
    return _json_safe(clean(rec))


def compute_branch(inputs: dict, key: str, code: dict) -> dict:
    """Run one stiffness branch (:class:`.definition.BranchSpec` inputs); never raises for a failing branch.

    The sweep is :func:`rodsim.continuation.follow_stiffness` over ``inputs["P"]``;
    with ``inputs["locate"]`` the limits and sign changes of :mod:`.regime` are then
    located, adding cases by continuation (``refinement`` cases).

    Returns
    -------
    dict
        ``{"branch": record, "cases": [record, ...], "texts": [str, ...]}``: one case record per P (grid
        cases in ascending P, then the refinement cases in the order computed; ``texts`` their file texts,
        when made here, else empty), each keyed by its own
        inputs (``{"swimmer", "numerics", "theory_only": False, "branch": inputs key of the
        branch[, "refinement": True]}``); the branch record (``status`` ``branch`` or ``error``)
        lists them by key and checksum and holds the cross-check and the located limits.
    """
    from .store import inputs_key

    t0, c0 = time.perf_counter(), time.process_time()
    mine = code_version()
    brec = _new_record(inputs, key, mine)
    brec.pop("shape"), brec.pop("metrics")
    if mine != code:
        brec["message"] = f"worker code version {mine} differs from the campaign's {code}"
        brec["key"] = case_key(inputs, mine)
        return {"branch": _json_safe(clean(brec)), "cases": []}
    bid = inputs_key(inputs)
    cases, texts = [], []
    said = []  # (key, where, the solver's lines) of each case, for one line each on stderr
    stack = contextlib.ExitStack()
    cap = stack.enter_context(captured())
    marks = {}  # id(Result) -> the solver's lines while it was computed (rodsim.solverlog)

    def marked(res):
        marks[id(res)] = cap.mark()
        return res

    try:
        from rodsim import theory
        from rodsim.continuation import follow_stiffness
        from rodsim.params import Numerics, Swimmer

        from . import regime

        base = Swimmer(**inputs["swimmer"])
        nu = Numerics(**inputs["numerics"])
        Ps = [float(p) for p in inputs["P"]]
        # each case keeps its own wall_time_max (and, past the loss of stability, its attractor's own
        # attractor_wall_time_max); the branch as a whole may not run longer than all of them together plus
        # the cross-check and the cases added to locate limits (a safety net, rodsim.deadline)
        per_case = nu.wall_time_max + (nu.attractor_wall_time_max if nu.attractor == "on" else 0.0)
        budget = per_case * (len(Ps) + 1 + (BRANCH_REFINE_BUDGET if inputs.get("locate") else 0))
        with within(time.perf_counter() + budget, budget):
            br = follow_stiffness(base, nu, Ps, theory=True, cross_check=bool(inputs.get("cross_check", True)),
                                  progress=marked)
            cap.mark()  # the cross-check's lines count for the branch only
        grid = list(br.results)  # ascending P, one per inputs["P"]
        located = None
        pool = None
        if inputs.get("locate"):
            loc = inputs["locate"]
            pool = regime.Pool(grid, lambda P: marked(br.refine(P, theory=True)))
            try:
                with within(time.perf_counter() + budget, budget):
                    located = regime.locate_limits(pool, loc["thresholds"], loc["tolerance"])
            except WallTimeExceeded as e:  # the cases computed so far stay results
                located = {"error": f"limits not located: {e.message}"}
            except Exception as e:  # the sweep's cases stay results; the report says why no limits
                located = {"error": f"{type(e).__name__}: {e}".replace("\n", " ")[:500],
                           "traceback": traceback.format_exc().strip().splitlines()[-12:]}
        added = pool.added if pool is not None else []
        loss, beyond = None, []
        if inputs.get("loss"):
            # issue 21: where stability is lost, and the attractor at factors of that P (continuation)
            try:
                loss = br.locate_loss()
                cap.mark()  # the search's probes are no case: their lines count for the branch only
            except Exception as e:  # the sweep's cases stay results; the report says why no P_c
                loss = {"P_c": None, "message": f"loss of stability not located: {type(e).__name__}: {e}"
                                                .replace("\n", " ")[:500],
                        "traceback": traceback.format_exc().strip().splitlines()[-12:]}
            if loss["P_c"] is not None:
                beyond = [marked(br.refine(f * loss["P_c"], theory=True)) for f in inputs["loss"]["factors"]]
            loss["factors"] = inputs["loss"]["factors"]
        listing = []
        own = inputs.get("own_P")
        for role, res in ([("grid", r) for r in grid] + [("refinement", r) for r in added]
                          + [("loss", r) for r in beyond]):
            sw = res.swimmer
            if role == "grid" and own is not None and abs(sw.P / own - 1.0) < 1e-9:
                role = "own"  # the swimmer's own stiffness (e.g. the preset's), a grid case too
            cin = {"swimmer": sw.to_dict(), "numerics": nu.to_dict(), "theory_only": False, "branch": bid}
            if role == "refinement":
                cin["refinement"] = True
            elif role == "loss":
                cin["loss"] = True
            ck = case_key(cin, mine)
            rec = _new_record(cin, ck, mine)
            rec["theory"] = res.theory if res.theory is not None else {}
            _fill(rec, res, sw, theory)
            rec["branch"] = {"key": key, "id": bid, "role": role, "path": res.path}
            rec["worker_wall_s"] = res.wall_time_s
            rec["solver_warnings"] = marks.get(id(res), {})
            rec["finished_at"] = time.time()
            said.append((ck, {"alpha_deg": sw.alpha_deg, "P": sw.P}, rec["solver_warnings"]))
            rec, text = _checksummed_case(clean(rec))
            cases.append(rec)
            texts.append(text)
            listing.append({"key": ck, "checksum": rec["checksum"], "role": role, "P": sw.P, "status": rec["status"],
                            "path": res.path})
        cc = br.cross_check
        if cc is not None:
            ref = next((r for r in grid if r.P == cc["P"]), None)
            est = (ref.error_estimate or {}).get("delta_U") if ref is not None else None
            cc = dict(cc, delta_U_rel_error_estimate=(abs(est / ref.delta_U) if est is not None and ref.delta_U else None))
        brec["status"] = BRANCH
        n_unstable = sum(1 for x in listing if x["status"] != STEADY)
        brec["message"] = (f"{len(grid)} cases by continuation in P ({sum(1 for x in listing if x['path'] == 'ida')} "
                           f"by IDA from the rigid helix), {len(added)} added to locate limits"
                           + (f", {n_unstable} not steady" if n_unstable else ""))
        brec["result"] = clean({"cases": listing, "cross_check": cc, "located": located,
                                "wall_time_s": time.perf_counter() - t0})
        if loss is not None:
            brec["result"]["loss"] = clean(loss)
    except ResourceRefused:
        raise  # as compute_case: lost, not stored
    except (Exception, WallTimeExceeded) as e:
        brec["status"] = ERROR
        tb = traceback.format_exc().strip().splitlines()
        brec["message"] = (e.message if isinstance(e, WallTimeExceeded) else
                           f"{type(e).__name__}: {e}").replace("\n", " ")[:500]
        brec["traceback"] = tb[-12:]
        cases, texts = _error_cases(inputs, bid, key, mine, brec["message"]), []
        brec["result"] = {"cases": [{"key": c["key"], "checksum": c["checksum"], "role": "grid", "P": None,
                                     "status": ERROR, "path": None} for c in cases],
                          "cross_check": None, "located": None}
    finally:
        stack.close()
    brec["solver_warnings"] = dict(cap.kinds)  # the whole branch's, the loss search's probes included
    _say_warnings(said)
    brec["worker_wall_s"] = time.perf_counter() - t0
    brec["worker_cpu_s"] = time.process_time() - c0  # the branch's cases included
    brec["finished_at"] = time.time()
    return {"branch": _json_safe(clean(brec)), "cases": cases, "texts": texts}


def _error_cases(inputs: dict, bid: str, key: str, code: dict, message: str) -> list:
    """``error`` records for the grid cases of a branch that failed as a whole (the same keys as its cases)."""
    from rodsim.params import Numerics, Swimmer

    from .store import record_checksum

    out = []
    try:
        base = Swimmer(**inputs["swimmer"])
        nu = Numerics(**inputs["numerics"])
    except Exception:  # noqa: BLE001 - inputs validated by the definition; nothing to key the cases by
        return out
    for P in inputs["P"]:
        cin = {"swimmer": base.with_P(float(P)).to_dict(), "numerics": nu.to_dict(), "theory_only": False,
               "branch": bid}
        rec = _new_record(cin, case_key(cin, code), code)
        rec["message"] = f"the branch failed: {message}"[:500]
        rec["branch"] = {"key": key, "id": bid, "role": "grid", "path": None}
        rec = _json_safe(clean(rec))
        rec["checksum"] = record_checksum(rec)
        out.append(rec)
    return out


def compute_batch(tasks: list) -> list:
    """Run several small units in one task (:data:`rodsim.campaign.runner.BATCH_MAX`): ``[(fn, *args), ...]``.

    One round trip to the executor for many cheap cases (theory-only: ~10 ms each, against ~90 ms of
    Dask's scheduling per task). Returns, in order, ``(record, None)`` for each unit, or ``(None, why)``
    when its function raised (the unit is then lost, as a task that raised would be).
    """
    out = []
    for fn, *args in tasks:
        try:
            out.append((fn(*args), None))
        except Exception as e:  # noqa: BLE001 - the caller loses this unit, not the batch
            out.append((None, f"{type(e).__name__}: {e}".replace("\n", " ")[:300]))
    return out
