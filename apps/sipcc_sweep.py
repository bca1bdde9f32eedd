"""sipcc-sweep: the paper's Table II / Fig. 4 sweep of the gripper around the sphere.

Every (mode, angle, gap) of the grid is one grasp of the sphere from the start
`circle:ANGLE:GAP` (see README "Circle starts"): the palm faces the sphere's centre from the
vertical x-z plane, turned about world y by ANGLE degrees (0: palm facing +x, lone finger on
top; 90: palm above facing down), and backed off until GAP, the least exact distance from the
sphere's surface (its cloud points) to the nearest robot link, is met (m). The paper gives
the palm's distance to the centre instead (0.06 to 0.12 m), which would put our palm inside
the sphere; the default gaps keep its 0.06 m span.

Modes: LSO, MVO, GSO (one run each, the paper's method: no restarts) and `default` (LSO with
sipcc-grasp's default restarts). Each run is solved as sipcc-grasp solves it, its result JSON
goes to OUT_DIR/<mode>_a<angle>_g<gap mm>mm.json, and it counts as a success only when it
converged and the independent checker (tests/grasp_checker.py) passes it. Per mode the table
gives Table II's columns (time mean / std / median over all runs, means of penetration,
complementarity gap and balance residual over the runs that returned a result, success rate)
beside the paper's row (apps/table2_paper.json); the summary JSON holds the table and every
run; --figure draws Fig. 4 (one polar panel per mode: angle around, gap outward, green
success, yellow failure).

Circle starts take the grasp sidecar's pre-grasp joints (``joints_pregrasp``, see
grasp.sweep_starts): the hand open around the sphere, as the paper's starts.

--hold-check: every run that converged is then settled in physics (sipcc-hold's test, the
sipcc-grasp --hold-check verifier, --hold-engine, --hold-push) after its solve, so single runs
stay single runs; its verdict goes into the run's JSON ("hold") and row ("held", "holds",
"pushes_passed") and the table gains a "hold" column: the share of all runs whose grasp held.
Success stays the solver's test and the checker's.

Exit status: 0 every run succeeded, 1 otherwise, 2 bad input (a flag, an unwritable --out-dir,
--summary or --figure), 130 interrupted (Ctrl-C; 143 for SIGTERM: the finished runs, the
summary and the figure are kept).
"""

from __future__ import annotations

import argparse
import datetime
import math
import platform
import statistics
import sys
import time
from pathlib import Path

from apps._common import OneLineErrorParser, StopSignals, check_writable, emit, finite_number, write_json
from apps.table1 import _load_checker
from apps.table1_rows import hold_columns
from sipcc_drake.errors import InputError, SipccError
from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.grasp.oracles import DEFAULT_ORACLE, ORACLE_NAMES
from sipcc_drake.grasp.restarts import RestartSettings, solve_grasp_with_restarts
from sipcc_drake.grasp.sweep_starts import MAX_GAP_M, SWEEP_ANGLES_DEG, SWEEP_GAPS_M
from sipcc_drake.json_file import read_json_file

PAPER_FILE = Path(__file__).resolve().with_name("table2_paper.json")
SUMMARY_VERSION = 1

#: mode -> (oracle, restarts after a stall)
MODES = {
    **{name: (name, 0) for name in ORACLE_NAMES},  # LSO, MVO, GSO
    "default": (DEFAULT_ORACLE, RestartSettings().max_restarts),
}

#: the summary's per-mode figures (Table II's columns), in the table's order
COLUMNS = (
    "time_mean_s",
    "time_std_s",
    "time_median_s",
    "penetration_mean_m",
    "complementarity_gap_mean",
    "balance_residual_mean",
    "success_rate_pct",
)
#: the column --hold-check adds (the paper has none)
HOLD_COLUMN = "hold_rate_pct"


def load_paper(path: Path = PAPER_FILE) -> dict:
    """Oracle -> the paper's Table II row (COLUMNS' keys)."""
    return read_json_file(Path(path), "Table II file")["rows"]


