"""sipcc-batch: generate grasps at scale from a spec file, every result checked, nothing lost.

The spec (JSON, or YAML when PyYAML is installed; docs/batch_schema.md) names robots, objects,
object poses, starts and settings; every combination is one run with a stable id (a hash of
its case and settings). Each run is solved as sipcc-grasp solves it, in a worker process:
local ones by default (-j N, a Dask LocalCluster on 127.0.0.1), or the workers of a Dask
cluster (--scheduler tcp://HOST:PORT; docs/batch.md). Its result goes to OUT/runs/<id>.json
(sipcc-grasp's JSON schema, plus the run's index row under "batch"), a run that ended without
a result to OUT/errors/<id>.json, and one row per run to OUT/index.jsonl: the case, status,
metrics, the independent checker's verdict, the hold verdict (settings.hold_check), timings,
worker and error.

Resumable: started again on the same OUT (after a crash, Ctrl-C or SIGKILL), it repairs the
index from the files, skips every finished run (--retry-failed: redoes those that failed) and
runs the rest. A run counts as a success only when it converged, the independent checker
passes it and, with the hold check, it held; the summary (OUT/summary.json) counts only those.

Exit status: 0 every run of the spec succeeded, 1 some did not, 2 bad input (the spec, a flag,
an unwritable OUT; one line naming the field), 130 / 143 Ctrl-C / SIGTERM (the runs recorded are
kept; those in flight are run again next time).
"""

from __future__ import annotations

import argparse
import datetime
import logging
import platform
import statistics
import sys
import time
from pathlib import Path

from apps._common import OneLineErrorParser, StopSignals, check_writable, emit, whole_number, write_json
from sipcc_drake.errors import InputError, SipccError

SUMMARY_VERSION = 1


def _workers(text: str) -> int:
    return whole_number(text, 1, "a whole number of workers")


