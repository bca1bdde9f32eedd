"""A grasp solve's outcome, and its JSON form (schema in docs/result_schema.md).

The metrics here are recomputed at the final configuration from the geometry
(SDF distances, deepest points over the whole cloud, the wrench sum), not
taken from the inner solver.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from sipcc_drake.grasp.problem import GraspProblem

SCHEMA_VERSION = 1


@dataclass
class Contact:
    """One index point carrying normal force at the final pose (world frame, SI)."""

    link: str
    point_W: np.ndarray
    normal_W: np.ndarray
    force_W: np.ndarray
    normal_force: float
    distance: float
    #: exact signed distance to the link's collision geometry (m; nan when not loaded)
    exact_distance: float = float("nan")
    #: the SceneGraph name of the collision geometry of ``link`` (the body) the point touches
    geometry: str = ""


@dataclass
class GraspMetrics:
    """The success test's figures at the final pose.

    penetration_m: L1 over links of max(0, -min distance over the whole cloud), m.
    complementarity_gap: sum over index points of f_N * |g|, N*m.
    balance_residual: ||[sum f + m g ; sum (p - com) x f]||_1 (the paper's code's norm); for a
        robust grasp the mean over its load scenarios of each one's (grasp/robust.py).
    balance_residual_l2: the same in the 2-norm.
    force_residual_N, torque_residual_Nm: 2-norms of the two halves.
    max_contact_distance_m: largest |exact distance| of a loaded contact to its link, m.
    self_penetration_m: deepest overlap of unfiltered robot link pairs (convex hulls), m.
    n_loaded_contacts: index points carrying more than SuccessSettings.loaded_force.
    exact_penetration_m: L1 over links of the deepest exact penetration (m), measured at the cloud
        points the SDF puts near each link; exact_penetration_measured False: an SDF estimate.
    surface_penetration_m: what the exact_penetration condition tests: L1 over contact links of
        each link's deepest exact penetration among those cloud points and the object's surface
        lattice (half the cloud spacing, at most 0.5 mm) inside it (plus the force-free meshes'
        cloud figure), m; nan unless measured. object_surface_penetration_m: the lattice's alone.
    link_feature_penetration_m: what the feature_penetration condition tests: L1 over contact
        links of the deepest of each link's vertices and sharp-edge points inside the object, m
        (nan unless measured).
    edge_force_angle_deg: what the edge_force_angle condition tests: the largest angle between a
        loaded contact's force and its link's outward normal over the contacts within a cloud
        spacing of a sharp object edge, degrees (0 when there are none).
    conditions: the grasp's own conditions (grasp/success.py): name -> value, limit, unit, passed.
    success: the paper's three tests under their tolerances and every condition.
    """

    penetration_m: float
    complementarity_gap: float
    balance_residual: float
    force_residual_N: float
    torque_residual_Nm: float
    success: bool
    balance_residual_l2: float = float("nan")
    max_contact_distance_m: float = float("nan")
    self_penetration_m: float = float("nan")
    n_loaded_contacts: int = 0
    exact_penetration_m: float = float("nan")
    exact_penetration_measured: bool = False
    surface_penetration_m: float = float("nan")
    object_surface_penetration_m: float = float("nan")
    link_feature_penetration_m: float = float("nan")
    edge_force_angle_deg: float = 0.0
    conditions: dict = dataclasses.field(default_factory=dict)
    paper_success: bool = False


def grasp_metrics(problem: GraspProblem, q, Y, Z, tolerances) -> tuple[GraspMetrics, list[Contact]]:
    """Recompute the success test and the loaded contacts at (q, Y, Z)."""
    setup = problem.setup
    Z = np.asarray(Z, dtype=float).reshape(len(Y), problem.force_dim)
    _, g_star = problem.deepest_points(q)
    penetration = float(np.sum(np.maximum(0.0, -g_star)))
    contacts: list[Contact] = []
    if len(Y):
        g = problem.constraint_values(q, Y)
        normal = problem.normal_load(Z)  # summed over the load scenarios of a robust grasp
        gap = float(np.sum(normal * np.abs(g)))
        s0, B = problem.aggregate_linear(Y)
        s = s0 + B @ Z.ravel()
        contacts = [c for c in index_point_list(problem, q, Y, Z) if c.normal_force > 0.0]
    else:
        gap = 0.0
        s = np.concatenate([setup.mass * setup.gravity_W, np.zeros(3)])
        s = (s[None] + problem.scenario_wrenches).ravel() / problem.num_scenarios
    balance = float(np.abs(s).sum())  # robust: the mean over scenarios of each one's L1 residual
    # each scenario's own residual, N and N*m (the largest is reported below)
    fields = s.reshape(-1, 6) * problem.num_scenarios
    if len(Y) and problem.num_scenarios > 1:
        fields = problem.scenario_residuals(Y, Z)
    paper = (
        penetration < tolerances.penetration_tolerance
        and gap < tolerances.complementarity_gap_tolerance
        and balance < tolerances.balance_tolerance
    )
    figures = problem.success_figures(q, Y, Z)
    conditions = problem.success_test.conditions_with_penetration(figures)
    if len(Y):
        exact = figures.contact_distances
        loaded = [i for i in range(len(Y)) if Z[i, problem.normal_force_index] > 0.0]
        for contact, i in zip(contacts, loaded):
            contact.exact_distance = float(exact[i])
    metrics = GraspMetrics(
        penetration_m=penetration,
        complementarity_gap=gap,
        balance_residual=balance,
        force_residual_N=float(np.max(np.linalg.norm(fields[:, :3], axis=1))),
        torque_residual_Nm=float(np.max(np.linalg.norm(fields[:, 3:], axis=1))),
        success=bool(paper and all(c.passed for c in conditions)),
        balance_residual_l2=float(np.linalg.norm(s)),
        max_contact_distance_m=figures.max_contact_distance,
        self_penetration_m=figures.self_penetration,
        n_loaded_contacts=figures.n_loaded,
        exact_penetration_m=figures.cloud_penetration if figures.penetration_exact else figures.penetration,
        exact_penetration_measured=figures.penetration_exact,
        surface_penetration_m=figures.penetration if figures.penetration_exact else float("nan"),
        object_surface_penetration_m=figures.object_surface_penetration,
        link_feature_penetration_m=(figures.link_feature_penetration if figures.penetration_exact
                                    else float("nan")),
        edge_force_angle_deg=figures.edge_force_angle,
        conditions={
            c.name: {"value": float(c.value), "limit": float(c.limit), "unit": c.unit, "passed": c.passed}
            for c in conditions
        },
        paper_success=bool(paper),
    )
    return metrics, contacts


def _geometry_name(setup, link: int) -> str:
    names = getattr(setup, "link_geometries", None) or []
    return names[link] if link < len(names) else ""


def index_point_list(problem: GraspProblem, q, Y, Z, scenario: int = 0) -> list[Contact]:
    """Every index point with its force (zero or not) and distance at q, as Contact records.

    scenario: which load scenario's field (0: gravity alone, the only one of a plain grasp).
    """
    if not len(Y):
        return []
    Z = np.asarray(Z, dtype=float).reshape(len(Y), problem.force_dim)
    Z = problem.scenario_forces(Z)[scenario]
    g = problem.constraint_values(q, Y)
    links, points = problem.split(Y)
    directions = problem.unit_wrenches(Y)[:, :, :3]
    cloud = problem.setup.cloud_W
    return [
        Contact(
            link=problem.setup.link_names[links[i]],
            point_W=cloud.points[points[i]].copy(),
            normal_W=cloud.normals[points[i]].copy(),
            force_W=directions[i].T @ Z[i],
            normal_force=float(Z[i, problem.num_edges]),
            distance=float(g[i]),
            geometry=_geometry_name(problem.setup, int(links[i])),
        )
        for i in range(len(Y))
    ]


@dataclass
class GraspResult:
    """What solve_grasp returns: the SIPCC result plus the grasp's own view of it."""

    problem: GraspProblem
    sipcc: Any  # sipcc_drake.sipcc.SipccResult
    q: np.ndarray
    metrics: GraspMetrics
    contacts: list[Contact]
    settings: dict
    #: (q, Y, Z) after each outer iteration, for animations.
    iterates: list = dataclasses.field(default_factory=list)
    #: one dict per attempt when restarts were allowed (grasp/restarts.py); empty otherwise.
    attempts: list = dataclasses.field(default_factory=list)
    #: the verification of the returned iterate the caller asked for (the physics hold check's
    #: report as a dict, under "hold" in the JSON); None when none was asked for or run.
    verification: dict | None = None
    #: the earlier stages of a staged solve (a robust grasp's plain, direct and ramp stages,
    #: grasp/robust.py solve_from_plain), one dict each with its iterations and time_s; else empty.
    stages: list = dataclasses.field(default_factory=list)

    @property
    def status(self) -> str:
        """The solver's status as a string ("converged", "max_iterations", ...)."""
        return _plain(self.sipcc.status)

    @property
    def converged(self) -> bool:
        """The solver converged and the grasp's success test holds."""
        return self.status == "converged" and self.metrics.success

    @property
    def total_time_s(self) -> float:
        """Solver seconds over all attempts (the returned run's own without restarts), with its
        earlier stages."""
        if self.attempts:
            return float(sum(a["time_s"] for a in self.attempts))
        return float(self.sipcc.total_time_s + sum(s["time_s"] for s in self.stages))

    @property
    def total_iterations(self) -> int:
        """Outer iterations over all attempts (the returned run's own without restarts), with its
        earlier stages."""
        if self.attempts:
            return int(sum(a["iterations"] for a in self.attempts))
        return int(self.sipcc.iterations + sum(s["iterations"] for s in self.stages))

    def to_json(self) -> dict:
        """The documented JSON result (docs/result_schema.md), plain Python types only."""
        setup = self.problem.setup
        scene = setup.scene
        plant = scene.plant
        context = plant.CreateDefaultContext()
        plant.SetPositions(context, self.q)
        names = scene.q_names()
        X_WB = plant.EvalBodyPoseInWorld(context, scene.base_body)
        quat = X_WB.rotation().ToQuaternion()
        joints = {}
        for index in plant.GetJointIndices(scene.robot_instance):
            joint = plant.get_joint(index)
            if joint.num_positions() == 1:
                joints[joint.name()] = float(self.q[joint.position_start()])
        links = []
        for i, (body, X_BG, name, mesh) in enumerate(zip(
            setup.distance.bodies, setup.distance.X_BG, setup.link_names, setup.link_meshes
        )):
            X_WG = plant.EvalBodyPoseInWorld(context, body).multiply(X_BG)
            pose = X_WG.GetAsMatrix4().tolist()
            # X_WG: the mesh (geometry) frame G in W, Drake's name; X_WL: the same, kept for compatibility
            entry = {"name": name, "mesh": str(mesh), "X_WG": pose, "X_WL": pose,
                     "body": body.name(), "geometry": _geometry_name(setup, i)}
            if i < len(setup.sdf_resolutions):
                entry["sdf_resolution"] = float(setup.sdf_resolutions[i])
            links.append(entry)
        sip = self.sipcc
        history = [_plain(dataclasses.asdict(r)) for r in sip.history]
        for entry, (q_k, Y_k, Z_k) in zip(history, self.iterates):
            entry["q_vector"] = [float(v) for v in q_k]
            entry["index_points"] = [
                _plain(dataclasses.asdict(c)) for c in index_point_list(self.problem, q_k, Y_k, Z_k)
            ]
        for entry in history:  # the documented names (docs/result_schema.md), in seconds
            for name in ("mpcc_time", "oracle_time", "line_search_time"):
                if name in entry:
                    entry.setdefault(f"{name}_s", entry[name])
        phases = sip.timings
        timings = {
            "oracle_s": phases.oracle,
            "exchange_s": phases.exchange,
            "mpcc_build_s": phases.mpcc_build,
            "mpcc_s": phases.mpcc_solve,
            "line_search_s": phases.line_search,
            "other_s": phases.other,
            "problem_evaluation_s": phases.problem_evaluation,
            "total_s": sip.total_time_s,
            **{f"setup_{k}": v for k, v in setup.setup_times.items()},
        }
        return {
            "schema_version": SCHEMA_VERSION,
            "status": self.status,
            "reason": str(getattr(sip, "reason", "")),
            "time_s": float(sip.total_time_s),
            "iterations": int(sip.iterations),
            "robot": {"name": scene.robot.name, "urdf": str(scene.robot.description_path),
                      "package_paths": [[name, str(folder)] for name, folder in scene.robot.package_paths],
                      "parsed_urdf": str(scene.robot.drake_path)},
            "q": joints,
            "base": {
                "position": X_WB.translation().tolist(),
                "quaternion_wxyz": [quat.w(), quat.x(), quat.y(), quat.z()],
                "rpy": RollPitchYaw(X_WB.rotation()).vector().tolist(),
            },
            "q_start": [float(v) for v in self.problem.q_start],
            "q_names": list(names),
            "q_vector": [float(v) for v in self.q],
            "base_reference_R_W": (np.eye(3) if scene.base_reference_R_W is None
                                   else np.asarray(scene.base_reference_R_W)).tolist(),
            "links": links,
            "self_collision_filtered_pairs": _filtered_pairs(scene, setup.link_names),
            "object": {
                "name": scene.object.name,
                "mesh": str(scene.object.mesh_path),
                "X_WO": scene.X_WO.GetAsMatrix4().tolist(),
                "mass": setup.mass,
                "com_W": setup.com_W.tolist(),
                "wall_thickness": setup.wall_thickness,
            },
            "gravity_W": setup.gravity_W.tolist(),
            "friction": setup.friction,
            "contacts": [_plain(dataclasses.asdict(c)) for c in self.contacts],
            "metrics": _plain(dataclasses.asdict(self.metrics)),
            "history": history,
            "settings": _settings_json({**self.settings, "self_collision_ignored": [
                list(p) for p in setup.self_collision_ignored], "hand": setup.hand_report}),
            "timings": _plain(timings),
            "n_cloud_points": int(len(setup.cloud_W.points)),
            "avg_index_points": float(sip.avg_index_before_exchange),
            "avg_active_index_points": float(sip.avg_index_after_exchange),
            "attempts": _plain(self.attempts),
            **({"stages": _plain(self.stages)} if self.stages else {}),
            "total_time_s": self.total_time_s,
            "total_iterations": self.total_iterations,
            **({"hold": _plain(self.verification)} if self.verification is not None else {}),
            **(robust_json(self.problem, self.q, self.sipcc.index_points, self.sipcc.forces)
               if self.problem.num_scenarios > 1 else {}),
        }