def run_name(mode: str, angle: float, gap: float) -> str:
    """The result file's stem: mode, angle (deg), gap (mm)."""
    return f"{mode}_a{angle:g}_g{gap * 1e3:g}mm"


def run_one(mode: str, angle: float, gap: float, out_dir: Path, *, checker, cloud_res=None,
            sdf_res=None, max_iters=None, time_limit=None, hold=None) -> dict:
    """Solve one start of the grid in one mode, write its JSON, check it; the summary's run row.

    hold: a factory case_dict -> verify(result) -> (held, report) (physics.hold_verifier), run on a
    converged result after the solve; None for no hold check (the row's "held" is then None).
    """
    oracle, restarts = MODES[mode]
    start = f"circle:{angle:g}:{gap:g}"
    out = {"mode": mode, "oracle": oracle, "restarts": restarts, "angle_deg": angle, "gap_m": gap,
           "start": start}
    started = time.perf_counter()
    try:
        case = GraspCase(object="sphere", start=start, cloud_res=cloud_res, sdf_res=sdf_res)
        inputs = prepare_case(case)
        settings = inputs.solver_settings(max_iters=max_iters, time_limit=time_limit)
        cpu = time.process_time()
        result = solve_grasp_with_restarts(
            inputs.setup, inputs.q_start, restart=RestartSettings(max_restarts=restarts, seed=case.seed),
            oracle=oracle, settings=settings,
        )
        out["cpu_s"] = time.process_time() - cpu  # the solve's CPU time: on a shared machine, its cost
    except SipccError as e:
        out.update(status="error", converged=False, success=False, error=str(e), check="n/a",
                   check_failures=[], held=None, wall_s=time.perf_counter() - started)
        return out
    out["held"] = None
    if hold is not None and result.converged:
        try:
            held, report = hold(inputs.describe())(result)
        except SipccError as e:  # the check could not run: it says nothing about the grasp
            held, report = None, {"error": f"hold check not run: {e}", "held": None}
        result.verification = report
        out["held"] = None if "error" in report else bool(held)  # None: not run (the report says why)
        out.update(hold_columns(report))
    data = result.to_json()
    data["settings"]["case"] = inputs.describe()
    data["settings"]["sweep_run"] = {k: out[k] for k in ("mode", "angle_deg", "gap_m")}
    path = out_dir / f"{run_name(mode, angle, gap)}.json"
    m = data["metrics"]
    out.update(
        status=data["status"],
        converged=bool(result.converged),
        iterations=data["total_iterations"],
        attempts=max(1, len(data["attempts"])),
        time_s=data["total_time_s"],
        penetration_m=m["penetration_m"],
        complementarity_gap=m["complementarity_gap"],
        balance_residual=m["balance_residual"],
        n_contacts=len(data["contacts"]),
    )
    try:
        write_json(data, path)
        out["json"] = str(path)
    except OSError as e:  # this run's file is lost, not the sweep
        out["write_error"] = f"cannot write {path}: {e.strerror or e}"
    if checker is None:
        out.update(check="n/a", check_failures=["tests/grasp_checker.py not found"])
    else:
        report = checker(data)
        out.update(check="pass" if report.passed else "FAIL", check_failures=list(report.failures))
    out["success"] = bool(out["converged"] and out["check"] == "pass")
    out["wall_s"] = time.perf_counter() - started
    return out


def _mean(values: list[float]) -> float | None:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return statistics.fmean(values) if values else None


