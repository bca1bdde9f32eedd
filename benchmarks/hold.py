"""Hold-check benchmark: the Drake hold check on paper Table I's result JSONs, wall time and verdicts.

For each row of apps/table1_cases.json (gripper rows, and the humanoid rows unless --no-humanoid)
the result JSON is read from --results (default results/table1/, where `make table1` writes it); a
missing one is solved first with apps/table1 (minutes). Then, with BLAS on one thread, the Drake
engine runs the settle with feed-forward (with the six pushes unless --no-push, timed apart),
and the control settle without feed-forward. Reported per case: wall and CPU seconds of each run
(the machine may be shared: CPU time is the steadier figure), the settle translation and
rotation, and the verdicts (1 pass, 0 fail; informational, never gated). Target (issue 13):
settle + control <= 20 s wall per gripper result.

--sensitivity: the same settles (with and without feed-forward) under changed physical
parameters (joint stiffness, hydroelastic modulus, time step, dissipation), printed as a table
of verdicts and written to benchmarks/results/hold_sensitivity.json (not gated).

Prints a table, writes benchmarks/results/hold.json, compares with benchmarks/baselines/hold.json.

Run: .venv/bin/python benchmarks/hold.py [--only NAME] [--no-push] [--no-humanoid] [--sensitivity]
     [--gate [PCT]] [--write-baseline]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core, before numpy
    os.environ.setdefault(_var, "1")

import dataclasses  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from _report import Metric, finish, make_parser  # noqa: E402

from apps.table1 import load_cases  # noqa: E402
from sipcc_drake.physics import HoldSettings, scene_from_result  # noqa: E402
from sipcc_drake.physics.drake_engine import run_hold  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
TARGET_S = 20.0

#: (label, changes to HoldSettings) of the sensitivity check (the default run is the benchmark's own).
VARIANTS = (
    ("kp 1e3", {"joint_stiffness": 1e3, "joint_damping": 5.0}),
    ("kp 1e2", {"joint_stiffness": 1e2, "joint_damping": 0.5}),
    ("E 1e6", {"drake_hydroelastic_modulus_pa": 1e6}),
    ("E 1e8", {"drake_hydroelastic_modulus_pa": 1e8}),
    ("dt 5e-4", {"time_step_s": 5e-4}),
    ("dt 2e-3", {"time_step_s": 2e-3}),
)


def rows(only, humanoid: bool) -> list[dict]:
    selected = [r for r in load_cases() if humanoid or r["robot"] != "humanoid"]
    if only:
        selected = [r for r in selected if any(o in r["name"] for o in only)]
    return selected


def result_path(row: dict, results: Path) -> Path:
    path = results / f"{row['name']}.json"
    if not path.is_file():
        from apps.table1 import main as table1_main

        print(f"{path} missing: solving {row['name']} with apps/table1 first", flush=True)
        table1_main(
            [
                "--only",
                row["name"],
                "--out-dir",
                str(results),
                "--summary",
                str(results / "hold_table1.json"),
                *(["--humanoid"] if row.get("group") == "humanoid" else []),
            ]
        )
        if not path.is_file():
            raise SystemExit(f"could not produce {path}")
    return path


def settle_figures(out: dict) -> dict:
    s = out["settle"]
    return {
        "passed": s["passed"],
        "translation_m": s["translation_m"],
        "rotation_deg": s["rotation_deg"],
        "drift_translation_m": s["drift_translation_m"],
        "duration_s": s["duration_s"],
        "wall_s": out["wall_time_s"],
        "cpu_s": out["timings"]["cpu_s"],
    }


def compact(out: dict) -> dict:
    """A run's dict without its per-sample trace and per-link forces (the JSON stays small)."""
    settle = {k: v for k, v in out["settle"].items() if k not in ("trace", "contact_force_by_link_N")}
    keep = ("engine", "feed_forward", "pushes", "wall_time_s", "notes", "timings", "contact_links", "model")
    return {"settle": settle, **{k: out[k] for k in keep if k in out}}


