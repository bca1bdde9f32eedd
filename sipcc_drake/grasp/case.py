"""A grasp case as a user names it (robot, object, pose, start) turned into a ready setup.

The case's start is resolved in grasp.case_start, the robot's grasp sidecar read in grasp.sidecar;
this module loads the models, picks the hand description and resolutions, and builds the setup.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from sipcc_drake.errors import InputError
from sipcc_drake.geometry.sdf_budget import SdfBudget
from sipcc_drake.grasp.auto_starts import ApproachCandidate, candidate_configuration, rank_candidates
from sipcc_drake.grasp.case_start import check_start, parse_circle_start, resolve_start, start_reference
from sipcc_drake.grasp.hand_palm import hand_opening, infer_hand_description, palm_spec
from sipcc_drake.grasp.input_values import as_number
from sipcc_drake.grasp.settings import (
    ContactSettings,
    DiscretizationSettings,
    GraspSettings,
    default_grasp_solver_settings,
)
from sipcc_drake.grasp.setup import GraspSetup, build_grasp_setup
from sipcc_drake.grasp.sidecar import (
    apply_overrides,
    grasp_sidecar_path,
    hand_defaults,
    read_sidecar,
    sidecar_standoff,
    sidecar_value,
)
from sipcc_drake.grasp.starts import PalmSpec, joint_posture
from sipcc_drake.models import build_scene, resolve_object, resolve_robot
from sipcc_drake.models.base_reference import base_pose_in_world, rebase, steep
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
        q = candidate_configuration(self.setup, self.palm, candidate, sidecar_standoff(self.robot_defaults))
        setup, q = self.placed(q)
        logger.info("restart from start candidate %d: %s", attempt, candidate.label)
        return setup, q, candidate.label

    def placed(self, q: np.ndarray) -> tuple[GraspSetup, np.ndarray]:
        """(setup, q) for a start q (n,) computed in this case's setup: the same when its base
        entries are not steep there; else a setup whose base reference is the start's own
        orientation, and q's base entries measured about it (the same pose in world)."""
        setup = self.setup
        if setup.scene.robot.floating_base and steep(q[:6]) and self._build is not None:
            R_WF, _ = base_pose_in_world(q[:6], setup.scene.base_reference_R_W)
            fresh = self._build(R_WF)
            fresh.hand_report = setup.hand_report
            q = np.array(q, dtype=float)
            q[:6] = rebase(q[:6], setup.scene.base_reference_R_W, fresh.scene.base_reference_R_W)
            setup = fresh
        return setup, q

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
            seconds = as_number(time_limit, "time_limit", field="time_limit")
            if not (math.isfinite(seconds) and seconds > 0):
                raise InputError(f"must be a finite number of seconds > 0 (omit it for no limit), "
                                 f"got {time_limit!r}", field="time_limit")
            termination = dataclasses.replace(termination, time_limit_s=seconds)
        mpcc = dataclasses.replace(base.mpcc, solver=solver)
        base = dataclasses.replace(base, termination=termination, mpcc=mpcc)
        if not guards:
            base = dataclasses.replace(base, guards=dataclasses.replace(base.guards, enabled=False))
        return base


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
    metres = as_number(value, field, field=field)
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
    defaults = read_sidecar(sidecar) if hand is None else {}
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
        defaults = hand_defaults(hand)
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
    chosen_sdf_res = sdf_res if sdf_res is not None else sidecar_value(defaults, "sdf_res", sidecar, None)
    disc = DiscretizationSettings(
        cloud_res=cloud_res if cloud_res is not None
        else sidecar_value(defaults, "cloud_res", sidecar, paper.cloud_res),
        sdf_res=sdf_res if sdf_res is not None
        else sidecar_value(defaults, "sdf_res", sidecar, paper.sdf_res),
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
