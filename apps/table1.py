"""table1: run the cases of paper Table I and print them beside the paper's figures.

The cases live in apps/table1_cases.json (robot, object, start, oracle and the paper's
row); adding a row there adds it here. Each case is solved in this process, as sipcc-grasp
solves it (up to --restarts fresh attempts after a stall; iterations and time count them
all); its result JSON goes to OUT_DIR/<case>.json and is checked by the independent checker
(tests/grasp_checker.py, which recomputes balance, friction cones, contact distances and
penetration from the JSON alone). A summary goes to results/table1.json.

Rows of the group "humanoid" run with --humanoid, or by themselves once the humanoid's
grasp sidecar (models/humanoid/humanoid.grasp.json) names its starts.

The cases file, the row selection and the table's format are in apps/table1_rows.py; this
module solves a row and runs the command line.

Exit status: 0 every row converged and passed the checker, 1 otherwise,
2 bad input (cases file, --only, --restarts, an unwritable --out-dir or --summary), 130 interrupted
(Ctrl-C; 143 for SIGTERM, as `timeout` sends: the finished rows and the summary are kept).
"""

from __future__ import annotations

import argparse
import datetime
import logging
import math
import platform
import sys
import time
from pathlib import Path

from apps._common import StopSignals, check_writable, emit, write_json
from apps.table1_rows import (  # noqa: F401 (re-exported: benchmarks and tests read them here)
    CASE_FIELDS,
    CASES_FILE,
    format_table,
    hold_columns,
    humanoid_ready,
    load_cases,
    progress_line,
    select_cases,
)
from sipcc_drake.errors import InputError, SipccError
from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.grasp.restarts import RestartSettings, solve_grasp_with_restarts
from sipcc_drake.grasp.settings import default_grasp_solver_settings
from sipcc_drake.sipcc.mpcc.solve import SOLVER_NAMES

REPO = Path(__file__).resolve().parents[1]
SUMMARY_VERSION = 1

logger = logging.getLogger("table1")


def _load_checker():
    """The independent checker's check_grasp_result (sipcc_drake/checking; tests/grasp_checker.py
    re-exports the same function), imported only when a run checks its results."""
    from sipcc_drake.checking import check_grasp_result

    return check_grasp_result


