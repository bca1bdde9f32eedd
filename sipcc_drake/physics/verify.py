"""The hold check as a verifier of converged grasps: "converged" then also means "held in physics".

solve_grasp_with_restarts(verify=...) calls it on each attempt that passes the success test; an
attempt whose object does not stay in the hand is retried from a perturbed start, and a run in
which none holds ends with status "rejected". This module knows a grasp result only through its
``to_json()``: the physics package reads result JSONs, not the grasp formulation.

sipcc-grasp and sipcc-batch run it by default (table1 too, its own way); the library's
solve_grasp and solve_grasp_with_restarts do not: they promise the paper's success test only.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sipcc_drake.errors import InputError, SipccError
from sipcc_drake.physics.hold import engine_names, engine_run_hold, hold_check
from sipcc_drake.physics.settings import HoldSettings


def require_engines(engine: str) -> list[str]:
    """The engine names of engine ("drake", "mujoco", "both"); InputError (field "engine") when
    one is unknown or not installed here, so that an app can refuse it before any geometry."""
    names = engine_names(engine)
    for name in names:
        try:
            engine_run_hold(name)
        except InputError as e:
            extra = "; MuJoCo is the 'physics' extra (pip install 'sipcc_drake[physics]')" \
                if name == "mujoco" else ""
            raise InputError(f"{e.problem.removeprefix('engine ')}{extra}", field="engine") from e
    return names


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
    case: recorded in the result's settings.case, as the apps do. An engine that is unknown or
    not installed (MuJoCo is an extra; Drake's needs only pydrake) is an InputError (field
    "engine") here, before any solve. A check that cannot run on a result (a model an engine
    refuses) rejects nothing: held is False only when physics said so, and the report says why it
    did not run. A robust result (it names hold_contacts) is pressed with its squeeze, its joints
    held with the squeeze gains, exactly as sipcc-hold checks it.
    """
    require_engines(engine)  # a bad or absent engine fails here, before any solve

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


def record_hold_check(data: dict, enabled: bool, engine: str | None = None, push: bool = False) -> dict:
    """Say in a result JSON whether the hold check ran: settings.hold_check (bool), hold_engine
    and hold_push (null without the check), and "hold": null when no check judged the returned
    attempt (the check was off, or the attempt did not converge). Returns data."""
    data["settings"].update(hold_check=bool(enabled), hold_engine=engine if enabled else None,
                            hold_push=bool(push) if enabled else None)
    data.setdefault("hold", None)
    return data
