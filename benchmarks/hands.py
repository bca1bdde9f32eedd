"""Real-hands benchmark: the five hands of example-robot-data, each from the package's own URDF.

For each hand (models/hands/<hand>.json with the URDF where the pip package example-robot-data
installed it, unmodified) x object (sphere, wineglass, box) x start (close, far) x seed: prepare
the case (the cache warm), solve with the CLI's defaults (restarts, auto candidates after a
stall) but without the CLI's hold check (the success test only; sipcc-hold or sipcc-grasp's
default judge the physics), write the result JSON, and check it with tests/grasp_checker.py.
Per hand, the cold preparation (an empty cache: URDF intake, meshes, link SDFs, object cloud)
of the sphere case is timed first. --inferred also runs Allegro and the Panda hand without a
description (inferred, as sipcc-grasp does without --hand; start auto).

Reported per run: converged (the solver's success test), the checker's verdict, attempts,
outer iterations (all attempts), warm solve wall time (all attempts); per hand: cold
preparation. Geometry at --cloud-res / --sdf-res (default 2 mm, coarser than the paper's 1 mm /
0.8 mm so that the matrix runs in minutes on a shared 2-core machine). Solve times are gated
loosely (shared machine); verdicts are informational.

Prints a table, writes benchmarks/results/hands.json and the result JSONs under
benchmarks/results/hands/, compares with benchmarks/baselines/hands.json.

Run: .venv/bin/python benchmarks/hands.py [--only HAND ...] [--objects ...] [--starts ...]
     [--seeds 0 1 2] [--inferred | --inferred-only] [--time-limit S] [--gate [PCT]] [--write-baseline]
At the paper's resolution (the CLI's defaults): --cloud-res 1e-3 --sdf-res 8e-4 --results-dir
benchmarks/results/paper_res (its seed-0 run is committed as benchmarks/baselines/hands_paper_res.json,
for the record; --gate compares with benchmarks/baselines/hands.json, the 2 mm run). --starts auto
runs the CLI's default start.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core, before numpy
    os.environ.setdefault(_var, "1")

import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
# before _report (it imports sipcc_drake): this checkout's package, not an installed one elsewhere
sys.path[:0] = [str(REPO), str(REPO / "tests")]

from _report import Metric, finish, make_parser  # noqa: E402
from example_robots import HANDS, SHARE, hand_urdf  # noqa: E402
from grasp_checker import check_grasp_result  # noqa: E402

from sipcc_drake.atomic import write_text_atomic  # noqa: E402
from sipcc_drake.errors import SipccError  # noqa: E402
from sipcc_drake.grasp.case import GraspCase, prepare_case  # noqa: E402
from sipcc_drake.grasp.restarts import RestartSettings, solve_grasp_with_restarts  # noqa: E402

OBJECTS = ("sphere", "wineglass", "box")
STARTS = ("close", "far")
INFERRED = ("allegro", "panda_hand")


def hand_file(hand: str) -> Path:
    return REPO / "models" / "hands" / f"{hand}.json"


def run_one(case: GraspCase, cache_dir: Path, time_limit: float | None, out_path: Path) -> dict:
    """Prepare (warm cache) and solve one case with the CLI's defaults; check the result."""
    start = time.perf_counter()
    try:
        inputs = prepare_case(case, cache_dir=cache_dir)
    except SipccError as e:
        return {"error": f"{type(e).__name__}: {e}"}
    prepare_s = time.perf_counter() - start
    restart = RestartSettings(seed=case.seed)
    result = solve_grasp_with_restarts(
        inputs.setup, inputs.q_start, restart=restart, settings=inputs.solver_settings(time_limit=time_limit),
        next_start=inputs.next_start if inputs.candidates else None,
    )
    data = result.to_json()
    data["settings"]["case"] = inputs.describe()
    write_text_atomic(out_path, json.dumps(data) + "\n")
    report = check_grasp_result(out_path)
    attempts = data.get("attempts") or [{}]
    return {
        "converged": bool(result.converged),
        "checker_passed": bool(report.passed),
        "checker_failures": list(report.failures),
        "attempts": len(attempts),
        "iterations": int(data.get("total_iterations", data["iterations"])),
        "solve_s": float(data.get("total_time_s", data["time_s"])),
        "prepare_warm_s": prepare_s,
        "status": data["status"],
        "contacts_by_link": sorted({c["link"] for c in data["contacts"]}),
        "result": str(out_path.relative_to(REPO)) if out_path.is_relative_to(REPO) else str(out_path),
    }


