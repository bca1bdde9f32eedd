"""Paths and the checker loader shared by the grasp tests.

A module of its own, not conftest: a test that imports a name from ``conftest`` gets whichever
conftest pytest imported last (tests/physics has one too), so a subset run could fail to import.
"""

from __future__ import annotations

import sys
from pathlib import Path

TESTS_DIR = Path(__file__).resolve().parents[1]
REPO = TESTS_DIR.parent


def load_checker():
    """check_grasp_result from tests/grasp_checker.py (independent of sipcc_drake)."""
    if str(TESTS_DIR) not in sys.path:
        sys.path.insert(0, str(TESTS_DIR))
    from grasp_checker import check_grasp_result

    return check_grasp_result
