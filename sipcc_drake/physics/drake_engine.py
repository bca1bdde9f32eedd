"""The Drake engine of the hold check: run_hold (engine_contract.md) on a SAP hydroelastic plant."""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator

from sipcc_drake.physics.drake_model import DrakeHoldModel, build_hold_model
from sipcc_drake.physics.scene import HoldScene, scene_from_result
from sipcc_drake.physics.settings import HoldSettings

logger = logging.getLogger(__name__)

ENGINE = "drake"

#: A phase stops early once the object has moved this many times its translation limit: it is lost.
LOST_FACTOR = 10.0

#: The object's pose is sampled this often to measure motion, drift and maxima, s.
SAMPLE_PERIOD_S = 0.01

#: The trace kept in the result samples the motion this often, s.
TRACE_PERIOD_S = 0.05

#: Push directions, in order (engine_contract.md).
PUSH_DIRECTIONS = (
    ("+x", (1, 0, 0)),
    ("-x", (-1, 0, 0)),
    ("+y", (0, 1, 0)),
    ("-y", (0, -1, 0)),
    ("+z", (0, 0, 1)),
    ("-z", (0, 0, -1)),
)


@dataclass
class PhaseMotion:
    """The object's motion over one phase, relative to the phase's start (m, degrees, s)."""

    translation_m: float
    rotation_deg: float
    max_translation_m: float
    max_rotation_deg: float
    drift_translation_m: float
    drift_rotation_deg: float
    duration_s: float
    lost: bool
    failure: str | None
    #: (t, translation, rotation) samples every TRACE_PERIOD_S from the phase's start (s, m, degrees)
    trace: list


