"""Benchmark of the SIPCC solver core on the reference problems of tests/sipcc/problems.py.

For each case: outer iterations, wall-clock time (median of --repeats runs), final metrics and two
shares of the total: "outside" (time outside the MPCC solves and the oracle, the problem's own
evaluations in the line search included) and "loop" (the loop's own code: outside the MPCC solves,
the oracle and the problem's functions), each also in ms per outer iteration. Prints a table and
writes benchmarks/results/sipcc_core.json; with --gate, exits 1 when a case no longer converges,
needs more iterations, or got more than --slack times slower than benchmarks/baselines/sipcc_core.json
(--write-baseline stores the current figures as that baseline).

Run: .venv/bin/python benchmarks/sipcc_core.py [--repeats 5] [--gate]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import statistics
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "sipcc"))

from problems import ChebyshevProblem, DiskInBowlProblem, DiskInCradleProblem  # noqa: E402

from sipcc_drake.atomic import write_text_atomic  # noqa: E402
from sipcc_drake.sipcc import (  # noqa: E402
    DeepestPointOracle,
    ExchangeSettings,
    MpccSettings,
    SipccSettings,
    TerminationSettings,
    solve_sipcc,
)

RESULTS = ROOT / "benchmarks" / "results" / "sipcc_core.json"
BASELINE = ROOT / "benchmarks" / "baselines" / "sipcc_core.json"


def _cases():
    cheb = SipccSettings(termination=TerminationSettings(step_tolerance=1e-7))
    bowl = DiskInBowlProblem()
    cradle = DiskInCradleProblem()
    return {
        "chebyshev_deg3_snopt": (ChebyshevProblem(3), np.zeros(4), cheb),
        "chebyshev_deg3_ipopt": (
            ChebyshevProblem(3), np.zeros(4), dataclasses.replace(cheb, mpcc=MpccSettings(solver="ipopt"))
        ),
        "chebyshev_deg4_snopt": (ChebyshevProblem(4), np.zeros(5), cheb),
        "chebyshev_infeasible": (
            ChebyshevProblem(3, t_max=0.1), np.zeros(4),
            dataclasses.replace(
                cheb,
                termination=dataclasses.replace(
                    cheb.termination, max_outer_iterations=30, max_consecutive_infeasible=5
                ),
            ),
        ),
        "cradle_close": (cradle, np.array([0.0, -0.12]), SipccSettings()),
        "cradle_penetrating": (cradle, cradle.optimal_apex() + np.array([0.0, 0.02]), SipccSettings()),
        "bowl_close": (bowl, bowl.centre_at_angle(0.3, 0.005), SipccSettings()),
        "bowl_penetrating": (bowl, bowl.optimal_centre() + np.array([0.002, -0.01]), SipccSettings()),
        "bowl_slide": (
            bowl, bowl.centre_at_angle(1.0, 0.005),
            SipccSettings(exchange=ExchangeSettings(force_threshold=0.05, distance_threshold=2e-3)),
        ),
        "bowl_slide_ipopt": (
            bowl, bowl.centre_at_angle(1.0, 0.005),
            SipccSettings(
                exchange=ExchangeSettings(force_threshold=0.05, distance_threshold=2e-3),
                mpcc=MpccSettings(solver="ipopt", trust_region=0.01),
            ),
        ),
    }


def run(repeats: int) -> dict:
    rows = {}
    for name, (problem, x0, settings) in _cases().items():
        solve_sipcc(problem, x0, DeepestPointOracle(), settings)  # warm-up (imports, first-call costs)
        results = [solve_sipcc(problem, x0, DeepestPointOracle(), settings) for _ in range(repeats)]
        times = [r.total_time_s for r in results]
        r = results[int(np.argsort(times)[len(times) // 2])]
        rows[name] = {
            "status": r.status.value,
            "iterations": r.iterations,
            "time_s": statistics.median(times),
            "mpcc_time_s": r.timings.mpcc_solve,
            "oracle_time_s": r.timings.oracle,
            "overhead_fraction": r.overhead_fraction,
            "overhead_ms_per_iteration": 1e3 * r.overhead_fraction * r.total_time_s / max(r.iterations, 1),
            "loop_fraction": r.loop_fraction,
            "loop_ms_per_iteration": 1e3 * r.loop_fraction * r.total_time_s / max(r.iterations, 1),
            "problem_evaluation_s": r.timings.problem_evaluation,
            "timings": dataclasses.asdict(r.timings),
            "metrics": dataclasses.asdict(r.metrics),
            "avg_index_points": r.avg_index_points,
            "avg_index_after_exchange": r.avg_index_after_exchange,
        }
    return rows


def _table(rows: dict) -> str:
    head = f"{'case':24s} {'status':14s} {'iter':>4s} {'time s':>8s} {'mpcc s':>8s} {'outside':>7s} " \
           f"{'ms/it':>6s} {'loop':>6s} {'ms/it':>6s} {'pen m':>8s} {'gap':>8s} {'bal':>8s} {'f':>9s}"
    lines = [head, "-" * len(head)]
    for name, row in rows.items():
        m = row["metrics"]
        lines.append(
            f"{name:24s} {row['status']:14s} {row['iterations']:4d} {row['time_s']:8.4f} "
            f"{row['mpcc_time_s']:8.4f} "
            f"{row['overhead_fraction']:7.1%} {row['overhead_ms_per_iteration']:6.2f} "
            f"{row['loop_fraction']:6.1%} {row['loop_ms_per_iteration']:6.2f} "
            f"{m['penetration']:8.1e} {m['complementarity_gap']:8.1e} "
            f"{m['balance_residual']:8.1e} {m['objective']:9.4g}"
        )
    return "\n".join(lines)


def _gate(rows: dict, slack: float) -> list[str]:
    if not BASELINE.exists():
        return [f"no baseline at {BASELINE} (run with --write-baseline)"]
    base = json.loads(BASELINE.read_text())["cases"]
    problems = []
    for name, row in rows.items():
        if name not in base:
            continue
        b = base[name]
        if b["status"] == "converged" and row["status"] != "converged":
            problems.append(f"{name}: status {row['status']} (baseline converged)")
        if row["iterations"] > b["iterations"]:
            problems.append(f"{name}: {row['iterations']} iterations (baseline {b['iterations']})")
        if row["time_s"] > slack * b["time_s"]:
            problems.append(f"{name}: {row['time_s']:.4f} s > {slack} x baseline {b['time_s']:.4f} s")
    return problems


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=5, help="runs per case; the median time is reported")
    parser.add_argument("--gate", action="store_true", help="compare with the baseline; exit 1 when worse")
    parser.add_argument("--slack", type=float, default=2.0, help="allowed time factor over the baseline")
    parser.add_argument("--write-baseline", action="store_true", help="store these figures as the baseline")
    args = parser.parse_args()
    rows = run(args.repeats)
    print(_table(rows))
    payload = {"machine": platform.platform(), "python": platform.python_version(), "repeats": args.repeats,
               "cases": rows}
    write_text_atomic(RESULTS, json.dumps(payload, indent=2))
    print(f"wrote {RESULTS}")
    if args.write_baseline:
        write_text_atomic(BASELINE, json.dumps(payload, indent=2))
        print(f"wrote {BASELINE}")
    if args.gate:
        problems = _gate(rows, args.slack)
        for p in problems:
            print("WORSE:", p)
        return 1 if problems else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
