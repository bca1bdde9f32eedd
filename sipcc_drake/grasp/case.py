"""A grasp case as a user names it (robot, object, pose, start) turned into a ready setup."""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from sipcc_drake.errors import InputError, ModelError
from sipcc_drake.geometry.sdf_budget import SdfBudget
from sipcc_drake.grasp.approach_starts import approach_reference, approach_start, parse_approach_start
from sipcc_drake.grasp.auto_starts import ApproachCandidate, candidate_configuration, rank_candidates
from sipcc_drake.grasp.hand_palm import hand_opening, infer_hand_description, palm_spec
from sipcc_drake.grasp.settings import (
    ContactSettings,
    DiscretizationSettings,
    GraspSettings,
    default_grasp_solver_settings,
)
from sipcc_drake.grasp.setup import GraspSetup, build_grasp_setup
from sipcc_drake.grasp.starts import PalmSpec, StartSettings, joint_posture, start_configuration
from sipcc_drake.grasp.sweep_starts import MAX_GAP_M, circle_joints, circle_reference, circle_start
from sipcc_drake.json_file import json_type, read_json_file
from sipcc_drake.models import build_scene, resolve_object, resolve_robot
from sipcc_drake.models.base_reference import base_pose_in_world, rebase, reference_matrix, steep
from sipcc_drake.models.hand_description import HandDescription, load_hand_description
from sipcc_drake.models.hand_subtree import cut_to_subtree, hand_root_link
from sipcc_drake.models.self_collision import touching_pairs
from sipcc_drake.sipcc.settings import SipccSettings

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class GraspCase:
    """Everything that names one grasp problem; None fields take the robot's or object's defaults.

    object_pose: (x, y, z, roll, pitch, yaw) of the object frame in world, m and rad.
    start: "auto" (candidates around the object, grasp.auto_starts; a robot without a palm takes
    its named "close" start), "close", "far", "circle:ANGLE_DEG:GAP_M" (grasp.sweep_starts),
    "approach:AZIMUTH_DEG:ELEVATION_DEG:ROLL_DEG:GAP_M" (grasp.approach_starts), a named start of
    the robot's grasp sidecar, comma-separated q values, or a JSON file path.
    cloud_res, sdf_res: m (sdf_res given here or by the robot's grasp sidecar: every link at
    exactly that resolution; otherwise the paper's, within the grid budget, geometry.sdf_budget,
    so an unknown big robot still builds in minutes). package_paths:
    ``NAME=DIR`` strings, where packages named by the robot's package:// URIs live, searched
    first (models.packages lists what else is searched).
    hand: a hand description file (docs/hand.md); None: the robot's grasp sidecar, or for a robot
    that has none, a description inferred from its tree (PreparedCase.hand_inferred).
    """

    robot: str = "gripper"
    object: str = "sphere"
    mass: float | None = None
    com: tuple[float, float, float] | None = None
    friction: float | None = None
    object_pose: tuple[float, ...] | None = None
    start: str = "auto"
    cloud_res: float | None = None
    sdf_res: float | None = None
    seed: int = 0
    package_paths: tuple[str, ...] = ()
    hand: str | None = None


