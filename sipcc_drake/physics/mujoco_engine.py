"""The MuJoCo engine of the physics hold check (issue 13; contract: engine_contract.md).

``run_hold(scene, settings, feed_forward=..., push=...)`` builds the MuJoCo model of the scene
(mujoco_model.py: the robot from its URDF, welded, PD-held at q, gravity compensated; the object
free, as convex pieces), then:

1. settle: settings.settle_duration_s from rest, the joints held at q by the position actuators
   plus, with feed_forward, the constant generalised force tau = sum_i J_i(p_i)^T f_i
   (feed_forward_torques) applied through qfrc_applied;
2. pushes: from the settled state (MuJoCo's integration state: positions, velocities, warm start,
   controls, applied forces), push_scale * m * |g| at the object's centre of mass (xfrc_applied)
   along +x, -x, +y, -y, +z, -z of W, each for push_duration_s, each from the settled state again.

The object's motion is measured from its free joint's qpos after every step: centre of mass
p_WCom = p_WO + R_WO com_O, rotation angle of R_start^T R.

mujoco is imported only inside the functions (it is the optional extra ``physics``).
"""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path

import numpy as np

from sipcc_drake.physics.mujoco_model import MujocoHoldModel, build_hold_model
from sipcc_drake.physics.mujoco_settings import MujocoSettings
from sipcc_drake.physics.scene import HoldContact, HoldScene, scene_from_result
from sipcc_drake.physics.settings import HoldSettings

logger = logging.getLogger(__name__)

ENGINE = "mujoco"

#: The push directions of the contract, in order.
PUSH_DIRECTIONS = (("+x", (1, 0, 0)), ("-x", (-1, 0, 0)), ("+y", (0, 1, 0)), ("-y", (0, -1, 0)),
                   ("+z", (0, 0, 1)), ("-z", (0, 0, -1)))


def run_hold(scene: HoldScene | dict, settings: HoldSettings, *, feed_forward: bool, push: bool,
             mujoco_settings: MujocoSettings | None = None, cache_dir: str | Path | None = None) -> dict:
    """Simulate the hold of scene in MuJoCo and return the contract's dict (engine_contract.md).

    scene: a HoldScene or a sipcc-grasp result dict. mujoco_settings: this engine's knobs
    (default: MujocoSettings.from_hold_settings(settings)). cache_dir: the geometry cache for the
    object's convex pieces (default: $SIPCC_DRAKE_CACHE or ~/.cache/sipcc_drake).
    Adds to the contract's fields: "mujoco" (model and contact diagnostics) and "timings".
    """
    import mujoco

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(_log_mujoco_warning)  # not MuJoCo's MUJOCO_LOG.TXT in the cwd
    try:
        return _run_hold(scene, settings, feed_forward=feed_forward, push=push,
                         mujoco_settings=mujoco_settings, cache_dir=cache_dir)
    finally:
        mujoco.set_mju_user_warning(previous)


def _log_mujoco_warning(message: str) -> None:
    logger.warning("mujoco: %s", message.strip())


