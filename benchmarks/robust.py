"""Robust-grasp benchmark: plain vs robust (--robust SCALE) solve times, then the push test.

For each case (the gripper on the sphere, the wine glass and the bowl, and the humanoid on the big
sphere unless --no-humanoid), from the close start: the plain solve, then the robust solve as
--robust does it by default ("robust": the plain grasp first, then the robust grasp from it,
grasp.robust.solve_from_plain, with the case's other starts for a plain grasp that cannot hold
the pushes, grasp.robust_starts; "robust_over_plain" is its returned stage's time,
"robust_warm_over_plain" every robust stage's, the target's measure, and "robust_total" adds the
plain stages) and, with --cold, the robust solve from the start with a plain
grasp's force weight (the first way, RobustSolveSettings(from_plain=False,
force_weight_factor=1)). The result of each solve that converged goes through the hold check
with the six pushes of the robust SCALE (sipcc-hold
--engine ENGINES --push --push-scale SCALE; the robust result presses with its hold_contacts, the
squeeze of grasp/squeeze.py, its joints held with HoldSettings.squeeze_joint_stiffness; the plain
result with the stiff position hold), unless --no-hold. Reported per case and solve: status, outer
iterations, seconds, and per engine settle (1/0) and pushes passed (of 6). Targets (issue 17):
robust converges and passes >= 5 of 6 pushes in Drake and MuJoCo; the robust solve warm-started
from the plain result takes <= 5x the plain time.

Prints a table, writes benchmarks/results/robust.json, compares with benchmarks/baselines/robust.json.

Run: .venv/bin/python benchmarks/robust.py [--only NAME ...] [--scale 0.5] [--cold] [--no-humanoid]
     [--cloud-res M --sdf-res M] [--max-iters N] [--engine both|drake|mujoco] [--no-hold]
     [--friction-margin M] [--margin-ramp M ...] [--other-plain-starts N]
     [--gate [PCT]] [--write-baseline]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core, before numpy
    os.environ.setdefault(_var, "1")

import dataclasses  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

from _report import Metric, finish, make_parser  # noqa: E402

from sipcc_drake.errors import SipccError  # noqa: E402
from sipcc_drake.grasp.case import GraspCase, prepare_case  # noqa: E402
from sipcc_drake.grasp.robust_starts import other_starts_of  # noqa: E402
from sipcc_drake.grasp.scenarios import DEFAULT_SCALE, RobustSettings, RobustSolveSettings  # noqa: E402
from sipcc_drake.grasp.solve import solve_grasp  # noqa: E402

#: name -> (robot, object)
CASES = {
    "gripper_sphere": ("gripper", "sphere"),
    "gripper_wineglass": ("gripper", "wineglass"),
    "gripper_bowl": ("gripper", "bowl"),
    "humanoid_big_sphere": ("humanoid", "big_sphere"),
}
WARM_TARGET = 5.0


def hold_figures(data: dict, scale: float, engine: str) -> dict:
    """The hold check with pushes of scale * m g: per engine settle and pushes passed."""
    from sipcc_drake.physics import HoldSettings, hold_check

    settings = dataclasses.replace(HoldSettings(), push_scale=scale)
    try:
        report = hold_check(data, settings, engine, control=False, push=True)
    except SipccError as e:
        return {"error": str(e)}
    out = {}
    for verdict in report.verdicts:
        run = verdict.judged
        out[verdict.engine] = {
            "settle": bool(run.settle.passed),
            "pushes_passed": int(sum(p.passed for p in run.pushes)),
            "pushes": {p.direction: bool(p.passed) for p in run.pushes},
        }
    out["wall_s"] = report.wall_time_s
    out["joint_hold"] = report.joint_hold  # a robust result: the squeeze hold (HoldSettings.held_as)
    out["joint_stiffness"] = report.settings["joint_stiffness"]
    return out


def solve_record(prepared, settings, **kwargs) -> tuple[dict, object]:
    t0 = time.perf_counter()
    result = solve_grasp(prepared.setup, prepared.q_start, settings=settings, **kwargs)
    wall = time.perf_counter() - t0
    return {
        "status": result.status,
        "converged": bool(result.converged),
        "iterations": int(result.sipcc.iterations),
        "time_s": float(result.sipcc.total_time_s),
        "total_time_s": float(result.total_time_s),
        "stages": list(result.stages),
        "wall_s": wall,
        "reason": str(result.sipcc.reason),
        "friction_margin_reached": (result.settings.get("robust") or {}).get("solve", {}).get(
            "friction_margin_reached"),
    }, result


def warm_seconds(record: dict) -> float:
    """Seconds of the robust stages (direct, ramp, margin; the returned one too): the warm robust
    solve that the target bounds, without the plain stages it starts from (the first start's and
    the other starts')."""
    stages = list(record["stages"]) + [{"stage": "returned", "time_s": record["time_s"]}]
    return float(sum(s["time_s"] for s in stages if not str(s["stage"]).startswith("plain")))


def benchmark(args) -> int:
    metrics, cases, table = [], {}, []
    plan = RobustSolveSettings(friction_margin=args.friction_margin, margin_ramp=tuple(args.margin_ramp),
                               other_plain_starts=args.other_plain_starts)
    names = [n for n in CASES if (not args.only or any(o in n for o in args.only))
             and (not args.no_humanoid or not n.startswith("humanoid"))]
    for name in names:
        robot, obj = CASES[name]
        prepared = prepare_case(GraspCase(robot=robot, object=obj, start="close",
                                          cloud_res=args.cloud_res, sdf_res=args.sdf_res))
        settings = prepared.solver_settings(max_iters=args.max_iters)
        robust = RobustSettings(scale=args.scale, solve=plan, other_starts=other_starts_of(prepared))
        solves = {}
        record, plain = solve_record(prepared, settings)
        solves["plain"] = (record, plain)
        solves["robust"] = solve_record(prepared, settings, robust=robust)
        if args.cold:
            first_way = RobustSolveSettings(from_plain=False, force_weight_factor=1.0)
            solves["robust_cold"] = solve_record(
                prepared, settings, robust=dataclasses.replace(robust, solve=first_way))
        case = {}
        for label, (record, result) in solves.items():
            if result.converged and not args.no_hold:
                data = result.to_json()
                data["settings"]["case"] = prepared.describe()
                record["hold"] = hold_figures(data, args.scale, args.engine)
            case[label] = record
            print(f"{name} {label}: {record['status']} in {record['time_s']:.1f} s, "
                  f"{record['iterations']} iterations; hold {record.get('hold', '-')}", flush=True)
            metrics.append(Metric(f"{name}_{label}_s", record["time_s"], "s", "lower", record["status"]))
            metrics.append(Metric(f"{name}_{label}_converged", float(record["converged"]), "bool", "higher"))
            for engine, figures in record.get("hold", {}).items():
                if isinstance(figures, dict) and "pushes_passed" in figures:
                    metrics.append(Metric(f"{name}_{label}_{engine}_pushes_passed",
                                          float(figures["pushes_passed"]), "of 6", "higher"))
        plain_s = case["plain"]["time_s"]
        if plain_s > 0:
            metrics.append(Metric(f"{name}_robust_over_plain", case["robust"]["time_s"] / plain_s, "x",
                                  None, "the returned stage alone"))
            warm = warm_seconds(case["robust"]) / plain_s
            metrics.append(Metric(f"{name}_robust_warm_over_plain", warm, "x", None,
                                  f"target <= {WARM_TARGET:g}: every robust stage from the plain result"))
            metrics.append(Metric(f"{name}_robust_total_over_plain", case["robust"]["total_time_s"] / plain_s,
                                  "x", None, "plain stage + robust stage"))
            if "robust_cold" in case:
                cold_s = case["robust_cold"]["time_s"]
                metrics.append(Metric(f"{name}_robust_cold_over_plain", cold_s / plain_s,
                                      "x", None, "the first way: cold, plain force weight"))
        cases[name] = case
        table.append((name, case))
    print()
    print(f"{'case':22s} {'solve':12s} {'status':15s} {'iters':>5s} {'time s':>8s} {'total s':>8s}  "
          "hold (settle/pushes per engine)")
    for name, case in table:
        for label, record in case.items():
            hold = record.get("hold", {})
            cells = " ".join(f"{e}:{int(h['settle'])}/{h['pushes_passed']}" for e, h in hold.items()
                             if isinstance(h, dict) and "settle" in h) or "-"
            print(f"{name:22s} {label:12s} {record['status']:15s} {record['iterations']:5d} "
                  f"{record['time_s']:8.1f} {record['total_time_s']:8.1f}  {cells}")
    print()
    extra = {"cases": cases, "scale": args.scale, "robust_solve": plan.describe(),
             "cloud_res": args.cloud_res, "sdf_res": args.sdf_res,
             "engine": args.engine}
    return finish("robust", metrics, args, extra)


def main() -> int:
    parser = make_parser(__doc__)
    parser.add_argument("--only", nargs="*", default=None, help="cases whose name contains one of these")
    parser.add_argument("--scale", type=float, default=DEFAULT_SCALE, help="robust SCALE (fraction of m g)")
    parser.add_argument("--cold", action="store_true",
                        help="also the first way: robust from the start, a plain grasp's force weight")
    parser.add_argument("--no-humanoid", action="store_true", help="skip the humanoid case (minutes)")
    parser.add_argument("--friction-margin", type=float, default=RobustSolveSettings.friction_margin,
                        help="RobustSolveSettings.friction_margin of the robust solve")
    parser.add_argument("--margin-ramp", type=float, nargs="*", default=list(RobustSolveSettings.margin_ramp),
                        help="RobustSolveSettings.margin_ramp: margins tried once the robust solve converged")
    parser.add_argument("--other-plain-starts", type=int, default=RobustSolveSettings.other_plain_starts,
                        help="RobustSolveSettings.other_plain_starts: other starts' plain grasps tried when "
                             "the first one's contacts cannot hold the pushes (0: off)")
    parser.add_argument("--cloud-res", type=float, default=None, help="cloud spacing, m (default: case's)")
    parser.add_argument("--sdf-res", type=float, default=None, help="SDF voxel, m (default: the case's)")
    parser.add_argument("--max-iters", type=int, default=None, help="outer iterations at most per solve")
    parser.add_argument("--engine", default="both", choices=("drake", "mujoco", "both"))
    parser.add_argument("--no-hold", action="store_true", help="no hold check")
    return benchmark(parser.parse_args())


if __name__ == "__main__":
    sys.exit(main())
