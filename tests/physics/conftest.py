"""Shared physics fixtures: one coarse (3 mm) grasp result, solved once per session."""

from __future__ import annotations

import json

import pytest


@pytest.fixture(scope="session")
def coarse_result(tmp_path_factory):
    """(path, dict): sipcc-grasp's result for the gripper at its close start on the sphere, 3 mm geometry."""
    from apps.sipcc_grasp import main

    directory = tmp_path_factory.mktemp("hold_result")
    path = directory / "sphere_close.json"
    mp = pytest.MonkeyPatch()
    mp.setenv("SIPCC_DRAKE_CACHE", str(directory / "cache"))
    try:
        code = main(
            [
                "--object",
                "sphere",
                "--start",
                "close",
                "--cloud-res",
                "3e-3",
                "--sdf-res",
                "3e-3",
                "--no-hold-check",  # the result the hold tests check: the success test alone made it
                "--json",
                str(path),
            ]
        )
    finally:
        mp.undo()
    assert code in (0, 1) and path.is_file()
    return path, json.loads(path.read_text())
