"""One batch run in a worker process: prepare the case, solve it as sipcc-grasp does, check it.

``execute_run`` is what the engine hands to a worker (a plain dict in, a plain dict out, so that
any process pool or Dask cluster can carry it). A worker keeps its prepared cases (models
loaded, geometry built, start resolved) in memory for the next run of the same case, and the
geometry it builds goes to the cache folder that every worker shares (atomic files): a robot,
object and resolution is built once for the whole batch and loaded from there by the rest.

The index row it returns says what happened (docs/batch_schema.md): the solver's status and
metrics, the independent checker's verdict (sipcc_drake.checking, which shares no code with the
solver's success test), the hold verdict when asked for, timings and where it ran. A Python
exception in the run is a row with status ``error`` and the reason, never an exception out of
here; a worker that dies is the engine's to record.
"""

from __future__ import annotations

import collections
import datetime
import os
import socket
import time
import traceback

from sipcc_drake.batch.spec import Run

#: Prepared cases a worker keeps, least recently used dropped first.
PREPARED_CACHE_SIZE = 4
_PREPARED: collections.OrderedDict = collections.OrderedDict()

#: Test hook: "<kind>:<run id prefix>[,<kind>:<prefix>...]" makes the matching runs fail on
#: purpose in their worker. kind: ``raise`` (a Python exception), ``exit`` (os._exit(3)),
#: ``segv`` (SIGSEGV to itself).
FAULT_ENV = "SIPCC_BATCH_FAULT"


def where_am_i() -> dict:
    """host, pid and (inside a Dask worker) the worker's address."""
    out = {"host": socket.gethostname(), "pid": os.getpid(), "worker": None}
    try:
        from distributed import get_worker

        out["worker"] = get_worker().address
    except (ImportError, ValueError):
        pass
    return out


def _prepared(case, cache_dir):
    """The worker's PreparedCase of case (built on first use) and the seconds it took."""
    from sipcc_drake.grasp.case import prepare_case

    key = (case, None if cache_dir is None else str(cache_dir))
    started = time.perf_counter()
    if key in _PREPARED:
        _PREPARED.move_to_end(key)
        return _PREPARED[key], 0.0, True
    prepared = prepare_case(case, cache_dir=cache_dir)
    _PREPARED[key] = prepared
    while len(_PREPARED) > PREPARED_CACHE_SIZE:
        _PREPARED.popitem(last=False)
    return prepared, time.perf_counter() - started, False


def _inject_fault(run_id: str) -> None:
    faults = [entry.partition(":") for entry in os.environ.get(FAULT_ENV, "").split(",")]
    kinds = [kind for kind, _, prefix in faults if prefix and run_id.startswith(prefix)]
    if not kinds:
        return
    kind = kinds[0]
    if kind == "raise":
        raise RuntimeError(f"fault injected by ${FAULT_ENV}")
    if kind == "exit":
        os._exit(3)
    if kind == "segv":
        import signal

        os.kill(os.getpid(), signal.SIGSEGV)


def hold_verdict(hold: dict | None) -> dict | None:
    """The index's hold column from a result's ``hold`` report: held, settled, pushes passed."""
    if hold is None:
        return None
    if hold.get("error"):
        return {"held": None, "settled": None, "pushes_passed": None, "pushes": None, "error": hold["error"]}
    pushes = [p for engine in hold.get("engines", {}).values() for p in (engine.get("runs") or [{}])[0]
              .get("pushes", [])]
    return {"held": hold.get("held"), "settled": hold.get("settled"),
            "pushes_passed": sum(bool(p.get("passed")) for p in pushes) if pushes else None,
            "pushes": len(pushes) if pushes else None, "accepted_on": hold.get("accepted_on")}