@dataclass
class PreparedCase:
    """A case with its models loaded, geometry built and start resolved."""

    case: GraspCase
    setup: GraspSetup
    q_start: np.ndarray
    palm: PalmSpec | None
    robot_defaults: dict
    #: the hand description used (given with case.hand, or inferred); None: the grasp sidecar's
    hand: HandDescription | None = None
    #: True when ``hand`` was inferred from the robot's tree (no --hand, no grasp sidecar)
    hand_inferred: bool = False
    #: with start "auto": the ranked approach candidates; the first is q_start's
    candidates: list[ApproachCandidate] = field(default_factory=list)
    #: builds a setup like ``setup`` with another base reference (None: world)
    _build: Callable | None = field(default=None, repr=False)

    def next_start(self, attempt: int) -> tuple[GraspSetup, np.ndarray, str] | None:
        """(setup, q, label) of auto candidate ``attempt`` for the restarts (grasp.restarts), or
        None when there is none (then the restart perturbs q_start).

        The candidate's base entries are measured about this case's setup when they are not
        steep there; else a setup is built whose base reference is the candidate's own orientation.
        """
        if attempt >= len(self.candidates) or self.palm is None:
            return None
        candidate = self.candidates[attempt]
        q = candidate_configuration(self.setup, self.palm, candidate, _standoff(self.robot_defaults),
                                    _back_off_along)
        setup = self.setup
        if setup.scene.robot.floating_base and steep(q[:6]) and self._build is not None:
            R_WF, _ = base_pose_in_world(q[:6], setup.scene.base_reference_R_W)
            fresh = self._build(R_WF)
            fresh.hand_report = setup.hand_report
            q = q.copy()
            q[:6] = rebase(q[:6], setup.scene.base_reference_R_W, fresh.scene.base_reference_R_W)
            setup = fresh
        logger.info("restart from start candidate %d: %s", attempt, candidate.label)
        return setup, q, candidate.label

    def describe(self) -> dict:
        """The case's fields as a plain dict (the JSON's settings.case)."""
        return dataclasses.asdict(self.case)

    def solver_settings(self, *, solver: str = "snopt", max_iters: int | None = None,
                        time_limit: float | None = None, guards: bool = True) -> SipccSettings:
        """The default solver settings, then the robot's ``solver_overrides``, then the given arguments.

        guards False: no guard points in the MPCCs, as in the paper (``--no-guards``).
        """
        base = apply_overrides(
            default_grasp_solver_settings(),
            self.robot_defaults.get("solver_overrides", {}),
            f"solver_overrides of {self.case.robot!r}",
        )
        termination = base.termination
        if max_iters is not None:
            if isinstance(max_iters, bool) or not isinstance(max_iters, (int, np.integer)) or max_iters < 1:
                raise InputError(f"must be a whole number >= 1, got {max_iters!r}", field="max_iters")
            termination = dataclasses.replace(termination, max_outer_iterations=int(max_iters))
        if time_limit is not None:
            seconds = _number(time_limit, "time_limit", field="time_limit")
            if not (math.isfinite(seconds) and seconds > 0):
                raise InputError(f"must be a finite number of seconds > 0 (omit it for no limit), "
                                 f"got {time_limit!r}", field="time_limit")
            termination = dataclasses.replace(termination, time_limit_s=seconds)
        mpcc = dataclasses.replace(base.mpcc, solver=solver)
        base = dataclasses.replace(base, termination=termination, mpcc=mpcc)
        if not guards:
            base = dataclasses.replace(base, guards=dataclasses.replace(base.guards, enabled=False))
        return base


def apply_overrides(settings, overrides: dict, where: str):
    """A copy of the frozen settings dataclass with ``overrides`` replaced, nested by field name.

    overrides: {field: value}, where a dataclass-valued field takes a dict of its own fields,
    e.g. ``{"termination": {"penetration_tolerance": 5e-4}, "mpcc": {"major_step_limit": 0.05}}``
    (the grasp sidecar's ``solver_overrides``: robot-specific tuning without touching the
    defaults of other robots). Values go through the dataclasses' own checks; an unknown
    field raises ModelError naming it and listing the known ones.
    """
    if not isinstance(overrides, dict):
        raise ModelError(f"{where}: expected a JSON object of settings fields, got {overrides!r}")
    fields = {f.name: f for f in dataclasses.fields(settings)}
    changes = {}
    for name, value in overrides.items():
        if name not in fields:
            raise ModelError(f"{where}: unknown field {name!r}; known: {sorted(fields)}")
        current = getattr(settings, name)
        if dataclasses.is_dataclass(current):
            changes[name] = apply_overrides(current, value, f"{where}.{name}")
        else:
            changes[name] = value
    try:
        return dataclasses.replace(settings, **changes)
    except (InputError, TypeError, ValueError) as e:
        raise ModelError(f"{where}: {e}") from e


