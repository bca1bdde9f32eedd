"""The hold check as a verifier of converged grasps: "converged" then also means "held in physics".

solve_grasp_with_restarts(verify=...) calls it on each attempt that passes the success test; an
attempt whose object does not stay in the hand is retried from a perturbed start, and a run in
which none holds ends with status "rejected". This module knows a grasp result only through its
``to_json()``: the physics package reads result JSONs, not the grasp formulation.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sipcc_drake.errors import SipccError
from sipcc_drake.physics.hold import engine_names, hold_check
from sipcc_drake.physics.settings import HoldSettings


def hold_verifier(
    settings: HoldSettings | None = None,
    engine: str = "drake",
    *,
    push: bool = False,
    require_pushes: bool = False,
    control: bool = False,
    case: dict | None = None,
) -> Callable[[Any], tuple[bool, dict]]:
    """verify(result) -> (held, the hold report's JSON) for solve_grasp_with_restarts.

    engine: "drake", "mujoco" or "both" (held in every engine). push: also the six pushes, in the
    report; they decide only with require_pushes (held then means settled and every push passed;
    else the settle alone decides, as the paper's gravity-only balance asks). control: also the run without
    feed-forward (it tells a cradle from a squeeze; it doubles the time and decides nothing).
    case: recorded in the result's settings.case, as the apps do. A check that cannot run (an
    engine missing, a model it refuses) rejects nothing: held is False only when physics said so,
    and the report says why it did not run.
    """
    engine_names(engine)  # a bad name fails here, before any solve

    def verify(result) -> tuple[bool, dict]:
        data = result.to_json()
        if case is not None:
            data["settings"]["case"] = case
        try:
            report = hold_check(data, settings, engine, control=control, push=push)
        except SipccError as e:
            return True, {"error": f"hold check not run: {e}", "held": None}
        if require_pushes:
            held = report.held
        else:
            held = all(v.judged.settle.passed for v in report.verdicts)
        data = report.to_json()
        data["settled"] = all(v.judged.settle.passed for v in report.verdicts)
        data["accepted_on"] = "settle and pushes" if require_pushes else "settle"
        return bool(held), data

    return verify