def _run_hold(scene, settings: HoldSettings, *, feed_forward: bool, push: bool,
              mujoco_settings: MujocoSettings | None, cache_dir) -> dict:
    import mujoco

    start = time.perf_counter()
    if isinstance(scene, dict):
        scene = scene_from_result(scene)
    ms = mujoco_settings or MujocoSettings.from_hold_settings(settings)
    hold = build_hold_model(scene, settings, ms, cache_dir=cache_dir)
    model = hold.model
    notes = list(hold.notes)
    build_s = time.perf_counter() - start

    data = mujoco.MjData(model)
    data.qpos[:] = hold.qpos_start
    data.ctrl[:] = hold.actuator_targets
    mujoco.mj_forward(model, data)
    tau = np.zeros(model.nv)
    contacts = scene.robot.contacts if scene.robot is not None else ()
    if feed_forward and contacts:
        tau = feed_forward_torques(hold, data, contacts)
        data.qfrc_applied[:] = tau
        notes.append(f"feed-forward from {len(contacts)} contact forces: |tau|max "
                     f"{np.abs(tau).max():.3g} (N*m or N)")
    elif feed_forward:
        notes.append("feed-forward asked, but the scene has no contact forces")

    sim = _Simulation(hold, data, ms)
    pose_start = sim.object_pose()
    settle_start = time.perf_counter()
    n_settle = _steps(settings.settle_duration_s, settings.time_step_s)
    lost_m = None if ms.lost_factor is None else ms.lost_factor * settings.settle_translation_limit_m
    track = sim.run(n_settle, pose_start, stop_beyond_m=lost_m)
    duration = track.steps * settings.time_step_s
    if track.blew_up:
        notes.append(f"simulation blew up (non-finite state or bad accelerations) at t = {duration:.3f} s")
    elif track.steps < n_settle:
        notes.append(f"settle stopped at t = {duration:.3f} s: the object moved more than "
                     f"{lost_m * 1e3:g} mm (lost)")
    drift_steps = min(track.steps, _steps(settings.drift_window_s, settings.time_step_s))
    drift_from = track.poses[track.steps - drift_steps] if drift_steps else track.poses[track.steps]
    pose_end = track.poses[track.steps]
    settle = {
        "passed": bool(not track.blew_up and track.translation_m[-1] < settings.settle_translation_limit_m
                       and track.rotation_deg[-1] < settings.settle_rotation_limit_deg),
        "translation_m": float(track.translation_m[-1]),
        "rotation_deg": float(track.rotation_deg[-1]),
        "drift_translation_m": _translation(drift_from, pose_end),
        "drift_rotation_deg": _rotation_deg(drift_from, pose_end),
        "duration_s": float(duration),
        "max_translation_m": float(track.translation_m.max()),
        "max_rotation_deg": float(track.rotation_deg.max()),
    }
    diagnostics = _contact_diagnostics(hold, data, ms.max_contacts_reported)
    diagnostics["max_joint_deflection"] = _joint_deflection(hold, data)
    if diagnostics["max_joint_deflection"] > ms.unstable_deflection:
        notes.append(f"WARNING: a joint ended the settle {diagnostics['max_joint_deflection']:.3g} "
                     "(rad or m) from its q: the PD hold was overwhelmed or unstable")
    diagnostics["feed_forward_tau"] = tau[hold.robot_dofs].tolist()
    settle_s = time.perf_counter() - settle_start

    pushes = []
    push_start = time.perf_counter()
    if push:
        settled = sim.save()
        force = settings.push_scale * scene.weight_N
        n_push = _steps(settings.push_duration_s, settings.time_step_s)
        for label, direction in PUSH_DIRECTIONS:
            sim.restore(settled)
            force_W = force * np.asarray(direction, dtype=float)
            data.xfrc_applied[hold.object_body, :3] = force_W
            push_track = sim.run(n_push, pose_end)
            data.xfrc_applied[hold.object_body, :] = 0.0
            entry = {
                "direction": label,
                "force_N": force_W.tolist(),
                "passed": bool(not push_track.blew_up
                               and push_track.translation_m.max() < settings.push_translation_limit_m
                               and push_track.rotation_deg.max() < settings.push_rotation_limit_deg),
                "translation_m": float(push_track.translation_m.max()),
                "rotation_deg": float(push_track.rotation_deg.max()),
                "end_translation_m": float(push_track.translation_m[-1]),
                "end_rotation_deg": float(push_track.rotation_deg[-1]),
            }
            if push_track.blew_up:
                notes.append(f"push {label}: simulation blew up")
            pushes.append(entry)
        sim.restore(settled)
    push_s = time.perf_counter() - push_start

    diagnostics["n_pieces"] = len(hold.pieces.pieces)
    diagnostics["pieces_source"] = hold.pieces.source
    return {
        "engine": ENGINE,
        "feed_forward": bool(feed_forward),
        "settle": settle,
        "pushes": pushes,
        "wall_time_s": time.perf_counter() - start,
        "notes": notes,
        "timings": {"build_s": build_s, "settle_s": settle_s, "pushes_s": push_s},
        "mujoco": diagnostics,
    }


def feed_forward_torques(hold: MujocoHoldModel, data, contacts: tuple[HoldContact, ...]) -> np.ndarray:
    """(nv,) generalised force sum_i J_i(p_i)^T f_i over the contacts, at data's configuration.

    f_i (force_W) is the force ON THE OBJECT; J_i is the translational Jacobian in W of the point
    p_i (point_W) fixed on link i. Applied to the robot's joints with the PD hold, it makes link i
    push on the object with f_i in static balance (the object pushes back with -f_i, whose
    generalised force J_i^T (-f_i) it cancels). Zero on the object's own dofs. data must hold
    kinematics (mj_forward) at the configuration wanted.
    """
    import mujoco

    model = hold.model
    tau = np.zeros(model.nv)
    jacp = np.zeros((3, model.nv))
    for contact in contacts:
        body = hold.link_bodies[contact.link]
        mujoco.mj_jac(model, data, jacp, None, np.asarray(contact.point_W, dtype=float), body)
        tau += jacp.T @ np.asarray(contact.force_W, dtype=float)
    tau[hold.object_dofs:hold.object_dofs + 6] = 0.0
    return tau


class _Track:
    """The object's motion over a run: poses (n+1, 7) [p_WCom, quat wxyz], distances per step."""

    def __init__(self, poses: np.ndarray, steps: int, reference: np.ndarray, blew_up: bool):
        self.poses = poses[: steps + 1]
        self.steps = steps
        self.blew_up = blew_up
        self.translation_m = np.linalg.norm(self.poses[:, :3] - reference[:3], axis=1)
        self.rotation_deg = np.array([_rotation_deg(reference, pose) for pose in self.poses])
        if blew_up:
            self.translation_m[-1] = math.inf
            self.rotation_deg[-1] = math.inf


