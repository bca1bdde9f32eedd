"""The staged robust solve's bookkeeping (grasp/robust.py solve_from_plain), with the stages'
solves replaced by scripted outcomes: which stages run, from which result, at which margin, and
which result is returned."""

from __future__ import annotations

import dataclasses
import types

import numpy as np
import pytest

import sipcc_drake.grasp.robust as robust_module
import sipcc_drake.grasp.solve as solve_module
from sipcc_drake.errors import InputError
from sipcc_drake.grasp.robust import solve_from_plain
from sipcc_drake.grasp.scenarios import RobustSettings, RobustSolveSettings
from sipcc_drake.grasp.settings import default_grasp_solver_settings


def _fake_result(label: str, converged: bool, iterations: int):
    sipcc = types.SimpleNamespace(iterations=iterations, total_time_s=0.5 * iterations)
    return types.SimpleNamespace(label=label, status="converged" if converged else "max_iterations",
                                 converged=converged, sipcc=sipcc, settings={}, stages=[])


def _run(monkeypatch, plan: RobustSolveSettings, fails: set):
    """solve_from_plain with the stages numbered in fails (1: the plain one) not converging, the
    others converging; returns (result, calls: one (scale, margin, started from) per stage)."""
    calls = []

    def fake_solve(setup, q_start, *, robust=None, x0=None, warm_start=None, **_):
        key = (None, None) if robust is None else (robust.scale, robust.solve.friction_margin)
        start = warm_start[0] if warm_start is not None else None
        calls.append((key[0], key[1], start))
        return _fake_result(f"{key}", len(calls) not in fails, 3 + len(calls))

    def fake_warm_start(result, num_scenarios):
        return None, result.label, None

    monkeypatch.setattr(solve_module, "solve_grasp", fake_solve)
    monkeypatch.setattr(robust_module, "warm_start_from", fake_warm_start)
    settings = default_grasp_solver_settings()
    robust = RobustSettings(scale=0.5, solve=plan)
    result = solve_from_plain(None, np.zeros(3), robust, oracle=None, settings=settings)
    return result, calls


def test_margin_ramp_returns_the_last_converged_margin(monkeypatch):
    """Direct converges at margin 0, the 0.1 stage converges from it, the 0.2 stage (from the 0.1
    result) fails, 0.3 is not tried: the 0.1 result is returned, the others (the failed 0.2
    included) are its stages in the order they ran, and friction_margin_reached is 0.1."""
    plan = RobustSolveSettings(margin_ramp=(0.1, 0.2, 0.3), friction_margin=0.0)
    result, calls = _run(monkeypatch, plan, {4})
    assert calls == [(None, None, None), (0.5, 0.0, "(None, None)"), (0.5, 0.1, "(0.5, 0.0)"),
                     (0.5, 0.2, "(0.5, 0.1)")]
    assert result.label == "(0.5, 0.1)"
    assert [s["stage"] for s in result.stages] == ["plain", "direct", "margin 0.2"]
    assert [s["friction_margin"] for s in result.stages] == [None, 0.0, 0.2]
    assert [s["converged"] for s in result.stages] == [True, True, False]
    assert result.settings["robust"]["solve"]["friction_margin_reached"] == 0.1
    assert result.settings["robust"]["solve"]["margin_ramp"] == [0.1, 0.2, 0.3]


def test_margin_ramp_follows_the_scale_ramp(monkeypatch):
    """When the direct stage fails, the scale ramp runs from the plain result; the margin stages
    start from its converged last stage at the full disturbances; all converge: the last margin's
    result is returned."""
    plan = RobustSolveSettings(margin_ramp=(0.1, 0.2), friction_margin=0.0)
    result, calls = _run(monkeypatch, plan, {2})
    scales = [round(c[0], 12) if c[0] is not None else None for c in calls]
    assert scales == [None, 0.5, 0.1, 0.25, 0.5, 0.5, 0.5]
    assert [c[1] for c in calls] == [None, 0.0, 0.0, 0.0, 0.0, 0.1, 0.2]
    assert calls[2][2] == "(None, None)" and calls[5][2] == "(0.5, 0.0)" and calls[6][2] == "(0.5, 0.1)"
    assert result.label == "(0.5, 0.2)"
    assert [s["stage"] for s in result.stages] == ["plain", "direct", "ramp x0.2", "ramp x0.5", "ramp x1",
                                                   "margin 0.1"]
    assert result.settings["robust"]["solve"]["friction_margin_reached"] == 0.2


def test_no_margin_stage_without_a_converged_robust_stage(monkeypatch):
    """A robust solve that never converges runs no margin stage and returns its last stage; with
    margin_ramp empty no margin stage runs either (friction_margin_reached: the plan's margin)."""
    plan = RobustSolveSettings(margin_ramp=(0.1,), ramp=(), friction_margin=0.0)
    result, calls = _run(monkeypatch, plan, {2})
    assert len(calls) == 2 and result.label == "(0.5, 0.0)" and not result.converged
    assert result.settings["robust"]["solve"]["friction_margin_reached"] == 0.0
    result, calls = _run(monkeypatch, dataclasses.replace(plan, margin_ramp=()), set())
    assert len(calls) == 2 and [s["stage"] for s in result.stages] == ["plain"]


