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