def grasp_sidecar_path(description_path: Path) -> Path:
    """``<robot>.grasp.json`` beside the robot's description."""
    description_path = Path(description_path)
    return description_path.with_name(description_path.stem + ".grasp.json")


#: Largest distance of the object from the world origin, m: far beyond any robot's reach, and
#: small enough that squares of positions stay far from overflow.
MAX_OBJECT_DISTANCE = 100.0
#: Largest magnitude of an object pose angle, rad (as the floating base's roll and yaw bounds).
MAX_OBJECT_ANGLE = 2.0 * math.pi


def object_pose(values) -> RigidTransform:
    """X_WO of (x, y, z, roll, pitch, yaw), m and rad; identity for None.

    InputError (field ``object_pose``) unless 6 finite numbers with the translation within
    MAX_OBJECT_DISTANCE of the origin and each angle within +/-MAX_OBJECT_ANGLE.
    """
    if values is None:
        return RigidTransform()
    accepted = (f"must be 6 finite numbers x y z roll pitch yaw (m, rad) with |(x, y, z)| <= "
                f"{MAX_OBJECT_DISTANCE:g} m and each angle within +/-2*pi rad")
    try:
        pose = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError) as e:
        raise InputError(f"{accepted}, got {values!r}", field="object_pose") from e
    if pose.shape != (6,) or not np.all(np.isfinite(pose)):
        raise InputError(f"{accepted}, got {values!r}", field="object_pose")
    far = np.any(np.abs(pose[:3]) > MAX_OBJECT_DISTANCE) or np.linalg.norm(pose[:3]) > MAX_OBJECT_DISTANCE
    if far or np.any(np.abs(pose[3:]) > MAX_OBJECT_ANGLE):
        raise InputError(f"{accepted}, got {tuple(float(v) for v in pose)}", field="object_pose")
    return RigidTransform(RollPitchYaw(pose[3:]), pose[:3])


def _resolution(value, field: str) -> float | None:
    """A cloud_res or sdf_res given in the case (None: the default): a finite number > 0, m."""
    if value is None:
        return None
    metres = _number(value, field, field=field)
    if not (math.isfinite(metres) and metres > 0):
        raise InputError(f"must be a finite number of metres > 0, got {value!r}", field=field)
    return metres


