"""Why line searches fail: the merit terms of every outer iteration's full MPCC step, for one grasp.

Diagnostic, not a speed figure. For each outer iteration it records the merit phi = f + mu ||v||_1
split by family (f, penetration at index points, complementarity |g z|, balance, extra, max-violation
over the whole cloud) at the start and at the full step, the full step's deepest penetration, the
distance of each penetrating link's deepest point from the nearest index point of that link, and the
balance the full step would keep after the force-support cleaning (forces only within 1 mm).
Prints per iteration the term that grew most at the full step, and counts rejected steps by it.

    PYTHONPATH=. python benchmarks/grasp_stall.py --object bowl --start far --seed 0
"""

from __future__ import annotations

import sys
from collections import Counter

import numpy as np
from _report import Metric, finish, make_parser

import sipcc_drake.sipcc.solver as solver_module
from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.grasp.solve import solve_grasp
from sipcc_drake.sipcc.evaluation import evaluate_point

TERMS = ("f", "pen", "comp", "bal", "extra", "maxv")


def _terms(problem, ev, weights, mu) -> dict[str, float]:
    parts = {
        "f": ev.f,
        "pen": mu * weights.constraint * float(np.abs(np.minimum(ev.g, 0.0)).sum()),
        "comp": mu * weights.complementarity * float(np.abs(ev.g * ev.normal_forces(problem)).sum()),
        "bal": mu * weights.balance * float(np.abs(ev.s).sum()),
        "extra": mu * weights.extra * float(np.abs(ev.extra).sum()),
        "maxv": mu * weights.max_violation * float(np.abs(np.minimum(ev.g_star, 0.0).sum())),
    }
    parts["phi"] = sum(parts.values())
    return parts


def main() -> int:
    parser = make_parser(__doc__)
    parser.add_argument("--object", default="bowl")
    parser.add_argument("--start", default="far")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--support", type=float, default=1e-3, help="force support distance, m (1e-3)")
    args = parser.parse_args()
    log: list[dict] = []
    original = solver_module.line_search

    def traced(problem, extra, ls, start, x_d, Z_d, mu_prev, **kwargs):
        search = original(problem, extra, ls, start, x_d, Z_d, mu_prev, **kwargs)
        full = evaluate_point(problem, x_d, start.Y, np.maximum(Z_d, 0.0), extra)
        Z_clean = full.Z.copy()
        Z_clean[full.g > args.support] = 0.0
        apart = []
        for link in np.flatnonzero(full.g_star < 0):
            d = problem.index_distance(full.Y_star[link : link + 1], start.Y)
            apart.append(float(d.min()) if d.size else float("inf"))
        log.append({
            "start": _terms(problem, start, ls.weights, search.mu),
            "full": _terms(problem, full, ls.weights, search.mu),
            "alpha": search.alpha, "accepted": search.accepted,
            "step": float(np.linalg.norm(x_d - start.x)),
            "full_depth": float(min(0.0, full.g_star.min())) if full.g_star.size else 0.0,
            "deepest_from_index_m": apart,
            "full_balance_supported": float(np.linalg.norm(problem.aggregate(x_d, start.Y, Z_clean)[0])),
        })
        return search

    solver_module.line_search = traced
    try:
        case = prepare_case(GraspCase(object=args.object, start=args.start, seed=args.seed))
        result = solve_grasp(case.setup, case.q_start, settings=case.solver_settings())
    finally:
        solver_module.line_search = original
    print(f"{args.object} {args.start} seed {args.seed}: {result.status} "
          f"after {result.sipcc.iterations} iterations")
    print(f"{'k':>3s} {'alpha':>6s} {'|dx|':>6s} {'phi0':>8s} {'phi(1)':>8s} {'grew most':>9s} "
          f"{'depth mm':>8s} {'from idx mm':>11s} {'bal(1) cleaned':>14s}")
    grew = Counter()
    for k, row in enumerate(log):
        d = {t: row["full"][t] - row["start"][t] for t in TERMS}
        worst = max(d, key=d.get)
        if not row["accepted"]:
            grew[worst] += 1
        near = min(row["deepest_from_index_m"]) * 1e3 if row["deepest_from_index_m"] else float("nan")
        print(f"{k:3d} {row['alpha']:6.3f} {row['step']:6.3f} {row['start']['phi']:8.3g} "
              f"{row['full']['phi']:8.3g} {worst:>9s} {row['full_depth'] * 1e3:8.2f} {near:11.2f} "
              f"{row['full_balance_supported']:14.3g}")
    rejected = sum(not r["accepted"] for r in log)
    print(f"rejected line searches: {rejected} of {len(log)}; term that grew most at their full step: "
          + ", ".join(f"{t} {n}" for t, n in grew.most_common()))
    metrics = [
        Metric("outer_iterations", float(len(log)), "count", "lower"),
        Metric("rejected_line_searches", float(rejected), "count", "lower"),
        Metric("rejected_by_max_violation", float(grew.get("maxv", 0)), "count", None),
    ]
    return finish(f"grasp_stall_{args.object}_{args.start}_{args.seed}", metrics, args, extra={"log": log})


if __name__ == "__main__":
    sys.exit(main())