class _Simulation:
    """Steps a MuJoCo model and reads the object's pose from its free joint's qpos."""

    def __init__(self, hold: MujocoHoldModel, data, ms: MujocoSettings):
        import mujoco

        self.hold = hold
        self.data = data
        self.com_O = np.asarray(hold.model.body_ipos[hold.object_body], dtype=float)
        self.state_kind = mujoco.mjtState.mjSTATE_INTEGRATION

    def object_pose(self) -> np.ndarray:
        """(7,) [p_WCom (3), quaternion wxyz (4)] of the object now."""
        qpos = self.data.qpos[self.hold.object_qpos:self.hold.object_qpos + 7]
        quat = qpos[3:] / np.linalg.norm(qpos[3:])
        return np.concatenate([qpos[:3] + _quat_rotate(quat, self.com_O), quat])

    def run(self, steps: int, reference: np.ndarray, *, stop_beyond_m: float | None = None) -> _Track:
        """Step steps times (or until the centre of mass is stop_beyond_m from reference's)."""
        import mujoco

        model, data = self.hold.model, self.data
        poses = np.empty((steps + 1, 7))
        poses[0] = self.object_pose()
        done, blew_up = 0, False
        bad_qacc = data.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        bad_before = bad_qacc.number
        for k in range(1, steps + 1):
            mujoco.mj_step(model, data)
            pose = self.object_pose()
            if bad_qacc.number > bad_before or not np.isfinite(data.qpos).all():
                blew_up = True
                poses[k] = poses[k - 1]
                done = k
                break
            poses[k] = pose
            done = k
            if stop_beyond_m is not None and np.linalg.norm(pose[:3] - reference[:3]) > stop_beyond_m:
                break
        return _Track(poses, done, reference, blew_up)

    def save(self) -> np.ndarray:
        import mujoco

        state = np.empty(mujoco.mj_stateSize(self.hold.model, self.state_kind))
        mujoco.mj_getState(self.hold.model, self.data, state, self.state_kind)
        return state

    def restore(self, state: np.ndarray) -> None:
        import mujoco

        mujoco.mj_setState(self.hold.model, self.data, state, self.state_kind)
        mujoco.mj_forward(self.hold.model, self.data)


def _contact_diagnostics(hold: MujocoHoldModel, data, max_listed: int) -> dict:
    """Robot-object contacts now: count, net force on the object, normal force per link."""
    import mujoco

    model = hold.model
    mujoco.mj_forward(model, data)
    net = np.zeros(3)
    per_link: dict[str, float] = {}
    listed = []
    wrench = np.zeros(6)
    count = 0
    for i in range(data.ncon):
        contact = data.contact[i]
        bodies = (model.geom_bodyid[contact.geom1], model.geom_bodyid[contact.geom2])
        if hold.object_body not in bodies:
            continue
        count += 1
        mujoco.mj_contactForce(model, data, i, wrench)
        frame = contact.frame.reshape(3, 3)  # rows: normal (from geom1 to geom2), tangents
        force_W = frame.T @ wrench[:3]  # force on geom2 from geom1
        on_object = force_W if bodies[1] == hold.object_body else -force_W
        net += on_object
        link_body = bodies[0] if bodies[1] == hold.object_body else bodies[1]
        link = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, link_body) or "world"
        per_link[link] = per_link.get(link, 0.0) + float(wrench[0])
        if len(listed) < max_listed:
            listed.append({"link": link, "point_W": contact.pos.tolist(), "force_W": on_object.tolist(),
                           "depth_m": float(-contact.dist)})
    return {"n_contacts_end": count, "net_contact_force_W": net.tolist(),
            "normal_force_by_link_N": per_link, "contacts_end": listed}


def _joint_deflection(hold: MujocoHoldModel, data) -> float:
    """Largest |q - target| over the held joints now, rad or m."""
    model = hold.model
    if model.nu == 0:
        return 0.0
    q = np.array([data.qpos[model.jnt_qposadr[model.actuator_trnid[a, 0]]] for a in range(model.nu)])
    return float(np.abs(q - hold.actuator_targets).max())


def _steps(duration_s: float, dt: float) -> int:
    return max(0, int(round(duration_s / dt)))


def _translation(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(b[:3] - a[:3]))


def _rotation_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle of the rotation between two poses' quaternions (wxyz), degrees."""
    w1, v1 = a[3], a[4:7]
    w2, v2 = b[3], b[4:7]
    w = w1 * w2 + float(np.dot(v1, v2))  # conj(a) * b, written out
    v = w1 * v2 - w2 * v1 - np.cross(v1, v2)
    return math.degrees(2.0 * math.atan2(float(np.linalg.norm(v)), abs(w)))


def _quat_rotate(quat: np.ndarray, v: np.ndarray) -> np.ndarray:
    w, x, y, z = quat
    u = np.array([x, y, z])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)