def prepare_case(case: GraspCase, *, cache_dir: str | Path | None = None) -> PreparedCase:
    """Load the models, build the geometry and resolve the start of ``case``.

    The start is checked on the bare scene (no cloud, no SDF) before any geometry is built.
    """
    # the fields checked without a model first: a bad value fails before any loading
    cloud_res, sdf_res = _resolution(case.cloud_res, "cloud_res"), _resolution(case.sdf_res, "sdf_res")
    X_WO = object_pose(case.object_pose)
    hand = load_hand_description(case.hand) if case.hand is not None else None
    robot = resolve_robot(case.robot, package_paths=case.package_paths, cache_dir=cache_dir)
    if hand is not None and hand.root_link is not None:
        robot = cut_to_subtree(robot, hand.root_link, cache_dir,
                               where=f"hand description {str(hand.source)!r}: field 'root_link'")
    obj = resolve_object(case.object, mass=case.mass, com=case.com, friction=case.friction,
                         cache_dir=cache_dir)
    sidecar = grasp_sidecar_path(robot.description_path)
    defaults = _read_sidecar(sidecar) if hand is None else {}
    text = str(case.start).strip()
    needs_palm = text in ("auto", "close", "far") or parse_circle_start(text) is not None
    inferred = hand is None and not defaults and robot.floating_base and needs_palm
    inner = None  # the hand's root link inside a whole robot, found for an inferred description
    if inferred and Path(robot.description_path).suffix.lower() == ".urdf":
        inner = hand_root_link(Path(robot.description_path))
        if inner is not None:  # a hand at the end of an arm: the arm is cut away
            logger.info("robot %s: the hand below %r is used (the rest is cut away)", robot.name, inner)
            robot = cut_to_subtree(robot, inner, cache_dir)
    if hand is not None or inferred:  # the description's palm frame replaces the sidecar's base frame
        robot = dataclasses.replace(robot, base_frame_rpy=(0.0, 0.0, 0.0))
    probe = build_scene(robot, obj, X_WO, cache_dir=cache_dir)  # cheap: no cloud, no SDF
    if inferred:
        hand = infer_hand_description(probe)
        if inner is not None:  # the printed description says where the hand was cut
            hand = dataclasses.replace(hand, root_link=inner)
    if hand is not None:
        palm = palm_spec(hand, probe)
        defaults = _hand_defaults(hand)
    else:
        # Palm fields are optional: a robot with only named starts (the humanoid) has none.
        palm = PalmSpec.from_dict(defaults, sidecar) if "palm_normal_B" in defaults else None
        if palm is not None:
            opening = defaults.get("opening")
            opening = hand_opening(probe, palm, palm.joints["far"]) if opening is None else float(opening)
            palm = dataclasses.replace(palm, opening=opening)
    check_start(case.start, probe, palm, defaults)
    rest = [probe.default_q()]
    if palm is not None:
        rest.append(joint_posture(probe, probe.default_q(), palm.joints["far"], "open posture"))
    declared = sorted(tuple(sorted(p)) for p in hand.ignored_pairs()) if hand is not None else []
    paper = DiscretizationSettings()
    # a resolution the user or the robot's own sidecar gives is built as given (or refused); only
    # the paper's default, chosen for a hand, is fitted to the grid budget on a big robot
    chosen_sdf_res = sdf_res if sdf_res is not None else _sidecar_value(defaults, "sdf_res", sidecar, None)
    disc = DiscretizationSettings(
        cloud_res=cloud_res if cloud_res is not None
        else _sidecar_value(defaults, "cloud_res", sidecar, paper.cloud_res),
        sdf_res=sdf_res if sdf_res is not None
        else _sidecar_value(defaults, "sdf_res", sidecar, paper.sdf_res),
    )
    settings = GraspSettings(discretization=disc, contact=ContactSettings(friction=case.friction))
    rest_q = [np.asarray(q, dtype=float) for q in rest]

    def ignored(scene):  # touching at rest (base entries do not move links against each other)
        qs = [np.concatenate([scene.default_q()[:6], q[6:]]) if scene.robot.floating_base else q
              for q in rest_q]
        return sorted(set(touching_pairs(scene, qs)) | set(declared))

    unused = [probe]  # the probe scene serves the first setup measured about world

    def build(reference):
        scene = unused.pop() if reference is None and unused else None
        return build_grasp_setup(
            robot, obj, X_WO, settings, cache_dir=cache_dir, seed=case.seed,
            contact_link_names=defaults.get("contact_links"), base_reference_R_W=reference,
            clear_link_names=defaults.get("clear_links"), self_collision_ignore=ignored, scene=scene,
            sdf_budget=None if chosen_sdf_res is None
            else SdfBudget(max_total_nodes=None, max_link_nodes=None),
        )

    reference = start_reference(case.start, robot, palm) if robot.floating_base else None
    setup = build(reference)
    q_start = resolve_start(case.start, setup, palm, defaults)
    if robot.floating_base and steep(q_start[:6]):
        # a start facing steeply down or up: its base angles measured about its own orientation
        R_WF, _ = base_pose_in_world(q_start[:6], reference)
        logger.info("start %r has base pitch %.3g rad: its base is measured about its own orientation",
                    case.start, q_start[1])
        setup = build(R_WF)
        q_start = q_start.copy()
        q_start[:6] = rebase(q_start[:6], reference, setup.scene.base_reference_R_W)
    candidates = []
    if str(case.start).strip() == "auto" and palm is not None:
        candidates = rank_candidates(setup.cloud_W.points, palm.opening, palm.grip_in_palm())
    if hand is not None:
        setup.hand_report = {
            "description": hand.to_json(), "inferred": inferred,
            "file": None if hand.source is None else str(hand.source),
            "opening": palm.opening, "start_candidates": [c.to_json() for c in candidates],
        }
    elif candidates:
        setup.hand_report = {"description": None, "inferred": False, "file": None, "opening": palm.opening,
                             "start_candidates": [c.to_json() for c in candidates]}
    return PreparedCase(case=case, setup=setup, q_start=q_start, palm=palm, robot_defaults=defaults,
                        hand=hand, hand_inferred=inferred, candidates=candidates, _build=build)


