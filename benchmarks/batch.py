"""sipcc-batch: throughput at 1 and 2 local workers, and a batch killed 3 times with SIGKILL.

Throughput: one batch (the gripper on the sphere from --throughput-runs distinct starts: close, far
and the sweep's circle starts, 24 angles at 5 mm, then at 25 mm, ...; 3 mm geometry, no restarts,
--time-limit per run),
run by `sipcc-batch -j 1` and by `sipcc-batch -j 2`, each in a fresh output folder after the
geometry cache is warm. Figures: runs per minute and verified grasps per minute (converged and
passed by the independent checker) over the batch's wall time, cluster start included, the
2-worker speed-up, the workers' busy fraction (time in runs over wall time x workers: what the
engine leaves idle, a straggler at the end included) and the median time of a run (which grows
with the workers when the cores are shared). Beside the end-to-end figures, the steady-state rate:
the runs after each worker's first over the time from the first rows to the last, which leaves out
the start of the process, the cluster and each worker's preparation, and is what a long batch
approaches. The load average at the start is in the JSON.

Kill test: a batch of --kill-runs runs over the built-in objects the gripper grasps (sphere,
wine glass, bowl; starts close, far, the 24 circle angles at 5 mm and random approaches, split
evenly; --kill-max-iters outer iterations per run so that it finishes in minutes: the test is of
the bookkeeping, not the grasps), with 2 local workers, killed with SIGKILL when a quarter, a
half and three quarters of the runs are indexed (each kill after a further random 0 to 4 s, so
that it falls anywhere in a run), started again each time, and finished. Then:
runs lost (in the spec, not in the index), duplicated (index lines of a run already indexed),
mismatched (index row differs from its file's "batch" row), redone (a row written before a kill
that changed after it). All four must be 0.

Run: .venv/bin/python benchmarks/batch.py [--kill-runs 200] [--throughput-runs 40] [--skip-throughput]
"""

from __future__ import annotations

import json
import math
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # this checkout's sipcc_drake (the batch runs it too), not an installed one
    sys.path.insert(0, str(REPO))

from _report import Metric, finish, make_parser  # noqa: E402

from sipcc_drake.batch import load_spec  # noqa: E402

COARSE = {"cloud_res": 3e-3, "sdf_res": 3e-3, "check_cloud_spacing": 3e-3}


