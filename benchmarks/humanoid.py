"""Humanoid benchmark: the two humanoid rows of paper Table I, solve time per phase, SDF cache warm.

For each humanoid case of apps/table1_cases.json (group "humanoid"), in this one process with
BLAS on one thread: one untimed preparation fills the default geometry cache, then --repeats
runs each time prepare_case (warm cache) and solve_grasp. Reported per case: the medians of
the solve time (the solver's wall clock, the paper's figure), of its CPU time (this process;
the machine may be shared) and of each phase of result.sipcc.timings (oracle, MPCC build,
MPCC solve, line search, exchange, other), plus the Table I columns of the last run and the
independent checker's verdict on it (tests/grasp_checker.py). Target (issue 6): each case
<= 15 s warm (the paper: 199 and 246 s).

Prints a table, writes benchmarks/results/humanoid.json, compares with
benchmarks/baselines/humanoid.json.

Run: .venv/bin/python benchmarks/humanoid.py [--repeats N] [--only NAME] [--cloud-res M --sdf-res M]
     [--gate [PCT]] [--write-baseline]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core, before numpy
    os.environ.setdefault(_var, "1")

import logging  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _report import Metric, finish, make_parser, peak_rss_mb  # noqa: E402

from apps.table1 import load_cases  # noqa: E402
from sipcc_drake.grasp.case import GraspCase, prepare_case  # noqa: E402
from sipcc_drake.grasp.solve import solve_grasp  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from grasp_checker import check_grasp_result  # noqa: E402

TARGET_S = 15.0
PHASES = ("oracle", "mpcc_build", "mpcc_solve", "line_search", "exchange", "other")


def humanoid_cases(only: list[str] | None) -> list[dict]:
    rows = [r for r in load_cases() if r["robot"] == "humanoid"]
    if only:
        rows = [r for r in rows if any(o in r["name"] for o in only)]
    return rows


def _case(row: dict, cloud_res: float | None, sdf_res: float | None) -> GraspCase:
    return GraspCase(robot=row["robot"], object=row["object"], start=str(row["start"]),
                     cloud_res=cloud_res, sdf_res=sdf_res)


def one_run(row: dict, cloud_res: float | None, sdf_res: float | None) -> tuple[dict, dict]:
    """prepare_case + solve_grasp of one row (default cache): its figures, and the result JSON."""
    t0 = time.perf_counter()
    inputs = prepare_case(_case(row, cloud_res, sdf_res))
    t1 = time.perf_counter()
    cpu0 = time.process_time()
    result = solve_grasp(inputs.setup, inputs.q_start, oracle=row["oracle"],
                         settings=inputs.solver_settings())
    cpu = time.process_time() - cpu0
    t2 = time.perf_counter()
    data = result.to_json()
    timings = result.sipcc.timings
    return {
        "prepare_s": t1 - t0,
        "solve_s": float(result.sipcc.total_time_s),
        "solve_cpu_s": cpu,
        "wall_s": t2 - t0,
        "phases_s": {p: float(getattr(timings, p)) for p in PHASES},
        "iterations": int(result.sipcc.iterations),
        "converged": bool(result.converged),
        "status": result.status,
        "complementarity_gap": float(result.metrics.complementarity_gap),
        "balance_residual": float(result.metrics.balance_residual),
        "penetration_m": float(result.metrics.penetration_m),
        "n_contacts": len(result.contacts),
        "avg_index_points": float(data["avg_index_points"]),
        "avg_active_index_points": float(data["avg_active_index_points"]),
        "n_cloud_points": int(data["n_cloud_points"]),
    }, data


def main() -> int:
    parser = make_parser(__doc__)
    parser.add_argument("--repeats", type=int, default=3, help="warm runs per case (median reported)")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="cases whose name contains NAME")
    parser.add_argument("--cloud-res", type=float, help="cloud spacing, m (default: the humanoid sidecar's)")
    parser.add_argument("--sdf-res", type=float, help="SDF voxel size, m (default: the humanoid sidecar's)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    rows = humanoid_cases(args.only)
    if not rows or args.repeats < 1:
        print("no humanoid case selected (or --repeats < 1)", file=sys.stderr)
        return 2

    metrics: list[Metric] = []
    table: list[dict] = []
    for row in rows:
        name = row["name"]
        prepare_case(_case(row, args.cloud_res, args.sdf_res))  # fills the cache: untimed
        runs, data = [], None
        for _ in range(args.repeats):
            figures, data = one_run(row, args.cloud_res, args.sdf_res)
            runs.append(figures)
        report = check_grasp_result(data)
        solve = np.array([r["solve_s"] for r in runs])
        phases = {p: float(np.median([r["phases_s"][p] for r in runs])) for p in PHASES}
        entry = {
            "case": name,
            "runs": runs,
            "solve_median_s": float(np.median(solve)),
            "solve_cpu_median_s": float(np.median([r["solve_cpu_s"] for r in runs])),
            "prepare_median_s": float(np.median([r["prepare_s"] for r in runs])),
            "phases_median_s": phases,
            "converged_fraction": float(np.mean([r["converged"] for r in runs])),
            "checker_passed": bool(report.passed),
            "checker": {"penetration_m": report.penetration_m,
                        "complementarity_gap": report.complementarity_gap,
                        "balance_residual": report.balance_residual,
                        "max_self_penetration_m": report.max_self_penetration_m,
                        "self_pairs_checked": len(report.self_penetration_m),
                        "n_force_contacts": report.n_force_contacts, "failures": report.failures},
            "target_s": TARGET_S,
            "target_met": bool(np.median(solve) <= TARGET_S),
        }
        table.append(entry)
        note = f"{args.repeats} warm runs, {runs[0]['n_cloud_points']} cloud points"
        metrics += [
            Metric(f"{name}_solve_s", entry["solve_median_s"], "s", "lower", f"median solve, {note}"),
            Metric(f"{name}_solve_cpu_s", entry["solve_cpu_median_s"], "s", "lower",
                   "median CPU time of the solve"),
            *(Metric(f"{name}_{p}_s", v, "s", None, "median phase time") for p, v in phases.items()),
            Metric(f"{name}_iterations", float(np.median([r["iterations"] for r in runs])), "", None),
            Metric(f"{name}_converged", entry["converged_fraction"], "fraction", "higher"),
            Metric(f"{name}_checker_passed", float(report.passed), "bool", "higher", "last run"),
        ]
        print(f"{name}: solve median {entry['solve_median_s']:.2f} s "
              f"(min {solve.min():.2f}, max {solve.max():.2f}; "
              f"CPU {entry['solve_cpu_median_s']:.2f} s), converged {entry['converged_fraction']:.0%}, "
              f"checker {'passed' if report.passed else 'FAILED'}", flush=True)
    metrics.append(Metric("peak_rss_mb", peak_rss_mb(), "MB", "lower"))

    header = ("case", "conv", "iters", "solve (s)", "cpu (s)", *PHASES, "gap", "bal", "pen (m)", "#c",
              "avg idx", "avg act", "checker", f"<= {TARGET_S:g} s")
    lines = []
    for e in table:
        last = e["runs"][-1]
        lines.append((
            e["case"], f"{sum(r['converged'] for r in e['runs'])}/{len(e['runs'])}",
            f"{np.median([r['iterations'] for r in e['runs']]):g}", f"{e['solve_median_s']:.2f}",
            f"{e['solve_cpu_median_s']:.2f}", *(f"{e['phases_median_s'][p]:.2f}" for p in PHASES),
            f"{last['complementarity_gap']:.1e}", f"{last['balance_residual']:.1e}",
            f"{last['penetration_m']:.1e}", str(last["n_contacts"]), f"{last['avg_index_points']:.1f}",
            f"{last['avg_active_index_points']:.1f}",
            "pass" if e["checker_passed"] else "FAIL", "yes" if e["target_met"] else "NO",
        ))
    widths = [max(len(x[i]) for x in [header, *lines]) for i in range(len(header))]
    print()
    for x in [header, tuple("-" * w for w in widths), *lines]:
        print("  ".join(c.ljust(w) for c, w in zip(x, widths)).rstrip())
    print()
    extra = {"cases": table, "repeats": args.repeats, "cloud_res": args.cloud_res, "sdf_res": args.sdf_res}
    return finish("humanoid", metrics, args, extra=extra)


if __name__ == "__main__":
    sys.exit(main())