def _scheduler(text: str) -> str:
    if not text.startswith(("tcp://", "tls://", "inproc://", "ucx://")) or ":" not in text.split("://", 1)[1]:
        raise argparse.ArgumentTypeError(f"expected a scheduler address tcp://HOST:PORT, got {text!r}")
    return text


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    parser = OneLineErrorParser(prog="sipcc-batch", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("spec", type=Path, help="the batch spec (.json, or .yaml/.yml with PyYAML)")
    parser.add_argument("--out", type=Path, required=True, help="output folder (runs/, errors/, index.jsonl)")
    parser.add_argument("-j", "--jobs", type=_workers, default=1,
                        help="local worker processes (default %(default)s; ignored with --scheduler)")
    parser.add_argument("--scheduler", type=_scheduler, default=None,
                        help="a running Dask scheduler, tcp://HOST:PORT: its workers run the batch")
    parser.add_argument("--cache-dir", type=Path, default=None,
                        help="the geometry cache every worker shares (default $SIPCC_DRAKE_CACHE, else "
                             "~/.cache/sipcc_drake); on a cluster, a folder every machine sees")
    parser.add_argument("--retry-failed", action="store_true",
                        help="run again the runs recorded as failed (error or crashed); finished runs that "
                             "did not converge are kept")
    parser.add_argument("--max-runs", type=_workers, default=None,
                        help="run at most this many of the runs still to do, then stop (a slice of a batch)")
    parser.add_argument("--dry-run", action="store_true", help="print the runs the spec expands to and exit")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="-v: Dask's and the solver's logs")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the batch; the process exit code (module docstring)."""
    args = build_parser().parse_args(argv)
    with StopSignals() as stop:
        return _run(args, stop)


def _run(args: argparse.Namespace, stop: StopSignals) -> int:
    from sipcc_drake.batch import BatchStore, load_spec

    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if not args.verbose:  # Dask's INFO lines (cluster start, workers) would bury the progress bar
        for handler in logging.getLogger().handlers:
            handler.addFilter(_quiet_dask)
    try:
        spec = load_spec(args.spec)
        check_writable(args.out, "--out", folder=True)
        if args.cache_dir is not None:
            check_writable(args.cache_dir, "--cache-dir", folder=True)
    except SipccError as e:
        print(f"sipcc-batch: error: {e}", file=sys.stderr)
        return 2
    if args.dry_run:
        for run in spec.runs:
            emit(f"{run.id}  {run.case.robot} {run.case.object} {run.case.start} {run.settings.oracle} "
                 f"restarts={run.settings.restarts}")
        dropped = f" ({spec.n_duplicates} duplicates dropped)" if spec.n_duplicates else ""
        emit(f"{len(spec.runs)} runs{dropped}")
        return 0
    store = BatchStore(args.out)
    try:
        repair = store.open()
    except InputError as e:
        print(f"sipcc-batch: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"sipcc-batch: error: --out {args.out}: {e.strerror or e}", file=sys.stderr)
        return 2
    try:
        return _run_open(args, stop, spec, store, repair)
    finally:
        store.close()


def _run_open(args: argparse.Namespace, stop: StopSignals, spec, store, repair) -> int:
    """The batch on the opened (locked) store: the runs still to do, the summary; the exit code."""
    if repair.rewritten:
        emit(f"sipcc-batch: index repaired: {repair.n_restored} rows restored from files, "
             f"{repair.n_torn} torn lines and {repair.n_duplicates} duplicates dropped, "
             f"{repair.n_orphans} rows without a file")
    for note in repair.notes[:5]:
        logging.getLogger("sipcc-batch").warning("%s", note)
    failed = {"error", "crashed"}
    todo = [r for r in spec.runs if not store.finished(r.id)
            or (args.retry_failed and store.rows[r.id]["status"] in failed)]
    if args.max_runs is not None:
        todo = todo[: args.max_runs]
    ids = [r.id for r in spec.runs]
    write_json({"schema_version": SUMMARY_VERSION, "spec": str(args.spec), "name": spec.name,
                "n_runs": len(ids), "run_ids": ids}, args.out / "batch.json")
    emit(f"sipcc-batch: {spec.name}: {len(spec.runs)} runs, {len(spec.runs) - len(todo)} finished before, "
         f"{len(todo)} to run on " + (args.scheduler or f"{args.jobs} local worker(s)"))
    started = time.perf_counter()
    session_rows: list[dict] = []
    bar = None if args.no_progress else _Bar(len(spec.runs), store, ids)
    interrupted = False
    if todo:
        from sipcc_drake.batch.engine import open_client, run_batch

        def on_row(row: dict) -> None:
            session_rows.append(row)
            if bar is not None:
                bar.update(row)

        try:
            with open_client(args.jobs, args.scheduler) as (client, notes):
                run_batch(todo, store, client, cache_dir=args.cache_dir, notes=notes, on_row=on_row)
        except KeyboardInterrupt:
            interrupted = True
        except OSError as e:  # the scheduler unreachable, the cluster refused to start
            if bar is not None:
                bar.close()
            where = f" {args.scheduler}" if args.scheduler else ""
            print(f"sipcc-batch: error: cannot reach the cluster{where}: {e}", file=sys.stderr)
            return 2
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - started
    with stop.deferred():
        summary = summarize(spec, store, session_rows, wall, args)
        write_json(summary, args.out / "summary.json")
    emit(format_summary(summary))
    if interrupted or stop.received is not None:
        emit(f"sipcc-batch: interrupted ({stop.name}); {summary['counts']['finished']} of {len(ids)} runs "
             "recorded; start it again to run the rest")
        return stop.exit_status
    return 0 if summary["counts"]["success"] == len(ids) else 1


def _quiet_dask(record: logging.LogRecord) -> bool:
    """Drop Dask's records below ERROR (a logging filter)."""
    return record.levelno >= logging.ERROR or not record.name.startswith(("distributed", "dask"))


