"""Grasp kernels benchmark: the per-call costs inside one gripper grasp solve (warm SDF cache).

At the gripper's close start beside the wine glass (0.8 mm link grids, 1 mm cloud), with
BLAS on one thread: RobotObjectDistance.distances for mixed (link, point) batches as the
MPCC's contact constraint asks for them (40 and 100 pairs over the 13 links, at a new q
and again at the same q), distances_only for a 2,000-point one-link batch, deepest_points
for all links, the LSO oracle per outer iteration (13 links x 2,000-point neighbourhoods,
with and without its deepest-point search), and one mid-solve MPCC (the 10th of the
wine-glass solve) solved by SNOPT, split into Python evaluator time and the rest (SNOPT
and Drake's wrapper). Times are CPU time of this process (process_time), the least of the
repeats: a shared machine inflates wall clock. Prints a table, writes
benchmarks/results/grasp_kernels.json, compares with benchmarks/baselines/grasp_kernels.json.

Run: .venv/bin/python benchmarks/grasp_kernels.py [--gate [PCT]] [--write-baseline]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core, before numpy
    os.environ.setdefault(_var, "1")

import dataclasses  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from _report import Metric, finish, make_parser, peak_rss_mb  # noqa: E402

import sipcc_drake.sipcc.solver as solver_module  # noqa: E402
from sipcc_drake.grasp.case import GraspCase, prepare_case  # noqa: E402
from sipcc_drake.grasp.oracles import LocalScoreOracle  # noqa: E402
from sipcc_drake.grasp.problem import GraspProblem  # noqa: E402
from sipcc_drake.grasp.settings import default_grasp_solver_settings  # noqa: E402
from sipcc_drake.grasp.solve import solve_grasp  # noqa: E402
from sipcc_drake.sipcc.mpcc import build_mpcc, solve_mpcc  # noqa: E402
from sipcc_drake.sipcc.mpcc.evaluators import ContactEvaluator  # noqa: E402
from sipcc_drake.sipcc.oracle import OracleQuery  # noqa: E402


def cpu_per_call(fn, calls: int, repeats: int = 3) -> float:
    """Least over repeats of the mean CPU seconds per call of fn(i), i = 0 .. calls - 1."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        for i in range(calls):
            fn(i)
        best = min(best, (time.process_time() - t0) / calls)
    return float(best)


def configurations(prepared, n: int, seed: int) -> list[np.ndarray]:
    """Configurations around the close start: fingers closing, base jittered by 1 cm."""
    rng = np.random.default_rng(seed)
    lower, upper = prepared.setup.scene.joint_limits()
    names = prepared.setup.scene.q_names()
    base = np.array([name.startswith("base_") for name in names])
    out = []
    for _ in range(n):
        q = prepared.q_start + np.where(base, 0.0, rng.uniform(0.0, 0.6, base.size))
        q[base] += np.where(
            [name in ("base_x", "base_y", "base_z") for name in np.array(names)[base]],
            rng.normal(scale=0.01, size=base.sum()), 0.0,
        )
        out.append(np.clip(q, lower, upper))
    return out


def mid_solve_mpcc(prepared, iteration: int):
    """The build_mpcc arguments of outer iteration `iteration` of the LSO solve."""
    captured = []
    original = solver_module.build_mpcc

    def capture(problem, x, Y, Z, tau, settings, **kw):
        captured.append((np.array(x), np.array(Y), np.array(Z), tau, settings, kw))
        return original(problem, x, Y, Z, tau, settings, **kw)

    settings = default_grasp_solver_settings()
    settings = dataclasses.replace(
        settings, termination=dataclasses.replace(settings.termination, max_outer_iterations=iteration)
    )
    solver_module.build_mpcc = capture
    try:
        solve_grasp(prepared.setup, prepared.q_start, oracle="LSO", settings=settings)
    finally:
        solver_module.build_mpcc = original
    return captured[-1]