def test_margin_ramp_skips_margins_not_above_the_margin(monkeypatch):
    """With friction_margin 0.2 and margin_ramp (0.1, 0.2, 0.3) only the 0.3 stage runs, from the
    direct stage at 0.2."""
    plan = RobustSolveSettings(margin_ramp=(0.1, 0.2, 0.3), friction_margin=0.2)
    result, calls = _run(monkeypatch, plan, set())
    assert [c[1] for c in calls] == [None, 0.2, 0.3] and calls[2][2] == "(0.5, 0.2)"
    assert result.settings["robust"]["solve"]["friction_margin_reached"] == 0.3


def test_default_plan_is_margin_01_then_02():
    """The default robust solve leaves 0.1 of mu unused and then tries 0.2 (README "Robust grasps")."""
    plan = RobustSolveSettings()
    assert plan.friction_margin == 0.1 and plan.margin_ramp == (0.2,)


def test_margin_ramp_must_increase_within_0_and_1():
    """margin_ramp values must be numbers increasing within (0, 1)."""
    for margins in [(0.2, 0.1), (0.1, 1.0), (0.0,), (0.1, 0.1), ("a",)]:
        with pytest.raises(InputError, match=r"robust.margin_ramp must be increasing margins in \(0, 1\)"):
            RobustSolveSettings(margin_ramp=margins)
    described = RobustSolveSettings(margin_ramp=(0.2, 0.3), friction_margin=0.3).describe()
    assert described["margin_ramp"] == [0.2, 0.3]


def test_a_margin_stage_gets_at_most_its_factor_of_the_time_spent(monkeypatch):
    """The plain (4 iterations) and direct (5) stages take 2 s and 2.5 s: with margin_time_factor
    2 the margin stage's wall-clock limit is 9 s, the earlier stages keep the run's (none)."""
    limits = []

    def fake_solve(setup, q_start, *, robust=None, settings=None, **_):
        limits.append(settings.termination.time_limit_s)
        return _fake_result(str(len(limits)), True, 3 + len(limits))

    monkeypatch.setattr(solve_module, "solve_grasp", fake_solve)
    monkeypatch.setattr(robust_module, "warm_start_from", lambda result, n: (None, result.label, None))
    plan = RobustSolveSettings(friction_margin=0.1, margin_ramp=(0.2,), margin_time_factor=2.0)
    solve_from_plain(None, np.zeros(3), RobustSettings(scale=0.5, solve=plan), oracle=None,
                     settings=default_grasp_solver_settings())
    assert len(limits) == 3 and limits[0] == limits[1] == float("inf")
    np.testing.assert_allclose(limits[2], 2.0 * (2.0 + 2.5), rtol=1e-12)


@pytest.mark.parametrize("factor", [0.0, -1.0, float("nan"), True])
def test_a_bad_margin_time_factor_names_its_field(factor):
    with pytest.raises(InputError, match="margin_time_factor"):
        RobustSolveSettings(margin_time_factor=factor)


def _run_with_other_starts(monkeypatch, plan: RobustSolveSettings, holding: set, converging=None):
    """solve_from_plain with two other starts ("far", "side") and the capacity check scripted:
    the plain stages whose start label is in holding can hold the pushes; the plain stages whose
    label is in converging (default: all) converge, every robust stage converges. Returns (result,
    calls: (stage's setup, its start q's first entry, robust or not, warm start's label, its
    wall-clock limit))."""
    calls = []
    converging = {"first", "far", "side"} if converging is None else converging

    def fake_solve(setup, q_start, *, robust=None, x0=None, warm_start=None, settings=None, **_):
        label = setup if robust is None else f"robust from {warm_start[0]}"
        start = None if warm_start is None else warm_start[0]
        calls.append((setup, float(q_start[0]), robust is not None, start, settings.termination.time_limit_s))
        result = _fake_result(label, robust is not None or setup in converging, 3 + len(calls))
        result.problem = types.SimpleNamespace(setup=setup, q_start=q_start)
        result.q = q_start
        return result

    def fake_capacity(problem, q, distance, tolerance):
        holds = problem in holding
        return types.SimpleNamespace(holds=holds, describe=lambda: {"holds": holds})

    others = {1: ("far", np.ones(3), "far"), 2: ("side", np.full(3, 2.0), "side")}
    monkeypatch.setattr(solve_module, "solve_grasp", fake_solve)
    monkeypatch.setattr(robust_module, "warm_start_from", lambda result, n: (None, result.label, None))
    monkeypatch.setattr(robust_module, "RobustGraspProblem", lambda setup, q_start, robust: setup)
    monkeypatch.setattr(robust_module, "contact_capacity", fake_capacity)
    robust = RobustSettings(scale=0.5, solve=plan, other_starts=others.get)
    result = solve_from_plain("first", np.zeros(3), robust, oracle=None,
                              settings=default_grasp_solver_settings())
    return result, calls