def benchmark(args) -> int:
    metrics, cases = [], {}
    table = []
    for row in rows(args.only, not args.no_humanoid):
        scene = scene_from_result(result_path(row, args.results))
        name = row["name"]
        judged = run_hold(scene, HoldSettings(), feed_forward=True, push=not args.no_push)
        control = run_hold(scene, HoldSettings(), feed_forward=False, push=False)
        settle_wall = judged["timings"]["build_s"] + judged["timings"]["settle_s"]
        pushes = judged["pushes"]
        cases[name] = {"feed_forward": compact(judged), "control": compact(control)}
        total = settle_wall + control["wall_time_s"]
        note = f"target {TARGET_S:g} s (gripper)" if row["robot"] != "humanoid" else "humanoid"
        metrics += [
            Metric(
                f"{name}_settle_and_control_s",
                total,
                "s",
                "lower",
                f"wall, settle with + without feed-forward; {note}",
            ),
            Metric(
                f"{name}_settle_and_control_cpu_s",
                judged["timings"]["cpu_s"] - judged["timings"]["pushes_cpu_s"] + control["timings"]["cpu_s"],
                "s",
                "lower",
                "CPU time of both settles",
            ),
            Metric(
                f"{name}_pushes_cpu_s", judged["timings"]["pushes_cpu_s"], "s", None, "CPU time, six pushes"
            ),
            Metric(f"{name}_pushes_s", judged["timings"]["pushes_s"], "s", None, "wall, six pushes"),
            Metric(f"{name}_settle_ff_passed", float(judged["settle"]["passed"]), "bool", None),
            Metric(f"{name}_settle_control_passed", float(control["settle"]["passed"]), "bool", None),
            Metric(f"{name}_pushes_passed", float(sum(p["passed"] for p in pushes)), "of 6", None),
        ]
        table.append((name, judged, control, settle_wall))
    print()
    print(
        f"{'case':28s} {'settle ff':>22s} {'settle no-ff':>22s} {'pushes':>7s} "
        f"{'wall s: ff + control + pushes':>30s} {'cpu s: settles, pushes':>23s}"
    )
    for name, judged, control, settle_wall in table:

        def cell(out):
            s = out["settle"]
            verdict = "pass" if s["passed"] else "FAIL"
            return f"{verdict} {s['translation_m'] * 1000:6.2f}mm {s['rotation_deg']:5.1f}d"

        pushes_cpu = judged["timings"]["pushes_cpu_s"]
        settles_cpu = judged["timings"]["cpu_s"] - pushes_cpu + control["timings"]["cpu_s"]
        n_push = (
            f"{sum(p['passed'] for p in judged['pushes'])}/{len(judged['pushes'])}"
            if judged["pushes"]
            else "-"
        )
        print(
            f"{name:28s} {cell(judged):>22s} {cell(control):>22s} {n_push:>7s} "
            f"{settle_wall:18.1f} + {control['wall_time_s']:4.1f} + {judged['timings']['pushes_s']:4.1f} "
            f"{settles_cpu:17.1f}, {pushes_cpu:4.1f}"
        )
    print()
    return finish("hold", metrics, args, extra={"cases": cases})


def sensitivity(args) -> int:
    out = {}
    lines = []
    for row in rows(args.only, not args.no_humanoid):
        scene = scene_from_result(result_path(row, args.results))
        out[row["name"]] = {}
        for label, change in VARIANTS:
            settings = dataclasses.replace(HoldSettings(), **change)
            figures = {
                ff: settle_figures(run_hold(scene, settings, feed_forward=ff, push=False))
                for ff in (True, False)
            }
            out[row["name"]][label] = {
                "settings": change,
                "feed_forward": figures[True],
                "control": figures[False],
            }
            cells = "  ".join(
                f"{'ff' if ff else 'no-ff'} {'pass' if f['passed'] else 'FAIL'} "
                f"{f['translation_m'] * 1000:6.2f} mm {f['duration_s']:4.2f} s {f['cpu_s']:5.1f} cpu-s"
                for ff, f in figures.items()
            )
            line = f"{row['name']:28s} {label:8s} {cells}"
            lines.append(line)
            print(line, flush=True)
    args.results_dir.mkdir(parents=True, exist_ok=True)
    path = args.results_dir / "hold_sensitivity.json"
    path.write_text(json.dumps({"variants": dict(VARIANTS), "cases": out}, indent=1) + "\n")
    print(f"wrote {path}")
    return 0


def main() -> int:
    parser = make_parser(__doc__)
    parser.add_argument(
        "--results",
        type=Path,
        default=REPO / "results" / "table1",
        help="directory of Table I's result JSONs",
    )
    parser.add_argument("--only", nargs="+", metavar="NAME", help="only the cases whose name contains NAME")
    parser.add_argument("--no-push", action="store_true", help="skip the pushes")
    parser.add_argument("--no-humanoid", action="store_true", help="skip the humanoid rows")
    parser.add_argument(
        "--sensitivity", action="store_true", help="verdicts under changed physical parameters"
    )
    args = parser.parse_args()
    return sensitivity(args) if args.sensitivity else benchmark(args)


if __name__ == "__main__":
    sys.exit(main())
