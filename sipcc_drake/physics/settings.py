"""Settings of the physics hold check: test durations and limits, and each engine's knobs."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from sipcc_drake.validation import check_fields


@dataclass(frozen=True)
class HoldSettings:
    """What the hold check simulates and what it calls a hold (SI units).

    Shared by every engine (the MuJoCo engine reads the common fields and its own ``mujoco_*``
    fields, the Drake engine its ``drake_*`` fields).

    Settle test (from the result's pose, the object free under gravity, the robot holding q):
    settle_duration_s: simulated time of the settle, s (issue 13: 2 s).
    settle_translation_limit_m: the object's centre of mass may move less than this over the
        settle, m (5 mm).
    settle_rotation_limit_deg: the object may turn less than this over the settle, degrees (5).
    drift_window_s: the drift is the motion over the last this-many seconds of the settle, s
        (0.5): a slow creep that has not yet crossed the limits shows there.

    Push test (each push starts from the settled state, not from the previous push's end):
    push_scale: push force as a fraction of the object's weight m*|g| (0.5), applied at the
        centre of mass along +x, -x, +y, -y, +z, -z of the world in turn.
    push_duration_s: simulated time of each push, s (1 s).
    push_translation_limit_m: motion limit of the centre of mass during a push, m (2 cm).
    push_rotation_limit_deg: rotation limit during a push, degrees (15).

    time_step_s: the discrete plant's time step, s (1 ms: SAP's joint PD is stable there with
        the gains below).

    Robot hold (both engines):
    joint_stiffness: proportional gain of each joint's position hold, N*m/rad (N/m for a
        prismatic joint). Stiff enough that the feed-forward torques of a few N*m deflect a
        joint by about 1e-4 rad.
    joint_damping: derivative gain of each joint's hold, N*m*s/rad.
    squeeze_joint_stiffness: the joints' proportional gain when the result is a robust grasp
        (it names hold_contacts, the squeeze of grasp/squeeze.py), N*m/rad; None: held with
        joint_stiffness like a plain result. A position hold as stiff as joint_stiffness cannot
        press: joint and contact act as springs in series, the stiff joint takes the
        feed-forward and the contact almost none (the gripper's glass settled with the same
        forces, to 0.01 N, with and without it). A hand that squeezes holds its fingers with an
        impedance softer than its contacts and presses by torque (README "Robust grasps": the
        choice of the value and the pushes measured at 10, 100 and 1e4).
    squeeze_joint_damping: the joints' derivative gain with squeeze_joint_stiffness,
        N*m*s/rad (the plain hold's ratio damping / stiffness, 5 ms).
    contact_link_distance_m: only robot links whose collision mesh comes within this distance
        of the object (at the result's pose) get contact geometry, m; the others cannot touch
        the object during a hold that passes (a hold moving more than this has failed anyway).

    Drake engine (sipcc_drake/physics/drake_engine.py):
    drake_hydroelastic_modulus_pa: hydroelastic modulus of the compliant robot links, Pa (1e7:
        a stiff rubber pad; at 10 N over 1 cm^2 it sinks about 0.1 mm).
    drake_hunt_crossley_dissipation_s_per_m: Hunt-Crossley dissipation of the links, s/m.
    drake_link_resolution_hint_m: resolution hint of the links' compliant hydroelastic meshes, m
        (each link is a Convex: Drake builds its pressure field from the hull's own faces and
        ignores the hint; kept for primitives). Every link is its mesh's convex hull; a link whose
        hull is more than 5 % larger than its mesh is named in the run's notes (none of the
        built-in robots' links is: hull volume = mesh volume).
    drake_object_resolution_hint_m: resolution hint of the object's rigid hydroelastic
        representation, m (used when the object is a primitive; a Mesh is used as it is).
    drake_margin_m: hydroelastic margin of the compliant links, m (0: contact only on overlap).
    drake_sap_near_rigid_threshold: SAP's near-rigid threshold (Drake's default 1.0).
    drake_record_dt_s: sample period of the trajectory kept for the HTML replay, s.
    """

    settle_duration_s: float = 2.0
    settle_translation_limit_m: float = 5e-3
    settle_rotation_limit_deg: float = 5.0
    drift_window_s: float = 0.5
    push_scale: float = 0.5
    push_duration_s: float = 1.0
    push_translation_limit_m: float = 0.02
    push_rotation_limit_deg: float = 15.0
    time_step_s: float = 1e-3
    joint_stiffness: float = 1e4
    joint_damping: float = 50.0
    squeeze_joint_stiffness: float | None = 100.0
    squeeze_joint_damping: float = 0.5
    contact_link_distance_m: float = 0.02
    drake_hydroelastic_modulus_pa: float = 1e7
    drake_hunt_crossley_dissipation_s_per_m: float = 5.0
    drake_link_resolution_hint_m: float = 0.01
    drake_object_resolution_hint_m: float = 0.005
    drake_margin_m: float = 0.0
    drake_sap_near_rigid_threshold: float = 1.0
    drake_record_dt_s: float = 0.02

    def __post_init__(self) -> None:
        check_fields(
            self,
            positive=("settle_duration_s", "settle_translation_limit_m", "settle_rotation_limit_deg",
                      "drift_window_s", "push_duration_s", "push_translation_limit_m",
                      "push_rotation_limit_deg", "time_step_s", "joint_stiffness",
                      "squeeze_joint_stiffness", "contact_link_distance_m", "drake_hydroelastic_modulus_pa",
                      "drake_link_resolution_hint_m", "drake_object_resolution_hint_m",
                      "drake_record_dt_s"),
            non_negative=("push_scale", "joint_damping", "squeeze_joint_damping",
                          "drake_hunt_crossley_dissipation_s_per_m", "drake_margin_m",
                          "drake_sap_near_rigid_threshold"),
        )

    def squeeze_hold(self, squeeze: bool) -> bool:
        """Whether a scene's joints get the squeeze gains: a robust result's (squeeze: it presses
        with hold_contacts) unless squeeze_joint_stiffness is None."""
        return bool(squeeze) and self.squeeze_joint_stiffness is not None

    def held_as(self, squeeze: bool) -> "HoldSettings":
        """The settings a scene's joints are held with (squeeze_hold: the squeeze gains)."""
        if not self.squeeze_hold(squeeze):
            return self
        return dataclasses.replace(self, joint_stiffness=float(self.squeeze_joint_stiffness),
                                   joint_damping=float(self.squeeze_joint_damping))