def run_hold(
    scene: HoldScene | dict,
    settings: HoldSettings,
    *,
    feed_forward: bool,
    push: bool,
    visualize=None,
    on_simulator=None,
) -> dict:
    """Simulate the hold of scene with Drake and return the contract's dict (engine_contract.md).

    visualize: see build_hold_model (the HTML replay adds a Meshcat visualizer through it).
    on_simulator: None, or a callable (phase: str, simulator) -> None called before and after
    the run ("start", "end"), for recording.
    """
    start, cpu_start = time.perf_counter(), time.process_time()
    if isinstance(scene, dict):
        scene = scene_from_result(scene)
    model = build_hold_model(scene, settings, feed_forward=feed_forward, visualize=visualize)
    notes = list(model.notes)
    plant, diagram = model.plant, model.diagram
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    if model.robot_instance is not None:
        plant.SetPositions(plant_context, model.robot_instance, model.robot_positions)
        plant.get_actuation_input_port(model.robot_instance).FixValue(plant_context, model.u_feed_forward)
        plant.get_desired_state_input_port(model.robot_instance).FixValue(
            plant_context, np.concatenate([model.q_desired, np.zeros_like(model.q_desired)])
        )
    obj = scene.object
    from pydrake.math import RigidTransform

    plant.SetFreeBodyPose(plant_context, model.object_body, RigidTransform(np.asarray(obj.X_WO, dtype=float)))
    force_port = plant.get_applied_spatial_force_input_port()
    force_port.FixValue(plant_context, [])
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    if on_simulator is not None:
        on_simulator("start", simulator)
    build_s = time.perf_counter() - start

    t0 = time.perf_counter()
    settle = _run_phase(
        simulator,
        model,
        obj.com_O,
        settings.settle_duration_s,
        settings.settle_translation_limit_m * LOST_FACTOR,
        settings.drift_window_s,
    )
    settle_s = time.perf_counter() - t0
    settle_passed = (
        settle.failure is None
        and settle.translation_m < settings.settle_translation_limit_m
        and settle.rotation_deg < settings.settle_rotation_limit_deg
    )
    if settle.lost:
        notes.append(
            f"settle stopped at {settle.duration_s:.3f} s: the object moved more than "
            f"{LOST_FACTOR:g} x the translation limit"
        )
    if settle.failure:
        notes.append(_failure_note("settle", settle, settings.settle_translation_limit_m))
    contact_force, contact_by_link = _contact_forces_on_object(model, plant_context)
    settle_record = {
        "passed": bool(settle_passed),
        "translation_m": settle.translation_m,
        "rotation_deg": settle.rotation_deg,
        "drift_translation_m": settle.drift_translation_m,
        "drift_rotation_deg": settle.drift_rotation_deg,
        "duration_s": settle.duration_s,
        "max_translation_m": settle.max_translation_m,
        "max_rotation_deg": settle.max_rotation_deg,
        "contact_force_N": contact_force.tolist(),
        "contact_force_by_link_N": contact_by_link,
        "trace": settle.trace,
        "simulation_failed": settle.failure is not None,
    }

    pushes = []
    t0, cpu0 = time.perf_counter(), time.process_time()
    if push:
        settled = context.Clone()
        t_settled = context.get_time()
        magnitude = settings.push_scale * scene.weight_N
        for k, (name, direction) in enumerate(PUSH_DIRECTIONS):
            context.SetTimeStateAndParametersFrom(settled)
            # phases follow each other in time so that a recording plays them in turn
            context.SetTime(t_settled + k * settings.push_duration_s)
            force = magnitude * np.asarray(direction, dtype=float)
            applied = ExternallyAppliedSpatialForce()
            applied.body_index = model.object_body.index()
            applied.p_BoBq_B = np.asarray(obj.com_O, dtype=float)
            applied.F_Bq_W = SpatialForce(np.zeros(3), force)
            force_port.FixValue(plant_context, [applied])
            simulator.Initialize()
            motion = _run_phase(
                simulator,
                model,
                obj.com_O,
                settings.push_duration_s,
                settings.push_translation_limit_m * LOST_FACTOR,
                0.0,
            )
            passed = (
                motion.failure is None
                and motion.max_translation_m < settings.push_translation_limit_m
                and motion.max_rotation_deg < settings.push_rotation_limit_deg
            )
            if motion.failure:
                notes.append(_failure_note(f"push {name}", motion, settings.push_translation_limit_m))
            pushes.append(
                {
                    "direction": name,
                    "force_N": force.tolist(),
                    "passed": bool(passed),
                    "translation_m": motion.max_translation_m,
                    "rotation_deg": motion.max_rotation_deg,
                    "end_translation_m": motion.translation_m,
                    "end_rotation_deg": motion.rotation_deg,
                    "duration_s": motion.duration_s,
                    "simulation_failed": motion.failure is not None,
                }
            )
        force_port.FixValue(plant_context, [])
    pushes_s, pushes_cpu_s = time.perf_counter() - t0, time.process_time() - cpu0
    if on_simulator is not None:
        on_simulator("end", simulator)
    wall = time.perf_counter() - start
    logger.info(
        "drake hold (feed_forward=%s): settle %s (%.2g m, %.2g deg) in %.1f s wall",
        feed_forward,
        "held" if settle_passed else "failed",
        settle.translation_m,
        settle.rotation_deg,
        wall,
    )
    return {
        "engine": ENGINE,
        "feed_forward": bool(feed_forward),
        "settle": settle_record,
        "pushes": pushes,
        "wall_time_s": wall,
        "notes": notes,
        "timings": {
            "build_s": build_s,
            "settle_s": settle_s,
            "pushes_s": pushes_s,
            "cpu_s": time.process_time() - cpu_start,
            "pushes_cpu_s": pushes_cpu_s,
        },
        "contact_links": list(model.contact_links),
        "result_force_by_link_N": _result_forces_by_link(scene),
        "model": {
            "time_step_s": settings.time_step_s,
            "joint_stiffness": settings.joint_stiffness,
            "joint_damping": settings.joint_damping,
            "hydroelastic_modulus_pa": settings.drake_hydroelastic_modulus_pa,
            "hunt_crossley_dissipation_s_per_m": settings.drake_hunt_crossley_dissipation_s_per_m,
            "friction": scene.friction,
            "max_feed_forward_torque": float(np.abs(model.u_feed_forward).max())
            if model.u_feed_forward.size
            else 0.0,
        },
    }


