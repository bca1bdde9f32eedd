"""hold_check: run a result's hold in one or more physics engines and gather the verdict."""

from __future__ import annotations

import dataclasses
import importlib
import logging
import time
from pathlib import Path
from typing import Callable

from sipcc_drake.errors import InputError
from sipcc_drake.physics.report import EngineRun, EngineVerdict, HoldReport
from sipcc_drake.physics.scene import HoldScene, scene_from_result
from sipcc_drake.physics.settings import HoldSettings

logger = logging.getLogger(__name__)

#: Engine name -> module holding its run_hold (imported only when the engine is asked for).
ENGINES = {
    "drake": "sipcc_drake.physics.drake_engine",
    "mujoco": "sipcc_drake.physics.mujoco_engine",
}


def engine_run_hold(name: str) -> Callable[..., dict]:
    """Return the run_hold of the engine called name (one of ENGINES); InputError if unknown or absent."""
    if name not in ENGINES:
        raise InputError(f"engine {name!r} is not one of {', '.join(sorted(ENGINES))}")
    try:
        module = importlib.import_module(ENGINES[name])
    except ImportError as e:
        raise InputError(f"engine {name!r} is not available here ({ENGINES[name]}: {e})") from e
    return module.run_hold


def engine_names(engine: str | list[str] | tuple[str, ...]) -> list[str]:
    """'drake', 'mujoco', 'both' (every engine) or a list of names, as a list of known names."""
    names = list(ENGINES) if engine == "both" else [engine] if isinstance(engine, str) else list(engine)
    for name in names:
        if name not in ENGINES:
            raise InputError(f"engine {name!r} is not one of {', '.join(sorted(ENGINES))} or 'both'")
    if not names:
        raise InputError("no engine given")
    return names


def hold_check(
    result: dict | str | Path | HoldScene,
    settings: HoldSettings | None = None,
    engine: str | list[str] = "drake",
    *,
    feed_forward: bool = True,
    control: bool = True,
    push: bool = False,
    html_path: Path | str | None = None,
) -> HoldReport:
    """Check the hold of a grasp result (a dict, a JSON file's path, or a HoldScene) in physics engines.

    feed_forward: the judged run presses with the result's contact forces (True) or holds q by
        PD alone (False). control: also run the other setting (without the pushes), which tells a
        cradle from a squeeze (HoldReport's kind). push: the judged run also does the pushes.
    html_path: write an HTML replay of the Drake engine's judged run there (needs engine drake).
    A robust result (scene.squeeze) is held with the squeeze gains (HoldSettings.held_as); the
    report's settings are the ones used.
    Raises InputError (bad result, unknown engine) or ModelError (robot or mesh unloadable).
    """
    start = time.perf_counter()
    settings = settings or HoldSettings()
    names = engine_names(engine)
    scene = result if isinstance(result, HoldScene) else scene_from_result(result)
    settings = settings.held_as(scene.squeeze)
    if html_path is not None and "drake" not in names:
        raise InputError(f"needs engine 'drake' (the HTML replays the Drake engine's run), got "
                         f"{', '.join(names)}", field="html_path")
    engines = {name: engine_run_hold(name) for name in names}  # every engine importable before any runs
    verdicts = []
    for name, run_hold in engines.items():
        if html_path is not None and name == "drake":
            from sipcc_drake.physics.replay import run_hold_with_html

            judged = run_hold_with_html(
                scene, settings, Path(html_path), feed_forward=feed_forward, push=push
            )
        else:
            judged = run_hold(scene, settings, feed_forward=feed_forward, push=push)
        judged_run = EngineRun.from_dict(judged)
        control_run = None
        if control:
            control_run = EngineRun.from_dict(
                run_hold(scene, settings, feed_forward=not feed_forward, push=False)
            )
        verdicts.append(EngineVerdict(name, judged_run, control_run))
    robot = scene.robot.urdf.stem if scene.robot is not None else "none"
    return HoldReport(
        source=scene.source,
        object_name=scene.object.name,
        robot_name=robot,
        verdicts=tuple(verdicts),
        settings=dataclasses.asdict(settings),
        push=push,
        joint_hold="squeeze" if settings.squeeze_hold(scene.squeeze) else "position",
        wall_time_s=time.perf_counter() - start,
    )
