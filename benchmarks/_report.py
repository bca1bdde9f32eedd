"""Shared benchmark reporting: print a table, write JSON, compare with a committed baseline.

Use from a benchmark script:

    from _report import Metric, finish, make_parser
    args = make_parser(__doc__).parse_args()
    ... measure ...
    sys.exit(finish("geometry", metrics, args))

Results go to benchmarks/results/<name>.json; the baseline is benchmarks/baselines/<name>.json
(write it with --write-baseline). With --gate PCT the script exits 1 when any metric with a
direction ("lower" or "higher" is better) got worse than its baseline by more than PCT percent.
Running this file itself does nothing.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import sys
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
# this checkout's package before any installed one (an editable install may point at another
# checkout): every benchmark imports this module before sipcc_drake
if str(HERE.parent) not in sys.path[:1]:
    sys.path.insert(0, str(HERE.parent))

from sipcc_drake.atomic import write_text_atomic  # noqa: E402

RESULTS_DIR = HERE / "results"
BASELINES_DIR = HERE / "baselines"
SCHEMA_VERSION = 1


@dataclass(frozen=True)
class Metric:
    """One measured figure. better: "lower", "higher" or None (informational, never gated)."""

    name: str
    value: float
    unit: str
    better: str | None = "lower"
    note: str = ""


def make_parser(description: str | None) -> argparse.ArgumentParser:
    """An argparse parser with the shared flags (--gate, --write-baseline, --results-dir)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument(
        "--gate", type=float, nargs="?", const=25.0, default=None, metavar="PCT",
        help="exit 1 if a figure is worse than the baseline by more than PCT %% (default 25)",
    )
    parser.add_argument(
        "--write-baseline", action="store_true",
        help="also write these results as the committed baseline",
    )
    parser.add_argument("--results-dir", type=Path, default=RESULTS_DIR, help="where the JSON goes")
    return parser


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, MB (Linux ru_maxrss is in kB)."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss / (1024.0 * 1024.0) if sys.platform == "darwin" else rss / 1024.0


def _machine() -> dict:
    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
    }


def _change(metric: Metric, base: float | None) -> float | None:
    if base is None or base == 0 or metric.better is None:
        return None
    return 100.0 * (metric.value - base) / abs(base)


def _worse(metric: Metric, change: float | None, pct: float) -> bool:
    if change is None:
        return False
    return change > pct if metric.better == "lower" else change < -pct


def finish(name: str, metrics: list[Metric], args: argparse.Namespace, extra: dict | None = None) -> int:
    """Print the table, write results (and the baseline if asked); return the exit code."""
    baseline_path = BASELINES_DIR / f"{name}.json"
    baseline = {}
    if baseline_path.is_file():
        baseline = json.loads(baseline_path.read_text()).get("metrics", {})
    rows, failed = [], []
    for m in metrics:
        base = baseline.get(m.name, {}).get("value")
        change = _change(m, base)
        bad = args.gate is not None and _worse(m, change, args.gate)
        if bad:
            failed.append(m.name)
        rows.append(
            (
                m.name,
                f"{m.value:.4g}",
                m.unit,
                "" if base is None else f"{base:.4g}",
                "" if change is None else f"{change:+.1f}%",
                "WORSE" if bad else "",
            )
        )
    header = ("metric", "value", "unit", "baseline", "change", "")
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for r in [header, tuple("-" * w for w in widths), *rows]:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())

    doc = {
        "schema": SCHEMA_VERSION,
        "benchmark": name,
        "time": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": _machine(),
        "metrics": {
            m.name: {"value": m.value, "unit": m.unit, "better": m.better, "note": m.note}
            for m in metrics
        },
        **(extra or {}),
    }
    out = args.results_dir / f"{name}.json"
    write_text_atomic(out, json.dumps(doc, indent=2) + "\n")
    print(f"wrote {out}")
    if args.write_baseline:
        write_text_atomic(baseline_path, json.dumps(doc, indent=2) + "\n")
        print(f"wrote baseline {baseline_path}")
    if failed:
        print(f"GATE: worse than baseline by more than {args.gate:g} %: {', '.join(failed)}")
        return 1
    return 0
