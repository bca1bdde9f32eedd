"""Grasp benchmark: the gripper rows of paper Table I, solve time with the SDF cache warm, and cold.

For each gripper case of apps/table1_cases.json (robot "gripper", no group), in this one
process with BLAS on one thread: one untimed preparation fills the default geometry cache,
then --repeats runs each time prepare_case (models, cloud and SDFs loaded from the warm
cache) and solves as sipcc-grasp does (solve_grasp_with_restarts, --restarts as its default;
without its hold check, which benchmarks/hold.py times apart);
the medians of the solve time (the solver's own wall clock over all attempts, the figure the
paper's Table I gives) and of the whole run (preparation + solve) are reported. The target is
met on the whole run.
One more run per case in a fresh temporary SIPCC_DRAKE_CACHE gives the cold-cache time
(every SDF and the cloud built), reported apart. Target (issue 4): each case <= 3 s warm.

Prints a table, writes benchmarks/results/grasp.json, compares with
benchmarks/baselines/grasp.json.

Run: .venv/bin/python benchmarks/grasp.py [--repeats N] [--only NAME] [--no-cold] [--gate [PCT]]
     [--write-baseline]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core, before numpy
    os.environ.setdefault(_var, "1")

import logging  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from _report import Metric, finish, make_parser, peak_rss_mb  # noqa: E402

from apps.table1 import load_cases  # noqa: E402
from sipcc_drake.grasp.case import GraspCase, prepare_case  # noqa: E402
from sipcc_drake.grasp.restarts import RestartSettings, solve_grasp_with_restarts  # noqa: E402

TARGET_S = 3.0


def gripper_cases(only: list[str] | None) -> list[dict]:
    rows = [r for r in load_cases() if r["robot"] == "gripper" and not r.get("group")]
    if only:
        rows = [r for r in rows if any(o in r["name"] for o in only)]
    return rows


def one_run(row: dict, restarts: int = RestartSettings().max_restarts) -> dict:
    """prepare_case + solve (with restarts, as sipcc-grasp) of one row (default cache), timed."""
    t0 = time.perf_counter()
    case = GraspCase(robot=row["robot"], object=row["object"], start=str(row["start"]))
    inputs = prepare_case(case)
    t1 = time.perf_counter()
    result = solve_grasp_with_restarts(
        inputs.setup, inputs.q_start, restart=RestartSettings(max_restarts=restarts, seed=case.seed),
        oracle=row["oracle"], settings=inputs.solver_settings(),
    )
    t2 = time.perf_counter()
    return {
        "prepare_s": t1 - t0,
        "solve_s": result.total_time_s,
        "wall_s": t2 - t0,
        "iterations": result.total_iterations,
        "attempts": max(1, len(result.attempts)),
        "converged": bool(result.converged),
        "status": result.status,
        "n_cloud_points": int(len(inputs.setup.cloud_W.points)),
        # shares of the solve: outside the MPCC solves and the oracle; the loop's own code
        "outside_fraction": float(result.sipcc.overhead_fraction),
        "loop_fraction": float(result.sipcc.loop_fraction),
    }


def cold_run(row: dict, restarts: int) -> dict:
    """one_run with SIPCC_DRAKE_CACHE pointing at a fresh temporary directory."""
    previous = os.environ.get("SIPCC_DRAKE_CACHE")
    with tempfile.TemporaryDirectory(prefix="sipcc_grasp_bench_") as tmp:
        os.environ["SIPCC_DRAKE_CACHE"] = tmp
        try:
            return one_run(row, restarts)
        finally:
            if previous is None:
                os.environ.pop("SIPCC_DRAKE_CACHE", None)
            else:
                os.environ["SIPCC_DRAKE_CACHE"] = previous


def main() -> int:
    parser = make_parser(__doc__)
    parser.add_argument("--repeats", type=int, default=3, help="warm runs per case (median reported)")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="cases whose name contains NAME")
    parser.add_argument("--no-cold", action="store_true", help="skip the cold-cache run")
    parser.add_argument("--restarts", type=int, default=RestartSettings().max_restarts,
                        help="fresh attempts after a stall, as sipcc-grasp (default %(default)s; 0: one run)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    rows = gripper_cases(args.only)
    if not rows or args.repeats < 1:
        print("no gripper case selected (or --repeats < 1)", file=sys.stderr)
        return 2

    metrics: list[Metric] = []
    table: list[dict] = []
    for row in rows:
        name = row["name"]
        prepare_case(GraspCase(robot=row["robot"], object=row["object"], start=str(row["start"])))  # warm
        runs = [one_run(row, args.restarts) for _ in range(args.repeats)]
        cold = None if args.no_cold else cold_run(row, args.restarts)
        solve = np.array([r["solve_s"] for r in runs])
        wall = np.array([r["wall_s"] for r in runs])
        entry = {
            "case": name,
            "runs": runs,
            "cold": cold,
            "solve_median_s": float(np.median(solve)),
            "wall_median_s": float(np.median(wall)),
            "converged_fraction": float(np.mean([r["converged"] for r in runs])),
            "target_s": TARGET_S,
            "target_met": bool(np.median(wall) <= TARGET_S),
        }
        table.append(entry)
        note = f"{args.repeats} warm runs, {runs[0]['n_cloud_points']} cloud points"
        metrics += [
            Metric(f"{name}_solve_s", entry["solve_median_s"], "s", "lower", f"median solve, {note}"),
            Metric(
                f"{name}_wall_s", entry["wall_median_s"], "s", "lower", "median prepare (warm cache) + solve"
            ),
            Metric(f"{name}_iterations", float(np.median([r["iterations"] for r in runs])), "", None),
            Metric(f"{name}_converged", entry["converged_fraction"], "fraction", "higher"),
            Metric(f"{name}_outside_fraction", float(np.median([r["outside_fraction"] for r in runs])),
                   "fraction", "lower", "solve time outside the MPCC solves and the oracle"),
            Metric(f"{name}_loop_fraction", float(np.median([r["loop_fraction"] for r in runs])),
                   "fraction", "lower", "the loop's own code (the problem's functions excluded too)"),
        ]
        if cold is not None:
            metrics.append(
                Metric(
                    f"{name}_cold_wall_s",
                    cold["wall_s"],
                    "s",
                    "lower",
                    f"fresh cache: prepare {cold['prepare_s']:.2f} s + solve {cold['solve_s']:.2f} s",
                )
            )
        cold_text = "" if cold is None else f", cold {cold['wall_s']:.2f} s"
        print(
            f"{name}: solve median {entry['solve_median_s']:.2f} s "
            f"(min {solve.min():.2f}, max {solve.max():.2f}), warm wall {entry['wall_median_s']:.2f} s"
            f"{cold_text}, converged {entry['converged_fraction']:.0%}",
            flush=True,
        )
    metrics.append(Metric("peak_rss_mb", peak_rss_mb(), "MB", "lower"))

    header = (
        "case",
        "converged",
        "iters",
        "tries",
        "solve median (s)",
        "solve min-max (s)",
        "warm wall (s)",
        "cold wall (s)",
        "cold prepare (s)",
        f"<= {TARGET_S:g} s",
    )
    lines = []
    for e in table:
        solve = [r["solve_s"] for r in e["runs"]]
        cold = e["cold"]
        lines.append(
            (
                e["case"],
                f"{sum(r['converged'] for r in e['runs'])}/{len(e['runs'])}",
                f"{np.median([r['iterations'] for r in e['runs']]):g}",
                f"{np.median([r['attempts'] for r in e['runs']]):g}",
                f"{e['solve_median_s']:.2f}",
                f"{min(solve):.2f}-{max(solve):.2f}",
                f"{e['wall_median_s']:.2f}",
                "-" if cold is None else f"{cold['wall_s']:.2f}",
                "-" if cold is None else f"{cold['prepare_s']:.2f}",
                "yes" if e["target_met"] else "NO",
            )
        )
    widths = [max(len(x[i]) for x in [header, *lines]) for i in range(len(header))]
    print()
    for x in [header, tuple("-" * w for w in widths), *lines]:
        print("  ".join(c.ljust(w) for c, w in zip(x, widths)).rstrip())
    print()
    return finish("grasp", metrics, args, extra={"cases": table, "repeats": args.repeats})


if __name__ == "__main__":
    sys.exit(main())