def execute_run(run_json: dict, out_dir: str | None = None, cache_dir: str | None = None) -> dict:
    """Solve and check one run (Run.describe()'s dict): {"row": index row, "data": result JSON or None}.

    out_dir: the batch folder, where the run's ``running/<id>.json`` note is written (skipped when
    it is not reachable from this worker). cache_dir: the shared geometry cache (None: the
    library's default, $SIPCC_DRAKE_CACHE).
    """
    started_wall = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    started = time.perf_counter()
    run = Run.from_json(run_json)
    where = where_am_i()
    if out_dir is not None:
        from sipcc_drake.batch.store import BatchStore

        store = BatchStore(out_dir)
        if store.running_dir.is_dir():  # the batch's folder, seen from this machine (not made here)
            try:
                store.mark_running(run.id, {**where, "started": started_wall})
            except OSError:
                pass
    row = {"id": run.id, "index": run.index, "case": run_json["case"], "settings": run_json["settings"],
           "status": "error", "converged": False, "verified": False, "success": False,
           "check": None, "hold": None, "metrics": None, "error": None, "worker": where,
           "timings": {}, "started": started_wall}
    timings = row["timings"]
    data = None
    try:
        _inject_fault(run.id)
        data = _solve(run, cache_dir, row, timings)
    except Exception as e:  # noqa: BLE001 - any failure of the run is its row's error, not the batch's
        row["status"] = "error"
        row["error"] = f"{type(e).__name__}: {e}"
        row["traceback"] = traceback.format_exc(limit=6)[-4000:]
        data = None
    timings["total_s"] = time.perf_counter() - started
    row["finished"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    return {"row": row, "data": data}


def _solve(run: Run, cache_dir, row: dict, timings: dict) -> dict:
    """Prepare, solve, write the JSON dict, check; fills row and timings; the result JSON."""
    from sipcc_drake.checking import check_grasp_result
    from sipcc_drake.grasp.restarts import RestartSettings, solve_grasp_with_restarts
    from sipcc_drake.physics.verify import record_hold_check

    s = run.settings
    prepared, timings["prepare_s"], row["warm"] = _prepared(run.case, cache_dir)
    settings = prepared.solver_settings(solver=s.solver, max_iters=s.max_iters, time_limit=s.time_limit_s,
                                        guards=s.guards)
    verify = None
    if s.hold_check:
        from sipcc_drake.physics import hold_verifier

        verify = hold_verifier(engine=s.hold_engine, push=s.hold_push, case=prepared.describe())
    t = time.perf_counter()
    result = solve_grasp_with_restarts(
        prepared.setup, prepared.q_start.copy(), restart=RestartSettings(max_restarts=s.restarts,
                                                                           seed=run.case.seed),
        oracle=s.oracle, settings=settings, verify=verify,
    )
    timings["solve_s"] = time.perf_counter() - t
    data = result.to_json()
    data["settings"]["case"] = prepared.describe()
    record_hold_check(data, s.hold_check, s.hold_engine, s.hold_push)  # as sipcc-grasp's JSON says it
    m = data["metrics"]
    row.update(
        status=data["status"], converged=bool(result.converged),
        metrics={"penetration_m": m["penetration_m"], "complementarity_gap": m["complementarity_gap"],
                 "balance_residual": m["balance_residual"], "paper_success": bool(m["success"]),
                 "n_contacts": len(data["contacts"]), "iterations": data["total_iterations"],
                 "attempts": max(1, len(data["attempts"])), "time_s": data["total_time_s"]},
    )
    t = time.perf_counter()
    try:
        report = check_grasp_result(data, cloud_spacing=s.check_cloud_spacing)
        row["check"] = {"verdict": "pass" if report.passed else "fail", "failures": list(report.failures)}
    except (OSError, ValueError, KeyError, TypeError) as e:
        row["check"] = {"verdict": "error", "failures": [f"cannot check: {type(e).__name__}: {e}"]}
    timings["check_s"] = time.perf_counter() - t
    row["verified"] = row["check"]["verdict"] == "pass"
    row["hold"] = hold_verdict(data.get("hold"))
    held = True if not s.hold_check else bool(row["hold"] and row["hold"]["held"])
    row["success"] = bool(row["converged"] and row["verified"] and held)
    return data