def mode_figures(runs: list[dict]) -> dict:
    """Table II's columns for one mode's runs (None where no run gives a figure).

    Times over every run that returned a result (single runs: that run; restarts: all attempts);
    penetration, comp gap and balance means over the same; success rate over all runs.
    """
    solved = [r for r in runs if r.get("status") != "error"]
    times = [r["time_s"] for r in solved]
    checked = [r for r in runs if r.get("held") is not None]
    cpu = [r["cpu_s"] for r in solved if r.get("cpu_s") is not None]
    return {
        "n_runs": len(runs),
        "n_success": sum(r["success"] for r in runs),
        "n_converged": sum(r["converged"] for r in runs),
        "n_error": len(runs) - len(solved),
        "time_mean_s": statistics.fmean(times) if times else None,
        "time_std_s": statistics.stdev(times) if len(times) > 1 else (0.0 if times else None),
        "time_median_s": statistics.median(times) if times else None,
        # the solves' CPU time (the process's, all threads): wall time on a shared machine is not
        "cpu_median_s": statistics.median(cpu) if cpu else None,
        "penetration_mean_m": _mean([r["penetration_m"] for r in solved]),
        "complementarity_gap_mean": _mean([r["complementarity_gap"] for r in solved]),
        "balance_residual_mean": _mean([r["balance_residual"] for r in solved]),
        "success_rate_pct": 100.0 * sum(r["success"] for r in runs) / len(runs) if runs else None,
        # --hold-check: held in physics, over all runs (a run that did not converge did not hold)
        "n_held": sum(bool(r.get("held")) for r in runs),
        "n_hold_checked": len(checked),
        HOLD_COLUMN: 100.0 * sum(bool(r.get("held")) for r in runs) / len(runs) if runs and checked else None,
    }


def success_by_gap(runs: list[dict]) -> dict[str, dict[str, float]]:
    """Mode -> gap (mm, as text) -> success rate (%) of its runs: how success falls with distance."""
    out: dict[str, dict[str, float]] = {}
    for mode in dict.fromkeys(r["mode"] for r in runs):
        mine = [r for r in runs if r["mode"] == mode]
        for gap in sorted({r["gap_m"] for r in mine}):
            ring = [r for r in mine if r["gap_m"] == gap]
            out.setdefault(mode, {})[f"{gap * 1e3:g}"] = 100.0 * sum(r["success"] for r in ring) / len(ring)
    return out


def _num(value, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, fmt)


def format_table(table: dict[str, dict], paper: dict[str, dict]) -> str:
    """One line per mode (ours) and, under it, the paper's row for its oracle; a "hold" column
    when some run was hold-checked (--hold-check)."""
    with_hold = any(f.get(HOLD_COLUMN) is not None for f in table.values())
    header = ("mode", "runs", "time mean / std / median (s)", "cpu median (s)", "pen mean (m)",
              "comp gap mean", "bal res mean", "success") + (("hold",) if with_hold else ())
    lines = []

    def percent(value):
        return _num(value, ".2f") + (" %" if value is not None else "")

    def row(label, f, runs):
        return (
            label,
            runs,
            " / ".join(_num(f.get(k), ".2f") for k in ("time_mean_s", "time_std_s", "time_median_s")),
            _num(f.get("cpu_median_s"), ".2f"),
            _num(f.get("penetration_mean_m"), ".1e"),
            _num(f.get("complementarity_gap_mean"), ".1e"),
            _num(f.get("balance_residual_mean"), ".1e"),
            percent(f.get("success_rate_pct")),
        ) + ((percent(f.get(HOLD_COLUMN)),) if with_hold else ())

    for mode, f in table.items():
        lines.append(row(mode, f, f"{f['n_success']}/{f['n_runs']}"))
        oracle, restarts = MODES[mode]
        if restarts == 0 and oracle in paper:
            lines.append(row(f"  paper {oracle}", paper[oracle], "-"))
    widths = [max(len(x[i]) for x in [header, *lines]) for i in range(len(header))]
    text = [header, tuple("-" * w for w in widths), *lines]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(x, widths)).rstrip() for x in text)


