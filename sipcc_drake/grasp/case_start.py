"""The start of a grasp case, as the user names it, checked and resolved to q.

A start is "auto", "close", "far", "circle:...", "approach:...", a named start of the robot's
grasp sidecar, inline q values or a JSON start file (GraspCase.start lists them). It is checked
on the bare scene before any geometry is built (check_start), so a typo costs no SDF build, and
resolved once the setup exists (resolve_start).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sipcc_drake.errors import InputError, ModelError
from sipcc_drake.grasp.approach_starts import approach_reference, approach_start, parse_approach_start
from sipcc_drake.grasp.auto_starts import candidate_configuration, rank_candidates
from sipcc_drake.grasp.input_values import as_vector, check_finite
from sipcc_drake.grasp.setup import GraspSetup
from sipcc_drake.grasp.sidecar import grasp_sidecar_path, sidecar_standoff
from sipcc_drake.grasp.start_file import read_start_file
from sipcc_drake.grasp.starts import PalmSpec, StartSettings, back_off, joint_posture, start_configuration
from sipcc_drake.grasp.sweep_starts import MAX_GAP_M, circle_joints, circle_reference, circle_start
from sipcc_drake.json_file import read_json_file
from sipcc_drake.models.base_reference import rebase, reference_matrix


def check_start(start: str, scene, palm: PalmSpec | None, defaults: dict) -> None:
    """Check a start on the bare scene, before any geometry is built (InputError / ModelError).

    A start that needs the palm (auto, close, far, circle) needs one, and its postures must name
    the robot's joints; inline values must be one finite number per position of q; a named start
    must name the robot's positions. Start files are read and checked when resolved.
    """
    text = str(start).strip()
    names = scene.q_names()
    named = defaults.get("starts", {})
    if text in named:
        _named_start(scene, named[text], f"start {text!r} of {scene.robot.name}")
        return
    if text == "auto" and palm is None:
        if "close" in named:
            return
        raise ModelError(f"start 'auto' of robot {scene.robot.name!r} needs a palm (a hand description, "
                         f"--hand, docs/hand.md) or a named 'close' start; give the start as {len(names)} "
                         "comma-separated values or a JSON file")
    if text in ("auto", "close", "far") or parse_circle_start(text) is not None:
        if palm is None:
            return  # resolve_start words the error (it names the sidecar)
        for kind in ("close", "far"):
            joint_posture(scene, scene.default_q(), palm.joints[kind], f"{kind} posture")
        return
    path = Path(text)
    if path.suffix.lower() == ".json" or path.exists():
        return
    try:
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        return  # resolve_start words the error, listing the choices
    check_finite(as_vector(values, len(names), "start", field="start"), "start", field="start")


def parse_circle_start(text: str) -> tuple[float, float] | None:
    """(angle_deg, gap_m) of a start ``circle:ANGLE_DEG:GAP_M``; None if it is not ``circle:...``.

    InputError (field ``start``) naming what is accepted when it starts with ``circle`` but is
    not two finite numbers with 0 <= GAP_M <= MAX_GAP_M.
    """
    text = str(text).strip()
    if text.split(":", 1)[0].strip().lower() != "circle":
        return None
    accepted = (f"circle:ANGLE_DEG:GAP_M, with ANGLE_DEG a finite number of degrees (0 = palm facing "
                f"+x with the lone finger on top, 90 = palm above facing down) and GAP_M the gap from "
                f"the object to the nearest link in metres, 0 <= GAP_M <= {MAX_GAP_M:g} "
                f"(e.g. circle:90:0.005)")
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError(text)
        angle, gap = float(parts[1]), float(parts[2])
    except ValueError as e:
        raise InputError(f"{text!r} is not {accepted}", field="start") from e
    if not (math.isfinite(angle) and math.isfinite(gap) and 0.0 <= gap <= MAX_GAP_M):
        raise InputError(f"{text!r} is not {accepted}", field="start")
    return angle, gap


def start_reference(start: str, robot, palm: PalmSpec | None) -> np.ndarray | None:
    """The base reference R_WP a start asks for before the scene is built (None: world).

    A circle start: its own orientation (grasp.sweep_starts), so its base angles are 0. A JSON
    start file with ``base_reference_R_W`` (a result of a run that had one): that reference, so
    its q_vector continues exactly. Every other start: None (a steep one is re-expressed after it
    is resolved, see prepare_case).
    """
    circle = parse_circle_start(start)
    if circle is not None:
        return None if palm is None else reference_matrix(
            circle_reference(robot.base_frame_rpy, palm, circle[0]), "circle start reference")
    approach = parse_approach_start(start)
    if approach is not None:
        return None if palm is None else reference_matrix(
            approach_reference(robot.base_frame_rpy, palm, approach), "approach start reference")
    path = Path(str(start).strip())
    if path.suffix.lower() == ".json" and path.is_file():
        data = read_json_file(path, "start file")
        if isinstance(data, dict) and data.get("base_reference_R_W") is not None:
            where = f"start file {str(path)!r}: base_reference_R_W"
            return reference_matrix(data["base_reference_R_W"], where)
    return None


def resolve_start(start: str, setup: GraspSetup, palm: PalmSpec | None, defaults: dict) -> np.ndarray:
    """q of a start given as close/far/circle, a named start, inline values or a JSON file.

    The base entries of the result are measured about the setup's base reference. Inline values
    and named starts give them in world terms (no reference); a JSON file about its
    ``base_reference_R_W`` (world if it has none); both are converted (the same pose in world).
    """
    scene = setup.scene
    names = scene.q_names()
    text = str(start).strip()
    named = defaults.get("starts", {})
    if text == "auto" and palm is None and "close" in named:
        text = "close"  # a robot with named starts and no palm (the humanoid)
    if text in named:
        q = _named_start(scene, named[text], f"start {text!r} of {scene.robot.name}")
        return _in_scene_reference(scene, q)
    if text == "auto" and palm is not None:
        first = rank_candidates(setup.cloud_W.points, palm.opening, palm.grip_in_palm())[0]
        return candidate_configuration(setup, palm, first, sidecar_standoff(defaults))
    circle = parse_circle_start(text)
    approach = parse_approach_start(text)
    if text in ("auto", "close", "far") or circle is not None or approach is not None:
        if palm is None:
            sidecar = grasp_sidecar_path(scene.robot.description_path)
            state = "lacks them" if sidecar.is_file() else "is absent"
            raise ModelError(
                f"start {text!r} of robot {scene.robot.name!r} needs the palm fields (palm_normal_B, ...) "
                f"of its grasp sidecar {str(sidecar)!r}, which {state}; "
                f"give the start as {len(names)} comma-separated values or a JSON file"
            )
        if circle is not None:
            joints = circle_joints(defaults, palm, f"grasp sidecar of {scene.robot.name!r}")
            return circle_start(setup, palm, *circle, joints=joints)
        if approach is not None:  # any side, like a circle start: the same pre-grasp posture
            joints = circle_joints(defaults, palm, f"grasp sidecar of {scene.robot.name!r}")
            return approach_start(setup, palm, approach, joints=joints)
        start_settings = StartSettings(
            standoff=sidecar_standoff(defaults),
            far_extra_standoff=float(defaults.get("far_extra_standoff", StartSettings.far_extra_standoff)),
        )
        q = start_configuration(text, scene, setup.cloud_W.points, setup.com_W, palm, start_settings)
        return back_off(setup, q, start_settings)
    path = Path(text)
    if path.suffix.lower() == ".json" or path.exists():
        return read_start_file(path, scene)
    try:
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError as e:
        choices = ", ".join(["auto", "close", "far", "circle:ANGLE_DEG:GAP_M", *sorted(named)])
        raise InputError(
            f"{text!r} is none of: {choices}, {len(names)} comma-separated numbers, a JSON file",
            field="start",
        ) from e
    q = as_vector(values, len(names), "start", field="start")
    return _in_scene_reference(scene, check_finite(q, "start", field="start"))


def _in_scene_reference(scene, q: np.ndarray) -> np.ndarray:
    """q whose base entries are in world terms, converted to the scene's base reference (if any)."""
    if scene.base_reference_R_W is None:
        return q
    q = q.copy()
    q[:6] = rebase(q[:6], None, scene.base_reference_R_W)
    return q


def _named_start(scene, spec: dict, where: str) -> np.ndarray:
    """q of a start written as {"base": [roll, pitch, yaw, x, y, z], "joints": {name: value}}."""
    names = scene.q_names()
    q = scene.default_q().copy()
    base = spec.get("base")
    if base is not None:
        base = as_vector(base, 6, f"{where}: base")
        q[: 6] = base
    for name, value in spec.get("joints", {}).items():
        if name not in names:
            raise ModelError(f"{where}: unknown joint {name!r}")
        q[names.index(name)] = float(value)
    return check_finite(q, where)
