"""Reading a saved grasp result (docs/result_schema.md) for drawing: checks, scene, frames.

Only the fields drawing needs are required: robot.urdf, object.mesh, object.X_WO, q_names,
q_vector, contacts (and object.mass, to rebuild the scene). Optional fields used when present:
top-level ``q_start`` (the start configuration), ``base_reference_R_W`` (what the base
entries of every q are measured about; the identity without it) and, per ``history`` entry, ``q_vector`` and
``index_points`` (a list like ``contacts``, for every index point of that iteration): with them
the recording animates every outer iteration; without them it shows the start (if known) and
the final pose.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.math import RigidTransform

from sipcc_drake.errors import InputError
from sipcc_drake.models import Scene, build_scene, resolve_object, resolve_robot
from sipcc_drake.models.base_reference import reference_matrix
from sipcc_drake.viz.frames import GraspFrame, frame_from_contacts, iteration_label

REQUIRED_FIELDS = ("robot.urdf", "object.mesh", "object.X_WO", "q_names", "q_vector", "contacts")


def load_result_json(path: str | os.PathLike) -> dict[str, Any]:
    """The parsed result at ``path``, checked by check_result_json; InputError if unusable."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"result file {str(path)!r} does not exist (or is not a file); "
                         "expected a grasp result JSON (GraspResult.to_json, as sipcc-grasp writes)")
    try:
        data = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(f"result file {str(path)!r} is not valid JSON: {e}") from e
    check_result_json(data, str(path))
    return data


def _field(data: dict, dotted: str) -> Any:
    value: Any = data
    for key in dotted.split("."):
        if not isinstance(value, dict) or key not in value:
            raise KeyError(dotted)
        value = value[key]
    return value


def check_result_json(data: Any, source: str = "result") -> None:
    """Raise InputError naming the field when ``data`` lacks what drawing needs."""
    if not isinstance(data, dict):
        raise InputError(f"{source}: a result must be a JSON object, got {type(data).__name__}")
    missing = []
    for name in REQUIRED_FIELDS:
        try:
            _field(data, name)
        except KeyError:
            missing.append(name)
    if missing:
        raise InputError(f"{source}: missing field(s) {', '.join(missing)}; a result needs "
                         f"{', '.join(REQUIRED_FIELDS)} (docs/result_schema.md)")
    for name in ("robot.urdf", "object.mesh"):
        if not isinstance(_field(data, name), str) or not _field(data, name):
            raise InputError(f"{source}: {name} must be a file path (a string), got {_field(data, name)!r}")
    names = data["q_names"]
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise InputError(f"{source}: q_names must be a list of position names (strings), "
                         f"got {str(names)[:80]}")
    q = data["q_vector"]
    if not isinstance(q, list) or len(q) != len(data["q_names"]) or not all(_finite(v) for v in q):
        raise InputError(f"{source}: q_vector must be {len(data['q_names'])} finite numbers "
                         "(one per q_names entry)")
    X = _pose_or_none(data["object"]["X_WO"])
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise InputError(f"{source}: object.X_WO must be a 4x4 list of finite numbers (row-major pose)")
    if not isinstance(data["contacts"], list):
        raise InputError(f"{source}: contacts must be a list")
    _check_optional_fields(data, source)


def _check_optional_fields(data: dict, source: str) -> None:
    """InputError naming the field when one that drawing reads, if present, is malformed."""
    obj = data["object"]
    mass = obj.get("mass")
    if mass is not None and not (_finite(mass) and mass > 0):
        raise InputError(f"{source}: object.mass must be a finite number > 0 (kg), got {mass!r}")
    com = obj.get("com_W")
    if com is not None and not (isinstance(com, list) and len(com) == 3 and all(_finite(v) for v in com)):
        raise InputError(f"{source}: object.com_W must be 3 finite numbers (m, world frame), got {com!r}")
    friction = data.get("friction")
    if friction is not None and not (_finite(friction) and friction >= 0):
        raise InputError(f"{source}: friction must be a finite number >= 0, got {friction!r}")
    for name in ("metrics", "robot", "object"):
        if name in data and not isinstance(data[name], dict):
            raise InputError(f"{source}: {name} must be a JSON object, got {data[name]!r:.80}")
    history = data.get("history")
    if history is None:
        return
    if not isinstance(history, list):
        raise InputError(f"{source}: history must be a list of iteration entries, got {history!r:.80}")
    for i, entry in enumerate(history):
        if not isinstance(entry, dict):
            raise InputError(f"{source}: history[{i}] must be a JSON object, got {entry!r:.80}")
        k = entry.get("k")
        if k is not None and (isinstance(k, bool) or not isinstance(k, int)):
            raise InputError(f"{source}: history[{i}].k must be a whole number (the iteration), got {k!r}")


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _pose_or_none(value: Any) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        return np.zeros(0)