def _contact_json(contact: Contact) -> dict:
    return _plain(dataclasses.asdict(contact))


def robust_json(problem: GraspProblem, q, Y, Z) -> dict:
    """A robust grasp's extra JSON fields (docs/result_schema.md): "robust" (each scenario's
    wrench, balance and loaded contacts; the feed-forward's rule and figures) and "hold_contacts"
    (the feed-forward field the hold check presses with, grasp/squeeze.py)."""
    from sipcc_drake.grasp.squeeze import RULE, feed_forward_field

    Y = np.asarray(Y)
    Z = np.asarray(Z, dtype=float).reshape(len(Y), problem.force_dim)
    residuals = problem.scenario_residuals(Y, Z) if len(Y) else (
        np.concatenate([problem.setup.mass * problem.setup.gravity_W, np.zeros(3)])[None]
        + problem.scenario_wrenches)
    scenarios = []
    for j, name in enumerate(problem.scenario_names):
        records = [c for c in index_point_list(problem, q, Y, Z, scenario=j) if c.normal_force > 0.0]
        s = residuals[j]
        scenarios.append({
            "name": name,
            "wrench_W": [float(v) for v in problem.scenario_wrenches[j]],
            "balance_residual": float(np.abs(s).sum()),
            "force_residual_N": float(np.linalg.norm(s[:3])),
            "torque_residual_Nm": float(np.linalg.norm(s[3:])),
            "total_normal_force_N": float(sum(c.normal_force for c in records)),
            "n_loaded_contacts": len(records),
            "contacts": [_contact_json(c) for c in records],
        })
    field = feed_forward_field(problem, Y, Z) if len(Y) else np.zeros((0, problem.field_dim))
    hold = []
    if len(Y):
        g = problem.constraint_values(q, Y)
        links, points = problem.split(Y)
        directions = problem.unit_wrenches(Y)[:, :, :3]
        cloud = problem.setup.cloud_W
        for i in np.flatnonzero(field[:, problem.num_edges] > 0.0):
            hold.append(Contact(
                link=problem.setup.link_names[links[i]], point_W=cloud.points[points[i]].copy(),
                normal_W=cloud.normals[points[i]].copy(), force_W=directions[i].T @ field[i],
                normal_force=float(field[i, problem.num_edges]), distance=float(g[i]),
            ))
    s0, B = problem.field_aggregate(Y)
    ff_residual = s0 + B @ field.ravel()
    gravity_total = scenarios[0]["total_normal_force_N"]
    total = float(sum(c.normal_force for c in hold))
    return {
        "robust": {
            "settings": problem.robust.describe(),
            "n_scenarios": int(problem.num_scenarios),
            "scenarios": scenarios,
            "feed_forward": {
                "rule": RULE,
                "balance_residual": float(np.abs(ff_residual).sum()),
                "total_normal_force_N": total,
                "squeeze_N": total - gravity_total,
            },
        },
        "hold_contacts": [_contact_json(c) for c in hold],
    }


