"""A grasp case as a user names it (robot, object, pose, start) turned into a ready setup."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from sipcc_drake.errors import InputError, ModelError
from sipcc_drake.grasp.settings import DiscretizationSettings, GraspSettings, ContactSettings
from sipcc_drake.grasp.setup import GraspSetup, build_grasp_setup
from sipcc_drake.grasp.starts import PalmSpec, StartSettings, start_configuration
from sipcc_drake.models import resolve_object, resolve_robot
from sipcc_drake.sipcc.settings import SipccSettings
from sipcc_drake.grasp.solve import default_grasp_solver_settings


@dataclass(frozen=True)
class GraspCase:
    """Everything that names one grasp problem; None fields take the robot's or object's defaults.

    object_pose: (x, y, z, roll, pitch, yaw) of the object frame in world, m and rad.
    start: "close", "far", comma-separated q values, or a JSON file path.
    cloud_res, sdf_res: m.
    """

    robot: str = "gripper"
    object: str = "sphere"
    mass: float | None = None
    com: tuple[float, float, float] | None = None
    friction: float | None = None
    object_pose: tuple[float, ...] | None = None
    start: str = "close"
    cloud_res: float | None = None
    sdf_res: float | None = None
    seed: int = 0


@dataclass
class PreparedCase:
    """A case with its models loaded, geometry built and start resolved."""

    case: GraspCase
    setup: GraspSetup
    q_start: np.ndarray
    palm: PalmSpec | None
    robot_defaults: dict

    def describe(self) -> dict:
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
            if max_iters < 1:
                raise InputError(f"--max-iters must be >= 1, got {max_iters}")
            termination = dataclasses.replace(termination, max_outer_iterations=int(max_iters))
        if time_limit is not None:
            if not time_limit > 0:
                raise InputError(f"--time-limit must be > 0 seconds, got {time_limit}")
            termination = dataclasses.replace(termination, time_limit_s=float(time_limit))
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


def object_pose(values) -> RigidTransform:
    if values is None:
        return RigidTransform()
    values = np.asarray(values, dtype=float).ravel()
    if values.shape != (6,) or not np.all(np.isfinite(values)):
        raise InputError("object pose must be 6 finite numbers: x y z roll pitch yaw")
    return RigidTransform(RollPitchYaw(values[3:]), values[:3])


def prepare_case(case: GraspCase, *, cache_dir: str | Path | None = None) -> PreparedCase:
    """Load the models, build the geometry and resolve the start of ``case``."""
    robot = resolve_robot(case.robot)
    obj = resolve_object(case.object, mass=case.mass, com=case.com, friction=case.friction, cache_dir=cache_dir)
    sidecar = grasp_sidecar_path(robot.description_path)
    defaults = _read_sidecar(sidecar)
    # Palm fields are optional: a robot with only named starts (the humanoid) has none.
    palm = PalmSpec.from_dict(defaults, sidecar) if "palm_normal_B" in defaults else None
    paper = DiscretizationSettings()
    disc = DiscretizationSettings(
        cloud_spacing=case.cloud_res if case.cloud_res is not None
        else defaults.get("cloud_spacing", paper.cloud_spacing),
        sdf_resolution=case.sdf_res if case.sdf_res is not None
        else defaults.get("sdf_resolution", paper.sdf_resolution),
    )
    settings = GraspSettings(discretization=disc, contact=ContactSettings(friction=case.friction))
    setup = build_grasp_setup(
        robot, obj, object_pose(case.object_pose), settings, cache_dir=cache_dir, seed=case.seed,
        contact_link_names=defaults.get("contact_links"),
    )
    q_start = resolve_start(case.start, setup, palm, defaults)
    return PreparedCase(case=case, setup=setup, q_start=q_start, palm=palm, robot_defaults=defaults)


def _read_sidecar(path: Path) -> dict:
    """The grasp sidecar's fields ({} when the robot has none)."""
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ModelError(f"grasp sidecar {path} is not valid JSON: {e}") from e
    if not isinstance(data, dict):
        raise ModelError(f"grasp sidecar {path}: expected a JSON object, got {type(data).__name__}")
    return data


def resolve_start(start: str, setup: GraspSetup, palm: PalmSpec | None, defaults: dict) -> np.ndarray:
    """q of a start given as close/far, inline values or a JSON file."""
    scene = setup.scene
    names = scene.q_names()
    text = str(start).strip()
    named = defaults.get("starts", {})
    if text in named:
        return _named_start(scene, named[text], f"start {text!r} of {scene.robot.name}")
    if text in ("close", "far"):
        if palm is None:
            raise ModelError(
                f"robot {scene.robot.name!r} has no grasp sidecar "
                f"({grasp_sidecar_path(scene.robot.description_path)}): give --start as values or a JSON file"
            )
        start_settings = StartSettings(
            standoff=float(defaults.get("standoff", StartSettings.standoff)),
            far_extra_standoff=float(defaults.get("far_extra_standoff", StartSettings.far_extra_standoff)),
        )
        q = start_configuration(text, scene, setup.cloud_W.points, setup.com_W, palm, start_settings)
        return back_off(setup, q, start_settings)
    path = Path(text)
    if path.suffix.lower() == ".json" or path.is_file():
        if not path.is_file():
            raise InputError(f"start file {path} not found")
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise InputError(f"start file {path}: not valid JSON ({e})") from e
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
            return _finite(q, f"start file {path}")
        return _finite(_vector(values, len(names), f"start file {path}"), f"start file {path}")
    try:
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError as e:
        raise InputError(
            f"--start {text!r}: expected close, far, {len(names)} comma-separated numbers or a JSON file"
        ) from e
    return _finite(_vector(values, len(names), "--start"), "--start")


def _number(value, where: str) -> float:
    if isinstance(value, bool):
        raise InputError(f"{where}: expected a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError) as e:
        raise InputError(f"{where}: expected a number, got {value!r}") from e


def _vector(values, n: int, where: str) -> np.ndarray:
    try:
        q = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError) as e:
        raise InputError(f"{where}: expected {n} numbers, got {str(values)[:80]!r}") from e
    if q.shape != (n,):
        raise InputError(f"{where}: expected {n} configuration values, got {q.size}")
    return q


def _finite(q: np.ndarray, where: str) -> np.ndarray:
    if not np.all(np.isfinite(q)):
        bad = [i for i, v in enumerate(q) if not math.isfinite(v)]
        raise InputError(f"{where}: configuration entries {bad} are not finite (NaN or inf)")
    return q


def back_off(setup: GraspSetup, q: np.ndarray, settings: StartSettings, max_steps: int = 50) -> np.ndarray:
    """Move a computed start away from the object until no link is closer than half the standoff.

    The palm pose keeps the palm clear, but flexed fingers of a wide object may
    still reach into it; a start is meant to be near, not inside.
    """
    approach = np.asarray(settings.approach_W, dtype=float)
    approach = approach / np.linalg.norm(approach)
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
