"""Checks shared by the command-line tests."""

from __future__ import annotations


def assert_clean_error(code, err, *words):
    """Exit 2 with one error line naming the problem, and no traceback."""
    assert code == 2, err
    assert "Traceback" not in err
    lines = [line for line in err.strip().splitlines() if "error" in line]
    assert len(lines) == 1, err
    assert all(w.lower() in lines[0].lower() for w in words), lines[0]