def _hand_defaults(hand: HandDescription) -> dict:
    """The grasp-sidecar fields a hand description stands for (contact links, standoffs)."""
    out: dict = {}
    if hand.collision_link_names is not None:
        out["contact_links"] = list(hand.collision_link_names)
    if hand.clear_link_names:
        out["clear_links"] = list(hand.clear_link_names)
    for key in ("standoff", "far_extra_standoff"):
        if getattr(hand, key) is not None:
            out[key] = getattr(hand, key)
    return out


def _standoff(defaults: dict) -> float:
    return float(defaults.get("standoff", StartSettings.standoff))


def _back_off_along(setup: GraspSetup, q: np.ndarray, approach_W) -> np.ndarray:
    """back_off along approach_W with the default standoff (auto start candidates)."""
    return back_off(setup, q, StartSettings(approach_W=tuple(float(v) for v in approach_W)))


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
    _finite(_vector(values, len(names), "start", field="start"), "start", field="start")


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


#: Sidecar keys read under an older name too (sidecars written before the names were unified).
SIDECAR_OLD_NAMES = {"cloud_res": "cloud_spacing", "sdf_res": "sdf_resolution"}


def _sidecar_value(defaults: dict, key: str, path: Path, default):
    """The sidecar's ``key`` (or its older name, see SIDECAR_OLD_NAMES), else ``default``.

    ModelError naming the file when both names are given with different values.
    """
    old = SIDECAR_OLD_NAMES.get(key)
    if old in defaults and key in defaults and defaults[old] != defaults[key]:
        raise ModelError(f"grasp sidecar {str(path)!r} gives {key} = {defaults[key]!r} and its older "
                         f"name {old} = {defaults[old]!r}: keep {key} only")
    return defaults.get(key, defaults.get(old, default))


def _read_sidecar(path: Path) -> dict:
    """The grasp sidecar's fields ({} when the robot has none)."""
    if not path.is_file():
        return {}
    data = read_json_file(path, "grasp sidecar", ModelError)
    if not isinstance(data, dict):
        raise ModelError(f"grasp sidecar {path}: expected a JSON object, got {json_type(data)}")
    return data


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
        return candidate_configuration(setup, palm, first, _standoff(defaults), _back_off_along)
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
            standoff=float(defaults.get("standoff", StartSettings.standoff)),
            far_extra_standoff=float(defaults.get("far_extra_standoff", StartSettings.far_extra_standoff)),
        )
        q = start_configuration(text, scene, setup.cloud_W.points, setup.com_W, palm, start_settings)
        return back_off(setup, q, start_settings)
    path = Path(text)
    if path.suffix.lower() == ".json" or path.exists():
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
                q[names.index(name)] = _number(value, f"start file {path}: position {name!r}")
        else:
            q = _vector(values, len(names), f"start file {path}")
        q = _finite(q, f"start file {path}")
        if source_reference is not None or scene.base_reference_R_W is not None:
            q = q.copy()  # the same base pose in world, measured about this scene's reference
            q[:6] = rebase(q[:6], source_reference, scene.base_reference_R_W)
        return q
    try:
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError as e:
        choices = ", ".join(["auto", "close", "far", "circle:ANGLE_DEG:GAP_M", *sorted(named)])
        raise InputError(
            f"{text!r} is none of: {choices}, {len(names)} comma-separated numbers, a JSON file",
            field="start",
        ) from e
    q = _vector(values, len(names), "start", field="start")
    return _in_scene_reference(scene, _finite(q, "start", field="start"))