def run_case(
    row: dict,
    out_dir: Path,
    *,
    checker,
    solver: str,
    time_limit: float | None,
    max_iters: int | None,
    restarts: int = RestartSettings().max_restarts,
    guards: bool = True,
    hold_engine: str | None = None,
    cross_check: str | None = None,
) -> dict:
    """Solve one row (with up to `restarts` fresh attempts after a stall), write its JSON, check it.

    guards False: no guard points in the MPCCs (the paper's; sipcc-grasp --no-guards).
    hold_engine: the physics hold check's engine ("drake", "mujoco", "both"), or None for none.
    With one, converged also means the object settles in that physics (an attempt whose object
    falls is retried, as sipcc-grasp --hold-check), and the pushes are run for the table.
    cross_check: another engine that then simulates the returned result once (settle and
    pushes), for the engines' agreement; it decides nothing.

    The table row's iterations and time are those of all attempts together (error rows carry 'error').
    """
    started = time.perf_counter()
    out = {
        "name": row["name"],
        "robot": row["robot"],
        "object": row["object"],
        "start": row["start"],
        "oracle": row["oracle"],
        "paper": row.get("paper"),
    }
    try:
        fields = {v: row[k] for k, v in CASE_FIELDS.items() if row.get(k) is not None}
        for key in ("object_pose", "com"):
            if isinstance(fields.get(key), list):  # else GraspCase's checks name the field
                fields[key] = tuple(fields[key])
        case = GraspCase(robot=row["robot"], object=row["object"], start=str(row["start"]), **fields)
        inputs = prepare_case(case)
        settings = inputs.solver_settings(
            solver=solver,
            max_iters=max_iters if max_iters is not None else row.get("max_iters"),
            time_limit=time_limit if time_limit is not None else row.get("time_limit"),
            guards=guards,
        )
        restart = RestartSettings(max_restarts=restarts, seed=case.seed)
        verify = None
        if hold_engine is not None:
            from sipcc_drake.physics import hold_verifier

            verify = hold_verifier(engine=hold_engine, push=True, case=inputs.describe())
        result = solve_grasp_with_restarts(
            inputs.setup, inputs.q_start, restart=restart, oracle=row["oracle"], settings=settings,
            verify=verify,
        )
    except SipccError as e:
        out.update(status="error", converged=False, error=str(e), check="n/a", check_failures=[])
        out["wall_s"] = time.perf_counter() - started
        return out
    data = result.to_json()
    data["settings"]["case"] = inputs.describe()
    data["settings"]["table1_case"] = row["name"]
    if cross_check is not None and data.get("hold") and "engines" in data["hold"]:
        from sipcc_drake.physics import hold_check

        try:  # before the write: the file then holds the cross-check (or why it failed)
            extra = hold_check(data, None, cross_check, control=False, push=True).to_json()
            data["hold"].setdefault("cross_check", {})[cross_check] = extra["engines"][cross_check]
        except (SipccError, OSError) as e:
            data["hold"]["cross_check_error"] = str(e)
    path = out_dir / f"{row['name']}.json"
    try:
        write_json(data, path)
    except OSError as e:  # a full disk: this row is lost (an earlier file stays whole), not the table
        out.update(status="error", converged=False, error=f"cannot write {path}: {e.strerror or e}",
                   check="n/a", check_failures=[])
        out["wall_s"] = time.perf_counter() - started
        return out
    m = data["metrics"]
    out.update(
        status=data["status"],
        converged=bool(result.converged),
        json=str(path),
        n_cloud_points=data["n_cloud_points"],
        dof=len(data["q_vector"]),
        iterations=data["total_iterations"],
        time_s=data["total_time_s"],
        attempts=max(1, len(data["attempts"])),
        complementarity_gap=m["complementarity_gap"],
        balance_residual=m["balance_residual"],
        penetration_m=m["penetration_m"],
        n_contacts=len(data["contacts"]),
        avg_index_points=data["avg_index_points"],
        avg_active_index_points=data["avg_active_index_points"],
        setup_s=sum(v for k, v in data["timings"].items() if k.startswith("setup_")),
        **hold_columns(data.get("hold")),
    )
    if checker is None:
        out.update(check="n/a", check_failures=["tests/grasp_checker.py not found"])
    else:
        report = checker(data)
        out.update(check="pass" if report.passed else "FAIL", check_failures=list(report.failures))
    out["wall_s"] = time.perf_counter() - started
    return out


def _write_summary(summary: dict, path: Path) -> str | None:
    """Write the summary JSON; None, or why it could not be written."""
    try:
        write_json(summary, path)
    except OSError as e:
        return e.strerror or str(e)
    return None