def test_a_plain_grasp_that_cannot_hold_hands_over_to_the_first_other_start_that_can(monkeypatch):
    """The first plain grasp cannot hold, the far start's cannot either, the side start's can: the
    robust stages run in the side start's setup with its start as reference, from its plain grasp;
    the stages record each plain grasp's capacity and the other starts' labels."""
    plan = RobustSolveSettings(margin_ramp=(), other_starts_time_factor=10.0)
    result, calls = _run_with_other_starts(monkeypatch, plan, holding={"side"})
    assert [(c[0], c[1], c[2]) for c in calls] == [("first", 0.0, False), ("far", 1.0, False),
                                                     ("side", 2.0, False), ("side", 2.0, True)]
    assert calls[3][3] == "side"  # the direct stage starts from the side start's plain grasp
    assert [s["stage"] for s in result.stages] == ["plain", "plain far", "plain side"]
    assert [s["capacity"]["holds"] for s in result.stages] == [False, False, True]
    assert [s.get("start") for s in result.stages] == [None, "far", "side"]
    assert result.settings["robust"]["solve"]["other_plain_starts"] == 3


def test_a_plain_grasp_that_holds_tries_no_other_start(monkeypatch):
    """When the first plain grasp's contacts can hold, the robust stages start from it at once."""
    plan = RobustSolveSettings(margin_ramp=())
    result, calls = _run_with_other_starts(monkeypatch, plan, holding={"first"})
    assert [(c[0], c[2]) for c in calls] == [("first", False), ("first", True)]
    assert [s["stage"] for s in result.stages] == ["plain"] and result.stages[0]["capacity"]["holds"]


def test_when_no_other_start_holds_the_first_plain_grasp_is_kept(monkeypatch):
    """No plain grasp can hold (the far one does not even converge): after the other starts (at
    most other_plain_starts of them) the robust stages start from the first plain grasp."""
    plan = RobustSolveSettings(margin_ramp=(), other_plain_starts=1, other_starts_time_factor=10.0)
    result, calls = _run_with_other_starts(monkeypatch, plan, holding=set(), converging={"first"})
    assert [(c[0], c[2]) for c in calls] == [("first", False), ("far", False), ("first", True)]
    assert calls[2][3] == "first"
    assert "capacity" not in result.stages[1]  # a plain grasp that did not converge is not checked


def test_the_other_starts_share_a_time_bound(monkeypatch):
    """The first plain stage takes 2 s (4 iterations): with other_starts_time_factor 1 the far
    start's plain stage gets a 2 s limit, takes 2.5 s, and the side start is not tried."""
    plan = RobustSolveSettings(margin_ramp=())
    result, calls = _run_with_other_starts(monkeypatch, plan, holding={"side"})
    assert [(c[0], c[2]) for c in calls] == [("first", False), ("far", False), ("first", True)]
    assert calls[0][4] == float("inf") and calls[2][4] == float("inf")
    np.testing.assert_allclose(calls[1][4], 2.0, rtol=1e-12)


def test_other_plain_starts_0_checks_nothing(monkeypatch):
    """other_plain_starts = 0 is the solve as before: no capacity check, no other start."""
    plan = RobustSolveSettings(margin_ramp=(), other_plain_starts=0)
    result, calls = _run_with_other_starts(monkeypatch, plan, holding=set())
    assert [(c[0], c[2]) for c in calls] == [("first", False), ("first", True)]
    assert "capacity" not in result.stages[0]


@pytest.mark.parametrize("field, value", [("other_plain_starts", -1), ("other_plain_starts", 1.5),
                                          ("capacity_distance", 0.0), ("capacity_tolerance", float("inf")),
                                          ("other_starts_time_factor", 0.0)])
def test_bad_other_start_settings_name_their_field(field, value):
    with pytest.raises(InputError, match=field):
        RobustSolveSettings(**{field: value})


def test_every_stage_tells_the_callback_it_begins(monkeypatch):
    """A callback with new_stage (the restarts' stall detector) hears of each stage before it runs:
    plain, direct and the margin stage."""
    events = []

    def fake_solve(setup, q_start, *, robust=None, callback=None, **_):
        events.append("solve")
        return _fake_result(str(len(events)), True, 4)

    class Callback:
        def __call__(self, record, state):
            return False

        def new_stage(self):
            events.append("new stage")

    monkeypatch.setattr(solve_module, "solve_grasp", fake_solve)
    monkeypatch.setattr(robust_module, "warm_start_from", lambda result, n: (None, result.label, None))
    solve_from_plain(None, np.zeros(3), RobustSettings(scale=0.5), oracle=None,
                     settings=default_grasp_solver_settings(), callback=Callback())
    assert events == ["new stage", "solve"] * 3
