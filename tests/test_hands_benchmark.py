"""The real-hands benchmark's summary (benchmarks/hands.py): counts over seeds, medians per hand."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="module")
def hands_benchmark():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        spec = importlib.util.spec_from_file_location("hands_benchmark", BENCHMARKS / "hands.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(BENCHMARKS))
    return module


def _run(seed, converged, passed, attempts, iterations, solve_s, obj="box"):
    return {"hand": "psyonic", "described": True, "object": obj, "start": "auto", "seed": seed,
            "converged": converged, "checker_passed": passed, "attempts": attempts,
            "iterations": iterations, "solve_s": solve_s}


def test_summary_counts_held_over_seeds_and_takes_medians(hands_benchmark, capsys):
    """Three seeds of one cell, one not converged and one failing the checker: held 1/3 and
    converged 2/3 for the hand, medians of solve time, iterations and attempts over its runs,
    and each seed's verdict in the cell's line; a run that raised counts in the total only."""
    runs = [_run(0, True, True, 1, 10, 5.0), _run(1, False, False, 4, 100, 90.0),
            _run(2, True, False, 2, 30, 20.0),
            {"hand": "allegro", "described": True, "object": "box", "start": "auto", "seed": 0,
             "error": "InputError: x"}]
    hands_benchmark.print_summary(runs, {"psyonic": 41.0})
    lines = capsys.readouterr().out.splitlines()
    hand = next(line for line in lines if line.startswith("psyonic ") and " auto " not in line).split()
    assert hand == ["psyonic", "41.0", "1/3", "2/3", "20.0", "30.0", "2.0"]
    cell = next(line for line in lines if line.startswith("psyonic ") and " auto " in line)
    assert cell.split()[:4] == ["psyonic", "box", "auto", "1/3"]
    assert cell.split("  s0: ")[1].split("  ") == ["held 1/10/5", "s1: not 4/100/90", "s2: conv 2/30/20"]
    allegro = next(line for line in lines if line.startswith("allegro ") and " auto " not in line).split()
    assert allegro[:4] == ["allegro", "-", "0/1", "0/1"]