def build_parser() -> argparse.ArgumentParser:
    """The command line (defaults: every ungrouped case, results under results/)."""
    parser = argparse.ArgumentParser(
        prog="table1", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--cases", type=Path, default=CASES_FILE, help="cases file (default: %(default)s)")
    parser.add_argument("--humanoid", action="store_true", help="also run the humanoid rows")
    parser.add_argument(
        "--only", nargs="+", metavar="NAME", help="run only the cases whose name contains NAME"
    )
    parser.add_argument("--out-dir", type=Path, default=Path("results/table1"), help="per-case result JSONs")
    parser.add_argument("--summary", type=Path, default=Path("results/table1.json"), help="summary JSON")
    parser.add_argument("--solver", default=default_grasp_solver_settings().mpcc.solver,
                        choices=list(SOLVER_NAMES))
    parser.add_argument("--time-limit", type=float, default=None, help="per-case wall-clock limit, s")
    parser.add_argument("--max-iters", type=int, default=None, help="per-case outer iterations at most")
    parser.add_argument("--restarts", type=int, default=RestartSettings().max_restarts,
                        help="fresh attempts after a stall, as sipcc-grasp (default %(default)s; 0: one run)")
    parser.add_argument("--no-guards", action="store_true",
                        help="no guard points, as in the paper (sipcc-grasp --no-guards)")
    parser.add_argument("--no-check", action="store_true", help="skip the independent checker (then exit 1)")
    parser.add_argument("--hold-engine", choices=("drake", "mujoco", "both"), default="drake",
                        help="physics of the hold check (default drake): converged also means the object "
                             "settles there (a falling attempt is retried); the pushes fill the table")
    parser.add_argument("--cross-check", choices=("drake", "mujoco", "none"), default="mujoco",
                        help="another engine that simulates each returned result once, for agreement "
                             "(default mujoco; none: skip)")
    parser.add_argument("--no-hold-check", action="store_true",
                        help="no physics hold check (the 'holds' and 'pushes' columns stay empty)")
    parser.add_argument("--list", action="store_true", help="list the selected cases and exit")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="-v: solver progress; -vv: debug")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the selected cases; the process exit code (see the module docstring)."""
    args = build_parser().parse_args(argv)
    with StopSignals() as stop:  # SIGTERM (timeout, a batch scheduler) stops as Ctrl-C does
        return _run(args, stop)


def _run(args: argparse.Namespace, stop: StopSignals) -> int:
    level = logging.WARNING if args.verbose == 0 else logging.INFO if args.verbose == 1 else logging.DEBUG
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.restarts < 0:
            raise InputError(f"--restarts must be >= 0, got {args.restarts}")
        if args.max_iters is not None and args.max_iters < 1:
            raise InputError(f"--max-iters must be >= 1, got {args.max_iters}")
        if args.time_limit is not None and not (math.isfinite(args.time_limit) and args.time_limit > 0):
            raise InputError(f"--time-limit must be a finite number of seconds > 0, got {args.time_limit}")
        if not args.list:  # before the first case: a typo must not cost the table
            check_writable(args.out_dir, "--out-dir", folder=True)
            check_writable(args.summary, "--summary")
        rows = select_cases(
            load_cases(args.cases), humanoid=args.humanoid or humanoid_ready(), only=args.only
        )
    except InputError as e:
        print(f"table1: error: {e}", file=sys.stderr)
        return 2
    if args.list:
        for r in rows:
            emit(f"{r['name']}: {r['robot']} {r['object']} {r['start']} {r['oracle']}")
        return 0
    checker = None if args.no_check else _load_checker()
    done: list[dict] = []
    interrupted = False
    emit(f"table1: {len(rows)} cases: {', '.join(r['name'] for r in rows)}")
    try:
        for i, row in enumerate(rows, 1):
            r = run_case(
                row,
                args.out_dir,
                checker=checker,
                solver=args.solver,
                time_limit=args.time_limit,
                max_iters=args.max_iters,
                restarts=args.restarts,
                guards=not args.no_guards,
                hold_engine=None if args.no_hold_check else args.hold_engine,
                cross_check=None if args.no_hold_check or args.cross_check in ("none", args.hold_engine)
                else args.cross_check,
            )
            done.append(r)
            emit(progress_line(i, len(rows), r))
            if r["status"] == "interrupted":  # Ctrl-C inside the solver ends that solve, not the process
                interrupted = True
                break
    except KeyboardInterrupt:
        interrupted = True
    if interrupted:
        emit(f"table1: interrupted after {len(done)} of {len(rows)} cases")
    emit()
    emit(format_table(done))
    passed = (
        bool(done)
        and not interrupted
        and len(done) == len(rows)
        and all(r["converged"] and r["check"] == "pass" for r in done)
    )
    with stop.deferred():  # the summary is finished even when a signal comes now
        summary_error = _write_summary(
            {
                "schema_version": SUMMARY_VERSION,
                "time": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                "machine": {"python": platform.python_version(), "platform": platform.platform()},
                "cases_file": str(args.cases),
                "rows": done,
                "interrupted": interrupted,
                "all_converged_and_checked": passed,
            },
            args.summary,
        )
    if summary_error:
        print(f"table1: error: --summary {args.summary}: cannot write the summary: {summary_error}",
              file=sys.stderr)
        return 2
    emit(
        f"\nsummary written to {args.summary}; "
        + (
            "all rows converged and passed the checker"
            if passed
            else f"{sum(r['converged'] and r['check'] == 'pass' for r in done)} of {len(rows)} rows "
            "converged and passed the checker"
        )
    )
    if interrupted or stop.received is not None:
        return stop.exit_status  # 130 Ctrl-C, 143 SIGTERM
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