def cold_prepare(hand: str, args) -> float:
    """s: prepare_case of the sphere, close start, with an empty cache."""
    with tempfile.TemporaryDirectory(prefix="hands_cold_") as tmp:
        case = GraspCase(robot=str(hand_urdf(hand)), object="sphere", start="close",
                         cloud_res=args.cloud_res, sdf_res=args.sdf_res, hand=str(hand_file(hand)))
        start = time.perf_counter()
        prepare_case(case, cache_dir=tmp)
        return time.perf_counter() - start


def benchmark(args) -> int:
    if SHARE is None:
        raise SystemExit("the pip package example-robot-data is not installed "
                         "(pip install example-robot-data)")
    out_dir = args.results_dir / "hands"
    out_dir.mkdir(parents=True, exist_ok=True)
    cache_dir = Path(tempfile.mkdtemp(prefix="hands_warm_"))
    runs, metrics, cold = [], [], {}
    plan = [] if args.inferred_only else [
        (hand, obj, start, seed, True) for hand in (args.only or sorted(HANDS))
        for obj in args.objects for start in args.starts for seed in args.seeds]
    if args.inferred or args.inferred_only:
        plan += [(hand, obj, "auto", seed, False) for hand in INFERRED if not args.only or hand in args.only
                 for obj in args.objects for seed in args.seeds]
    for hand, obj, start, seed, described in plan:
        if described and hand not in cold:
            cold[hand] = cold_prepare(hand, args)
            print(f"{hand}: cold preparation {cold[hand]:.1f} s", flush=True)
            metrics.append(Metric(f"{hand}_cold_prepare_s", cold[hand], "s", "lower",
                                  f"empty cache, sphere, {args.sdf_res:g} m SDFs"))
        label = f"{hand}{'' if described else '_inferred'}_{obj}_{start}_s{seed}"
        case = GraspCase(robot=str(hand_urdf(hand)), object=obj, start=start, seed=seed,
                         cloud_res=args.cloud_res, sdf_res=args.sdf_res,
                         hand=str(hand_file(hand)) if described else None)
        run = run_one(case, cache_dir, args.time_limit, out_dir / f"{label}.json")
        run.update(hand=hand, object=obj, start=start, seed=seed, described=described, label=label)
        runs.append(run)
        print(line(run), flush=True)
        if "error" not in run:
            metrics += [
                Metric(f"{label}_converged", float(run["converged"]), "bool", None),
                Metric(f"{label}_checker_passed", float(run["checker_passed"]), "bool", None),
                Metric(f"{label}_solve_s", run["solve_s"], "s", "lower", "warm, all attempts"),
                Metric(f"{label}_iterations", float(run["iterations"]), "iterations", None),
            ]
    print()
    print(header())
    for run in runs:
        print(line(run))
    print()
    print_summary(runs, cold)
    print()
    extra = {"runs": runs, "cold_prepare_s": cold,
             "settings": {"cloud_res": args.cloud_res, "sdf_res": args.sdf_res, "time_limit": args.time_limit,
                          "seeds": list(args.seeds)}}
    return finish("hands", metrics, args, extra=extra)


def header() -> str:
    return (f"{'hand':14s} {'desc':5s} {'object':10s} {'start':6s} {'seed':>4s} {'conv':>5s} {'check':>6s} "
            f"{'att':>4s} {'iters':>5s} {'solve s':>8s}")


def line(run: dict) -> str:
    desc = "file" if run["described"] else "infer"
    head = f"{run['hand']:14s} {desc:5s} {run['object']:10s} {run['start']:6s} {run['seed']:4d}"
    if "error" in run:
        return f"{head} error: {run['error']}"
    converged = "yes" if run["converged"] else "no"
    verdict = "pass" if run["checker_passed"] else "FAIL"
    return (f"{head} {converged:>5s} {verdict:>6s} "
            f"{run['attempts']:4d} {run['iterations']:5d} {run['solve_s']:8.1f}")


