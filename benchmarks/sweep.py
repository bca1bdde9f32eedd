"""The Table II sweep's targets: CPU median per run and success rate per mode (issue 16).

Either solves a sample of the sweep's grid (default: LSO, MVO and default at 8 angles 0, 45, ...,
315 degrees and the 25 mm gap, the case's full resolutions, one process, warm: the case is
prepared before the solve's clock starts) or, with --summary, reads the runs of sipcc-sweep
summaries (e.g. the full grid's, merged as --merge merges them) and solves nothing.

Per mode it reports the median CPU time of a solve (the process's CPU, so a shared machine's
load counts less than in wall time) against the target of 1.5 s, and the success rate (converged
and passed by the independent checker) against the targets LSO >= 97 %, MVO >= 90 %, default
100 %; prints whether each is met and writes benchmarks/results/sweep.json. With --gate, a CPU
median more than PCT percent above the baseline (or a success rate below it) fails.

Run: .venv/bin/python benchmarks/sweep.py [--modes LSO MVO default] [--angles ...] [--gaps ...]
     .venv/bin/python benchmarks/sweep.py --summary results/table2.json
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core, before numpy
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # this checkout's apps and sipcc_drake, not an installed one
    sys.path.insert(0, str(REPO))

from _report import Metric, finish, make_parser  # noqa: E402

from apps.sipcc_sweep import MODES, merged_runs, mode_figures, run_one  # noqa: E402
from apps.table1 import _load_checker  # noqa: E402

#: the issue's targets: CPU median per run (s, every mode) and success rate per mode (%).
CPU_TARGET_S = 1.5
SUCCESS_TARGETS_PCT = {"LSO": 97.0, "MVO": 90.0, "default": 100.0}
DEFAULT_MODES = ("LSO", "MVO", "default")
DEFAULT_ANGLES = (0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0)


def _solve_sample(modes, angles, gaps) -> list[dict]:
    checker = _load_checker()
    runs = []
    with tempfile.TemporaryDirectory() as out:
        for mode in modes:
            for gap in gaps:
                for angle in angles:
                    row = run_one(mode, angle, gap, Path(out), checker=checker)
                    print(f"{mode} circle:{angle:g}:{gap:g}: {row.get('status')} cpu "
                          f"{row.get('cpu_s', float('nan')):.2f} s, "
                          f"{'success' if row['success'] else 'failure'}", flush=True)
                    runs.append(row)
    return runs


def main() -> int:
    parser = make_parser(__doc__)
    parser.add_argument("--modes", nargs="+", choices=list(MODES), default=list(DEFAULT_MODES))
    parser.add_argument("--angles", nargs="+", type=float, default=list(DEFAULT_ANGLES), metavar="DEG")
    parser.add_argument("--gaps", nargs="+", type=float, default=[0.025], metavar="M")
    parser.add_argument("--summary", nargs="+", type=Path, default=None, metavar="JSON",
                        help="read the runs of these sipcc-sweep summaries instead of solving")
    args = parser.parse_args()
    if args.summary:
        runs, _ = merged_runs(args.summary)
        runs = [r for r in runs if r["mode"] in args.modes]
    else:
        runs = _solve_sample(args.modes, args.angles, args.gaps)
    metrics, verdicts = [], []
    for mode in args.modes:
        mine = [r for r in runs if r["mode"] == mode]
        if not mine:
            continue
        figures = mode_figures(mine)
        cpu, rate = figures["cpu_median_s"], figures["success_rate_pct"]
        note = f"{len(mine)} runs"
        if cpu is not None:
            metrics.append(Metric(f"{mode}_cpu_median_s", cpu, "s", "lower",
                                  f"{note}; target <= {CPU_TARGET_S}"))
            verdicts.append(f"{mode}: CPU median {cpu:.2f} s, target <= {CPU_TARGET_S} s: "
                            f"{'met' if cpu <= CPU_TARGET_S else 'MISSED'}")
        target = SUCCESS_TARGETS_PCT.get(mode)
        metrics.append(Metric(f"{mode}_success_pct", rate, "%", "higher",
                              note + ("" if target is None else f"; target >= {target:g}")))
        if target is not None:
            verdicts.append(f"{mode}: success {rate:.2f} %, target >= {target:g} %: "
                            f"{'met' if rate >= target else 'MISSED'}")
    code = finish("sweep", metrics, args, extra={"targets": verdicts, "n_runs": len(runs)})
    for line in verdicts:
        print(line)
    return code


if __name__ == "__main__":
    sys.exit(main())