def main() -> int:
    args = make_parser(__doc__).parse_args()
    prepared = prepare_case(GraspCase(robot="gripper", object="wineglass", start="close"))
    distance = prepared.setup.distance
    problem = GraspProblem(prepared.setup, prepared.q_start)
    qs = configurations(prepared, 40, seed=0)
    metrics: list[Metric] = []

    # ----- distances: the contact constraint's mixed batches -----------------------------
    index, _ = distance.deepest_points(qs[0])
    cloud = prepared.setup.cloud_W
    for pairs in (40, 100):
        per_link = -(-pairs // distance.num_links)
        points = np.concatenate([cloud.nearest(cloud.points[i], per_link) for i in index])[:pairs]
        links = np.repeat(np.arange(distance.num_links), per_link)[:pairs]
        new_q = cpu_per_call(lambda i: distance.distances(qs[i % len(qs)], links, points), 200)
        distance.distances(qs[0], links, points)
        same_q = cpu_per_call(lambda i: distance.distances(qs[0], links, points), 200)
        metrics.append(Metric(f"distances_grad_{pairs}_pairs_new_q", new_q * 1e3, "ms", "lower",
                              f"{pairs} pairs over 13 links, q changes every call (kinematics)"))
        metrics.append(Metric(f"distances_grad_{pairs}_pairs_same_q", same_q * 1e3, "ms", "lower",
                              "same q as the previous call (poses and Jacobians cached)"))
    neighbourhood = cloud.nearest(cloud.points[index[3]], 2000)
    one_link = np.full(neighbourhood.size, 3)
    dt = cpu_per_call(lambda i: distance.distances_only(qs[i % len(qs)], one_link, neighbourhood), 100)
    metrics.append(Metric("distances_only_2000_one_link", dt * 1e3, "ms", "lower"))

    # ----- deepest points, LSO -----------------------------------------------------------
    dt = cpu_per_call(lambda i: distance.deepest_points(qs[i % len(qs)]), len(qs))
    metrics.append(Metric("deepest_points_13_links", dt * 1e3, "ms", "lower", "around the close start"))
    oracle = LocalScoreOracle(prepared.setup.settings.oracle)
    rng = np.random.default_rng(1)
    queries = [
        OracleQuery(x=q, Y=np.zeros((0, 2)), Z=np.zeros((0, problem.force_dim)),
                    balance_residual=rng.normal(size=6) * [3, 3, 3, 0.1, 0.1, 0.1])
        for q in qs
    ]
    oracle.propose(problem, queries[0])  # per-problem precomputation
    dt = cpu_per_call(lambda i: oracle.propose(problem, queries[i % len(queries)]), len(queries))
    metrics.append(Metric("lso_propose_per_iteration", dt * 1e3, "ms", "lower",
                          "13 links x 2,000 points, incl. deepest_points"))
    mvo = [problem.split(problem.deepest_points(q.x)[0]) for q in queries]

    def best_points(i: int) -> None:
        query = queries[i % len(queries)]
        for link, point in zip(*mvo[i % len(queries)]):
            oracle._best_point(problem, query, int(link), int(point), 0.0)

    dt = cpu_per_call(best_points, len(queries))
    metrics.append(Metric("lso_best_points_per_iteration", dt * 1e3, "ms", "lower",
                          "13 links x 2,000 points, given the deepest points"))

    # ----- one mid-solve MPCC -----------------------------------------------------------
    x, Y, Z, tau, settings, kw = mid_solve_mpcc(prepared, 10)  # settings: MpccSettings
    evaluator_time = [0.0]
    original_call = ContactEvaluator.__call__

    def timed_call(self, v):
        t0 = time.process_time()
        try:
            return original_call(self, v)
        finally:
            evaluator_time[0] += time.process_time() - t0

    runs = []
    ContactEvaluator.__call__ = timed_call
    try:
        for _ in range(5):
            program = build_mpcc(problem, x, Y, Z, tau, settings, **kw)
            evaluator_time[0] = 0.0
            t0 = time.process_time()
            step = solve_mpcc(program, settings)
            runs.append((time.process_time() - t0, evaluator_time[0], step))
    finally:
        ContactEvaluator.__call__ = original_call
    total, in_evaluator, step = min(runs, key=lambda r: r[0])
    note = (f"N={len(Y)} index points, {program.prog.num_vars()} variables, {step.evaluator_calls} "
            f"evaluator calls, {step.status}")
    metrics.append(Metric("mpcc_solve_total", total * 1e3, "ms", "lower", note))
    metrics.append(Metric("mpcc_solve_python_evaluator", in_evaluator * 1e3, "ms", "lower",
                          "contact evaluator incl. distances"))
    metrics.append(Metric("mpcc_solve_snopt_and_wrapper", (total - in_evaluator) * 1e3, "ms", "lower",
                          "SNOPT, Drake's wrapper, self-collision constraint"))
    metrics.append(Metric("peak_rss", peak_rss_mb(), "MB", None))
    return finish("grasp_kernels", metrics, args)


if __name__ == "__main__":
    sys.exit(main())
