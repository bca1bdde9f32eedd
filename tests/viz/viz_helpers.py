"""Shared inputs of the viz tests: one small gripper + sphere solve, cached per test session."""

from __future__ import annotations

import functools

from sipcc_drake.grasp import solve_grasp
from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.viz import FrameRecorder

CASE = GraspCase(robot="gripper", object="sphere", start="close")


@functools.lru_cache(maxsize=1)
def prepared_case():
    """The gripper beside the sphere, started close (setup built once)."""
    return prepare_case(CASE)


@functools.lru_cache(maxsize=None)
def small_solve(max_iters: int = 3):
    """(prepared case, GraspResult, per-iteration frames) of a solve cut at max_iters outer iterations."""
    pc = prepared_case()
    recorder = FrameRecorder(pc.setup)
    result = solve_grasp(pc.setup, pc.q_start, oracle="LSO", settings=pc.solver_settings(max_iters=max_iters),
                         callback=recorder)
    return pc, result, recorder.frames