def _filtered_pairs(scene, link_names: list[str]) -> list[list[str]]:
    """Pairs of contact links whose collision SceneGraph filters (adjacent links and declared groups)."""
    inspector = scene.scene_graph.model_inspector()
    plant = scene.plant
    geometry = {}
    for body, _, _ in scene.contact_links:
        ids = plant.GetCollisionGeometriesForBody(body)
        if ids:
            geometry[body.name()] = ids
    # each body once, however many collision geometries (contact links) it has
    names = list(dict.fromkeys(n for n in link_names if n in geometry))
    pairs = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            if all(
                inspector.CollisionFiltered(ga, gb) for ga in geometry[a] for gb in geometry[b]
            ):
                pairs.append([a, b])
    return pairs


#: settings.grasp.discretization fields also written under their first names (the JSON only
#: adds fields): new name -> old name.
_DISCRETIZATION_OLD_NAMES = {"cloud_res": "cloud_spacing", "sdf_res": "sdf_resolution"}


def _settings_json(settings: dict) -> dict:
    """The JSON's settings: _plain(settings), with settings.grasp.discretization's cloud_res and
    sdf_res also under their first names, cloud_spacing and sdf_resolution (same values)."""
    out = _plain(settings)
    discretization = (out.get("grasp") or {}).get("discretization") if isinstance(out, dict) else None
    if isinstance(discretization, dict):
        for new, old in _DISCRETIZATION_OLD_NAMES.items():
            if new in discretization:
                discretization.setdefault(old, discretization[new])
    return out


def _plain(value):
    """JSON-ready copy: numpy to lists and floats, enums to their values, inf/nan to None."""
    if isinstance(value, enum.Enum):
        return _plain(value.value)
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _plain(dataclasses.asdict(value))
    if isinstance(value, RigidTransform):
        return value.GetAsMatrix4().tolist()
    if value is None or isinstance(value, (str, int, bool)):
        return value
    return str(value)
