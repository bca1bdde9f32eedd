"""A start read from a JSON file (a start written by hand, or the result of an earlier run).

Such a file may come from another robot or from a run measured about another base reference,
so it is checked against the scene and its base entries re-expressed before it is used.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sipcc_drake.errors import InputError
from sipcc_drake.grasp.input_values import as_number, as_vector, check_finite
from sipcc_drake.json_file import json_type, read_json_file
from sipcc_drake.models.base_reference import rebase, reference_matrix


def read_start_file(path: Path, scene) -> np.ndarray:
    """q of a JSON start file, its base entries measured about ``scene``'s base reference.

    The file holds ``q_vector`` or ``q`` (a list, or {position name: value}), or is that value
    itself; a sipcc-grasp result is one. Its base entries are measured about its own
    ``base_reference_R_W`` (world if it has none) and converted (the same base pose in world).
    InputError when it is written for another robot or a value is not a finite number.
    """
    names = scene.q_names()
    data = read_json_file(path, "start file")
    source_reference = None
    if isinstance(data, dict):
        _check_start_robot(data, path, scene)
        source_reference = _start_file_reference(data, path, scene)
    if isinstance(data, dict) and "q_vector" in data:
        values = data["q_vector"]
    elif isinstance(data, dict) and "q" in data:
        values = data["q"]
    else:
        values = data
    if isinstance(values, dict):
        q = scene.default_q().copy()
        for name, value in values.items():
            if name not in names:
                raise InputError(f"start file {path}: unknown position {name!r}; known: {names}")
            q[names.index(name)] = as_number(value, f"start file {path}: position {name!r}")
    else:
        q = as_vector(values, len(names), f"start file {path}")
    q = check_finite(q, f"start file {path}")
    if source_reference is not None or scene.base_reference_R_W is not None:
        q = q.copy()  # the same base pose in world, measured about this scene's reference
        q[:6] = rebase(q[:6], source_reference, scene.base_reference_R_W)
    return q


def _start_file_reference(data: dict, path: Path, scene) -> np.ndarray | None:
    """The start file's ``base_reference_R_W`` (None: absent, null or the identity).

    InputError if it is malformed, or set (not the identity) for a robot without a floating base.
    """
    value = data.get("base_reference_R_W")
    if value is None:
        return None
    reference = reference_matrix(value, f"start file {str(path)!r}: base_reference_R_W")
    if reference is not None and not scene.robot.floating_base:
        raise InputError(f"start file {str(path)!r} has a base_reference_R_W, but robot "
                         f"{scene.robot.name!r} has no floating base to measure about it")
    return reference


def _check_start_robot(data: dict, path: Path, scene) -> None:
    """Refuse a start file written for another robot.

    Its ``robot`` (a name, or {"name", "urdf"} as in a sipcc-grasp result) and ``q_names``,
    when present, must be this robot's.
    """
    names = scene.q_names()
    ours = f"{scene.robot.name!r} ({scene.robot.description_path})"
    robot = data.get("robot")
    their_name = robot.get("name") if isinstance(robot, dict) else robot
    if their_name is not None and their_name != scene.robot.name:
        theirs = repr(their_name)
        if isinstance(robot, dict) and robot.get("urdf"):
            theirs += f" ({robot['urdf']})"
        raise InputError(f"start file {str(path)!r} is a start of robot {theirs}, not of {ours}")
    their_names = data.get("q_names")
    if their_names is None or their_names == names:
        return
    if not isinstance(their_names, list):
        raise InputError(f"start file {str(path)!r}: q_names must be a list of position names, "
                         f"got {json_type(their_names)}")
    if len(their_names) != len(names):
        raise InputError(f"start file {str(path)!r} has q_names of {len(their_names)} positions; "
                         f"robot {ours} has {len(names)}: {names}")
    differ = [(t, o) for t, o in zip(their_names, names) if t != o]
    raise InputError(f"start file {str(path)!r} has q_names that are not those of robot {ours}: "
                     f"{len(differ)} of {len(names)} differ, e.g. {differ[0][0]!r} where the robot has "
                     f"{differ[0][1]!r}")
