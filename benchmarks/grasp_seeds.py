"""Robustness of the gripper grasps: each Table I gripper row over several cloud-sampling seeds.

A converged result at one seed can be luck (the solver is sensitive at the 1e-16 level); the
success count over seeds is the figure to watch. Runs `--jobs` cases at a time in subprocesses.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from _report import Metric, finish, make_parser

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sipcc_drake.grasp.restarts import RestartSettings  # noqa: E402

CASES = [
    ("wineglass", "close"), ("wineglass", "far"), ("bowl", "close"), ("bowl", "far"), ("sphere", "close"),
]

_ONE_RUN = """
import json, sys, time
from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.grasp.restarts import RestartSettings, solve_grasp_with_restarts
obj, start, seed, restarts = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
case = prepare_case(GraspCase(object=obj, start=start, seed=seed))
t = time.perf_counter()
r = solve_grasp_with_restarts(case.setup, case.q_start, settings=case.solver_settings(),
                              restart=RestartSettings(max_restarts=restarts, seed=seed))
m = r.metrics
print(json.dumps({"status": r.status, "iterations": r.total_iterations, "attempts": max(1, len(r.attempts)),
                  "time_s": time.perf_counter() - t,
                  "penetration_m": m.penetration_m, "complementarity_gap": m.complementarity_gap,
                  "balance_residual": m.balance_residual}))
"""


def _run(obj: str, start: str, seed: int, restarts: int) -> dict:
    out = subprocess.run([sys.executable, "-c", _ONE_RUN, obj, start, str(seed), str(restarts)], cwd=ROOT,
                         capture_output=True, text=True, check=True)
    return {"object": obj, "start": start, "seed": seed, **json.loads(out.stdout.strip().splitlines()[-1])}


def main() -> int:
    parser = make_parser(__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="cloud seeds (0 1 2)")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time (2)")
    parser.add_argument("--restarts", type=int, default=RestartSettings().max_restarts,
                        help="fresh attempts from perturbed starts after a stall, as sipcc-grasp "
                             "(grasp/restarts.py; default %(default)s; 0: one run)")
    parser.add_argument("--only", nargs="+", help="object:start pairs to run (default: all five rows)")
    args = parser.parse_args()
    cases = [tuple(c.split(":")) for c in args.only] if args.only else CASES
    jobs = [(o, s, seed, args.restarts) for seed in args.seeds for o, s in cases]
    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        runs = list(pool.map(lambda job: _run(*job), jobs))
    print(f"{'object':10s} {'start':6s} {'seed':>4s}  {'status':15s} {'iters':>5s} {'tries':>5s} "
          f"{'time s':>7s}  {'pen m':>8s} {'gap':>8s} {'bal':>8s}")
    for r in runs:
        print(f"{r['object']:10s} {r['start']:6s} {r['seed']:4d}  {r['status']:15s} {r['iterations']:5d} "
              f"{r['attempts']:5d} {r['time_s']:7.2f}  {r['penetration_m']:8.1e} "
              f"{r['complementarity_gap']:8.1e} {r['balance_residual']:8.1e}")
    converged = [r for r in runs if r["status"] == "converged"]
    metrics = [
        Metric("converged_runs", float(len(converged)), "runs", "higher", f"of {len(runs)}"),
        Metric("converged_fraction", len(converged) / len(runs), "fraction", "higher"),
        Metric("median_time_converged_s",
               sorted(r["time_s"] for r in converged)[len(converged) // 2] if converged else float("nan"),
               "s", "lower"),
        Metric("sweep_wall_s", time.perf_counter() - t0, "s", None),
    ]
    name = "grasp_seeds" if not args.restarts else f"grasp_seeds_restarts{args.restarts}"
    return finish(name, metrics, args, extra={"runs": runs, "restarts": args.restarts})


if __name__ == "__main__":
    sys.exit(main())