def _batch(spec: Path, out: Path, jobs: int, env: dict) -> subprocess.Popen:
    argv = [sys.executable, "-m", "apps.sipcc_batch", str(spec), "--out", str(out), "-j", str(jobs),
            "--no-progress"]
    return subprocess.Popen(argv, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def _rows(out: Path) -> list[dict]:
    path = out / "index.jsonl"
    if not path.is_file():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except ValueError:
            pass
    return rows


def throughput_starts(n_runs: int) -> list[str]:
    """close, far, then the sweep's circle starts (24 angles) at 5 mm, 25 mm, 45 mm, ...: n_runs distinct."""
    circle = [f"circle:{a}:{gap:.3f}" for gap in (0.005, 0.025, 0.045, 0.065) for a in range(0, 360, 15)]
    starts = (["close", "far"] + circle)[:n_runs]
    if len(starts) < n_runs:
        raise SystemExit(f"--throughput-runs: at most {len(starts)} distinct starts, got {n_runs}")
    return starts


def throughput(work: Path, n_runs: int, jobs: int, env: dict, time_limit: float) -> dict:
    starts = throughput_starts(n_runs)
    spec = work / f"throughput_{jobs}.json"
    spec.write_text(json.dumps({"name": f"throughput-{jobs}", "objects": ["sphere"], "starts": starts,
                                "settings": {**COARSE, "restarts": 0, "time_limit_s": time_limit}}))
    out = work / f"throughput_{jobs}"
    log_path = work / f"throughput_{jobs}.log"
    t0 = time.perf_counter()
    with open(log_path, "w") as log_file:
        argv = [sys.executable, "-m", "apps.sipcc_batch", str(spec), "--out", str(out), "-j", str(jobs),
                "--no-progress"]
        proc = subprocess.Popen(argv, cwd=REPO, env=env, stdout=log_file, stderr=subprocess.STDOUT)
        seen_at: list[float] = []  # seconds after t0 at which each index row was first seen
        while proc.poll() is None:
            n = len(_rows(out))
            seen_at += [time.perf_counter() - t0] * (n - len(seen_at))
            time.sleep(0.05)
    wall = time.perf_counter() - t0
    rows = _rows(out)
    if len(rows) != len(starts):
        raise RuntimeError(f"throughput batch -j {jobs}: {len(rows)} of {len(starts)} runs indexed\n"
                           f"{log_path.read_text()[-3000:]}")
    seen_at += [wall] * (len(rows) - len(seen_at))
    success = sum(bool(r["success"]) for r in rows)
    busy = sum(r["timings"].get("total_s", 0.0) for r in rows)  # seconds the workers spent in runs
    # steady state: the rows after the first `jobs` (which include the process, cluster and
    # preparation start-up) over the time from the jobs-th row to the last
    steady_span = seen_at[-1] - seen_at[jobs - 1]
    steady = 60.0 * (len(rows) - jobs) / steady_span if steady_span > 0 else float("nan")
    return {"jobs": jobs, "runs": len(rows), "success": success, "wall_s": wall,
            "first_row_s": seen_at[0], "worker_busy_fraction": busy / (wall * jobs),
            "median_run_s": statistics.median(r["timings"].get("total_s", 0.0) for r in rows),
            "runs_per_min": 60.0 * len(rows) / wall, "grasps_per_min": 60.0 * success / wall,
            "steady_runs_per_min": steady, "solve_s": [r["timings"].get("solve_s") for r in rows]}


def kill_spec(work: Path, n_runs: int, max_iters: int) -> tuple[Path, int]:
    objects = ["sphere", "wineglass", "bowl"]
    per_object = math.ceil(n_runs / len(objects))
    named = ["close", "far"][:per_object]
    circle = [f"circle:{a}:0.005" for a in range(0, 360, 15)][: max(0, per_object - len(named))]
    n_random = per_object - len(named) - len(circle)
    random = [{"random": {"count": n_random, "seed": 1, "gap_m": 0.01}}] if n_random else []
    starts = named + circle + random
    spec = work / "kill.json"
    spec.write_text(json.dumps({"name": "kill-test", "objects": objects, "starts": starts,
                                "settings": {**COARSE, "restarts": 0, "max_iters": max_iters}}))
    return spec, per_object * len(objects)


def kill_test(work: Path, n_runs: int, max_iters: int, env: dict, kills: int = 3, seed: int = 0) -> dict:
    spec, total = kill_spec(work, n_runs, max_iters)
    out = work / "kill"
    snapshots: list[dict[str, dict]] = []
    killed_at = []
    delays = []
    rng = random.Random(seed)
    t0 = time.perf_counter()
    for k in range(1, kills + 1):
        target = math.floor(total * k / (kills + 1))
        proc = _batch(spec, out, 2, env)
        while proc.poll() is None and len(_rows(out)) < target:
            time.sleep(0.05)
        # then a random wait, so that the kill falls anywhere in a run (writing a file, between a
        # file and its row, solving), not just after a row
        delays.append(rng.uniform(0.0, 4.0))
        time.sleep(delays[-1])
        if proc.poll() is not None:
            raise RuntimeError(f"the batch ended before kill {k}: {proc.stdout.read()[-3000:]}")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
        rows = _rows(out)
        killed_at.append(len(rows))
        snapshots.append({r["id"]: r for r in rows})
        time.sleep(1.0)  # the killed batch's workers notice their parent is gone
    proc = _batch(spec, out, 2, env)
    log = proc.communicate()[0]
    wall = time.perf_counter() - t0
    ids = [r.id for r in load_spec(spec).runs]
    lines = [x for x in (out / "index.jsonl").read_text().splitlines() if x.strip()]
    rows = [json.loads(x) for x in lines]
    seen: set[str] = set()
    duplicated = 0
    for r in rows:
        duplicated += r["id"] in seen
        seen.add(r["id"])
    final = {r["id"]: r for r in rows}
    lost = [i for i in ids if i not in final]
    mismatched = 0
    for rid, row in final.items():
        path = out / ("runs" if row.get("result") else "errors") / f"{rid}.json"
        data = json.loads(path.read_text())
        mismatched += (data["batch"] if row.get("result") else data) != row
    redone = sum(final.get(rid) != row for snap in snapshots for rid, row in snap.items())
    statuses: dict[str, int] = {}
    for r in final.values():
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    return {"runs": total, "kills": kills, "indexed_at_kills": killed_at, "kill_delays_s": delays,
            "lost": len(lost),
            "duplicated": duplicated, "mismatched": mismatched, "redone": redone, "wall_s": wall,
            "statuses": statuses, "crashed": statuses.get("crashed", 0), "error": statuses.get("error", 0),
            "final_log_tail": log[-1500:]}


def main() -> int:
    parser = make_parser(__doc__)
    parser.add_argument("--kill-runs", type=int, default=200, help="runs of the kill test (default 200)")
    parser.add_argument("--kill-max-iters", type=int, default=1, help="outer iterations per kill-test run")
    parser.add_argument("--throughput-runs", type=int, default=40,
                        help="runs of each throughput batch (at most 98)")
    parser.add_argument("--time-limit", type=float, default=60.0, help="wall clock per throughput run, s")
    parser.add_argument("--skip-throughput", action="store_true")
    parser.add_argument("--skip-kill", action="store_true")
    parser.add_argument("--work-dir", type=Path, default=None,
                        help="keep the batches here (default: a temp dir)")
    args = parser.parse_args()
    work = args.work_dir or Path(tempfile.mkdtemp(prefix="sipcc-batch-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env.setdefault("SIPCC_DRAKE_CACHE", str(work / "cache"))
    load = os.getloadavg()
    metrics: list[Metric] = []
    extra: dict = {"work_dir": str(work), "load_average_at_start": load}
    if not args.skip_throughput:
        (work / "warm").mkdir(exist_ok=True)
        warm = throughput(work / "warm", 2, 1, env, args.time_limit)  # fills the geometry cache
        one = throughput(work, args.throughput_runs, 1, env, args.time_limit)
        two = throughput(work, args.throughput_runs, 2, env, args.time_limit)
        speedup = two["runs_per_min"] / one["runs_per_min"]
        steady_speedup = two["steady_runs_per_min"] / one["steady_runs_per_min"]
        print(f"throughput: 1 worker {one['runs_per_min']:.2f} runs/min ({one['grasps_per_min']:.2f} "
              f"verified grasps/min), 2 workers {two['runs_per_min']:.2f} runs/min "
              f"({two['grasps_per_min']:.2f}); "
              f"speed-up {speedup:.2f}x (steady state {steady_speedup:.2f}x: "
              f"{one['steady_runs_per_min']:.2f} and {two['steady_runs_per_min']:.2f} runs/min after the "
              f"first run per worker); load average at start {load[0]:.2f}")
        metrics += [
            Metric("runs_per_min_1_worker", one["runs_per_min"], "runs/min", "higher"),
            Metric("runs_per_min_2_workers", two["runs_per_min"], "runs/min", "higher"),
            Metric("grasps_per_min_1_worker", one["grasps_per_min"], "grasps/min", "higher"),
            Metric("grasps_per_min_2_workers", two["grasps_per_min"], "grasps/min", "higher"),
            Metric("grasps_per_min_per_core_2_workers", two["grasps_per_min"] / 2, "grasps/min", "higher",
                   note="one worker process per core"),
            Metric("speedup_2_workers", speedup, "x", "higher", note="target >= 1.8 on 2 idle cores"),
            Metric("steady_runs_per_min_1_worker", one["steady_runs_per_min"], "runs/min", "higher",
                   note="after each worker's first run: no process, cluster or preparation start-up"),
            Metric("steady_runs_per_min_2_workers", two["steady_runs_per_min"], "runs/min", "higher"),
            Metric("steady_speedup_2_workers", steady_speedup, "x", "higher",
                   note="what many runs per worker approach"),
            Metric("worker_busy_fraction_2_workers", two["worker_busy_fraction"], "", None,
                   note="time in runs / (wall * workers): the engine's idle share is 1 minus this"),
            Metric("median_run_s_1_worker", one["median_run_s"], "s", None),
            Metric("median_run_s_2_workers", two["median_run_s"], "s", None,
                   note="longer than at 1 worker when the cores are shared with other work"),
        ]
        extra.update(throughput={"warm_up": warm, "1": one, "2": two})
    if not args.skip_kill:
        kill = kill_test(work, args.kill_runs, args.kill_max_iters, env)
        print(f"kill test: {kill['runs']} runs, SIGKILL at {kill['indexed_at_kills']} indexed rows, then "
              f"finished: lost {kill['lost']}, duplicated {kill['duplicated']}, mismatched "
              f"{kill['mismatched']}, redone {kill['redone']}; statuses {kill['statuses']}; "
              f"{kill['wall_s']:.0f} s")
        metrics += [
            Metric("kill_test_runs", kill["runs"], "runs", None),
            Metric("kill_test_lost", kill["lost"], "runs", "lower"),
            Metric("kill_test_duplicated", kill["duplicated"], "rows", "lower"),
            Metric("kill_test_mismatched", kill["mismatched"], "rows", "lower"),
            Metric("kill_test_redone", kill["redone"], "runs", "lower"),
            Metric("kill_test_crashed", kill["crashed"], "runs", "lower"),
        ]
        extra.update(kill=kill)
    return finish("batch", metrics, args, extra)


if __name__ == "__main__":
    sys.exit(main())
