"""Hold rate over a sample of the paper's Table II starts (the gripper on a circle around the sphere).

For each start (default: the 24 angles 0, 15, ..., 345 degrees at a 25 mm gap, `circle:A:0.025`)
the grasp is solved through the Python API as sipcc-grasp solves it (restarts included), twice:

- "plain": the success test alone; every converged result is then simulated (Drake, settle with
  feed-forward) and counted as held or dropped: the hold rate of converged results before the fix;
- "verified": with the hold check as the verifier (`solve_grasp_with_restarts(verify=...)`, as
  sipcc-grasp --hold-check): converged now means settled in Drake; each converged result is also
  simulated in MuJoCo, for the engines' agreement.

Prints a table per start and the rates; writes benchmarks/results/hold_sample.json. Informational
(no figure is gated): the figures depend on the machine's load only through the times.

Run: .venv/bin/python benchmarks/hold_sample.py [--angles 0 15 ...] [--gap 0.025] [--modes plain verified]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core, before numpy
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
import time  # noqa: E402

from _report import Metric, finish, make_parser  # noqa: E402

from sipcc_drake.errors import SipccError  # noqa: E402
from sipcc_drake.grasp.case import GraspCase, prepare_case  # noqa: E402
from sipcc_drake.grasp.restarts import RestartSettings, solve_grasp_with_restarts  # noqa: E402
from sipcc_drake.physics import hold_check, hold_verifier  # noqa: E402


def _settled(data: dict, engine: str) -> tuple[bool, float]:
    t0 = time.perf_counter()
    report = hold_check(data, None, engine, control=False)
    return all(v.judged.settle.passed for v in report.verdicts), time.perf_counter() - t0


def run_start(angle: float, gap: float, mode: str) -> dict:
    start = f"circle:{angle:g}:{gap:g}"
    row = {"start": start, "angle_deg": angle, "gap_m": gap, "mode": mode}
    t0 = time.perf_counter()
    try:
        inputs = prepare_case(GraspCase(object="sphere", start=start))
        verify = hold_verifier(engine="drake", case=inputs.describe()) if mode == "verified" else None
        result = solve_grasp_with_restarts(
            inputs.setup, inputs.q_start, restart=RestartSettings(), settings=inputs.solver_settings(),
            verify=verify,
        )
    except SipccError as e:
        row.update(status="error", error=str(e), wall_s=time.perf_counter() - t0)
        return row
    data = result.to_json()
    data["settings"]["case"] = inputs.describe()
    row.update(status=data["status"], converged=result.converged,
               attempts=max(1, len(data["attempts"])), iterations=data["total_iterations"],
               solve_s=data["total_time_s"])
    if result.converged:
        if mode == "plain":
            row["drake_settled"], row["drake_s"] = _settled(data, "drake")
        else:
            row["drake_settled"] = bool(data["hold"]["settled"])
        row["mujoco_settled"], row["mujoco_s"] = _settled(data, "mujoco")
    row["wall_s"] = time.perf_counter() - t0
    return row


def main() -> int:
    parser = make_parser(__doc__)
    parser.add_argument("--angles", type=float, nargs="+", default=[15.0 * k for k in range(24)])
    parser.add_argument("--gap", type=float, default=0.025,
                        help="nearest link to the surface at the start, m")
    parser.add_argument("--modes", nargs="+", default=["plain", "verified"], choices=["plain", "verified"])
    args = parser.parse_args()
    metrics: list[Metric] = []
    header = ("mode", "start", "status", "tries", "solve s", "drake", "mujoco", "wall s")
    print("{:9} {:20} {:11} {:>5} {:>8} {:>6} {:>6} {:>7}".format(*header))
    for mode in args.modes:
        rows = []
        for angle in args.angles:
            r = run_start(angle, args.gap, mode)
            rows.append(r)
            print(f"{mode:9} {r['start']:20} {r['status']:11} {r.get('attempts', '-'):>5} "
                  f"{r.get('solve_s', float('nan')):8.2f} {str(r.get('drake_settled', '-')):>6} "
                  f"{str(r.get('mujoco_settled', '-')):>6} {r['wall_s']:7.1f}", flush=True)
        converged = [r for r in rows if r.get("converged")]
        held = [r for r in converged if r.get("drake_settled")]
        agree = [r for r in converged if r.get("drake_settled") == r.get("mujoco_settled")]
        n = max(len(converged), 1)
        print(f"{mode}: {len(converged)}/{len(rows)} converged; of them {len(held)} settle in Drake "
              f"({100.0 * len(held) / n:.0f} %), engines agree on {len(agree)}")
        metrics += [
            Metric(f"{mode}_converged", float(len(converged)), "count", None, f"of {len(rows)} starts"),
            Metric(f"{mode}_held_rate", 100.0 * len(held) / n, "%", "higher",
                   "converged that settle (Drake)"),
            Metric(f"{mode}_engines_agree", float(len(agree)), "count", None,
                   "Drake and MuJoCo settle verdicts"),
            Metric(f"{mode}_median_wall", sorted(r["wall_s"] for r in rows)[len(rows) // 2], "s", None,
                   "solve + hold checks per start"),
        ]
    return finish("hold_sample", metrics, args)


if __name__ == "__main__":
    sys.exit(main())