def _run_phase(
    simulator: Simulator,
    model: DrakeHoldModel,
    com_O: np.ndarray,
    duration: float,
    lost_translation: float,
    drift_window: float,
) -> PhaseMotion:
    """Advance duration seconds, sampling the object's pose; stop early once it is lost."""
    plant = model.plant
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(context)
    t_start = context.get_time()

    def pose():
        X = plant.EvalBodyPoseInWorld(plant_context, model.object_body)
        return X.multiply(np.asarray(com_O, dtype=float)), X.rotation().matrix()

    p0, R0 = pose()
    times, points, rotations = [0.0], [p0], [R0]
    failure, lost = None, False
    n = max(1, int(round(duration / SAMPLE_PERIOD_S)))
    for k in range(1, n + 1):
        try:
            simulator.AdvanceTo(t_start + duration * k / n)
        except RuntimeError as e:  # SAP failed to converge, or a non-finite state
            failure = str(e).splitlines()[0].split(" Reasons for")[0]
            break
        p, R = pose()
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(R))):
            failure = "non-finite object pose"
            break
        times.append(duration * k / n)
        points.append(p)
        rotations.append(R)
        if np.linalg.norm(p - p0) > lost_translation:
            lost = True
            break
    translations = [float(np.linalg.norm(p - p0)) for p in points]
    angles = [rotation_angle_deg(R0, R) for R in rotations]
    t_end = times[-1]
    i_window = int(np.searchsorted(times, t_end - drift_window - 1e-9))
    i_window = min(i_window, len(times) - 1)
    every = max(1, int(round(TRACE_PERIOD_S / (duration / n))))
    trace = [[round(times[i], 6), translations[i], angles[i]] for i in range(0, len(times), every)]
    if (len(times) - 1) % every:
        trace.append([round(times[-1], 6), translations[-1], angles[-1]])
    return PhaseMotion(
        translation_m=translations[-1],
        rotation_deg=angles[-1],
        max_translation_m=max(translations),
        max_rotation_deg=max(angles),
        drift_translation_m=float(np.linalg.norm(points[-1] - points[i_window])),
        drift_rotation_deg=rotation_angle_deg(rotations[i_window], rotations[-1]),
        duration_s=float(t_end),
        lost=lost,
        failure=failure,
        trace=trace,
    )


def _contact_forces_on_object(model: DrakeHoldModel, plant_context) -> tuple[np.ndarray, dict]:
    """Return the total contact force on the object now and its part from each link, W, N."""
    plant = model.plant
    results = plant.get_contact_results_output_port().Eval(plant_context)
    inspector = model.scene_graph.model_inspector()
    object_frame = plant.GetBodyFrameIdOrThrow(model.object_body.index())
    by_link: dict[str, np.ndarray] = {}

    def add(link: str, force: np.ndarray) -> None:
        by_link[link] = by_link.get(link, np.zeros(3)) + force

    for i in range(results.num_hydroelastic_contacts()):
        info = results.hydroelastic_contact_info(i)
        surface = info.contact_surface()
        f = info.F_Ac_W().translational()
        # F_Ac_W acts on the body of geometry M at the centroid; on N it is -F
        frame_m, frame_n = inspector.GetFrameId(surface.id_M()), inspector.GetFrameId(surface.id_N())
        if frame_m == object_frame:
            add(plant.GetBodyFromFrameId(frame_n).name(), f)
        elif frame_n == object_frame:
            add(plant.GetBodyFromFrameId(frame_m).name(), -f)
    for i in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(i)
        f = info.contact_force()  # on body B
        if info.bodyB_index() == model.object_body.index():
            add(plant.get_body(info.bodyA_index()).name(), f)
        elif info.bodyA_index() == model.object_body.index():
            add(plant.get_body(info.bodyB_index()).name(), -f)
    total = sum(by_link.values(), np.zeros(3))
    return total, {k: v.tolist() for k, v in sorted(by_link.items())}


def _failure_note(phase: str, motion: PhaseMotion, limit_m: float) -> str:
    """Say that the simulation failed, and whether the object was already beyond its limit then."""
    where = "beyond" if motion.max_translation_m >= limit_m else "still within"
    return (
        f"{phase}: the simulation stopped {motion.duration_s:.3f} s into the phase ({motion.failure}), "
        f"the object then {motion.max_translation_m * 1000:.1f} mm from the phase's start at most, "
        f"{where} the "
        f"{limit_m * 1000:g} mm limit; the phase counts as failed"
    )


def _result_forces_by_link(scene: HoldScene) -> dict:
    """Return the result's contact forces on the object summed per link, W, N."""
    by_link: dict[str, np.ndarray] = {}
    for contact in scene.robot.contacts if scene.robot is not None else ():
        force = np.asarray(contact.force_W, dtype=float)
        by_link[contact.link] = by_link.get(contact.link, np.zeros(3)) + force
    return {k: v.tolist() for k, v in sorted(by_link.items())}


def rotation_angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle of the rotation R_a^T R_b, degrees."""
    c = (np.trace(np.asarray(R_a).T @ np.asarray(R_b)) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))
