"""Printing and writing shared by the command-line apps (nothing the library needs)."""

from __future__ import annotations

import collections
import json
import os
import sys
from pathlib import Path

from sipcc_drake._atomic import write_text_atomic


def drop_stdout() -> None:
    """Send the rest of stdout to the null device: its reader has gone away (`| head`).

    The results still go to their files; without this the next print, or the flush at exit,
    raises BrokenPipeError.
    """
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def emit(*args, **kwargs) -> None:
    """print(..., flush=True) to stdout, going quiet once stdout's reader has gone away."""
    try:
        print(*args, **kwargs, flush=True)
    except BrokenPipeError:
        drop_stdout()


def write_json(data: dict, path: Path) -> None:
    """Write ``data`` as strict JSON, replacing ``path`` whole (an earlier file survives a failure)."""
    write_text_atomic(path, json.dumps(data, indent=1, allow_nan=False))


def print_summary(data: dict) -> None:
    """One screen: status, time, iterations, contacts per link, metrics."""
    m = data["metrics"]
    t = data["timings"]
    print(f"status      {data['status']}  ({data['reason']})")
    print(f"robot       {data['robot']['name']}   object {data['object']['name']}"
          f"   cloud points {data['n_cloud_points']}")
    print(f"time        {data['time_s']:.2f} s  (oracle {t['oracle_s']:.2f}, MPCC {t['mpcc_s']:.2f},"
          f" line search {t['line_search_s']:.2f}); iterations {data['iterations']}")
    print(f"index pts   avg {data['avg_index_points']:.1f}, avg active {data['avg_active_index_points']:.1f}")
    if data.get("attempts"):
        print(f"attempts    {len(data['attempts'])}: " + ", ".join(a["status"] for a in data["attempts"])
              + f"  (all attempts: {data['total_time_s']:.2f} s, {data['total_iterations']} iterations)")
    print(f"penetration {m['penetration_m']:.2e} m   comp gap {m['complementarity_gap']:.2e} N*m"
          f"   balance {m['balance_residual']:.2e}   success {m['success']}")
    per_link = collections.Counter(c["link"] for c in data["contacts"])
    print(f"contacts    {len(data['contacts'])}: "
          + (", ".join(f"{k} x{v}" for k, v in sorted(per_link.items())) or "none"))