def object_pose(data: dict) -> RigidTransform:
    """X_WO of a checked result."""
    return RigidTransform(np.asarray(data["object"]["X_WO"], dtype=float))


def scene_from_result_json(data: dict, package_paths=()) -> Scene:
    """The result's robot and object rebuilt as a Drake scene (ModelError if a file is gone).

    package_paths: ``NAME=DIR`` strings searched first for the robot's package:// URIs, then
    the result's own ``robot.package_paths``. Raises InputError when the rebuilt robot's
    positions are not the result's q_names.
    """
    packages = list(package_paths)
    for entry in data["robot"].get("package_paths") or []:
        if isinstance(entry, (list, tuple)) and len(entry) == 2 and Path(str(entry[1])).is_dir():
            packages.append(f"{entry[0]}={entry[1]}")
    robot = resolve_robot(data["robot"]["urdf"], package_paths=packages)
    obj_data = data["object"]
    com_O = None
    if "com_W" in obj_data:
        com_O = object_pose(data).inverse().multiply(np.asarray(obj_data["com_W"], dtype=float))
    mass = obj_data.get("mass")
    try:
        obj = resolve_object(obj_data["mesh"], mass=1.0 if mass is None else mass, com=com_O,
                             friction=data.get("friction"))
    except InputError as e:  # name the result's field, not resolve_object's argument
        fields = {"mass": "object.mass", "com": "object.com_W (in the object frame)", "friction": "friction"}
        if e.field not in fields:
            raise
        raise InputError(f"result's {e.named(fields[e.field])}") from e
    reference = data.get("base_reference_R_W")
    if reference is not None:
        reference = reference_matrix(reference, "result's base_reference_R_W")
    scene = build_scene(robot, obj, object_pose(data), base_reference_R_W=reference)
    if list(scene.q_names()) != list(data["q_names"]):
        raise InputError(f"result's q_names {data['q_names']} do not match the positions of the robot "
                         f"{data['robot']['urdf']} ({scene.q_names()})")
    return scene


def _metrics_label(k: int | str, entry: dict, frame: GraspFrame, all_points: bool = True) -> str:
    """all_points: the frame holds every index point (history), not only the loaded ones (contacts)."""
    keys = {"merit": "merit", "penetration": "penetration", "gap": "gap", "balance": "balance_residual"}
    metrics = {name: entry[key] for name, key in keys.items() if key in entry}
    metrics["carrying"] = int(frame.carrying.sum())
    if all_points:
        metrics["index"] = len(frame.points_W)
    return iteration_label(k, metrics)


def final_frame_from_json(data: dict) -> GraspFrame:
    """The final pose and its contacts, labelled with the status and the final metrics."""
    frame = frame_from_contacts(data["q_vector"], data["contacts"], where="contacts")
    metrics = data.get("metrics", {})
    entry = {"penetration": metrics.get("penetration_m"), "gap": metrics.get("complementarity_gap"),
             "balance_residual": metrics.get("balance_residual")}
    entry = {k: v for k, v in entry.items() if v is not None}
    title = f"FINAL {str(data.get('status', '')).upper()}".strip()
    frame.label = _metrics_label(title, entry, frame, all_points=False)
    frame.k = None
    return frame


def frames_from_result_json(data: dict) -> list[GraspFrame]:
    """Start (if q_start), every history entry with q_vector (and index_points), then the final frame."""
    frames = []
    nq = len(data["q_names"])
    start = data.get("q_start")
    if isinstance(start, list) and len(start) == nq and all(_finite(v) for v in start):
        frames.append(GraspFrame.pose_only(start, label="START", k=-1))
    for i, entry in enumerate(data.get("history") or []):
        if not isinstance(entry, dict):
            continue
        q = entry.get("q_vector")
        if not (isinstance(q, list) and len(q) == nq and all(_finite(v) for v in q)):
            continue
        k = int(entry.get("k", i))
        frame = frame_from_contacts(q, entry.get("index_points") or [], k=k,
                                    where=f"history[{i}].index_points")
        frame.label = _metrics_label(k, entry, frame)
        frames.append(frame)
    frames.append(final_frame_from_json(data))
    return frames