def _median(values: list) -> float:
    return float(statistics.median(values)) if values else float("nan")


def print_summary(runs: list[dict], cold: dict) -> None:
    """Per hand: cold preparation, held (converged and checker passed) and converged over all its
    runs (every object, start and seed), medians of warm solve time, iterations and attempts;
    then per hand x object x start: held over the seeds."""
    print(f"{'hand':24s} {'cold prep s':>11s} {'held/runs':>9s} {'conv/runs':>9s} {'median solve s':>14s} "
          f"{'median iters':>12s} {'median att':>10s}")
    keys = sorted({(r["hand"], r["described"]) for r in runs})
    for hand, described in keys:
        mine = [r for r in runs if r["hand"] == hand and r["described"] == described and "error" not in r]
        held = sum(r["converged"] and r["checker_passed"] for r in mine)
        converged = sum(r["converged"] for r in mine)
        total = sum(1 for r in runs if r["hand"] == hand and r["described"] == described)
        name = hand if described else f"{hand} (inferred)"
        cold_s = f"{cold[hand]:.1f}" if described and hand in cold else "-"
        medians = [_median([r[key] for r in mine]) for key in ("solve_s", "iterations", "attempts")]
        print(f"{name:24s} {cold_s:>11s} {held:>4d}/{total:<4d} {converged:>4d}/{total:<4d} "
              f"{medians[0]:14.1f} {medians[1]:12.1f} {medians[2]:10.1f}")
    print()
    print(f"{'hand':24s} {'object':10s} {'start':6s} {'held/seeds':>10s}  "
          "per seed: verdict attempts/iterations/solve s")
    for hand, described in keys:
        for obj in sorted({r["object"] for r in runs}):
            for start in sorted({r["start"] for r in runs}):
                cell = sorted((r for r in runs if r["hand"] == hand and r["described"] == described
                               and r["object"] == obj and r["start"] == start), key=lambda r: r["seed"])
                if not cell:
                    continue
                held = sum(r.get("converged", False) and r.get("checker_passed", False) for r in cell)
                name = hand if described else f"{hand} (inferred)"
                print(f"{name:24s} {obj:10s} {start:6s} {held:>4d}/{len(cell):<5d}  "
                      + "  ".join(f"s{r['seed']}: {_verdict(r)}" for r in cell))


def _verdict(run: dict) -> str:
    """held / conv (checker fails) / not, then attempts/iterations/solve seconds; or error."""
    if "error" in run:
        return "error"
    verdict = "held" if run["converged"] and run["checker_passed"] else "conv" if run["converged"] else "not"
    return f"{verdict} {run['attempts']}/{run['iterations']}/{run['solve_s']:.0f}"


def main() -> int:
    parser = make_parser(__doc__)
    parser.add_argument("--only", nargs="+", choices=sorted(HANDS), help="these hands only")
    parser.add_argument("--objects", nargs="+", default=list(OBJECTS), help="objects (default: %(default)s)")
    parser.add_argument("--starts", nargs="+", default=list(STARTS), help="starts (default: %(default)s)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0], help="seeds (default: 0)")
    parser.add_argument("--inferred", action="store_true",
                        help="also Allegro and the Panda hand without --hand (inferred description)")
    parser.add_argument("--inferred-only", action="store_true",
                        help="only Allegro and the Panda hand without --hand (no described runs)")
    parser.add_argument("--cloud-res", type=float, default=2e-3,
                        help="object cloud spacing, m (default 2e-3)")
    parser.add_argument("--sdf-res", type=float, default=2e-3, help="link SDF voxel, m (default 2e-3)")
    parser.add_argument("--time-limit", type=float, default=120.0,
                        help="wall-clock limit per solve (all attempts), s (default 120)")
    return benchmark(parser.parse_args())


if __name__ == "__main__":
    sys.exit(main())