def draw_figure(runs: list[dict], modes: list[str], path: Path) -> None:
    """Fig. 4: a polar panel per mode, angle around, gap (mm) outward; green success, yellow failure
    (a red cross on a converged run that the hold check saw fall, with --hold-check)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gaps = sorted({r["gap_m"] for r in runs}) or [0.0]
    fig, axes = plt.subplots(1, len(modes), subplot_kw={"projection": "polar"},
                             figsize=(max(3.6 * len(modes), 5.0), 3.9), squeeze=False)
    for ax, mode in zip(axes[0], modes):
        mine = [r for r in runs if r["mode"] == mode]
        for ok, color, label in ((True, "tab:green", "success"), (False, "gold", "failure")):
            sel = [r for r in mine if r["success"] == ok]
            ax.scatter([math.radians(r["angle_deg"]) for r in sel], [r["gap_m"] * 1e3 for r in sel],
                       c=color, s=60, edgecolors="k", linewidths=0.5, label=label, zorder=3)
        dropped = [r for r in mine if r.get("held") is False]
        if dropped:
            ax.scatter([math.radians(r["angle_deg"]) for r in dropped], [r["gap_m"] * 1e3 for r in dropped],
                       c="tab:red", marker="x", s=40, linewidths=1.5, label="did not hold", zorder=4)
        ax.set_rlim(0, max(gaps) * 1e3 * 1.15 + 1)
        ax.set_rorigin(-0.4 * max(gaps) * 1e3)  # a hole in the middle: the innermost ring is not a dot
        ax.set_rticks([g * 1e3 for g in gaps])
        ax.set_yticklabels([f"{g * 1e3:g}" for g in gaps], fontsize=7)
        n_ok = sum(r["success"] for r in mine)
        ax.set_title(f"{mode}: {n_ok}/{len(mine)} succeed", fontsize=10)
    handles = {}
    for ax in axes[0]:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, handle)
    axes[0][0].legend(handles.values(), handles.keys(), loc="lower left", bbox_to_anchor=(-0.45, -0.22),
                      fontsize=8)
    fig.suptitle("Sphere sweep (paper Fig. 4)\nangle (deg) around, gap to the nearest link (mm) outward",
                 fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _positive(text: str) -> float:
    return finite_number(text, "a finite number > 0", lambda value: value > 0)


def _angle(text: str) -> float:
    return finite_number(text, "a finite angle in degrees")


def _gap(text: str) -> float:
    return finite_number(text, f"a gap in m from 0 to {MAX_GAP_M:g}", lambda value: 0.0 <= value <= MAX_GAP_M)


def build_parser() -> argparse.ArgumentParser:
    """The command line (defaults: the paper's full grid, results under results/)."""
    parser = OneLineErrorParser(
        prog="sipcc-sweep", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--angles", type=_angle, nargs="+", default=[float(a) for a in SWEEP_ANGLES_DEG],
                        metavar="DEG", help="start angles, degrees about world y (default 0 15 ... 345)")
    parser.add_argument("--gaps", type=_gap, nargs="+", default=list(SWEEP_GAPS_M), metavar="M",
                        help="start gaps, m: the distance from the sphere's surface to the nearest robot "
                             "link at the start (default %(default)s)")
    parser.add_argument("--modes", nargs="+", default=list(MODES), choices=list(MODES),
                        help="LSO, MVO, GSO: one run each (the paper's method); default: LSO with "
                             f"sipcc-grasp's {RestartSettings().max_restarts} restarts (default: all)")
    parser.add_argument("--out-dir", type=Path, default=Path("results/table2"),
                        help="one result JSON per run, <mode>_a<deg>_g<mm>mm.json (default %(default)s)")
    parser.add_argument("--summary", type=Path, default=Path("results/table2.json"),
                        help="summary JSON (default %(default)s)")
    parser.add_argument("--figure", type=Path, default=Path("results/table2.png"),
                        help="Fig. 4 as a PNG (default %(default)s)")
    parser.add_argument("--no-figure", action="store_true", help="draw no figure")
    parser.add_argument("--cloud-res", type=_positive, default=None, metavar="M",
                        help="object cloud spacing, m (default: the case's, 1 mm); coarser for quick runs")
    parser.add_argument("--sdf-res", type=_positive, default=None, metavar="M",
                        help="SDF voxel size, m (default: the case's)")
    parser.add_argument("--max-iters", type=int, default=None, help="outer iterations per run at most")
    parser.add_argument("--time-limit", type=_positive, default=None, help="wall-clock limit per run, s")
    parser.add_argument("--no-check", action="store_true", help="skip the independent checker (no successes)")
    parser.add_argument("--merge", type=Path, nargs="+", default=None, metavar="SUMMARY",
                        help="solve nothing: the table, --summary and --figure of the runs of these "
                             "summaries (e.g. modes or gaps run in parallel processes; a later file's run "
                             "of the same mode, angle and gap replaces an earlier one's)")
    parser.add_argument("--hold-check", action="store_true",
                        help="settle every converged run in physics after its solve (sipcc-grasp's "
                             "--hold-check verifier, not in the loop): the table gains a hold column")
    parser.add_argument("--hold-engine", choices=("drake", "mujoco", "both"), default="drake",
                        help="engine of --hold-check (default drake)")
    parser.add_argument("--hold-push", action="store_true",
                        help="--hold-check also pushes the settled object six ways (reported, not judged)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the grid; the process exit code (see the module docstring)."""
    args = build_parser().parse_args(argv)
    with StopSignals() as stop:
        return _run(args, stop)


def merged_runs(paths: list[Path]) -> tuple[list[dict], dict]:
    """The runs of several summaries (a later file's run of the same mode, angle and gap replaces an
    earlier one's) and the first summary's grid; InputError naming a file that is not a summary."""
    runs: dict[tuple, dict] = {}
    grid = None
    for path in paths:
        data = read_json_file(Path(path), "--merge summary")
        rows = data.get("runs") if isinstance(data, dict) else None
        if not isinstance(rows, list) or not all(
                isinstance(r, dict) and r.get("mode") in MODES and {"angle_deg", "gap_m", "success"} <= set(r)
                for r in rows):
            raise InputError(f"--merge {path}: not a sipcc-sweep summary (expected 'runs': a list of rows "
                             f"with mode in {list(MODES)}, angle_deg, gap_m and success)")
        grid = grid or data.get("grid")
        for r in rows:
            runs[r["mode"], float(r["angle_deg"]), float(r["gap_m"])] = r
    return list(runs.values()), grid or {}


def _run(args: argparse.Namespace, stop: StopSignals) -> int:
    merged = None
    try:
        if args.merge:
            merged, merged_grid = merged_runs(args.merge)
        if args.max_iters is not None and args.max_iters < 1:
            raise InputError(f"--max-iters must be >= 1, got {args.max_iters}")
        if merged is None:  # --merge writes no run file
            check_writable(args.out_dir, "--out-dir", folder=True)
        check_writable(args.summary, "--summary")
        if not args.no_figure:
            if args.figure.suffix.lower() != ".png":
                raise InputError(f"--figure {args.figure}: must end in .png")
            check_writable(args.figure, "--figure")
        paper = load_paper()
    except InputError as e:
        print(f"sipcc-sweep: error: {e}", file=sys.stderr)
        return 2
    if merged is not None:
        modes = [m for m in MODES if any(r["mode"] == m for r in merged)]
        angles = sorted({float(r["angle_deg"]) for r in merged})
        gaps = sorted({float(r["gap_m"]) for r in merged})
        args.cloud_res = merged_grid.get("cloud_res")
        args.sdf_res = merged_grid.get("sdf_res")
        args.merged_hold_check = merged_grid.get("hold_check")
        order = {m: i for i, m in enumerate(MODES)}
        merged.sort(key=lambda r: (order[r["mode"]], r["gap_m"], r["angle_deg"]))
        return _report(args, stop, paper, merged, modes, angles, gaps, len(merged), False)
    modes = list(dict.fromkeys(args.modes))
    angles = list(dict.fromkeys(args.angles))
    gaps = list(dict.fromkeys(args.gaps))
    grid = [(m, a, g) for m in modes for g in gaps for a in angles]
    checker = None if args.no_check else _load_checker()
    hold = None
    if args.hold_check:
        from sipcc_drake.physics import hold_verifier

        def hold(case: dict):
            return hold_verifier(engine=args.hold_engine, push=args.hold_push, case=case)
    emit(f"sipcc-sweep: {len(grid)} runs ({len(modes)} modes x {len(angles)} angles x {len(gaps)} gaps)")
    runs: list[dict] = []
    interrupted = False
    try:
        for i, (mode, angle, gap) in enumerate(grid, 1):
            r = run_one(mode, angle, gap, args.out_dir, checker=checker, cloud_res=args.cloud_res,
                        sdf_res=args.sdf_res, max_iters=args.max_iters, time_limit=args.time_limit,
                        hold=hold)
            runs.append(r)
            if r["status"] == "error":
                emit(f"[{i}/{len(grid)}] {mode} {r['start']}: error: {r['error']}")
            else:
                emit(f"[{i}/{len(grid)}] {mode} {r['start']}: {r['status']} in {r['time_s']:.2f} s "
                     f"(cpu {r['cpu_s']:.2f} s) "
                     f"({r['iterations']} iterations, {r['attempts']} tries), checker {r['check']}"
                     + (" -> success" if r["success"] else "")
                     + ("" if r.get("held") is None else ", held" if r["held"] else ", DID NOT HOLD")
                     + "".join(f"\n        {f}" for f in r["check_failures"][:2]))
            if r["status"] == "interrupted":
                interrupted = True
                break
    except KeyboardInterrupt:
        interrupted = True
    if interrupted:
        emit(f"sipcc-sweep: interrupted after {len(runs)} of {len(grid)} runs")
    return _report(args, stop, paper, runs, modes, angles, gaps, len(grid), interrupted)


def _report(args, stop, paper, runs, modes, angles, gaps, n_grid, interrupted) -> int:
    """Print the table, write the summary and the figure; the exit code."""
    table = {m: mode_figures([r for r in runs if r["mode"] == m]) for m in modes
             if any(r["mode"] == m for r in runs)}
    emit()
    emit(format_table(table, paper))
    by_gap = success_by_gap(runs)
    if any(len(rates) > 1 for rates in by_gap.values()):
        emit("\nsuccess by gap (mm):")
        for mode, rates in by_gap.items():
            emit(f"  {mode:<8} " + "  ".join(f"{gap}: {rate:.1f} %" for gap, rate in rates.items()))
    if args.merge:
        hold_info = args.merged_hold_check
    else:
        hold_info = {"engine": args.hold_engine, "push": args.hold_push} if args.hold_check else None
    with stop.deferred():
        summary = {
            "schema_version": SUMMARY_VERSION,
            "time": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "machine": {"python": platform.python_version(), "platform": platform.platform()},
            "grid": {"modes": modes, "angles_deg": angles, "gaps_m": gaps,
                     "gap_measured": "sphere surface (cloud points) to the nearest robot link, m",
                     "cloud_res": args.cloud_res, "sdf_res": args.sdf_res,
                     "start_joints": "the grasp sidecar's joints_pregrasp (grasp.sweep_starts.circle_joints)",
                     "hold_check": hold_info,
                     "merged_from": [str(p) for p in args.merge] if args.merge else None},
            "modes": {m: {"oracle": MODES[m][0], "restarts": MODES[m][1]} for m in modes},
            "table": {m: {"ours": f, "paper": paper.get(MODES[m][0]) if MODES[m][1] == 0 else None}
                      for m, f in table.items()},
            "success_by_gap": by_gap,
            "runs": runs,
            "interrupted": interrupted,
            "all_succeeded": bool(runs) and not interrupted and all(r["success"] for r in runs),
            "figure": None,
        }
        figure_error = None
        if not args.no_figure and runs:
            try:
                draw_figure(runs, [m for m in modes if m in table], args.figure)
                summary["figure"] = str(args.figure)
            except (OSError, ValueError) as e:
                figure_error = str(e)
        try:
            write_json(summary, args.summary)
        except OSError as e:
            print(f"sipcc-sweep: error: --summary {args.summary}: cannot write the summary: "
                  f"{e.strerror or e}", file=sys.stderr)
            return 2
    if figure_error:
        print(f"sipcc-sweep: error: --figure {args.figure}: {figure_error}", file=sys.stderr)
    emit(f"\nsummary written to {args.summary}"
         + (f", figure to {args.figure}" if summary["figure"] else "")
         + f"; {sum(r['success'] for r in runs)} of {n_grid} runs succeeded")
    if interrupted or stop.received is not None:
        return stop.exit_status
    return 0 if summary["all_succeeded"] else 1


if __name__ == "__main__":
    sys.exit(main())