def _in_scene_reference(scene, q: np.ndarray) -> np.ndarray:
    """q whose base entries are in world terms, converted to the scene's base reference (if any)."""
    if scene.base_reference_R_W is None:
        return q
    q = q.copy()
    q[:6] = rebase(q[:6], None, scene.base_reference_R_W)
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


def _number(value, where: str, *, field: str | None = None) -> float:
    """float(value); InputError naming ``where`` (or, given a field, the field) if it is not a number."""
    if not isinstance(value, (bool, str)):
        try:
            return float(value)
        except (TypeError, ValueError, OverflowError):
            pass
    if field is not None:
        raise InputError(f"must be a number, got {value!r}", field=field)
    raise InputError(f"{where}: expected a number, got {value!r}")


def _vector(values, n: int, where: str, *, field: str | None = None) -> np.ndarray:
    """(n,) floats of values; InputError naming ``where`` (or the field) otherwise."""
    try:
        q = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError) as e:
        problem = f"must be {n} numbers, got {str(values)[:80]!r}"
        raise (InputError(problem, field=field) if field else InputError(f"{where}: {problem}")) from e
    if q.shape != (n,):
        problem = f"must be {n} numbers (one per position), got {q.size}"
        raise InputError(problem, field=field) if field else InputError(f"{where}: {problem}")
    return q


def _finite(q: np.ndarray, where: str, *, field: str | None = None) -> np.ndarray:
    """Return q itself; InputError naming ``where`` (or the field) and its NaN or inf entries."""
    if not np.all(np.isfinite(q)):
        bad = [i for i, v in enumerate(q) if not math.isfinite(v)]
        problem = f"has entries {bad} that are not finite (NaN or inf)"
        raise InputError(problem, field=field) if field else InputError(f"{where}: {problem}")
    return q


def back_off(setup: GraspSetup, q: np.ndarray, settings: StartSettings, max_steps: int = 50) -> np.ndarray:
    """Move a computed start away from the object until no link is closer than half the standoff.

    The palm pose keeps the palm clear, but flexed fingers of a wide object may
    still reach into it; a start is meant to be near, not inside.
    """
    approach = np.asarray(settings.approach_W, dtype=float)
    approach = approach / np.linalg.norm(approach)
    if setup.scene.base_reference_R_W is not None:  # base x, y, z are measured in the reference
        approach = setup.scene.base_reference_R_W.T @ approach
    base = [i for i, name in enumerate(setup.scene.q_names()) if name in ("base_x", "base_y", "base_z")]
    if len(base) != 3:
        return q
    q = q.copy()
    clearance = 0.5 * settings.standoff
    for _ in range(max_steps):
        _, g = setup.distance.deepest_points(q)
        worst = float(np.min(g))
        if worst >= clearance:
            break
        q[base] -= (clearance - worst + 1e-3) * approach
    return q


def _named_start(scene, spec: dict, where: str) -> np.ndarray:
    """q of a start written as {"base": [roll, pitch, yaw, x, y, z], "joints": {name: value}}."""
    names = scene.q_names()
    q = scene.default_q().copy()
    base = spec.get("base")
    if base is not None:
        base = _vector(base, 6, f"{where}: base")
        q[: 6] = base
    for name, value in spec.get("joints", {}).items():
        if name not in names:
            raise ModelError(f"{where}: unknown joint {name!r}")
        q[names.index(name)] = float(value)
    return _finite(q, where)
