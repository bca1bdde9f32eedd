"""The rows of apps/table1.py (make table1): its cases file, which rows run, and how a row prints.

table1.py was one module of about 480 lines holding the cases file, the solve of a row, the table's
format and the command line; this module is the first and the third (no solving, no Drake), the
app keeps the solve of a row and the command line.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from sipcc_drake.errors import InputError, SipccError
from sipcc_drake.grasp.sidecar import grasp_sidecar_path
from sipcc_drake.json_file import json_type, read_json_file

CASES_FILE = Path(__file__).resolve().with_name("table1_cases.json")

#: optional per-case keys and the GraspCase field each sets
CASE_FIELDS = {
    "object_pose": "object_pose",
    "cloud_res": "cloud_res",
    "sdf_res": "sdf_res",
    "seed": "seed",
    "mass": "mass",
    "com": "com",
    "friction": "friction",
}
REQUIRED_KEYS = ("name", "robot", "object", "start", "oracle")


def load_cases(path: Path = CASES_FILE) -> list[dict]:
    """The case rows of a cases file; InputError naming the file and row when one is malformed."""
    path = Path(path)
    data = read_json_file(path, "cases file")
    rows = data.get("cases") if isinstance(data, dict) else None
    if not isinstance(rows, list):
        raise InputError(f"cases file {str(path)!r}: expected a JSON object {{'cases': [...]}} whose "
                         f"'cases' is a list of rows, got {json_type(data)}")
    names = set()
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            raise InputError(f"cases file {str(path)!r}: row {i} is {json_type(row)}; each row is a "
                             f"JSON object with {list(REQUIRED_KEYS)}")
        missing = [k for k in REQUIRED_KEYS if k not in row]
        if missing:
            raise InputError(f"cases file {str(path)!r}: row {i} lacks {missing}; "
                             f"each row needs {list(REQUIRED_KEYS)}")
        if not isinstance(row["name"], str):
            raise InputError(f"cases file {str(path)!r}: row {i}'s name must be a string, "
                             f"got {row['name']!r}")
        if row["name"] in names:
            raise InputError(f"cases file {str(path)!r}: case name {row['name']!r} appears twice")
        names.add(row["name"])
    return rows


def humanoid_ready() -> bool:
    """True when the humanoid's grasp sidecar exists and names starts."""
    try:
        from sipcc_drake.models import resolve_robot

        sidecar = grasp_sidecar_path(resolve_robot("humanoid").description_path)
        return bool(json.loads(sidecar.read_text()).get("starts"))
    except (SipccError, OSError, ValueError):
        return False


def select_cases(rows: list[dict], *, humanoid: bool, only: list[str] | None) -> list[dict]:
    """Rows without a group, plus the humanoid group when asked; --only filters by name substring."""
    chosen = [r for r in rows if not r.get("group") or (r.get("group") == "humanoid" and humanoid)]
    if only:
        chosen = [r for r in rows if any(o in r["name"] for o in only)]
        if not chosen:
            raise InputError(f"--only {only}: no case matches; cases: {[r['name'] for r in rows]}")
    return chosen


def hold_columns(hold: dict | None) -> dict:
    """The table's "holds" and "pushes" entries from a result's hold report (engine -> verdict)."""
    if not hold or "engines" not in hold:
        return {"holds": None, "pushes_passed": None, "hold_error": (hold or {}).get("error")}
    holds, pushes = {}, {}
    for name, verdict in {**hold["engines"], **hold.get("cross_check", {})}.items():
        judged = next(r for r in verdict["runs"] if r["feed_forward"] == verdict["judged_feed_forward"])
        holds[name] = bool(judged["settle"]["passed"])
        pushes[name] = [int(sum(p["passed"] for p in judged["pushes"])), len(judged["pushes"])]
    return {"holds": holds, "pushes_passed": pushes, "hold_time_s": hold.get("wall_time_s")}


def holds_text(r: dict) -> str:
    """The "holds" column: each engine's initial and whether the object settled ("-": no check)."""
    holds = r.get("holds")
    if holds is None:
        return "-"
    return " ".join(f"{name[0]}:{'yes' if ok else 'NO'}" for name, ok in holds.items())


def pushes_text(r: dict) -> str:
    """The "pushes" column: each engine's initial and pushes passed of pushes run ("-": none)."""
    pushes = r.get("pushes_passed")
    if pushes is None:
        return "-"
    return " ".join(f"{name[0]}:{a}/{b}" for name, (a, b) in pushes.items())


def _num(value, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, fmt)


def format_table(rows: list[dict]) -> str:
    """Table I's columns, ours beside the paper's time, plus status and checker verdict."""
    header = (
        "case",
        "# in PC",
        "DoF",
        "start",
        "iters",
        "tries",
        "time (s)",
        "paper (s)",
        "comp gap",
        "bal res",
        "pen (m)",
        "# contacts",
        "avg index",
        "avg active",
        "status",
        "check",
        "holds",
        "pushes",
    )
    lines = []
    for r in rows:
        paper = r.get("paper") or {}
        label = f"{r['robot']}, {r['object']}"
        if r.get("status") == "error":
            lines.append(
                (
                    label,
                    "-",
                    "-",
                    r["start"],
                    "-",
                    "-",
                    "-",
                    _num(paper.get("time_s"), ".1f"),
                    "-",
                    "-",
                    "-",
                    "-",
                    "-",
                    "-",
                    "error",
                    r["check"],
                    "-",
                    "-",
                )
            )
            continue
        lines.append(
            (
                label,
                str(r["n_cloud_points"]),
                str(r["dof"]),
                r["start"],
                str(r["iterations"]),
                str(r["attempts"]),
                _num(r["time_s"], ".2f"),
                _num(paper.get("time_s"), ".1f"),
                _num(r["complementarity_gap"], ".1e"),
                _num(r["balance_residual"], ".1e"),
                _num(r["penetration_m"], ".1e"),
                str(r["n_contacts"]),
                _num(r["avg_index_points"], ".1f"),
                _num(r["avg_active_index_points"], ".1f"),
                r["status"],
                r["check"],
                holds_text(r),
                pushes_text(r),
            )
        )
    widths = [max(len(x[i]) for x in [header, *lines]) for i in range(len(header))]
    text = [header, tuple("-" * w for w in widths), *lines]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(x, widths)).rstrip() for x in text)


def progress_line(i: int, n: int, r: dict) -> str:
    """The line printed after row i of n: its status, figures, checker verdict and file."""
    if r["status"] == "error":
        return f"[{i}/{n}] {r['name']}: error: {r['error']}"
    line = (
        f"[{i}/{n}] {r['name']}: {r['status']} in {r['time_s']:.2f} s ({r['iterations']} iterations, "
        f"{r['n_contacts']} contacts), checker {r['check']}"
        + (f", holds {holds_text(r)}, pushes {pushes_text(r)}" if r.get("holds") is not None else "")
        + f"  -> {r['json']}"
    )
    return line + "".join(f"\n        {f}" for f in r["check_failures"][:4])