class _Bar:
    """tqdm over the spec's runs, its postfix the counts of successes (verified) and failures."""

    def __init__(self, total: int, store, ids: list[str]) -> None:
        from tqdm import tqdm

        rows = [store.rows[i] for i in ids if i in store.rows]
        self.success = sum(bool(r.get("success")) for r in rows)
        self.failed = sum(r.get("status") in ("error", "crashed") for r in rows)
        self.other = len(rows) - self.success - self.failed
        self.started = time.perf_counter()
        self.n_session = 0
        self.bar = tqdm(total=total, initial=len(rows), unit="run", dynamic_ncols=True, file=sys.stderr)
        self._postfix()

    def _postfix(self) -> None:
        minutes = (time.perf_counter() - self.started) / 60.0
        rate = self.n_session / minutes if minutes > 0 else 0.0
        self.bar.set_postfix_str(f"success {self.success}, not converged/verified {self.other}, failed "
                                 f"{self.failed}, {rate:.1f} runs/min")

    def update(self, row: dict) -> None:
        self.n_session += 1
        if row.get("success"):
            self.success += 1
        elif row.get("status") in ("error", "crashed"):
            self.failed += 1
        else:
            self.other += 1
        self.bar.update(1)
        self._postfix()

    def close(self) -> None:
        self.bar.close()


def summarize(spec, store, session_rows: list[dict], wall_s: float, args) -> dict:
    """The batch's summary over the spec's runs (only verified results count as successes)."""
    rows = [store.rows[r.id] for r in spec.runs if r.id in store.rows]
    hold_rows = [r for r in rows if (r.get("settings") or {}).get("hold_check")]
    counts = {
        "runs": len(spec.runs),
        "finished": len(rows),
        "success": sum(bool(r["success"]) for r in rows),
        "converged": sum(bool(r["converged"]) for r in rows),
        "converged_not_verified": sum(bool(r["converged"]) and not r["verified"] for r in rows),
        "not_converged": sum(not r["converged"] and r["status"] not in ("error", "crashed") for r in rows),
        "error": sum(r["status"] == "error" for r in rows),
        "crashed": sum(r["status"] == "crashed" for r in rows),
        "not_run": len(spec.runs) - len(rows),
    }
    if hold_rows:
        counts["held"] = sum(bool((r.get("hold") or {}).get("held")) for r in hold_rows)
    solve_times = [r["timings"]["solve_s"] for r in rows if "solve_s" in (r.get("timings") or {})]
    session_success = sum(bool(r["success"]) for r in session_rows)
    minutes = wall_s / 60.0
    return {
        "schema_version": SUMMARY_VERSION,
        "time": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": {"python": platform.python_version(), "platform": platform.platform()},
        "spec": str(args.spec), "name": spec.name, "out": str(args.out),
        "workers": None if args.scheduler else args.jobs, "scheduler": args.scheduler,
        "counts": counts,
        "success_rate_pct": 100.0 * counts["success"] / counts["runs"] if counts["runs"] else None,
        "hold_rate_pct": 100.0 * counts["held"] / len(hold_rows) if hold_rows else None,
        "solve_time_s": {"mean": statistics.fmean(solve_times), "median": statistics.median(solve_times)}
        if solve_times else None,
        "session": {"runs": len(session_rows), "success": session_success, "wall_s": wall_s,
                    "runs_per_min": len(session_rows) / minutes if minutes > 0 else None,
                    "grasps_per_min": session_success / minutes if minutes > 0 else None},
    }


def format_summary(summary: dict) -> str:
    """A few lines: counts, rates, this session's throughput."""
    c = summary["counts"]
    s = summary["session"]
    lines = [
        f"runs {c['runs']}: finished {c['finished']}, success {c['success']} (converged and verified by the "
        f"independent checker" + (", and held" if "held" in c else "") + ")",
        f"  converged {c['converged']} (of which not verified {c['converged_not_verified']}), not converged "
        f"{c['not_converged']}, error {c['error']}, crashed {c['crashed']}, not run {c['not_run']}",
    ]
    if summary["success_rate_pct"] is not None:
        hold = summary["hold_rate_pct"]
        lines.append(f"  success rate {summary['success_rate_pct']:.1f} %"
                     + (f", hold rate {hold:.1f} %" if hold is not None else ""))
    if s["runs"]:
        lines.append(f"this session: {s['runs']} runs in {s['wall_s']:.1f} s, {s['runs_per_min']:.2f} "
                     f"runs/min, {s['grasps_per_min']:.2f} verified grasps/min")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
